"""Acceptance criteria: rates and fractions of verdicts per exposure, with their confidence."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from rvmon.dsl import ast, ir
from rvmon.dsl.check.ranges import MAX_COUNT, Range

if TYPE_CHECKING:
    from rvmon.dsl.check.spatial import Checker
from rvmon.dsl.check.names import Names

EXPOSURE_UNITS = {"h": "h", "km": "km", "lists": "lists", "list": "lists"}
#: The largest exposure a rate may be stated per, in its own unit.
MAX_EXPOSURE = 1e12
_EXPOSURE_HINT = "an exposure: h (hours driven), km (kilometres driven) or lists (object lists evaluated)"
_ACCEPTED_VERDICTS = {"core": ("inconsistent", "no_data"), "temporal": ("violated", "no_data")}
_VERDICT_WORDS = {"inconsistent": "inconsistent", "violated": "violated", "no_data": "without data"}


def check_acceptance(checker: Checker, node: ast.Acceptance, names: Names) -> tuple[ir.Criterion, ...]:
    """The acceptance criteria; each bounds one thing (its key) at most once."""
    out: list[ir.Criterion] = []
    seen: dict[str, int] = {}
    for criterion in node.criteria:
        checked = _check_criterion(checker, criterion, names)
        if checked is None:
            continue
        if checked.key in seen:
            checker.error(f"an acceptance criterion on {checked.key} is given twice (first on line {seen[checked.key]})", criterion.pos)
            continue
        seen[checked.key] = checked.line
        out.append(checked)
    return tuple(out)


def _check_criterion(checker: Checker, node: ast.Criterion, names: Names) -> ir.Criterion | None:
    if node.kind == "complete":
        key = "every drive complete"
        return checker.node(ir.Criterion, node.pos, key=key, kind="complete", text=node.text, without_rejections=node.without_rejections,
                            line=node.pos.line)  # fmt: skip
    target = node.target
    kind = "core" if target.name in names.core else "temporal" if target.name in names.temporal else None
    if kind is None:
        checker.unknown("requirement", target, [*names.core, *names.temporal])
        return None
    if node.verdict not in _ACCEPTED_VERDICTS[kind]:
        what = "a consistency" if kind == "core" else "a temporal"
        allowed = " or ".join(f"'{_VERDICT_WORDS[v]}'" for v in _ACCEPTED_VERDICTS[kind])
        checker.error(f"{target.name} is {what} requirement: it is never '{_VERDICT_WORDS[node.verdict]}'", target.pos, allowed)
        return None
    if node.kind == "rate":
        return _check_rate(checker, node)
    return _check_fraction(checker, node)


def _check_rate(checker: Checker, node: ast.Criterion) -> ir.Criterion | None:
    ok = True
    if node.times is None or not node.times.is_integer() or not 0 <= node.times <= MAX_COUNT:
        checker.error(
            f"the number of times must be a whole number from 1 to {MAX_COUNT}", node.times_pos or node.pos, "e.g. 'at most 3 times'"
        )
        ok = False
    elif node.times == 0:
        checker.error(
            "a criterion that allows no episode at all can never be shown by driving: no exposure bounds a rate of zero",
            node.times_pos or node.pos,
            "'at most once per <exposure>'",
        )
        ok = False
    exposure = _exposure(checker, node.exposure)
    confidence = _confidence(checker, node, required=True)
    if not ok or exposure is None or confidence != confidence:
        return None
    unit, per = exposure
    return checker.node(
        ir.Criterion, node.pos, key=f"{node.target.name} {node.verdict} per {unit}", kind="rate", text=node.text,
        requirement=node.target.name, verdict=node.verdict, count=int(node.times), per=per, exposure=unit, confidence=confidence,
        line=node.pos.line,
    )  # fmt: skip


def _check_fraction(checker: Checker, node: ast.Criterion) -> ir.Criterion | None:
    measured = node.of == "time"  # a share of the driving time is measured, a share of the verdicts estimated
    allowed = Range(0, 100, high_open=True) if measured else Range(0, 100, low_open=True, high_open=True)
    fraction = _percent(checker, node.limit, allowed, "share")
    confidence = _confidence(checker, node, required=not measured)
    if fraction != fraction or confidence != confidence:
        return None
    of = "the driving time" if measured else "its verdicts"
    return checker.node(
        ir.Criterion, node.pos, key=f"{node.target.name} {node.verdict} of {of}", kind="fraction", text=node.text,
        requirement=node.target.name, verdict=node.verdict, fraction=fraction, of=node.of, confidence=confidence, line=node.pos.line,
    )  # fmt: skip


def _exposure(checker: Checker, quantity: ast.Quantity) -> tuple[str, float] | None:
    unit = EXPOSURE_UNITS.get(quantity.unit)
    if unit is None:
        checker.error(f"unknown unit '{quantity.unit}' for an exposure", quantity.unit_pos, _EXPOSURE_HINT)
        return None
    if not (math.isfinite(quantity.value) and 0 < quantity.value <= MAX_EXPOSURE):
        checker.error(f"an exposure of {quantity.text} is outside (0, {MAX_EXPOSURE:g} {unit}]", quantity.pos, "e.g. 'per 1000 h'")
        return None
    return unit, quantity.value


def _confidence(checker: Checker, node: ast.Criterion, required: bool) -> float | None:
    """The confidence as a fraction; None where the criterion has none; NaN after an error."""
    if node.confidence is None:
        if required:
            checker.error("this criterion needs its confidence", node.pos, "', at 95 % confidence' at the end of the sentence")
            return math.nan
        return None
    if not required:
        checker.error(
            "a share of the driving time is measured, not estimated: it has no confidence",
            node.confidence.pos,
            "no ', at ... confidence', or 'of its verdicts' for a bound at a confidence",
        )
        return math.nan
    return _percent(checker, node.confidence, Range(50, 100, high_open=True), "confidence")


def _percent(checker: Checker, quantity: ast.Quantity, allowed: Range, what: str) -> float:
    """A percentage as a fraction, or NaN after reporting a unit other than % or a value outside ``allowed`` (in %)."""
    if quantity.unit != "%":
        checker.error(f"a {what} is written in %, not '{quantity.unit}'", quantity.unit_pos, f"a {what} in {allowed.render('%')}")
        return math.nan
    if not (math.isfinite(quantity.value) and allowed.contains(quantity.value)):
        checker.error(
            f"a {what} of {quantity.text} is outside {allowed.render('%')}",
            quantity.pos,
            f"e.g. {'95 %' if what == 'confidence' else '0.1 %'}",
        )
        return math.nan
    return round(quantity.value / 100, 12)  # 99.9 % is 0.999, not 0.9990000000000001


