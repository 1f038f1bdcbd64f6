"""Checked IR -> plan: what a monitor evaluates, resolved once and free of state.

A plan holds the spec and, per consistency requirement, the one matching rule
its hazards combine into. The engine (:class:`~rvmon.monitor.engine.Monitor`)
builds its state from a plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rvmon.dsl import ir

#: Absolute slack (metres) in threshold comparisons, so "at most 0.15 m" admits 1.35 - 1.20.
THRESHOLD_TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True)
class MatchRule:
    """The thresholds a pair must satisfy, with the spec lines that set them."""

    class_equal_line: int | None
    limits: tuple[float, ...]  # per ATTRIBUTES; inf where the spec sets no threshold
    limit_lines: tuple[int | None, ...]
    confidence_floor: float | None
    confidence_floor_line: int | None
    iou_floor: float | None = None  # image boxes of one camera must overlap at least this much
    iou_floor_line: int | None = None
    #: What the matching reads of the limits, computed once with the rule and as frozen as it: the limit a
    #: trace shows (None: unbounded), the limits widened by the tolerance (the compiled loops'), and per
    #: attribute 1 / limit (the closeness tie-break; 0 where unbounded). Never part of its meaning.
    shown_limits: tuple[float | None, ...] = field(init=False, compare=False, repr=False)
    tolerant_limits: tuple[float, ...] = field(init=False, compare=False, repr=False)
    scale: tuple[float, ...] = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        limits = self.limits
        object.__setattr__(self, "shown_limits", tuple(limit if limit < math.inf else None for limit in limits))
        object.__setattr__(self, "tolerant_limits", tuple(limit + THRESHOLD_TOLERANCE for limit in limits))
        object.__setattr__(self, "scale", tuple(1 / limit if 0 < limit < math.inf else 0.0 for limit in limits))


@dataclass(frozen=True, slots=True)
class CompiledRequirement:
    id: str
    line: int
    sources: tuple[str, ...]
    hazards: tuple[str, ...]
    rule: MatchRule


def combine_thresholds(hazards: list[ir.Hazard]) -> MatchRule:
    """Combine the thresholds of all mitigated hazards, keeping the strictest of each.

    A pair must satisfy every hazard, so the tightest limit binds; its spec line
    is the one a trace cites. For the confidence floor the *lowest* floor binds:
    ignoring fewer detections means more objects must be matched, the safe side.
    """
    limits = [math.inf] * len(ir.ATTRIBUTES)
    lines: list[int | None] = [None] * len(ir.ATTRIBUTES)
    class_line: int | None = None
    floor: float | None = None
    floor_line: int | None = None
    iou: float | None = None
    iou_line: int | None = None
    for hazard in hazards:
        if hazard.class_equal_line is not None and class_line is None:
            class_line = hazard.class_equal_line
        for threshold in hazard.thresholds:
            k = ir.ATTRIBUTES.index(threshold.attribute)
            if threshold.limit < limits[k]:
                limits[k] = threshold.limit
                lines[k] = threshold.line
        if hazard.confidence_floor is not None and (floor is None or hazard.confidence_floor < floor):
            floor, floor_line = hazard.confidence_floor, hazard.confidence_floor_line
        if hazard.iou_floor is not None and (iou is None or hazard.iou_floor > iou):  # the largest bound binds
            iou, iou_line = hazard.iou_floor, hazard.iou_floor_line
    return MatchRule(class_line, tuple(float(v) for v in limits), tuple(lines), floor, floor_line, iou, iou_line)


def plan_requirements(spec: ir.Spec) -> tuple[CompiledRequirement, ...]:
    return tuple(
        CompiledRequirement(
            id=req.id,
            line=req.line,
            sources=req.sources,
            hazards=req.mitigates,
            rule=combine_thresholds([spec.hazard(h) for h in req.mitigates]),
        )
        for req in spec.requirements
    )


@dataclass(frozen=True, slots=True)
class Plan:
    """A compiled spec: the checked IR and the resolved consistency requirements."""

    spec: ir.Spec
    requirements: tuple[CompiledRequirement, ...]


def compile_plan(spec: ir.Spec) -> Plan:
    """Resolve a checked spec into a :class:`Plan`."""
    return Plan(spec, plan_requirements(spec))
