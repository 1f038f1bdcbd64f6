"""Temporal requirements: their hazards, scope, clauses and formulas."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rvmon.dsl import ast, ir
from rvmon.dsl.check.ranges import MAX_COUNT
from rvmon.temporal import patterns
from rvmon.temporal.parser import parse_formula
from rvmon.temporal.tautology import is_tautology
from rvmon.units import Dimension

if TYPE_CHECKING:
    from rvmon.dsl.check.spatial import Checker
from rvmon.dsl.check.formulas import check_formula, compiles
from rvmon.dsl.check.names import Names

_SCOPE_DIMENSIONS = {"speed": Dimension.SPEED, "steering_angle": Dimension.ANGLE, "acceleration": Dimension.ACCELERATION}


def check_temporal(checker: Checker, node: ast.TemporalRequirement, hazards: list[ast.Hazard], names: Names):
    ok = True
    for ref in node.mitigates:
        if ref.name not in checker.hazard_ids:
            checker.unknown("hazard", ref, [h.id for h in hazards])
            ok = False
    scope = None
    if node.scope is not None:
        value = checker.si(node.scope.quantity, _SCOPE_DIMENSIONS[node.scope.signal], node.scope.signal.replace("_", " "))
        if value == value:
            scope = patterns.scope_formula(node.scope.signal, node.scope.comparison, value)
        else:
            ok = False
    clause = node.clause
    duration = None
    if clause.duration is not None:
        duration = checker.si(clause.duration, Dimension.TIME, "duration")
        ok &= duration == duration and duration > 0
    target = clause.target.name if clause.target else None
    if clause.kind in ("tolerated_for", "tolerated_times"):
        if target in names.temporal:
            checker.error(f"'{target}' is a temporal requirement; these sentences speak of consistency requirements", clause.target.pos)
            ok = False
        elif target not in names.core:
            checker.unknown("requirement", clause.target, names.core)
            ok = False
        if clause.kind == "tolerated_times" and (clause.times is None or clause.times > MAX_COUNT):
            checker.error(f"the number of times must be a whole number from 0 to {MAX_COUNT}", clause.times_pos, "e.g. 3")
            ok = False
    if clause.kind == "never_silent" and target not in names.object_sources:
        checker.unknown("source", clause.target, names.object_sources)
        ok = False
    formula = None
    if ok and clause.kind == "tolerated_for":
        formula = patterns.tolerated_for(target, clause.verdict, duration, scope)
    elif ok and clause.kind == "tolerated_times":
        formula = patterns.tolerated_times(target, clause.verdict, clause.times, duration, scope)
    elif ok and clause.kind == "never_silent":
        formula = patterns.never_silent(target, duration, scope)
    elif clause.kind == "formula":
        formula = check_formula(checker, clause.formula, clause.formula_pos, names)
    if ok and formula is not None and node.semantics == "piecewise" and "count[" in formula:
        checker.error(
            "counting instants ('at most N times', count[...]) has no meaning in the piecewise semantics",
            node.semantics_pos or node.pos,
            "'with points semantics'",
        )
        ok = False
    if ok and formula is not None and not compiles(checker, formula, node.semantics, clause.formula_pos or clause.pos):
        ok = False
    if ok and formula is not None and is_tautology(parse_formula(formula)):
        where = clause.formula_pos if clause.kind == "formula" and clause.formula_pos else clause.pos
        checker.error(
            f"requirement {node.id} can never be violated: its formula {formula!r} is true at every instant",
            where,
            "a formula that some trace makes false",
        )
        ok = False
    if not ok or formula is None:
        return None
    return checker.node(
        ir.TemporalRequirement,
        node.pos,
        id=node.id,
        title=node.title,
        mitigates=tuple(r.name for r in node.mitigates),
        kind=clause.kind,
        formula=formula,
        target=target,
        verdict=clause.verdict,
        duration=duration,
        times=clause.times,
        semantics=node.semantics,
        line=node.pos.line,
    )


#: Units of an exposure ('per 1000 h'): hours driven, kilometres driven, object lists evaluated.
