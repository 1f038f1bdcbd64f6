"""The checked, unit-normalised intermediate representation of a spec.

Everything here is in SI units (metres, seconds, radians) and already
validated; every node remembers the spec line it came from so that traces and
evidence can cite it. The IR is plain data: frozen msgspec structs that
:func:`dump` turns into dicts and JSON, compared field by field, with nothing
referring back to the spec text. :func:`build` constructs a node with every type
and range below validated; the checker builds every node through it.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, TypeVar

import msgspec

ATTRIBUTES = ("distance", "position", "width", "height")
Attribute = Literal["distance", "position", "width", "height"]


class _Node(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A node of the checked spec: immutable, hashable where its fields are."""


Node = TypeVar("Node", bound=_Node)


def build(model: type[Node], **fields: Any) -> Node:
    """``model(**fields)`` with the types and ranges declared below checked (msgspec.ValidationError otherwise)."""
    return msgspec.convert(fields, model)


def replace(node: Node, **changes: Any) -> Node:
    """A copy of ``node`` with some fields changed, checked like :func:`build`."""
    return build(type(node), **{**msgspec.structs.asdict(node), **changes})


def dump(node: _Node) -> dict[str, Any]:
    """The node as plain data (dicts, tuples, str, float, int, bool, None), fields in declaration order.

    A spec's optional clauses (:data:`OPTIONAL_CLAUSES`) appear only when it has them: a spec
    written before they existed dumps, and hashes, as it always did.
    """
    data = msgspec.to_builtins(node)
    if isinstance(node, Spec):
        for name in OPTIONAL_CLAUSES:
            if data.get(name) in (None, (), []):
                data.pop(name, None)
    return data


Positive = Annotated[float, msgspec.Meta(gt=0)]
NonNegative = Annotated[float, msgspec.Meta(ge=0)]


class Vehicle(_Node, kw_only=True):
    """Geometry and braking ability of the ego vehicle (ISO 8855, origin at the rear axle)."""

    name: str
    length: Positive
    width: Positive
    wheelbase: Positive
    front_overhang: Annotated[float, msgspec.Meta(description="rear axle to front bumper, metres")]
    reaction_time: NonNegative
    max_deceleration: Positive
    line: int

    @property
    def rear_bumper_x(self) -> float:
        """x of the rear-bumper centre: the front bumper minus the vehicle length."""
        return self.front_overhang - self.length


class OperatingDomain(_Node, kw_only=True):
    """Where the vehicle drives: an ego state beyond it gives ``no_data`` for every requirement."""

    max_speed: Annotated[float, msgspec.Meta(gt=0, description="|speed| at most this, m/s")]
    max_steering_angle: Annotated[float, msgspec.Meta(gt=0, lt=math.pi / 2, description="|steering| at most, rad")] | None = None
    max_speed_line: int
    max_steering_angle_line: int | None = None
    line: int


Fraction = Annotated[float, msgspec.Meta(ge=0, le=1)]


class Criterion(_Node, kw_only=True):
    """An acceptance criterion (docs/spec-language.md; its statistics: rvmon.evidence.acceptance)."""

    key: Annotated[str, msgspec.Meta(description="what it bounds, unique in a spec: 'SR-1 inconsistent per h'")]
    kind: Literal["rate", "fraction", "complete"]
    text: Annotated[str, msgspec.Meta(description="the sentence, as rvmon fmt writes it")]
    requirement: str | None = None
    verdict: Literal["inconsistent", "violated", "no_data"] | None = None
    count: Annotated[int, msgspec.Meta(ge=1, description="rate: episodes allowed per `per` of exposure")] | None = None
    per: Annotated[float, msgspec.Meta(gt=0, description="rate: an amount of exposure")] | None = None
    exposure: Literal["h", "km", "lists"] | None = None
    fraction: Annotated[Fraction, msgspec.Meta(description="fraction: the largest share allowed, 0 to 1")] | None = None
    of: Literal["time", "verdicts"] | None = None
    confidence: Annotated[float, msgspec.Meta(ge=0.5, lt=1, description="one-sided, of the upper bound")] | None = None
    without_rejections: bool = False
    line: int


#: Objects per list unless the spec says otherwise ("..., at most N objects").
DEFAULT_MAX_OBJECTS = 1000


class Camera(_Node, kw_only=True):
    """A pinhole camera (docs/semantics.md): intrinsics in pixels, mounting in the vehicle frame (m, rad)."""

    name: str
    fx: float
    fy: float
    cx: float
    cy: float
    width: Annotated[float, msgspec.Meta(description="image width, px")]
    height: Annotated[float, msgspec.Meta(description="image height, px")]
    x: float
    y: float
    z: float
    yaw: float
    pitch: float
    roll: float
    line: int


class Source(_Node, kw_only=True):
    name: str
    kind: Literal["objects", "ego"]
    stale_after: Annotated[float, msgspec.Meta(gt=0, description="seconds")]
    max_objects: Annotated[int, msgspec.Meta(ge=1, description="a longer list is rejected")] = DEFAULT_MAX_OBJECTS
    camera: Annotated[str | None, msgspec.Meta(description="image boxes with depth from this camera (None: bird's-eye lists)")] = None
    projected_into: Annotated[
        str | None, msgspec.Meta(description="a bird's-eye list projected into this camera for image-plane thresholds")
    ] = None
    line: int

    @property
    def stale_after_ns(self) -> int:
        return round(self.stale_after * 1e9)


class Zone(_Node, kw_only=True):
    length: Annotated[float, msgspec.Meta(ge=0, description="clear: beyond the stopping distance; focus: beyond the clear zone")]
    lateral_margin: Annotated[float, msgspec.Meta(ge=0, description="added to half the vehicle width on each side")]
    line: int


class SafeZone(_Node, kw_only=True):
    clear: Zone
    focus: Zone


class Threshold(_Node, kw_only=True):
    attribute: Attribute
    limit: NonNegative
    line: int


class Hazard(_Node, kw_only=True):
    id: str
    title: str
    asil: Literal["QM", "A", "B", "C", "D"]
    class_equal_line: int | None = None
    thresholds: tuple[Threshold, ...] = ()
    confidence_floor: Annotated[float, msgspec.Meta(ge=0, le=1)] | None = None
    confidence_floor_line: int | None = None
    iou_floor: Annotated[float, msgspec.Meta(gt=0, le=1, description="the least IoU of two image boxes of one camera")] | None = None
    iou_floor_line: int | None = None
    line: int


class Requirement(_Node, kw_only=True):
    id: str
    title: str
    mitigates: tuple[str, ...]
    subject: str
    sources: Annotated[tuple[str, ...], msgspec.Meta(min_length=2)]
    line: int


class TemporalRequirement(_Node, kw_only=True):
    """A requirement over time, compiled to a past-time MTL formula (docs/temporal.md)."""

    id: str
    title: str
    mitigates: tuple[str, ...] = ()
    kind: Literal["tolerated_for", "tolerated_times", "never_silent", "formula"]
    formula: Annotated[str, msgspec.Meta(description="the formula the sentence compiles to, in the concrete syntax")]
    target: Annotated[str | None, msgspec.Meta(description="the requirement or source the sentence speaks of")] = None
    verdict: str | None = None
    duration: Annotated[float | None, msgspec.Meta(description="seconds")] = None
    times: int | None = None
    semantics: Literal["points", "piecewise"] = "points"
    line: int


class Transition(_Node, kw_only=True):
    source: Annotated[str | None, msgspec.Meta(description="None: from any mode")]
    target: str
    requirement: str
    status: Literal["consistent", "inconsistent", "no_data", "satisfied", "violated"]
    held_for: Annotated[float | None, msgspec.Meta(description="seconds the status must have held")] = None
    priority: int | None = None
    line: int


class ModeControl(_Node, kw_only=True):
    modes: Annotated[tuple[str, ...], msgspec.Meta(description="declared, or else as named by the transitions")]
    initial: str
    transitions: tuple[Transition, ...]
    line: int


#: Fields of :class:`Spec` that :func:`dump` leaves out when the spec does not state them.
OPTIONAL_CLAUSES = ("domain", "acceptance")


class Spec(_Node, kw_only=True, dict=True):
    """A whole checked spec: what :func:`rvmon.compile` turns into a monitor."""

    name: str
    version: str
    path: str
    vehicle: Vehicle
    cameras: tuple[Camera, ...] = ()
    sources: tuple[Source, ...]
    safe_zone: SafeZone
    class_synonyms: Annotated[dict[str, str], msgspec.Meta(description="class -> canonical class")] = msgspec.field(default_factory=dict)
    hazards: tuple[Hazard, ...]
    requirements: tuple[Requirement, ...]
    temporal: tuple[TemporalRequirement, ...] = ()
    modes: ModeControl | None = None
    time_alignment_line: Annotated[
        int | None, msgspec.Meta(description="spec line of 'lists are aligned to the evaluation time by the ego motion' (None: off)")
    ] = None
    domain: Annotated[OperatingDomain | None, msgspec.Meta(description="the operating domain (None: not stated)")] = None
    acceptance: Annotated[tuple[Criterion, ...], msgspec.Meta(description="the acceptance criteria, in spec order")] = ()

    @property
    def time_alignment(self) -> bool:
        """Whether lists are moved from their stamps to the evaluation time by the ego motion."""
        return self.time_alignment_line is not None

    def camera(self, name: str) -> Camera:
        return next(c for c in self.cameras if c.name == name)

    def source(self, name: str) -> Source:
        return next(s for s in self.sources if s.name == name)

    def hazard(self, hazard_id: str) -> Hazard:
        index = self.__dict__.get("_hazard_index")
        if index is None:  # built once: specs with thousands of hazards stay linear
            index = self.__dict__["_hazard_index"] = {h.id: h for h in self.hazards}
        return index[hazard_id]

    @property
    def ego(self) -> Source:
        return next(s for s in self.sources if s.kind == "ego")

    @property
    def object_sources(self) -> tuple[Source, ...]:
        return tuple(s for s in self.sources if s.kind == "objects")
