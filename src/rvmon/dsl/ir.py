"""The checked, unit-normalised intermediate representation of a spec.

Everything here is in SI units (metres, seconds, radians) and already
validated; every node remembers the spec line it came from so that traces and
evidence can cite it. The IR is plain data: it can be dumped to JSON and
compared, and nothing in it refers back to the spec text.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

ATTRIBUTES = ("distance", "position", "width", "height")
Attribute = Literal["distance", "position", "width", "height"]


class _Node(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Vehicle(_Node):
    """Geometry and braking ability of the ego vehicle (ISO 8855, origin at the rear axle)."""

    name: str
    length: float = Field(gt=0)
    width: float = Field(gt=0)
    wheelbase: float = Field(gt=0)
    front_overhang: float = Field(description="rear axle to front bumper, metres")
    reaction_time: float = Field(ge=0)
    max_deceleration: float = Field(gt=0)
    line: int

    @property
    def rear_bumper_x(self) -> float:
        """x of the rear-bumper centre: the front bumper minus the vehicle length."""
        return self.front_overhang - self.length


#: Objects per list unless the spec says otherwise ("..., at most N objects").
DEFAULT_MAX_OBJECTS = 1000


class Camera(_Node):
    """A pinhole camera (docs/semantics.md): intrinsics in pixels, mounting in the vehicle frame (m, rad)."""

    name: str
    fx: float
    fy: float
    cx: float
    cy: float
    width: float = Field(description="image width, px")
    height: float = Field(description="image height, px")
    x: float
    y: float
    z: float
    yaw: float
    pitch: float
    roll: float
    line: int


class Source(_Node):
    name: str
    kind: Literal["objects", "ego"]
    stale_after: float = Field(gt=0, description="seconds")
    max_objects: int = Field(default=DEFAULT_MAX_OBJECTS, ge=1, description="a longer list is rejected")
    camera: str | None = Field(default=None, description="image boxes with depth from this camera (None: bird's-eye lists)")
    projected_into: str | None = Field(default=None, description="a bird's-eye list projected into this camera for image-plane thresholds")
    line: int

    @property
    def stale_after_ns(self) -> int:
        return round(self.stale_after * 1e9)


class Zone(_Node):
    length: float = Field(ge=0, description="clear: beyond the stopping distance; focus: beyond the clear zone")
    lateral_margin: float = Field(ge=0, description="added to half the vehicle width on each side")
    line: int


class SafeZone(_Node):
    clear: Zone
    focus: Zone


class Threshold(_Node):
    attribute: Attribute
    limit: float = Field(ge=0)
    line: int


class Hazard(_Node):
    id: str
    title: str
    asil: Literal["QM", "A", "B", "C", "D"]
    class_equal_line: int | None = None
    thresholds: tuple[Threshold, ...] = ()
    confidence_floor: float | None = Field(default=None, ge=0, le=1)
    confidence_floor_line: int | None = None
    iou_floor: float | None = Field(default=None, gt=0, le=1, description="the least IoU of two image boxes of one camera")
    iou_floor_line: int | None = None
    line: int


class Requirement(_Node):
    id: str
    title: str
    mitigates: tuple[str, ...]
    subject: str
    sources: tuple[str, ...] = Field(min_length=2)
    line: int


class TemporalRequirement(_Node):
    """A requirement over time, compiled to a past-time MTL formula (docs/temporal.md)."""

    id: str
    title: str
    mitigates: tuple[str, ...] = ()
    kind: Literal["tolerated_for", "tolerated_times", "never_silent", "formula"]
    formula: str = Field(description="the formula the sentence compiles to, in the concrete syntax")
    target: str | None = Field(default=None, description="the requirement or source the sentence speaks of")
    verdict: str | None = None
    duration: float | None = Field(default=None, description="seconds")
    times: int | None = None
    semantics: Literal["points", "piecewise"] = "points"
    line: int


class Transition(_Node):
    source: str | None = Field(description="None: from any mode")
    target: str
    requirement: str
    status: Literal["consistent", "inconsistent", "no_data", "satisfied", "violated"]
    held_for: float | None = Field(default=None, description="seconds the status must have held")
    priority: int | None = None
    line: int


class ModeControl(_Node):
    modes: tuple[str, ...] = Field(description="declared, or else as named by the transitions")
    initial: str
    transitions: tuple[Transition, ...]
    line: int


class Spec(_Node):
    """A whole checked spec: what :func:`rvmon.compile` turns into a monitor."""

    name: str
    version: str
    path: str
    vehicle: Vehicle
    cameras: tuple[Camera, ...] = ()
    sources: tuple[Source, ...]
    safe_zone: SafeZone
    class_synonyms: dict[str, str] = Field(default_factory=dict, description="class -> canonical class")
    hazards: tuple[Hazard, ...]
    requirements: tuple[Requirement, ...]
    temporal: tuple[TemporalRequirement, ...] = ()
    modes: ModeControl | None = None
    time_alignment_line: int | None = Field(
        default=None, description="spec line of 'lists are aligned to the evaluation time by the ego motion' (None: off)"
    )

    @property
    def time_alignment(self) -> bool:
        """Whether lists are moved from their stamps to the evaluation time by the ego motion."""
        return self.time_alignment_line is not None

    def camera(self, name: str) -> Camera:
        return next(c for c in self.cameras if c.name == name)

    def source(self, name: str) -> Source:
        return next(s for s in self.sources if s.name == name)

    def hazard(self, hazard_id: str) -> Hazard:
        cached = self.__dict__.get("_hazard_index")
        # Built once (specs with thousands of hazards stay linear), for these hazards: a copy made with
        # model_copy(update={"hazards": ...}) carries the old index along and must not use it.
        if cached is None or cached[0] is not self.hazards:
            cached = (self.hazards, {h.id: h for h in self.hazards})
            object.__setattr__(self, "_hazard_index", cached)
        return cached[1][hazard_id]

    @property
    def ego(self) -> Source:
        return next(s for s in self.sources if s.kind == "ego")

    @property
    def object_sources(self) -> tuple[Source, ...]:
        return tuple(s for s in self.sources if s.kind == "objects")
