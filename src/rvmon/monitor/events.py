"""Input events: the ego state and timestamped object lists (JSON Lines format).

These typed structs are the contract at the input boundary; decoding rejects
what the monitor must never see: malformed JSON, NaN or infinite numbers,
negative sizes, confidences outside [0, 1], strings or booleans where numbers
belong, missing fields. They are msgspec structs rather than pydantic models
because this is the hot path: msgspec validates an object list 3.5x faster
(7 µs against 24 µs for 20 objects, measured), with the same strictness.

Time is integer nanoseconds from the input to every comparison. A JSON Lines
event gives either ``"t"``, seconds as a decimal number whose digits are read
exactly (never through a binary float, so ``1714000000.107`` is exactly
1714000000107000000 ns; digits below 1 ns round half to even), or ``"t_ns"``,
an integer; with both, they must agree to 1 µs and ``t_ns`` counts. Float
seconds (``event.t``) exist for display only.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from decimal import Decimal, InvalidOperation
from typing import Annotated, Any

import msgspec
import orjson

from rvmon import kernel
from rvmon.monitor.json_structure import structure_problem, too_deep

#: The ranges of every field (docs/formats.md); a value outside is a rejection that names the range.
MAX_COORDINATE = 10_000.0  # metres from the rear axle
MAX_SIZE = 1_000.0  # metres
MAX_INT = (1 << 63) - 1  # seq and integer ids: 64-bit, as every consumer of the output can hold them
Coordinate = Annotated[float, msgspec.Meta(ge=-MAX_COORDINATE, le=MAX_COORDINATE)]
Size = Annotated[float, msgspec.Meta(ge=0, le=MAX_SIZE)]
Range = Annotated[float, msgspec.Meta(ge=0, le=MAX_COORDINATE * 2)]
Probability = Annotated[float, msgspec.Meta(ge=0, le=1)]
SteeringAngle = Annotated[float, msgspec.Meta(gt=-math.pi / 2, lt=math.pi / 2)]
ClassName = Annotated[str, msgspec.Meta(min_length=1, max_length=256)]
ObjectId = Annotated[str, msgspec.Meta(max_length=256)] | Annotated[int, msgspec.Meta(ge=-MAX_INT, le=MAX_INT)]
Sequence = Annotated[int, msgspec.Meta(ge=0, le=MAX_INT)]
SourceName = Annotated[str, msgspec.Meta(min_length=1, max_length=256)]
MAX_SPEED = 1_000.0  # m/s, an object's velocity component
Velocity = Annotated[float, msgspec.Meta(ge=-MAX_SPEED, le=MAX_SPEED)]
MAX_YAW_RATE = 20.0  # rad/s
YawRate = Annotated[float, msgspec.Meta(ge=-MAX_YAW_RATE, le=MAX_YAW_RATE)]


class DetectedObject(msgspec.Struct, frozen=True, gc=False, rename={"class_": "class"}):
    """One detection in the vehicle frame (ISO 8855, origin at the rear-axle centre)."""

    class_: ClassName
    x: Coordinate
    y: Coordinate
    width: Size
    height: Size
    confidence: Probability
    id: ObjectId | None = None
    distance: Range | None = None
    vx: Velocity | None = None  # velocity over ground, in the vehicle frame at the list's stamp (m/s)
    vy: Velocity | None = None


Pixels = Annotated[float, msgspec.Meta(ge=-100_000, le=100_000)]
PixelSize = Annotated[float, msgspec.Meta(gt=0, le=100_000)]
Depth = Annotated[float, msgspec.Meta(gt=0, le=MAX_COORDINATE)]


class ImageBox(msgspec.Struct, frozen=True, gc=False):
    """A detection's box in the image: pixels, origin at the image's top-left corner, x right, y down."""

    left: Pixels
    top: Pixels
    width: PixelSize
    height: PixelSize


class ImageDetection(msgspec.Struct, frozen=True, gc=False, rename={"class_": "class"}):
    """A 2.5D detection: an image box and the depth of the object along the camera's optical axis (m)."""

    class_: ClassName
    box: ImageBox
    depth: Depth
    confidence: Probability
    id: ObjectId | None = None


class EventError(ValueError):
    """An input that cannot become an event; the message names the field and the problem."""


#: Times must lie within +-2^63 ns (+-292 years) of the epoch: an int64, as in ROS 2.
MAX_ABS_T_NS = (1 << 63) - 1
_OUT_OF_RANGE = "{field}: must be a finite number within 292 years of 0 (64-bit nanoseconds)"
#: With both "t" and "t_ns" given, they must agree this closely.
T_AGREEMENT_NS = 1_000


class EgoEvent(msgspec.Struct, frozen=True, gc=False, tag_field="kind", tag="ego"):
    """The ego vehicle's motion state at time ``t_ns``: speed in m/s (negative when
    reversing), front-wheel steering angle in rad (positive to the left), and
    optionally the measured yaw rate in rad/s (positive to the left)."""

    t_ns: int
    speed: float
    steering_angle: SteeringAngle
    acceleration: float = 0.0
    yaw_rate: float | None = None

    @property
    def kind(self) -> str:
        return "ego"

    @property
    def t(self) -> float:
        """Seconds, for display: the double nearest to the exact time."""
        return self.t_ns / 1e9


class ObjectsEvent(msgspec.Struct, frozen=True, gc=False, tag_field="kind", tag="objects"):
    """One perception component's object list, sensed at time ``t_ns``.

    Object ids are unique within the list, counting the automatic ``#index`` id
    of an object that has none: a list where two objects would share an id in a
    trace is refused.
    """

    source: str
    t_ns: int
    objects: list[DetectedObject]
    seq: int | None = None
    boxes: list[ImageDetection] | None = None  # a 2.5D source's detections, before the camera model places them

    @property
    def kind(self) -> str:
        return "objects"

    @property
    def t(self) -> float:
        """Seconds, for display: the double nearest to the exact time."""
        return self.t_ns / 1e9

    def __post_init__(self) -> None:
        detections = self.boxes if self.boxes is not None else self.objects
        ids = ids_of(detections)
        if len(set(ids)) != len(ids):
            seen: set[str] = set()
            k = next(k for k, i in enumerate(ids) if i in seen or seen.add(i))
            first = ids.index(ids[k])
            if detections[k].id in (None, "") or detections[first].id in (None, ""):
                raise ValueError(
                    f"object id '{ids[k]}' of objects.{max(first, k)} is the automatic id of objects.{min(first, k)}: "
                    "give every object an id, or none an id of the form '#<index>'"
                )
            raise ValueError(f"object id '{ids[k]}' occurs twice in one list (objects.{first} and objects.{k})")


def ids_of(detections: list) -> list[str]:
    """The ids of a list's detections as traces show them: the given id as text, else ``#index``.

    An empty id is no id (as in a ROS 2 message, whose ``id`` is an empty string when there is none).
    """
    return kernel.impl.ids_of(detections)


# The wire form: time as written ("t" decimal seconds or "t_ns" integer), converted to t_ns.
class _EgoWire(msgspec.Struct, frozen=True, gc=False, tag_field="kind", tag="ego"):
    speed: float
    steering_angle: SteeringAngle
    acceleration: float = 0.0
    yaw_rate: YawRate | None = None
    t: Any = None  # a number as written: int, or Decimal from the decoder's float hook
    t_ns: int | None = None


class _ObjectsWire(msgspec.Struct, frozen=True, gc=False, tag_field="kind", tag="objects"):
    source: SourceName
    objects: list[DetectedObject] | None = None
    seq: Sequence | None = None
    boxes: list[ImageDetection] | None = None
    t: Any = None  # a number as written: int, or Decimal from the decoder's float hook
    t_ns: int | None = None


Event = EgoEvent | ObjectsEvent
_DECODER = msgspec.json.Decoder(_EgoWire | _ObjectsWire, float_hook=Decimal)  # keeps the digits of 't'
_NS = Decimal(1_000_000_000)


def seconds_to_ns(t: Decimal | float | int | str) -> int:
    """Seconds, as exact decimal digits, -> integer nanoseconds (half to even below 1 ns).

    A float is read by its shortest decimal form (``repr``), so ``0.107`` is
    107000000 ns, not the binary float's 106999999.99999999 ns.
    """
    cls = t.__class__
    if cls is int:
        ns = t * 1_000_000_000
    else:
        if cls is float:
            if not math.isfinite(t):
                raise EventError("t: must be a finite number")
            t = repr(t)
        try:
            exact = t if cls is Decimal else Decimal(t)
            if not exact.is_finite():
                raise EventError(f"t: must be a finite number of seconds (got {t!r})")
            if exact.adjusted() > 12:  # beyond 10^13 s: never build a huge integer
                raise EventError(_OUT_OF_RANGE.format(field="t"))
            ns = int((exact * _NS).to_integral_value())
        except InvalidOperation:
            raise EventError(f"t: must be a finite number of seconds (got {t!r})") from None
    _check_range(ns, "t")
    return ns


def to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds, exact for the decimal a float prints as."""
    return seconds_to_ns(t)


def _check_range(ns: int, field: str) -> None:
    if not -MAX_ABS_T_NS <= ns <= MAX_ABS_T_NS:
        raise EventError(_OUT_OF_RANGE.format(field=field))


def _time_of(wire: _EgoWire | _ObjectsWire) -> int:
    if wire.t_ns is not None:
        _check_range(wire.t_ns, "t_ns")
        if wire.t is not None and abs(seconds_to_ns(_seconds_field(wire.t)) - wire.t_ns) > T_AGREEMENT_NS:
            raise EventError(f"t and t_ns disagree: t={wire.t} s but t_ns={wire.t_ns} (give one, or both within 1 µs)")
        return wire.t_ns
    if wire.t is None:
        raise EventError("t: field required (seconds; or t_ns, integer nanoseconds)")
    return seconds_to_ns(_seconds_field(wire.t))


def _seconds_field(t: Any) -> Decimal | int | float:
    if t.__class__ in (Decimal, int, float):  # not bool, not str
        return t
    got = {bool: "a boolean", str: "a string"}.get(t.__class__, type(t).__name__)
    raise EventError(f"t: expected a number, got {got} (got {t!r})")


def _from_wire(wire: _EgoWire | _ObjectsWire) -> EgoEvent | ObjectsEvent:
    t = wire.t
    if wire.t_ns is None and t.__class__ is Decimal and t.is_finite() and t.adjusted() <= 9:
        t_ns = int((t * _NS).to_integral_value())  # the common case, inlined: decimal seconds below 10^10 s
    else:
        t_ns = _time_of(wire)
    if wire.__class__ is _EgoWire:
        return EgoEvent(t_ns, wire.speed, wire.steering_angle, wire.acceleration, wire.yaw_rate)
    if wire.objects is None:
        if wire.boxes is None:
            raise EventError("objects: field required (or boxes, from a source of image boxes)")
        return ObjectsEvent(wire.source, t_ns, [], wire.seq, wire.boxes)
    if wire.boxes is not None:
        raise EventError("objects and boxes: give one (bird's-eye objects, or image boxes with depth), not both")
    return ObjectsEvent(wire.source, t_ns, wire.objects, wire.seq)


_AT = re.compile(r" - at `\$(?P<path>[^`]*)`$")
#: msgspec counts a malformed line's bytes from 0; rvmon's messages count them from 1, as columns are.
_BYTE_AT = re.compile(r"\(byte (\d+)\)")
_BOM = b"\xef\xbb\xbf"
_WORDS = {"float": "a number", "str": "a string", "int": "an integer", "bool": "a boolean", "object": "an object", "array": "an array"}


def _describe(error: Exception, raw: str | bytes | None = None, data: object = None) -> str:
    """msgspec's message in rvmon's form: ``path: problem (got value)``, paths as objects.0.width."""
    text = str(error)
    if isinstance(error, msgspec.DecodeError) and not isinstance(error, msgspec.ValidationError):
        detail = _BYTE_AT.sub(lambda m: f"(byte {int(m.group(1)) + 1})", text.removeprefix("JSON is malformed: "))
        if raw is not None and raw.startswith(_BOM if isinstance(raw, bytes) else "\ufeff"):
            detail = "the line starts with a byte-order mark (bytes EF BB BF); JSON Lines are UTF-8 without one"
        elif raw is not None and re.search(rb"NaN|Infinity" if isinstance(raw, bytes) else r"NaN|Infinity", raw):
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
        wire = _DECODER.decode(text)
        if not kernel.impl.plain_structure(text) and (problem := structure_problem(text)) is not None:
            raise EventError(problem)  # too deep, or a key twice: the rule of rvmon.monitor.json_structure
        return _from_wire(wire)
    except EventError:
        raise
    except RecursionError:  # msgspec ran out of stack: deeper than the limit, said where the limit is passed
        raise EventError(too_deep(text)) from None
    except (msgspec.DecodeError, ValueError) as error:
        raise EventError(_describe(error, raw=text)) from None


def parse_event(data: object) -> EgoEvent | ObjectsEvent:
    """Validate an already-decoded mapping (or pass an event through)."""
    if isinstance(data, (EgoEvent, ObjectsEvent)):
        return data
    if not isinstance(data, Mapping):
        raise EventError("an event must be a JSON object")
    try:
        return _from_wire(msgspec.convert(data, _EgoWire | _ObjectsWire, strict=True))
    except EventError:
        raise
    except (msgspec.ValidationError, ValueError) as error:
        raise EventError(_describe(error, data=data)) from None
