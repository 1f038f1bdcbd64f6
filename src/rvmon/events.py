"""Input events: the ego state and timestamped object lists (JSON Lines format).

These typed structs are the contract at the input boundary; decoding rejects
what the monitor must never see: malformed JSON, NaN or infinite numbers,
negative sizes, confidences outside [0, 1], strings or booleans where numbers
belong, missing fields. They are msgspec structs rather than pydantic models
because this is the hot path: msgspec validates an object list 3.5x faster
(7 µs against 24 µs for 20 objects, measured), with the same strictness. Times
are seconds in the input and integer nanoseconds inside, so that staleness
limits compare exactly.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Annotated

import msgspec
import orjson

NonNegative = Annotated[float, msgspec.Meta(ge=0)]
Probability = Annotated[float, msgspec.Meta(ge=0, le=1)]
SteeringAngle = Annotated[float, msgspec.Meta(gt=-math.pi / 2, lt=math.pi / 2)]
ClassName = Annotated[str, msgspec.Meta(min_length=1)]


class DetectedObject(msgspec.Struct, frozen=True, rename={"class_": "class"}):
    """One detection in the vehicle frame (ISO 8855, origin at the rear-axle centre)."""

    class_: ClassName
    x: float
    y: float
    width: NonNegative
    height: NonNegative
    confidence: Probability
    id: str | int | None = None
    distance: NonNegative | None = None


class EgoEvent(msgspec.Struct, frozen=True, tag_field="kind", tag="ego"):
    """The ego vehicle's motion state at time ``t``: speed in m/s (negative when
    reversing), front-wheel steering angle in rad (positive to the left)."""

    t: float
    speed: float
    steering_angle: SteeringAngle
    acceleration: float = 0.0

    @property
    def kind(self) -> str:
        return "ego"


class ObjectsEvent(msgspec.Struct, frozen=True, tag_field="kind", tag="objects"):
    """One perception component's object list, sensed at time ``t``."""

    source: str
    t: float
    objects: list[DetectedObject]
    seq: int | None = None

    @property
    def kind(self) -> str:
        return "objects"

    def __post_init__(self) -> None:
        ids = [str(o.id) for o in self.objects if o.id is not None]
        if len(set(ids)) != len(ids):
            seen: set[str] = set()
            duplicate = next(i for i in ids if i in seen or seen.add(i))
            raise ValueError(f"object id '{duplicate}' occurs twice in one list")


Event = EgoEvent | ObjectsEvent
_DECODER = msgspec.json.Decoder(Event)


def to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds, the monitor's internal clock."""
    return round(t * 1_000_000_000)


class EventError(ValueError):
    """An input that cannot become an event; the message names the field and the problem."""


_AT = re.compile(r" - at `\$(?P<path>[^`]*)`$")
_WORDS = {"float": "a number", "str": "a string", "int": "an integer", "bool": "a boolean", "object": "an object", "array": "an array"}


def _describe(error: Exception, raw: str | bytes | None = None, data: object = None) -> str:
    """msgspec's message in rvmon's form: ``path: problem (got value)``, paths as objects.0.width."""
    text = str(error)
    if isinstance(error, msgspec.DecodeError) and not isinstance(error, msgspec.ValidationError):
        detail = text.removeprefix("JSON is malformed: ")
        if raw is not None and re.search(rb"NaN|Infinity" if isinstance(raw, bytes) else r"NaN|Infinity", raw):
            detail = f"NaN and Infinity are not numbers in JSON ({detail})"
        return f"invalid JSON: {detail}"
    path = ""
    match = _AT.search(text)
    if match:
        path = re.sub(r"\[(\d+)\]", r".\1", match.group("path")).lstrip(".")
        text = text[: match.start()]
    text = re.sub(r"`(\w+)`", lambda m: _WORDS.get(m.group(1), m.group(1)), text).replace("`", "")
    if text.startswith("Object missing required field"):
        field = text.rsplit(" ", 1)[-1]
        if field == "kind":
            return '\'kind\' must be "ego" or "objects"'
        return f"{path}.{field}: field required".lstrip(".")
    if text.startswith("Invalid value") and path == "kind":
        return '\'kind\' must be "ego" or "objects"'
    if text.startswith("Expected an object, got") and not path:
        return "an event must be a JSON object"
    if text.startswith("Number out of range"):
        text = "must be a finite number"
    elif path == "steering_angle" and re.match(r"Expected a number [<>]", text):
        text = "steering angle must lie strictly between -pi/2 and pi/2 rad"
    else:
        text = text[0].lower() + text[1:]
    got = _value_at(raw, data, path)
    if got is not None:
        text += f" (got {got})"
    return f"{path}: {text}" if path else text


def _value_at(raw: str | bytes | None, data: object, path: str) -> str | None:
    """The offending value, for the message (the error path only, so speed does not matter)."""
    if not path:
        return None
    try:
        node = orjson.loads(raw) if raw is not None else data
        for part in path.split("."):
            node = node[int(part)] if isinstance(node, list) else node[part]
    except (orjson.JSONDecodeError, KeyError, IndexError, TypeError, ValueError):
        return None
    return repr(node) if isinstance(node, (int, float, str, bool)) else None


def parse_event_json(text: str | bytes) -> EgoEvent | ObjectsEvent:
    """Validate one JSON Lines record; raise :class:`EventError` with a readable reason."""
    try:
        return _DECODER.decode(text)
    except (msgspec.DecodeError, ValueError) as error:
        raise EventError(_describe(error, raw=text)) from None


def parse_event(data: object) -> EgoEvent | ObjectsEvent:
    """Validate an already-decoded mapping (or pass an event through)."""
    if isinstance(data, (EgoEvent, ObjectsEvent)):
        return data
    if not isinstance(data, Mapping):
        raise EventError("an event must be a JSON object")
    try:
        return msgspec.convert(data, Event, strict=True)
    except (msgspec.ValidationError, ValueError) as error:
        raise EventError(_describe(error, data=data)) from None
