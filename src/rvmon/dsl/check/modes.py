"""Mode Control: modes, transitions, their conditions, and which modes can be reached."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rvmon.dsl import ast, ir
from rvmon.dsl.check.ranges import MAX_COUNT
from rvmon.dsl.signals import CORE_STATUSES, TEMPORAL_STATUSES
from rvmon.temporal import patterns
from rvmon.units import Dimension

if TYPE_CHECKING:
    from rvmon.dsl.check.spatial import Checker
from rvmon.dsl.check.conflicts import check_conflicts
from rvmon.dsl.check.formulas import compiles
from rvmon.dsl.check.names import Names


def check_modes(checker: Checker, node: ast.ModeControl, names: Names) -> ir.ModeControl | None:
    modes: list[str] = []
    for ref in node.modes:
        if ref.name in modes:
            checker.error(f"mode '{ref.name}' is declared twice", ref.pos)
        else:
            modes.append(ref.name)
    declared = bool(modes)
    if not declared:
        # Without a 'modes' line the modes are those the clauses name, in order of appearance.
        named = [r.name for r in node.initial] + [m for tr in node.transitions for m in (tr.source, tr.target) if m]
        modes = list(dict.fromkeys(named))
    if len(node.initial) != 1:
        where = node.initial[1].pos if len(node.initial) > 1 else node.pos
        checker.error("mode control needs exactly one initial mode", where, "'initially <mode>'")
        return None
    initial = node.initial[0]
    ok = True
    if initial.name not in modes:
        checker.unknown("mode", initial, modes)
        ok = False
    transitions: list[ir.Transition] = []
    for tr in node.transitions:
        for name, where in ((tr.source, tr.source_pos), (tr.target, tr.target_pos)):
            if name is not None and name not in modes:
                checker.unknown("mode", ast.Ref(name, where), modes)
                ok = False
        req, status = tr.condition.requirement, tr.condition.status
        allowed = CORE_STATUSES if req.name in names.core else TEMPORAL_STATUSES if req.name in names.temporal else None
        if allowed is None:
            checker.unknown("requirement", req, [*names.core, *names.temporal])
            ok = False
            continue
        if status not in allowed:
            kind = "a consistency" if req.name in names.core else "a temporal"
            checker.error(f"{req.name} is {kind} requirement: it is never '{status}'", tr.condition.pos, " or ".join(allowed))
            ok = False
            continue
        held = checker.si(tr.condition.held_for, Dimension.TIME, "duration") if tr.condition.held_for else None
        if held is not None and (held != held or not compiles(checker, patterns.held(status, req.name, held), "points", tr.condition.pos)):
            ok = False
            continue
        if tr.priority is not None and not (tr.priority.is_integer() and 1 <= tr.priority <= MAX_COUNT):
            checker.error(
                f"priority {tr.priority_text} must be a whole number from 1 to {MAX_COUNT}",
                tr.priority_pos or tr.pos,
                "e.g. 'with priority 1'",
            )
            ok = False
            continue
        transitions.append(
            ir.build(
                ir.Transition,
                source=tr.source,
                target=tr.target,
                requirement=req.name,
                status=status,
                held_for=held,
                priority=None if tr.priority is None else int(tr.priority),
                line=tr.pos.line,
            )
        )
    if not ok:
        return None
    check_conflicts(checker, node, transitions)
    _check_reachable(checker, node, modes, initial.name, transitions)
    if not any((tr.source is None or tr.source == initial.name) and tr.target != initial.name for tr in transitions):
        checker.warn(
            f"the initial mode '{initial.name}' can never be left: Mode Control never reacts",
            initial.pos,
            f"a transition 'from {initial.name} to <mode> when ...'",
        )
    return ir.build(ir.ModeControl, modes=tuple(modes), initial=initial.name, transitions=tuple(transitions), line=node.pos.line)



def _check_reachable(checker: Checker, node: ast.ModeControl, modes: list[str], initial: str, transitions: list[ir.Transition]) -> None:
    """Every mode must be reachable from the initial one (linear: one pass over an adjacency list)."""
    leaving: dict[str | None, list[str]] = {}
    for tr in transitions:
        leaving.setdefault(tr.source, []).append(tr.target)
    reached, frontier = {initial}, [initial]
    for target in leaving.get(None, []):  # from any mode: reachable as soon as any mode is
        if target not in reached:
            reached.add(target)
            frontier.append(target)
    while frontier:
        for target in leaving.get(frontier.pop(), []):
            if target not in reached:
                reached.add(target)
                frontier.append(target)
    mentions = list(node.modes) or [
        *node.initial,
        *(ast.Ref(name, pos) for tr in node.transitions for name, pos in ((tr.source, tr.source_pos), (tr.target, tr.target_pos)) if name),
    ]
    for ref in mentions:
        if ref.name not in reached:
            checker.error(f"mode '{ref.name}' can never be reached from '{initial}'", ref.pos, "a transition into it")
            reached.add(ref.name)

