"""IR -> monitor: resolve each requirement's hazards into one matching rule."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rvmon import ir
from rvmon.matching import MatchRule
from rvmon.modes import ModeController
from rvmon.monitor import Monitor
from rvmon.object_list import ClassTable
from rvmon.safe_zone import SafeZone
from rvmon.temporal_requirements import CompiledTemporal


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


def compile(spec: ir.Spec) -> Monitor:
    """Compile a checked spec into a fresh :class:`~rvmon.monitor.Monitor` with empty state."""
    return Monitor(
        spec=spec,
        requirements=compile_requirements(spec),
        safe_zone=SafeZone(spec.vehicle, spec.safe_zone),
        classes=ClassTable(spec.class_synonyms),
        temporal=tuple(CompiledTemporal.build(t) for t in spec.temporal),
        modes=ModeController(spec.modes) if spec.modes is not None else None,
    )
