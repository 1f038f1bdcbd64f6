"""Input events: the ego state and timestamped object lists (JSON Lines format).

These pydantic models are the contract at the input boundary; they reject
what the monitor must never see: NaN or infinite numbers, negative sizes,
confidences outside [0, 1], wrong types. Times are seconds in the input and
integer nanoseconds inside, so that staleness limits compare exactly.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, NotRequired

from pydantic import BaseModel, ConfigDict, Field, StrictInt, StrictStr, TypeAdapter, ValidationError, field_validator
from typing_extensions import TypedDict  # pydantic needs this TypedDict before Python 3.12

# Strict floats accept JSON integers but not strings or booleans.
Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)]
Probability = Annotated[float, Field(strict=True, ge=0, le=1, allow_inf_nan=False)]


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="ignore", allow_inf_nan=False, populate_by_name=True)


#: One detection in the vehicle frame (ISO 8855, origin at the rear-axle centre).
#: A typed dict rather than a model: lists are validated in one pass by
#: pydantic-core and then turned into numpy columns, never used object by object.
DetectedObject = TypedDict(
    "DetectedObject",
    {
        "id": NotRequired[StrictStr | StrictInt],
        "class": Annotated[StrictStr, Field(min_length=1)],
        "x": Finite,
        "y": Finite,
        "width": NonNegative,
        "height": NonNegative,
        "confidence": Probability,
        "distance": NotRequired[NonNegative],
    },
)


class EgoEvent(_Model):
    """The ego vehicle's motion state at time ``t``."""

    kind: Literal["ego"]
    t: Finite
    speed: Finite = Field(description="m/s, negative when reversing")
    steering_angle: Finite = Field(description="rad, front-wheel angle, positive to the left")
    acceleration: Finite = 0.0

    @field_validator("steering_angle")
    @classmethod
    def _below_right_angle(cls, value: float) -> float:
        if not abs(value) < math.pi / 2:
            raise ValueError("steering angle must lie strictly between -pi/2 and pi/2 rad")
        return value


class ObjectsEvent(_Model):
    """One perception component's object list, sensed at time ``t``."""

    kind: Literal["objects"]
    source: StrictStr
    t: Finite
    seq: StrictInt | None = None
    objects: list[DetectedObject]

    @field_validator("objects")
    @classmethod
    def _unique_ids(cls, objects: list[DetectedObject]) -> list[DetectedObject]:
        ids = [str(o["id"]) for o in objects if "id" in o]
        if len(set(ids)) != len(ids):
            seen: set[str] = set()
            duplicate = next(i for i in ids if i in seen or seen.add(i))
            raise ValueError(f"object id '{duplicate}' occurs twice in one list")
        return objects


Event = Annotated[EgoEvent | ObjectsEvent, Field(discriminator="kind")]
_EVENT = TypeAdapter(Event)


def to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds, the monitor's internal clock."""
    return round(t * 1_000_000_000)


class EventError(ValueError):
    """An input that cannot become an event; the message names the field and the problem."""


def _describe(error: ValidationError) -> str:
    parts = []
    for item in error.errors(include_url=False):
        path = item["loc"][1:] if len(item["loc"]) > 1 and item["loc"][0] in ("ego", "objects") else item["loc"]
        loc = ".".join(str(p) for p in path)
        if item["type"] == "json_invalid":
            parts.append(f"invalid JSON: {item['ctx'].get('error', item['msg'])}")
            continue
        if item["type"] in ("dict_type", "model_attributes_type") and not item["loc"]:
            parts.append("an event must be a JSON object")
            continue
        message = item["msg"]
        if item["type"] in ("union_tag_not_found", "union_tag_invalid"):
            message = '\'kind\' must be "ego" or "objects"'
            loc = "kind"
        if "input" in item and item["type"] not in ("missing", "union_tag_not_found") and not isinstance(item["input"], (dict, list)):
            message += f" (got {item['input']!r})"
        parts.append(f"{loc}: {message}" if loc else message)
    # One event can have many problems; the first few are enough to act on.
    shown = "; ".join(dict.fromkeys(parts[:3]))
    return shown + (f" (and {len(parts) - 3} more)" if len(parts) > 3 else "")


def parse_event_json(text: str | bytes) -> EgoEvent | ObjectsEvent:
    """Validate one JSON Lines record; raise :class:`EventError` with a readable reason."""
    try:
        return _EVENT.validate_json(text)
    except ValidationError as error:
        raise EventError(_describe(error)) from None


def parse_event(data: object) -> EgoEvent | ObjectsEvent:
    """Validate an already-decoded mapping (or pass a model through)."""
    if isinstance(data, (EgoEvent, ObjectsEvent)):
        return data
    try:
        return _EVENT.validate_python(data)
    except ValidationError as error:
        raise EventError(_describe(error)) from None
