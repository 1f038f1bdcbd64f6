"""The AI Perception Validator's core: one-to-one matching of two object lists.

Every object inside the ROI, in either list, must be matched to a distinct
object of the other list that satisfies every threshold of the rule; the
partner itself may lie outside the ROI. Whether such a matching exists is a
maximum-weight bipartite matching where each pair scores the number of its
ends that lie inside the ROI: a matching covering every inside object exists
exactly when the best score equals the number of inside objects (a
consequence of the Mendelsohn-Dulmage theorem). Ties are broken towards the
closest pairs, which also makes the trace deterministic.

Only pairs with an end inside the ROI can matter, and a partner must lie
within the position (or distance) threshold, so candidates come from a window
query on an x-sorted (or distance-sorted) index instead of all n x m pairs.
When the compatible pairs are disjoint (the usual case) the matching is
forced; otherwise the assignment is solved exactly with scipy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from rvmon.ir import ATTRIBUTES
from rvmon.object_list import DISTANCE, HEIGHT, WIDTH, Kept, ObjectList, X, Y
from rvmon.safe_zone import ZONE_NAMES

#: Absolute slack (metres) in threshold comparisons, so "at most 0.15 m" admits 1.35 - 1.20.
THRESHOLD_TOLERANCE = 1e-9
_SCORE = 1e6  # one more inside object covered outweighs any closeness tie-break
_ZONE_LABELS = {0: "outside", **ZONE_NAMES}
_INF = math.inf


@dataclass(frozen=True, slots=True)
class MatchRule:
    """The thresholds a pair must satisfy, with the spec lines that set them."""

    class_equal_line: int | None
    limits: tuple[float, ...]  # per ATTRIBUTES; inf where the spec sets no threshold
    limit_lines: tuple[int | None, ...]
    confidence_floor: float | None
    confidence_floor_line: int | None

    @property
    def window(self) -> float:
        """How far in x a partner can be: the position limit (inf when there is none)."""
        return self.limits[1] + THRESHOLD_TOLERANCE


@dataclass(frozen=True, slots=True)
class Side:
    """One list as it takes part: the kept detections and the zone of every object."""

    objects: ObjectList
    kept: Kept
    zones: list[int]

    def inside(self) -> list[int]:
        zones = self.zones
        if not any(zones):
            return []
        return [k for k in self.kept.index if zones[k]]

    def candidates(self, x: float, window: float) -> list[int]:
        return self.kept.near_x(x, window) if window < _INF else self.kept.index


def difference(p: tuple, q: tuple) -> tuple[float, float, float, float]:
    """(distance, position, width, height) differences of two object rows."""
    return (
        abs(p[DISTANCE] - q[DISTANCE]),
        math.hypot(p[X] - q[X], p[Y] - q[Y]),
        abs(p[WIDTH] - q[WIDTH]),
        abs(p[HEIGHT] - q[HEIGHT]),
    )


def _within(diff: tuple[float, ...], limits: tuple[float, ...]) -> bool:
    tol = THRESHOLD_TOLERANCE
    return diff[0] <= limits[0] + tol and diff[1] <= limits[1] + tol and diff[2] <= limits[2] + tol and diff[3] <= limits[3] + tol


def compare(rule: MatchRule, a: Side, b: Side) -> tuple[bool, dict]:
    """Check two sides against each other; return (consistent, trace of the comparison)."""
    inside_a, inside_b = a.inside(), b.inside()
    names = (a.objects.source, b.objects.source)
    trace: dict = {"sources": list(names), "inside": {names[0]: len(inside_a), names[1]: len(inside_b)}, "matched": [], "unmatched": []}
    if not inside_a and not inside_b:
        return True, trace

    pairs = _compatible_pairs(rule, a, b, inside_a, inside_b)
    match_of_a, match_of_b = _match(rule, pairs, set(inside_a), set(inside_b))
    for i, j in sorted(match_of_a.items()):
        trace["matched"].append(
            {
                names[0]: a.objects.ids[i],
                names[1]: b.objects.ids[j],
                "zones": {names[0]: _ZONE_LABELS[a.zones[i]], names[1]: _ZONE_LABELS[b.zones[j]]},
                "difference": _rounded(pairs[i, j]),
            }
        )
    lonely_a = [i for i in inside_a if i not in match_of_a]
    lonely_b = [j for j in inside_b if j not in match_of_b]
    for i in lonely_a:
        trace["unmatched"].append(_unmatched(rule, a, b, i, {j: d for (p, j), d in pairs.items() if p == i}, match_of_b))
    for j in lonely_b:
        trace["unmatched"].append(_unmatched(rule, b, a, j, {i: d for (i, q), d in pairs.items() if q == j}, match_of_a))
    return not (lonely_a or lonely_b), trace


def _compatible_pairs(rule: MatchRule, a: Side, b: Side, inside_a: list[int], inside_b: list[int]) -> dict[tuple[int, int], tuple]:
    """Every (row of a, row of b) pair with an end inside that satisfies the rule, with its differences."""
    rows_a, rows_b = a.objects.rows, b.objects.rows
    codes_a, codes_b = a.objects.codes, b.objects.codes
    same_class = rule.class_equal_line is not None
    limits, window = rule.limits, rule.window
    pairs: dict[tuple[int, int], tuple] = {}
    for i in inside_a:
        p, code = rows_a[i], codes_a[i]
        for j in b.candidates(p[X], window):
            if same_class and codes_b[j] != code:
                continue
            diff = difference(p, rows_b[j])
            if _within(diff, limits):
                pairs[i, j] = diff
    checked = set(inside_a)  # pairs with an inside row of a were all tried above
    for j in inside_b:
        q, code = rows_b[j], codes_b[j]
        for i in a.candidates(q[X], window):
            if i in checked or (same_class and codes_a[i] != code):
                continue
            diff = difference(rows_a[i], q)
            if _within(diff, limits):
                pairs[i, j] = diff
    return pairs


def _match(rule: MatchRule, pairs: dict[tuple[int, int], tuple], inside_a: set[int], inside_b: set[int]) -> tuple[dict, dict]:
    """Partners {row: col} and {col: row} of a best matching over the compatible pairs."""
    if not pairs:
        return {}, {}
    rows = sorted({i for i, _ in pairs})
    cols = sorted({j for _, j in pairs})
    if len(rows) == len(cols) == len(pairs):
        # Disjoint compatible pairs (the usual case): the only matching there is.
        return {i: j for i, j in pairs}, {j: i for i, j in pairs}
    row_at = {i: k for k, i in enumerate(rows)}
    col_at = {j: k for k, j in enumerate(cols)}
    scale = [1 / limit if 0 < limit < _INF else 0.0 for limit in rule.limits]
    score = np.zeros((len(rows), len(cols)))
    for (i, j), diff in pairs.items():
        covered = (i in inside_a) + (j in inside_b)
        closeness = sum(d * s for d, s in zip(diff, scale, strict=True))
        score[row_at[i], col_at[j]] = covered * _SCORE - closeness
    r, c = linear_sum_assignment(score, maximize=True)
    chosen = [(rows[x], cols[y]) for x, y in zip(r.tolist(), c.tolist(), strict=True) if score[x, y] > 0]
    return {i: j for i, j in chosen}, {j: i for i, j in chosen}


def _micro(value: float) -> float:
    """A non-negative difference to the micrometre, half up (2x cheaper than round(value, 6))."""
    return int(value * 1e6 + 0.5) / 1e6


def _rounded(diff: tuple) -> dict:
    """Differences for a trace, to the micrometre (keys in ATTRIBUTES order)."""
    return {"distance": _micro(diff[0]), "position": _micro(diff[1]), "width": _micro(diff[2]), "height": _micro(diff[3])}


def _unmatched(rule: MatchRule, own: Side, other: Side, k: int, compatible: dict[int, tuple], partner_of_other: dict[int, int]) -> dict:
    """Why object k of ``own`` has no partner: its nearest candidate and what it violates."""
    obj = own.objects
    row = obj.rows[k]
    entry: dict = {
        "source": obj.source,
        "id": obj.ids[k],
        "class": obj.classes[k],
        "x": round(row[X], 6),
        "y": round(row[Y], 6),
        "zone": _ZONE_LABELS[own.zones[k]],
    }
    other_list = other.objects
    if compatible:
        # Every candidate that satisfies the thresholds is the partner of another object.
        m = min(compatible, key=lambda j: (compatible[j][1], j))
        taken_by = partner_of_other.get(m)
        entry["nearest"] = {"id": other_list.ids[m], "difference": _rounded(compatible[m]), "violations": []}
        entry["reason"] = "every compatible candidate is matched to another object" + (
            f" (the nearest to {obj.ids[taken_by]})" if taken_by is not None else ""
        )
        return entry
    if not other.kept.index:
        entry["nearest"] = None
        entry["reason"] = f"the {other_list.source} list has no object to match"
        return entry
    diffs = {j: difference(row, other_list.rows[j]) for j in other.kept.index}
    m = min(diffs, key=lambda j: (diffs[j][1], j))
    violations = []
    if rule.class_equal_line is not None and obj.codes[k] != other_list.codes[m]:
        values = {obj.source: obj.classes[k], other_list.source: other_list.classes[m]}
        violations.append({"attribute": "class", "values": values, "spec_line": rule.class_equal_line})
    for attribute, value, limit, line in zip(ATTRIBUTES, diffs[m], rule.limits, rule.limit_lines, strict=True):
        if value > limit + THRESHOLD_TOLERANCE:
            violations.append(
                {
                    "attribute": attribute,
                    "difference": round(value, 6),
                    "limit": round(limit, 6),
                    "excess": round(value - limit, 6),
                    "spec_line": line,
                }
            )
    entry["nearest"] = {"id": other_list.ids[m], "difference": _rounded(diffs[m]), "violations": violations}
    entry["reason"] = f"no object of the {other_list.source} list satisfies every threshold"
    return entry
