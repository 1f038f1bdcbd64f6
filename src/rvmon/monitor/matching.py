"""The AI Perception Validator's core: one-to-one matching of two object lists.

Every object inside the ROI, in either list, must be matched to a distinct
object of the other list that satisfies every threshold of the rule; the
partner itself may lie outside the ROI. Whether such a matching exists is a
maximum-weight bipartite matching where each pair scores the number of its
ends that lie inside the ROI: a matching covering every inside object exists
exactly when the best score equals the number of inside objects (a
consequence of the Mendelsohn-Dulmage theorem). Ties are broken towards the
closest pairs, which also makes the trace deterministic.

Only pairs with an end inside the ROI can matter: inside-A x kept-B, and
kept-A outside the ROI x inside-B. Their compatibility is a boolean matrix
from broadcast differences (numpy; a plain loop for the few pairs of short
lists, with the same arithmetic). One arithmetic defines every difference:
``|a - b|`` for distance, width and height, ``sqrt(dx*dx + dy*dy)`` for
position, each operation IEEE double and correctly rounded, so numpy and
Python give the same bits and every path the same verdicts and bytes.

When every object has at most one compatible partner the matching is forced;
otherwise the isolated pairs are kept and the rest is assigned exactly with
scipy, so the cost is bounded by the list-size limit of the spec (1000
objects by default: at most a 1000 x 1000 assignment, well under a second).
Among equally good matchings scipy's ``linear_sum_assignment`` decides, over
rows and columns in list order: deterministic. The runtime restates scipy's
algorithm with its choices (``assignment``), so where it is built a run never
imports scipy (0.5-1 s on this machine).

The per-list arithmetic is the kernel's (:mod:`rvmon.kernel`: ``kernel.impl``,
the compiled runtime or the Python definitions in :mod:`rvmon.kernel.reference`):
the comparison of lists within :data:`KERNEL_CANDIDATES` candidate pairs, the
pairs, the exact matching's input and its assignment, the largest differences
and the pair records. This module keeps what the kernel does not take: the
window query and numpy blocks of very long lists, the image-plane IoU bound,
and the traces of unmatched objects.
"""

from __future__ import annotations

import functools
import math
from bisect import bisect_left, bisect_right
from itertools import filterfalse
from operator import itemgetter
from typing import TYPE_CHECKING

import msgspec

from rvmon import kernel
from rvmon.dsl.ir import ATTRIBUTES
from rvmon.kernel import round6
from rvmon.monitor import trace as tr
from rvmon.monitor.objects import DISTANCE, HEIGHT, VECTORISE_FROM, WIDTH, Kept, ObjectList, X, Y
from rvmon.monitor.plan import THRESHOLD_TOLERANCE, MatchRule
from rvmon.monitor.records import FrozenDict
from rvmon.monitor.safe_zone import ZONE_NAMES

if TYPE_CHECKING:
    import numpy as np

_ATTRIBUTES = tuple(ATTRIBUTES)
_SCORE = 1e6  # one more inside object covered outweighs any closeness tie-break
_ZONE_LABELS = {0: "outside", **ZONE_NAMES}
_LABELS = tuple(_ZONE_LABELS[code] for code in range(len(_ZONE_LABELS)))  # by zone code, for the compiled records
_INF = math.inf
#: From this many window-query candidates in a block on, compatibility is one numpy broadcast (measured crossover).
VECTORISE_PAIRS = 512
#: From this many compatible pairs on, they stay numpy arrays: no Python object per pair.
ARRAY_PAIRS = 4096
#: Up to this many candidate tests per comparison, the kernel tests them all (compiled, about 2 ns each);
#: beyond, the window query and the numpy blocks.
KERNEL_CANDIDATES = 1 << 16


class Side(msgspec.Struct, frozen=True, gc=False):
    """One list as it takes part: the kept detections and the zone of every object (immutable;
    two per comparison, so a cheap struct)."""

    objects: ObjectList
    kept: Kept
    zones: list[int]

    def inside(self) -> list[int]:
        zones = self.zones
        if not any(zones):
            return []
        return [k for k in self.kept.index if zones[k]]


def position_difference(dx: float, dy: float) -> float:
    """The position difference of two objects ``dx, dy`` apart: ``sqrt(dx*dx + dy*dy)``.

    The one definition (see the module docstring): every operation correctly
    rounded, so numpy's ``np.sqrt(dx * dx + dy * dy)`` gives the same bits.
    """
    return math.sqrt(dx * dx + dy * dy)


def difference(p: tuple, q: tuple) -> tuple[float, float, float, float]:
    """(distance, position, width, height) differences of two object rows."""
    dx, dy = p[X] - q[X], p[Y] - q[Y]
    return (abs(p[DISTANCE] - q[DISTANCE]), math.sqrt(dx * dx + dy * dy), abs(p[WIDTH] - q[WIDTH]), abs(p[HEIGHT] - q[HEIGHT]))


class Pairs:
    """The compatible pairs of a comparison: rows of a, rows of b and their (distance, position,
    width, height) differences, as parallel lists (short lists) or numpy arrays (``vectorised``)."""

    __slots__ = ("cols", "diffs", "matched", "ordered_disjoint", "row_ordered", "rows", "vectorised")

    def __init__(
        self,
        rows,
        cols,
        diffs,
        vectorised: bool = False,
        ordered_disjoint: bool = False,
        matched: list[int] | None = None,
        row_ordered: bool = False,
    ):
        self.rows, self.cols, self.diffs, self.vectorised = rows, cols, diffs, vectorised
        #: Known to be in increasing (row, col) order, as the compiled loops return them.
        self.row_ordered = row_ordered or ordered_disjoint
        #: Known to be in increasing (row, col) order with no row or column twice: the forced matching itself.
        self.ordered_disjoint = ordered_disjoint
        #: The positions of a best matching's pairs in row order, where the compiled comparison chose it.
        self.matched = matched

    def __len__(self) -> int:
        return len(self.rows)

    def of_row(self, i: int) -> dict[int, tuple]:
        """{col: differences} of the pairs of row i (for the trace of an unmatched object)."""
        if self.vectorised:
            import numpy as np

            picked = np.flatnonzero(self.rows == i)
            return dict(zip(self.cols[picked].tolist(), map(tuple, self.diffs[picked].tolist()), strict=True))
        if self.row_ordered:
            rows = self.rows
            start = bisect_left(rows, i)
            end = bisect_right(rows, i, start)
            return dict(zip(self.cols[start:end], self.diffs[start:end], strict=True))
        return self._at(self.rows, self.cols, i)

    def of_col(self, j: int) -> dict[int, tuple]:
        """{row: differences} of the pairs of column j."""
        if self.vectorised:
            import numpy as np

            picked = np.flatnonzero(self.cols == j)
            return dict(zip(self.rows[picked].tolist(), map(tuple, self.diffs[picked].tolist()), strict=True))
        return self._at(self.cols, self.rows, j)

    def _at(self, ends: list[int], others: list[int], end: int) -> dict[int, tuple]:
        """{other end: differences} of the pairs with this end, in pair order: found by ``list.index``,
        which scans in C (only an unmatched object asks, so nothing is indexed in advance)."""
        found: dict[int, tuple] = {}
        find, diffs, k = ends.index, self.diffs, -1
        while True:
            try:
                k = find(end, k + 1)
            except ValueError:
                return found
            found[others[k]] = diffs[k]


def compare(rule: MatchRule, a: Side, b: Side, full: bool = False) -> tuple[bool, tr.Comparison]:
    """Check two sides against each other; return (consistent, the comparison's trace record).

    ``full``: every pair's differences in the trace even when consistent (an
    inconsistent comparison always has them).
    """
    if rule.iou_floor is None or not iou_applies(rule, a.objects, b.objects):
        found = _kernel_compare(rule, a, b, full)
        if found is not None:
            return found
    inside_a, inside_b = a.inside(), b.inside()
    if not inside_a and not inside_b:
        return decide(rule, a, b, inside_a, inside_b, Pairs([], [], []), full)
    rows_out = outside_rows(a, inside_b)
    return decide(rule, a, b, inside_a, inside_b, _compatible_pairs(rule, a, b, inside_a, inside_b, rows_out), full)


def _kernel_compare(rule: MatchRule, a: Side, b: Side, full: bool) -> tuple[bool, tr.Comparison] | None:
    """:func:`compare` on the kernel's pair loop: the inside objects, both blocks and, for a green
    lean comparison (its matching forced, or a best one), its record in one call; anything
    else goes on to :func:`decide` with the pairs found. None beyond :data:`KERNEL_CANDIDATES`."""
    green = None
    if not full:
        head, tail = _green_meta(rule)
        green = (*head, (a.objects.source, b.objects.source), a.objects.ids, b.objects.ids, *tail)
    same_class = rule.class_equal_line is not None
    objects_a, objects_b = a.objects, b.objects
    found = kernel.impl.comparison(
        objects_a.rows, objects_a.codes, a.zones, a.kept.index, objects_b.rows, objects_b.codes, b.zones, b.kept.index,
        rule.tolerant_limits, same_class, KERNEL_CANDIDATES, green,
    )  # fmt: skip
    if found is None:
        return None
    if found.__class__ is tr.Comparison:
        return True, found
    inside_a, inside_b, rows, cols, diffs, disjoint, matched = found
    return decide(rule, a, b, inside_a, inside_b, _pairs_of(rows, cols, diffs, disjoint, matched), full)


#: The record types the kernel's comparison writes a green lean record with.
_GREEN_TYPES = (tr.Comparison, tr.Pair, tr.Largest)


def _green_meta(rule: MatchRule) -> tuple[tuple, tuple]:
    """What the kernel's comparison needs, besides the two lists, to write a green lean record: the
    record types, then the zone labels, :func:`_largest_meta`, the closeness scale and the cover
    score of :func:`_best_positions_lists`."""
    return _GREEN_TYPES, (_LABELS, *_largest_meta(rule), rule.scale, _SCORE)


def _largest_meta(rule: MatchRule) -> tuple[tuple, tuple, tuple]:
    """Per attribute: its name, the limit a trace shows (None: unbounded) and its spec line."""
    return _ATTRIBUTES, rule.shown_limits, rule.limit_lines


def _pairs_of(rows: list[int], cols: list[int], diffs: list[tuple], disjoint: bool, matched: list[int] | None = None) -> Pairs:
    """The kernel loop's pairs (and the best matching among them, when it chose one): as lists,
    or as arrays from :data:`ARRAY_PAIRS` on."""
    if len(rows) >= ARRAY_PAIRS:
        import numpy as np

        return Pairs(np.asarray(rows, np.intp), np.asarray(cols, np.intp), np.asarray(diffs, np.float64).reshape(-1, 4), vectorised=True)
    return Pairs(rows, cols, diffs, ordered_disjoint=disjoint, matched=matched, row_ordered=True)


def iou_applies(rule: MatchRule, a: ObjectList, b: ObjectList) -> bool:
    """Whether the rule's IoU bound applies: both lists are image boxes of one camera."""
    return rule.iou_floor is not None and a.camera is not None and a.camera == b.camera


def iou(p, q) -> float:
    """Intersection over union of two image boxes (left, top, width, height in px); 0 when either is
    missing (a projected object outside the image: no overlap can be shown)."""
    if p is None or q is None:
        return 0.0
    w = min(p.left + p.width, q.left + q.width) - max(p.left, q.left)
    h = min(p.top + p.height, q.top + q.height) - max(p.top, q.top)
    if w <= 0 or h <= 0:
        return 0.0
    inter = w * h
    return inter / (p.width * p.height + q.width * q.height - inter)


def compatible_graph(rule: MatchRule, a: Side, b: Side) -> tuple[list[int], list[int], Pairs]:
    """The inside objects of both sides and every compatible pair with its differences: what
    :func:`compare` decides on (for tools that study the matching, e.g. rvmon.calibration)."""
    inside_a, inside_b = a.inside(), b.inside()
    if not inside_a and not inside_b:
        return inside_a, inside_b, Pairs([], [], [])
    return inside_a, inside_b, _compatible_pairs(rule, a, b, inside_a, inside_b, outside_rows(a, inside_b))


def outside_rows(a: Side, inside_b: list[int]) -> list[int]:
    """The kept objects of ``a`` outside the ROI that can matter: partners of inside objects of b."""
    return [i for i in a.kept.index if not a.zones[i]] if inside_b else []


def decide(
    rule: MatchRule, a: Side, b: Side, inside_a: list[int], inside_b: list[int], pairs: Pairs, full: bool
) -> tuple[bool, tr.Comparison]:
    """The matching over the compatible pairs and the comparison's trace: shared by every engine."""
    sources = (a.objects.source, b.objects.source)
    inside = (len(inside_a), len(inside_b))
    if not inside_a and not inside_b:
        return True, tr.Comparison(sources, inside, (), (), ())
    rows, cols, diffs = _matched(rule, pairs, inside_a, inside_b)
    match_of_a, match_of_b = dict(zip(rows, cols, strict=True)), dict(zip(cols, rows, strict=True))
    lonely_a = list(filterfalse(match_of_a.__contains__, inside_a))  # in list order
    lonely_b = list(filterfalse(match_of_b.__contains__, inside_b))
    consistent = not (lonely_a or lonely_b)
    ids_a, ids_b, zones_a, zones_b = a.objects.ids, b.objects.ids, a.zones, b.zones
    if full or not consistent:  # with their differences to the micrometre
        pair_records = kernel.impl.pair_records(tr.Pair, rows, cols, ids_a, ids_b, zones_a, zones_b, _LABELS, tr.Differences, diffs)
    else:
        pair_records = kernel.impl.pair_records(tr.Pair, rows, cols, ids_a, ids_b, zones_a, zones_b, _LABELS)
    unmatched = [_unmatched(rule, a, b, i, pairs.of_row(i), match_of_b) for i in lonely_a]
    unmatched += [_unmatched(rule, b, a, j, pairs.of_col(j), match_of_a) for j in lonely_b]
    largest = _largest(rule, rows, cols, diffs, ids_a, ids_b)
    return consistent, tr.Comparison(sources, inside, pair_records, largest, tuple(unmatched))


def _largest(rule: MatchRule, rows: list[int], cols: list[int], diffs: list, ids_a: tuple, ids_b: tuple) -> tuple[tr.Largest, ...]:
    """Per attribute, the largest difference over the matched pairs (the first such pair in list order)."""
    if not rows:
        return ()
    out = []
    for k, (top, at) in enumerate(kernel.impl.largest(diffs)):
        limit = rule.limits[k]
        out.append(
            tr.Largest(ATTRIBUTES[k], round6(top), limit if limit < _INF else None, rule.limit_lines[k], (ids_a[rows[at]], ids_b[cols[at]]))
        )
    return tuple(out)


def _compatible_pairs(rule: MatchRule, a: Side, b: Side, inside_a: list[int], inside_b: list[int], rows_out: list[int]) -> Pairs:
    """Every (row of a, row of b) pair with an end inside that satisfies the rule, with its differences.

    Two blocks: inside-A x kept-B, and kept-A outside the ROI x inside-B.
    Candidates come from a window query on the x-sorted index (a partner lies
    within the position limit in x); a block with at least
    :data:`VECTORISE_PAIRS` candidates is one numpy broadcast over the block,
    a smaller one a loop over its candidates. Both give the same pairs with
    the same differences.
    """
    window = rule.limits[1] + THRESHOLD_TOLERANCE
    boxes = iou_applies(rule, a.objects, b.objects)  # the image-plane test is the loop's
    found = kernel_pairs(rule, a, b, inside_a, inside_b, rows_out)
    if found is not None:
        return found
    import numpy as np

    vectorise = VECTORISE_PAIRS if not boxes else math.inf
    found = []
    if inside_a:
        candidates = candidates_of(rule, a.objects, b.kept, inside_a, window)
        if sum(map(len, candidates)) >= vectorise:
            found.append(_block(rule, a.objects, b.objects, inside_a, b.kept.index))
        else:
            found.append(loop_pairs(rule, a, b, inside_a, candidates))
    if rows_out and inside_b:
        candidates = near_x_among(a.objects.rows, rows_out, b.objects.rows, inside_b, window)
        if sum(map(len, candidates)) >= vectorise:
            found.append(_block(rule, a.objects, b.objects, rows_out, inside_b))
        else:
            found.append(loop_pairs(rule, a, b, rows_out, candidates))
    total = sum(len(rows) for rows, _, _ in found)
    if found and total >= ARRAY_PAIRS:
        arrays = [tuple(np.asarray(part) for part in block) for block in found]
        rows, cols, diffs = (np.concatenate(parts) for parts in zip(*arrays, strict=True))
        return Pairs(rows, cols, diffs.reshape(-1, 4), vectorised=True)
    rows, cols, diffs = [], [], []
    for block_rows, block_cols, block_diffs in found:
        is_array = isinstance(block_rows, np.ndarray)
        rows += block_rows.tolist() if is_array else block_rows
        cols += block_cols.tolist() if is_array else block_cols
        diffs += block_diffs.tolist() if is_array else block_diffs
    return Pairs(rows, cols, diffs)


def kernel_pairs(rule: MatchRule, a: Side, b: Side, inside_a: list[int], inside_b: list[int], rows_out: list[int]) -> Pairs | None:
    """Both blocks by the kernel's pair loop (rvmon.kernel): every candidate of a block tested, no
    window query. None where it does not apply: an image-plane IoU bound (the loop below), or blocks
    too large for it (the numpy path's case)."""
    if iou_applies(rule, a.objects, b.objects):
        return None
    kept_b = b.kept.index
    if len(inside_a) * len(kept_b) + len(rows_out) * len(inside_b) > KERNEL_CANDIDATES:
        return None
    blocks = ((inside_a, kept_b), (rows_out, inside_b)) if rows_out and inside_b else ((inside_a, kept_b),)
    same_class = rule.class_equal_line is not None
    own, other = a.objects, b.objects
    found = kernel.impl.pairs(own.rows, own.codes, other.rows, other.codes, blocks, rule.tolerant_limits, same_class)
    return _pairs_of(*found)


def candidates_of(rule: MatchRule, own: ObjectList, kept: Kept, mine: list[int], reach: float) -> list[list[int]]:
    """For each of ``mine``, the kept objects of the other list within ``reach`` in x (and of its class, when the rule says so)."""
    rows = own.rows
    if rule.class_equal_line is not None:  # only objects of the same class can be partners
        codes = own.codes
        return [kept.near_x_of_class(rows[i][X], reach, codes[i]) for i in mine]
    return [kept.near_x(rows[i][X], reach) for i in mine]


def near_x_among(rows_own: list, mine: list[int], rows_other: list, theirs: list[int], reach: float) -> list[list[int]]:
    """For each of ``mine``, the objects of ``theirs`` whose x lies within ``reach`` of its x (a window query)."""
    ordered = sorted([(rows_other[j][X], j) for j in theirs])
    xs, index = [x for x, _ in ordered], [j for _, j in ordered]
    return [index[bisect_left(xs, rows_own[i][X] - reach) : bisect_right(xs, rows_own[i][X] + reach)] for i in mine]


def loop_pairs(rule: MatchRule, own: Side, other: Side, mine: list[int], candidates: list[list[int]]) -> tuple[list, list, list]:
    """Compatible pairs of ``mine`` (objects of ``own``, side a) with their ``candidates`` in ``other`` (side b): the
    kernel's pair test (rvmon.kernel.reference.block) on each one's candidates, then the image-plane IoU bound."""
    rows_own, rows_other = own.objects.rows, other.objects.rows
    codes_own, codes_other = own.objects.codes, other.objects.codes
    same_class, limits = rule.class_equal_line is not None, rule.tolerant_limits
    found = []
    for i, near in zip(mine, candidates, strict=True):
        found += kernel.reference.block(rows_own, codes_own, rows_other, codes_other, (i,), near, limits, same_class)
    if iou_applies(rule, own.objects, other.objects):
        boxes_own, boxes_other, iou_floor = own.objects.boxes, other.objects.boxes, rule.iou_floor
        found = [(i, j, d) for i, j, d in found if iou(boxes_own[i].box, boxes_other[j].box) >= iou_floor]
    return [i for i, _, _ in found], [j for _, j, _ in found], [d for _, _, d in found]


def block_limits(rule: MatchRule) -> np.ndarray:
    """The limits of a block's (distance, position, |dy|, width, height) planes, tolerance included; |dy| is unbounded."""
    return _block_limits(rule.limits)


@functools.lru_cache(maxsize=64)
def _block_limits(limits: tuple[float, ...]) -> np.ndarray:
    """:func:`block_limits` for these limits, read-only (shared by every rule with the same limits)."""
    import numpy as np

    tol = THRESHOLD_TOLERANCE
    array = np.array([limits[0] + tol, limits[1] + tol, _INF, limits[2] + tol, limits[3] + tol]).reshape(5, 1, 1)
    array.setflags(write=False)
    return array


def _block(rule: MatchRule, a: ObjectList, b: ObjectList, rows: list[int], cols: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compatible pairs of rows x cols: their indices and (k, 4) differences, in row-major order.

    One (5, rows, cols) difference matrix over the columns (distance, x, y,
    width, height); the x plane becomes the position difference in place.
    """
    import numpy as np

    ca, cb = a.columns, b.columns
    rows_all, cols_all = len(rows) == len(a), len(cols) == len(b)
    row_index, col_index = np.asarray(rows, np.intp), np.asarray(cols, np.intp)
    pa = ca if rows_all else ca[:, row_index]
    pb = cb if cols_all else cb[:, col_index]
    d = pa[:, :, None] - pb[:, None, :]
    np.abs(d, out=d)
    dx, dy = d[1], d[2]
    np.multiply(dx, dx, out=dx)
    dx += dy * dy
    np.sqrt(dx, out=dx)
    ok = (d <= block_limits(rule)).all(axis=0)
    if rule.class_equal_line is not None:
        codes_a = a.code_array if rows_all else a.code_array[row_index]
        codes_b = b.code_array if cols_all else b.code_array[col_index]
        ok &= codes_a[:, None] == codes_b[None, :]
    ii, jj = np.nonzero(ok)
    diffs = d[:, ii, jj][(0, 1, 3, 4), :].T
    return row_index[ii], col_index[jj], diffs


def _matched(rule: MatchRule, pairs: Pairs, inside_a: list[int], inside_b: list[int]) -> tuple[list[int], list[int], list]:
    """The pairs of a best matching, in increasing row order: (rows, cols, differences)."""
    if not len(pairs):
        return [], [], []
    if pairs.vectorised:
        import numpy as np

        rows, cols, diffs = pairs.rows, pairs.cols, pairs.diffs
        chosen = _best_positions_arrays(rule, pairs, inside_a, inside_b)
        if chosen is not None:
            rows, cols, diffs = rows[chosen], cols[chosen], diffs[chosen]
        order = np.argsort(rows, kind="stable")
        return rows[order].tolist(), cols[order].tolist(), diffs[order].tolist()
    if pairs.ordered_disjoint:
        return pairs.rows, pairs.cols, pairs.diffs
    rows, cols, diffs = pairs.rows, pairs.cols, pairs.diffs
    picked = pairs.matched
    if picked is None:
        picked = sorted(_best_positions_lists(rule, pairs, inside_a, inside_b), key=rows.__getitem__)  # a matching: each row once
    if len(picked) < 2:  # itemgetter gives a tuple from two positions on
        return [rows[k] for k in picked], [cols[k] for k in picked], [diffs[k] for k in picked]
    pick = itemgetter(*picked)
    return list(pick(rows)), list(pick(cols)), list(pick(diffs))


def _scale(rule: MatchRule) -> tuple[float, ...]:
    """Per attribute, 1 / limit: the closeness tie-break weighs each difference against its limit."""
    return rule.scale


def _best_positions_lists(rule: MatchRule, pairs: Pairs, inside_a: list[int], inside_b: list[int]) -> list[int]:
    """Positions of the chosen pairs: the isolated ones (forced), and an exact assignment of the rest (the kernel's)."""
    forced, n_rows, n_cols, scores, cells = kernel.impl.conflicts(
        pairs.rows, pairs.cols, pairs.diffs, inside_a, inside_b, rule.scale, _SCORE
    )
    if not n_rows:
        return forced
    position = memoryview(cells).cast("q")  # the pair at each cell, row-major
    return forced + [position[cell] for cell in kernel.impl.assignment(scores, n_rows, n_cols)]


def _best_positions_arrays(rule: MatchRule, pairs: Pairs, inside_a: list[int], inside_b: list[int]) -> np.ndarray | None:
    """:func:`_best_positions_lists` on pair arrays (None: every pair is chosen); the same arithmetic, elementwise."""
    import numpy as np

    rows, cols, diffs = pairs.rows, pairs.cols, pairs.diffs
    degree_r = np.bincount(rows)[rows]
    degree_c = np.bincount(cols)[cols]
    isolated = (degree_r == 1) & (degree_c == 1)
    if isolated.all():
        return None
    rest = np.flatnonzero(~isolated)
    rows_rest, cols_rest = rows[rest], cols[rest]
    n_rows, n_cols = int(rows.max()) + 1, int(cols.max()) + 1
    unique_rows, r_index = _compact(rows_rest, n_rows)
    unique_cols, c_index = _compact(cols_rest, n_cols)
    covered = _mask(inside_a, n_rows)[rows_rest].astype(np.float64) + _mask(inside_b, n_cols)[cols_rest]
    scale, d = _scale(rule), diffs[rest]
    closeness = ((d[:, 0] * scale[0] + d[:, 1] * scale[1]) + d[:, 2] * scale[2]) + d[:, 3] * scale[3]
    score = np.zeros((len(unique_rows), len(unique_cols)))
    score[r_index, c_index] = covered * _SCORE - closeness
    position = np.full(score.shape, -1, dtype=np.intp)
    position[r_index, c_index] = rest
    return np.concatenate([np.flatnonzero(isolated), position[_assign(score)]])


def _compact(values: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct values (sorted) and each value's position among them: ``np.unique`` for small integers."""
    import numpy as np

    present = np.zeros(size, dtype=bool)
    present[values] = True
    return np.flatnonzero(present), (np.cumsum(present) - 1)[values]


def _mask(indices: list[int], size: int) -> np.ndarray:
    """A boolean array of ``size`` that is true at ``indices`` (those below ``size``)."""
    import numpy as np

    mask = np.zeros(size, dtype=bool)
    mask[[k for k in indices if k < size]] = True
    return mask


def _assign(score: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows and columns of a maximum-score assignment's cells that are real pairs (score > 0): the kernel's."""
    import numpy as np

    if not score.size:
        return np.empty(0, dtype=np.intp), np.empty(0, dtype=np.intp)
    n_rows, n_cols = score.shape
    cells = np.asarray(kernel.impl.assignment(np.ascontiguousarray(score, dtype=np.float64).tobytes(), n_rows, n_cols), dtype=np.intp)
    return cells // n_cols, cells % n_cols


def _nearest(row: tuple, other: Side) -> int:
    """The kept object of ``other`` nearest to ``row`` by position (the lowest index among equals)."""
    index = other.kept.index
    if len(index) < VECTORISE_FROM:
        rows = other.objects.rows
        return min(index, key=lambda j: (position_difference(row[X] - rows[j][X], row[Y] - rows[j][Y]), j))
    import numpy as np

    attributes = other.objects.attributes[index]
    dx, dy = row[X] - attributes[:, X], row[Y] - attributes[:, Y]
    return index[int(np.argmin(np.sqrt(dx * dx + dy * dy)))]  # argmin: the first, i.e. lowest, index among equals


def _differences(diff) -> tr.Differences:
    """Differences for a trace, to the micrometre (round6: the one rounding rule of every trace number)."""
    return tr.Differences(round6(diff[0]), round6(diff[1]), round6(diff[2]), round6(diff[3]))


def _unmatched(
    rule: MatchRule, own: Side, other: Side, k: int, compatible: dict[int, tuple], partner_of_other: dict[int, int]
) -> tr.Unmatched:
    """Why object k of ``own`` has no partner: its nearest candidate and what it violates."""
    obj = own.objects
    row = obj.rows[k]
    other_list = other.objects

    def record(nearest: tr.Nearest | None, reason: str) -> tr.Unmatched:
        zone = _ZONE_LABELS[own.zones[k]]
        unmatched = tr.Unmatched(obj.source, obj.ids[k], obj.class_of(k), round6(row[X]), round6(row[Y]), zone, nearest, reason)
        if obj.boxes is None:
            return unmatched
        detection = obj.boxes[k]
        if detection.box is None:
            return msgspec.structs.replace(unmatched, depth=round6(detection.depth))
        box = (round6(detection.box.left), round6(detection.box.top), round6(detection.box.width), round6(detection.box.height))
        return msgspec.structs.replace(unmatched, box=box, depth=round6(detection.depth))

    if compatible:
        # Every candidate that satisfies the thresholds is the partner of another object.
        m = min(compatible, key=lambda j: (compatible[j][1], j))
        taken_by = partner_of_other.get(m)
        nearest = tr.Nearest(other_list.ids[m], _differences(compatible[m]), ())
        reason = "every compatible candidate is matched to another object"
        return record(nearest, reason + (f" (the nearest to {obj.ids[taken_by]})" if taken_by is not None else ""))
    if not other.kept.index:
        return record(None, f"the {other_list.source} list has no object to match")
    m = _nearest(row, other)
    diff = difference(row, other_list.rows[m])
    violations = []
    if rule.class_equal_line is not None and obj.codes[k] != other_list.codes[m]:
        values = FrozenDict({obj.source: obj.class_of(k), other_list.source: other_list.class_of(m)})
        violations.append(tr.Violation("class", rule.class_equal_line, values=values))
    for attribute, value, limit, line in zip(ATTRIBUTES, diff, rule.limits, rule.limit_lines, strict=True):
        if value > limit + THRESHOLD_TOLERANCE:
            shown, bound = round6(value), round6(limit)  # excess: of the numbers shown, so that they add up
            violations.append(tr.Violation(attribute, line, shown, bound, round6(shown - bound)))
    if iou_applies(rule, obj, other_list):
        overlap = iou(obj.boxes[k].box, other_list.boxes[m].box)
        if overlap < rule.iou_floor:
            floor = rule.iou_floor
            shown = round6(overlap)
            violations.append(tr.Violation("iou", rule.iou_floor_line, limit=floor, excess=round6(floor - shown), value=shown))
    nearest = tr.Nearest(other_list.ids[m], _differences(diff), tuple(violations))
    return record(nearest, f"no object of the {other_list.source} list satisfies every threshold")
