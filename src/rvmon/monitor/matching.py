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
query on an x-sorted (or distance-sorted) index instead of all n x m pairs;
long lists (more than :data:`VECTORISE_PAIRS` candidate pairs) are tested in
a few numpy passes instead. When the compatible pairs are disjoint (the usual
case) the matching is forced; otherwise the assignment is solved exactly with
scipy over the objects that have a compatible pair, so its cost is bounded by
the list-size limit of the spec (1000 objects by default: at most a
1000 x 1000 assignment, decided in well under a second).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rvmon.dsl.ir import ATTRIBUTES
from rvmon.monitor.objects import DISTANCE, HEIGHT, VECTORISE_FROM, WIDTH, Kept, ObjectList, X, Y
from rvmon.monitor.plan import THRESHOLD_TOLERANCE, MatchRule
from rvmon.monitor.safe_zone import ZONE_NAMES

_SCORE = 1e6  # one more inside object covered outweighs any closeness tie-break
_ZONE_LABELS = {0: "outside", **ZONE_NAMES}
_INF = math.inf
#: From this many candidate pairs on, compatibility is computed as numpy matrices.
VECTORISE_PAIRS = 4096
#: numpy's and Python's hypot may differ in the last bit: values this close to a limit or a tie
#: are decided again with Python's arithmetic, the single definition of the check.
_NEAR_TIE = 1e-12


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


class Pairs:
    """The compatible pairs of a comparison: (row of a, row of b) -> attribute differences.

    Kept as parallel lists; look-ups by row or column are grouped once, on first use.
    """

    __slots__ = ("_by_col", "_by_row", "cols", "diffs", "rows")

    def __init__(self, rows: list[int], cols: list[int], diffs: list[tuple]):
        self.rows, self.cols, self.diffs = rows, cols, diffs
        self._by_row: dict[int, dict[int, tuple]] | None = None
        self._by_col: dict[int, dict[int, tuple]] | None = None

    def __len__(self) -> int:
        return len(self.rows)

    def disjoint(self) -> bool:
        return len(set(self.rows)) == len(set(self.cols)) == len(self.rows)

    def of_row(self, i: int) -> dict[int, tuple]:
        if self._by_row is None:
            self._by_row = {}
            for r, c, d in zip(self.rows, self.cols, self.diffs, strict=True):
                self._by_row.setdefault(r, {})[c] = d
        return self._by_row.get(i, {})

    def of_col(self, j: int) -> dict[int, tuple]:
        if self._by_col is None:
            self._by_col = {}
            for r, c, d in zip(self.rows, self.cols, self.diffs, strict=True):
                self._by_col.setdefault(c, {})[r] = d
        return self._by_col.get(j, {})


class ArrayPairs:
    """:class:`Pairs` as numpy arrays, for long lists: no Python object per pair.

    Look-ups by row or column sort the pairs once and slice them.
    """

    __slots__ = ("_order", "cols", "diffs", "rows")

    def __init__(self, rows: np.ndarray, cols: np.ndarray, diffs: np.ndarray):
        self.rows, self.cols, self.diffs = rows, cols, diffs
        self._order: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.rows)

    def disjoint(self) -> bool:
        n = len(self.rows)
        return len(np.unique(self.rows)) == n and len(np.unique(self.cols)) == n

    def _group(self, by: str, key: int) -> dict[int, tuple]:
        if by not in self._order:
            keys = self.rows if by == "row" else self.cols
            order = np.argsort(keys, kind="stable")
            self._order[by] = (order, keys[order])
        order, sorted_keys = self._order[by]
        lo, hi = np.searchsorted(sorted_keys, key, "left"), np.searchsorted(sorted_keys, key, "right")
        picked = order[lo:hi]
        others = (self.cols if by == "row" else self.rows)[picked].tolist()
        return dict(zip(others, map(tuple, self.diffs[picked].tolist()), strict=True))

    def of_row(self, i: int) -> dict[int, tuple]:
        return self._group("row", i)

    def of_col(self, j: int) -> dict[int, tuple]:
        return self._group("col", j)


def compare(rule: MatchRule, a: Side, b: Side) -> tuple[bool, dict]:
    """Check two sides against each other; return (consistent, trace of the comparison)."""
    inside_a, inside_b = a.inside(), b.inside()
    names = (a.objects.source, b.objects.source)
    trace: dict = {"sources": list(names), "inside": {names[0]: len(inside_a), names[1]: len(inside_b)}, "matched": [], "unmatched": []}
    if not inside_a and not inside_b:
        return True, trace

    if (len(inside_a) + len(inside_b)) * max(len(a.kept.index), len(b.kept.index)) >= VECTORISE_PAIRS:
        pairs = _compatible_pairs_vectorised(rule, a, b, inside_a, inside_b)
    else:
        pairs = _compatible_pairs(rule, a, b, inside_a, inside_b)
    match_of_a, match_of_b = _match(rule, pairs, set(inside_a), set(inside_b))
    for i, j in sorted(match_of_a.items()):
        trace["matched"].append(
            {
                names[0]: a.objects.ids[i],
                names[1]: b.objects.ids[j],
                "zones": {names[0]: _ZONE_LABELS[a.zones[i]], names[1]: _ZONE_LABELS[b.zones[j]]},
                "difference": _rounded(difference(a.objects.rows[i], b.objects.rows[j])),
            }
        )
    lonely_a = [i for i in inside_a if i not in match_of_a]
    lonely_b = [j for j in inside_b if j not in match_of_b]
    for i in lonely_a:
        trace["unmatched"].append(_unmatched(rule, a, b, i, pairs.of_row(i), match_of_b))
    for j in lonely_b:
        trace["unmatched"].append(_unmatched(rule, b, a, j, pairs.of_col(j), match_of_a))
    return not (lonely_a or lonely_b), trace


def _compatible_pairs(rule: MatchRule, a: Side, b: Side, inside_a: list[int], inside_b: list[int]) -> Pairs:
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
    return Pairs([i for i, _ in pairs], [j for _, j in pairs], list(pairs.values()))


def _compatible_pairs_vectorised(rule: MatchRule, a: Side, b: Side, inside_a: list[int], inside_b: list[int]) -> ArrayPairs:
    """:func:`_compatible_pairs` in numpy passes over the kept rows (the same pairs, the same differences)."""
    kept_a, kept_b = np.asarray(a.kept.index, dtype=np.intp), np.asarray(b.kept.index, dtype=np.intp)
    if not len(kept_a) or not len(kept_b):
        return ArrayPairs(np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros((0, 4)))
    rows_a, rows_b = a.objects.attributes[kept_a], b.objects.attributes[kept_b]
    relevant = np.zeros((len(kept_a), len(kept_b)), dtype=bool)
    ins_a = np.isin(kept_a, inside_a)
    ins_b = np.isin(kept_b, inside_b)
    relevant[ins_a, :] = True
    relevant[:, ins_b] = True
    limits, tol = rule.limits, THRESHOLD_TOLERANCE
    if rule.class_equal_line is not None:
        codes_a = np.asarray(a.objects.codes, dtype=np.int64)[kept_a]
        codes_b = np.asarray(b.objects.codes, dtype=np.int64)[kept_b]
        relevant &= codes_a[:, None] == codes_b[None, :]
    d_distance = np.abs(rows_a[:, DISTANCE, None] - rows_b[None, :, DISTANCE])
    d_width = np.abs(rows_a[:, WIDTH, None] - rows_b[None, :, WIDTH])
    d_height = np.abs(rows_a[:, HEIGHT, None] - rows_b[None, :, HEIGHT])
    d_position = np.hypot(rows_a[:, X, None] - rows_b[None, :, X], rows_a[:, Y, None] - rows_b[None, :, Y])
    wide, narrow = tol + _NEAR_TIE, tol - _NEAR_TIE
    sure = (d_distance <= limits[0] + narrow) & (d_position <= limits[1] + narrow)
    sure &= (d_width <= limits[2] + narrow) & (d_height <= limits[3] + narrow)
    maybe = (d_distance <= limits[0] + wide) & (d_position <= limits[1] + wide)
    maybe &= (d_width <= limits[2] + wide) & (d_height <= limits[3] + wide)
    borderline = relevant & maybe & ~sure
    relevant &= sure
    rows_a_list, rows_b_list = a.objects.rows, b.objects.rows
    for x, y in zip(*np.nonzero(borderline), strict=True):  # within 1e-12 m of a limit: Python decides, as the short path does
        relevant[x, y] = _within(difference(rows_a_list[kept_a[x]], rows_b_list[kept_b[y]]), limits)
    ii, jj = np.nonzero(relevant)
    diffs = np.column_stack([d_distance[ii, jj], d_position[ii, jj], d_width[ii, jj], d_height[ii, jj]])
    return ArrayPairs(kept_a[ii], kept_b[jj], diffs)


def _match(rule: MatchRule, pairs: Pairs | ArrayPairs, inside_a: set[int], inside_b: set[int]) -> tuple[dict, dict]:
    """Partners {row: col} and {col: row} of a best matching over the compatible pairs."""
    if not len(pairs):
        return {}, {}
    if pairs.disjoint():
        # Disjoint compatible pairs (the usual case): the only matching there is.
        rows, cols = (pairs.rows.tolist(), pairs.cols.tolist()) if isinstance(pairs, ArrayPairs) else (pairs.rows, pairs.cols)
        return dict(zip(rows, cols, strict=True)), dict(zip(cols, rows, strict=True))
    scale = [1 / limit if 0 < limit < _INF else 0.0 for limit in rule.limits]
    if isinstance(pairs, ArrayPairs):
        unique_rows, unique_cols, score = _score_arrays(pairs, inside_a, inside_b, scale)
    else:
        unique_rows, unique_cols, score = _score_lists(pairs, inside_a, inside_b, scale)
    from scipy.optimize import linear_sum_assignment  # imported on first use: 0.3 s that most commands never need

    r, c = linear_sum_assignment(score, maximize=True)
    chosen = [(unique_rows[x], unique_cols[y]) for x, y in zip(r.tolist(), c.tolist(), strict=True) if score[x, y] > 0]
    return {i: j for i, j in chosen}, {j: i for i, j in chosen}


def _score_lists(pairs: Pairs, inside_a: set[int], inside_b: set[int], scale: list[float]) -> tuple[list, list, np.ndarray]:
    """The assignment's score matrix, built in Python: cheaper than numpy's fixed costs for short lists."""
    rows, cols = sorted(set(pairs.rows)), sorted(set(pairs.cols))
    row_at = {i: k for k, i in enumerate(rows)}
    col_at = {j: k for k, j in enumerate(cols)}
    score = np.zeros((len(rows), len(cols)))
    for i, j, diff in zip(pairs.rows, pairs.cols, pairs.diffs, strict=True):
        covered = (i in inside_a) + (j in inside_b)
        score[row_at[i], col_at[j]] = covered * _SCORE - sum(d * s for d, s in zip(diff, scale, strict=True))
    return rows, cols, score


def _score_arrays(pairs: ArrayPairs, inside_a: set[int], inside_b: set[int], scale: list[float]) -> tuple[list, list, np.ndarray]:
    """The assignment's score matrix from the pair arrays of a long list."""
    unique_rows, r_index = np.unique(pairs.rows, return_inverse=True)
    unique_cols, c_index = np.unique(pairs.cols, return_inverse=True)
    inside_rows = np.isin(pairs.rows, np.fromiter(inside_a, dtype=np.intp, count=len(inside_a)))
    inside_cols = np.isin(pairs.cols, np.fromiter(inside_b, dtype=np.intp, count=len(inside_b)))
    score = np.zeros((len(unique_rows), len(unique_cols)))
    score[r_index, c_index] = (inside_rows.astype(np.float64) + inside_cols) * _SCORE - pairs.diffs @ np.asarray(scale)
    return unique_rows.tolist(), unique_cols.tolist(), score


def _nearest(row: tuple, other: Side) -> int:
    """The kept object of ``other`` nearest to ``row`` by position (the lowest index among equals)."""
    index = other.kept.index
    if len(index) < VECTORISE_FROM:
        rows = other.objects.rows
        return min(index, key=lambda j: (math.hypot(row[X] - rows[j][X], row[Y] - rows[j][Y]), j))
    attributes = other.objects.attributes[index]
    distances = np.hypot(row[X] - attributes[:, X], row[Y] - attributes[:, Y])
    near = np.flatnonzero(distances <= distances.min() + _NEAR_TIE).tolist()  # numpy narrows, Python decides ties
    rows = other.objects.rows
    return min((index[k] for k in near), key=lambda j: (math.hypot(row[X] - rows[j][X], row[Y] - rows[j][Y]), j))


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
        # Python's arithmetic decides and reports, so both pair paths give the same bytes.
        exact = {j: difference(row, other_list.rows[j]) for j in compatible}
        m = min(exact, key=lambda j: (exact[j][1], j))
        taken_by = partner_of_other.get(m)
        entry["nearest"] = {"id": other_list.ids[m], "difference": _rounded(exact[m]), "violations": []}
        entry["reason"] = "every compatible candidate is matched to another object" + (
            f" (the nearest to {obj.ids[taken_by]})" if taken_by is not None else ""
        )
        return entry
    if not other.kept.index:
        entry["nearest"] = None
        entry["reason"] = f"the {other_list.source} list has no object to match"
        return entry
    m = _nearest(row, other)
    diffs = {m: difference(row, other_list.rows[m])}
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
