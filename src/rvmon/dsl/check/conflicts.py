"""Transitions of Mode Control that could fire at the same instant."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rvmon.dsl import ast, ir

if TYPE_CHECKING:
    from rvmon.dsl.check.spatial import Checker


def _exclusive(a: ir.Transition, b: ir.Transition) -> bool:
    """Can the two conditions never hold at once? (the same requirement, two different verdicts)"""
    return a.requirement == b.requirement and a.held_for is None and b.held_for is None and a.status != b.status


def check_conflicts(checker: Checker, node: ast.ModeControl, transitions: list[ir.Transition]) -> None:
    """Report each transition that can fire at once with an earlier one from the same mode (the first such).

    Linear in the number of transitions: an earlier transition is remembered only
    as the first of its kind (source, priority, requirement, status, held), and
    only those of the same requirement can be exclusive, so each search stops
    after a handful of steps.
    """
    positions = {t.pos.line: t.pos for t in node.transitions}
    # source -> priority (None: no priority; "all": any) -> first transition of each kind, in spec order
    firsts: dict[str | None, dict[object, dict[tuple, ir.Transition]]] = {}

    def first_conflict(kinds: dict[tuple, ir.Transition], b: ir.Transition) -> ir.Transition | None:
        return next((t for t in kinds.values() if not _exclusive(t, b)), None)

    for b in transitions:
        buckets = firsts.setdefault(b.source, {})
        if b.priority is None:
            found = [first_conflict(buckets.get("all", {}), b)]
        else:
            found = [first_conflict(buckets.get(None, {}), b), first_conflict(buckets.get(b.priority, {}), b)]
        a = min((t for t in found if t is not None), key=lambda t: t.line, default=None)
        if a is not None:
            where = "any mode" if a.source is None else f"'{a.source}'"
            checker.error(
                f"the transitions on lines {a.line} and {b.line} leave {where} and can fire at once",
                positions.get(b.line, node.pos),
                "distinct priorities: '... with priority 1' (1 is tried first)",
            )
        kind = (b.requirement, b.status, b.held_for)
        buckets.setdefault(b.priority, {}).setdefault(kind, b)
        buckets.setdefault("all", {}).setdefault(kind, b)


