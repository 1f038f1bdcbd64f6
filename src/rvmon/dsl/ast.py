"""Typed syntax tree of a spec file.

Nodes mirror the grammar one to one and carry their source position, so that
the checker can point at the exact token when something is wrong. No value is
interpreted here: quantities keep the unit exactly as written.
"""

from __future__ import annotations

import msgspec


class Pos(msgspec.Struct, frozen=True):
    """A 1-based source position (line and column of the first character)."""

    line: int
    column: int
    end_line: int
    end_column: int


class Quantity(msgspec.Struct, frozen=True):
    value: float
    unit: str
    text: str
    pos: Pos
    unit_pos: Pos


class Header(msgspec.Struct, frozen=True):
    name: str
    version: str
    pos: Pos


class VehicleProp(msgspec.Struct, frozen=True):
    key: str  # length, width, wheelbase, front_overhang, reaction_time, max_deceleration
    quantity: Quantity
    pos: Pos


class Vehicle(msgspec.Struct, frozen=True):
    name: str
    props: tuple[VehicleProp, ...]
    pos: Pos


class DomainLimit(msgspec.Struct, frozen=True):
    key: str  # max_speed | max_steering_angle
    quantity: Quantity
    pos: Pos


class OperatingDomain(msgspec.Struct, frozen=True):
    """``operating domain: speed at most Q, steering angle at most Q``."""

    limits: tuple[DomainLimit, ...]
    pos: Pos


class SourceDecl(msgspec.Struct, frozen=True):
    name: str  # "ego" for the ego state
    kind: str  # "objects" | "ego"
    stale_after: Quantity
    pos: Pos
    max_objects: float | None = None  # as written: "at most N objects"
    max_objects_text: str | None = None
    max_objects_pos: Pos | None = None
    camera: str | None = None  # image boxes with depth from this camera
    camera_pos: Pos | None = None
    projected: bool = False  # a bird's-eye list projected into ``camera`` (image-plane thresholds apply)


class CameraDecl(msgspec.Struct, frozen=True):
    """A pinhole camera: intrinsics in pixels, mounting in the vehicle frame."""

    name: str
    focal: tuple[Quantity, Quantity]  # fx, fy
    principal: tuple[Quantity, Quantity]  # cx, cy
    image: tuple[Quantity, Quantity]  # width, height
    position: tuple[Quantity, Quantity, Quantity]  # x, y, z
    angles: tuple[Quantity, Quantity, Quantity]  # yaw, pitch, roll
    pos: Pos


class Cameras(msgspec.Struct, frozen=True):
    decls: tuple[CameraDecl, ...]
    pos: Pos


class Alignment(msgspec.Struct, frozen=True):
    """'lists are aligned to the evaluation time by the ego motion' (in the sources section)."""

    pos: Pos
    name = ""
    kind = "alignment"


class Sources(msgspec.Struct, frozen=True):
    decls: tuple[SourceDecl | Alignment, ...]
    pos: Pos


class ZoneDecl(msgspec.Struct, frozen=True):
    zone: str  # "clear" | "focus"
    length: Quantity
    lateral: Quantity
    pos: Pos


class SafeZone(msgspec.Struct, frozen=True):
    zones: tuple[ZoneDecl, ...]
    pos: Pos


class Synonym(msgspec.Struct, frozen=True):
    classes: tuple[str, ...]
    class_pos: tuple[Pos, ...]
    pos: Pos


class Classes(msgspec.Struct, frozen=True):
    synonyms: tuple[Synonym, ...]
    pos: Pos


class ClassEqual(msgspec.Struct, frozen=True):
    pos: Pos


class Tolerance(msgspec.Struct, frozen=True):
    attribute: str  # distance | position | width | height
    limit: Quantity
    pos: Pos


class ConfidenceFloor(msgspec.Struct, frozen=True):
    value: float
    text: str
    pos: Pos
    value_pos: Pos | None = None


class IouFloor(msgspec.Struct, frozen=True):
    """'boxes must overlap with an IoU of at least N': image boxes of one camera, compared in the image."""

    value: float
    text: str
    pos: Pos
    value_pos: Pos | None = None


HazardClause = ClassEqual | Tolerance | ConfidenceFloor | IouFloor


class Hazard(msgspec.Struct, frozen=True):
    id: str
    title: str
    asil: str
    clauses: tuple[HazardClause, ...]
    pos: Pos
    id_pos: Pos


class Ref(msgspec.Struct, frozen=True):
    """A reference by name to something declared elsewhere (a hazard, a source)."""

    name: str
    pos: Pos


class Requirement(msgspec.Struct, frozen=True):
    id: str
    title: str
    mitigates: tuple[Ref, ...]
    subject: str
    sources: tuple[Ref, ...]
    pos: Pos
    id_pos: Pos


class Scope(msgspec.Struct, frozen=True):
    """``while SIGNAL is above|below QUANTITY``."""

    signal: str  # speed | steering_angle | acceleration
    comparison: str  # above | below
    quantity: Quantity
    pos: Pos


class TemporalClause(msgspec.Struct, frozen=True):
    """One controlled-natural-language temporal sentence, or a ``formula "..."`` escape."""

    kind: str  # tolerated_for | tolerated_times | never_silent | formula
    pos: Pos
    target: Ref | None = None  # the requirement (or source, for never_silent) it speaks of
    verdict: str | None = None  # inconsistent | no_data | not_consistent
    duration: Quantity | None = None
    times: int | None = None
    times_pos: Pos | None = None
    formula: str | None = None
    formula_pos: Pos | None = None


class TemporalRequirement(msgspec.Struct, frozen=True):
    id: str
    title: str
    mitigates: tuple[Ref, ...]
    scope: Scope | None
    clause: TemporalClause
    pos: Pos
    id_pos: Pos
    semantics: str = "points"
    semantics_pos: Pos | None = None


class Condition(msgspec.Struct, frozen=True):
    requirement: Ref
    status: str  # violated | satisfied | consistent | inconsistent | no_data
    held_for: Quantity | None
    pos: Pos


class Transition(msgspec.Struct, frozen=True):
    source: str | None  # None: from any mode
    target: str
    condition: Condition
    priority: float | None  # as written; the checker wants a whole number
    pos: Pos
    source_pos: Pos
    target_pos: Pos
    priority_text: str | None = None
    priority_pos: Pos | None = None


class ModeControl(msgspec.Struct, frozen=True):
    modes: tuple[Ref, ...]
    initial: tuple[Ref, ...]
    transitions: tuple[Transition, ...]
    pos: Pos


class Criterion(msgspec.Struct, frozen=True):
    """One sentence of the ``acceptance:`` section."""

    kind: str  # rate | fraction | complete
    text: str  # the sentence as ``rvmon fmt`` lays it out on one line
    pos: Pos
    target: Ref | None = None  # the requirement it speaks of
    verdict: str | None = None  # inconsistent | violated | no_data
    times: float | None = None  # rate: as written ('once' is 1)
    times_text: str | None = None
    times_pos: Pos | None = None
    exposure: Quantity | None = None  # rate: 'per 1000 h'
    limit: Quantity | None = None  # fraction: '0.1 %'
    of: str | None = None  # fraction: time | verdicts
    confidence: Quantity | None = None
    without_rejections: bool = False


class Acceptance(msgspec.Struct, frozen=True):
    criteria: tuple[Criterion, ...]
    pos: Pos


Section = (
    Vehicle
    | OperatingDomain
    | Acceptance
    | Cameras
    | Sources
    | SafeZone
    | Classes
    | Hazard
    | Requirement
    | TemporalRequirement
    | ModeControl
)


class SpecFile(msgspec.Struct, frozen=True):
    header: Header
    sections: tuple[Section, ...] = ()
