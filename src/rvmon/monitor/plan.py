"""Checked IR -> plan: what a monitor evaluates, resolved once and free of state.

A plan holds the spec and, per consistency requirement, the one matching rule
its hazards combine into. Engines (:class:`~rvmon.monitor.engine.Monitor` for
streams, :mod:`rvmon.monitor.batch` for files) build their state from a plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rvmon.dsl import ir
from rvmon.monitor.matching import MatchRule


@dataclass(frozen=True, slots=True)
class CompiledRequirement:
    id: str
    line: int
    sources: tuple[str, ...]
    hazards: tuple[str, ...]
    rule: MatchRule


def compile_rule(hazards: list[ir.Hazard]) -> MatchRule:
    """Combine the thresholds of all mitigated hazards, keeping the strictest of each.

    A pair must satisfy every hazard, so the tightest limit binds; its spec line
    is the one a trace cites. For the confidence floor the *lowest* floor binds:
    ignoring fewer detections means more objects must be matched, the safe side.
    """
    limits = np.full(len(ir.ATTRIBUTES), np.inf)
    lines: list[int | None] = [None] * len(ir.ATTRIBUTES)
    class_line: int | None = None
    floor: float | None = None
    floor_line: int | None = None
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
    return MatchRule(class_line, tuple(float(v) for v in limits), tuple(lines), floor, floor_line)


def compile_requirements(spec: ir.Spec) -> tuple[CompiledRequirement, ...]:
    return tuple(
        CompiledRequirement(
            id=req.id,
            line=req.line,
            sources=req.sources,
            hazards=req.mitigates,
            rule=compile_rule([spec.hazard(h) for h in req.mitigates]),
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
    return Plan(spec, compile_requirements(spec))
