"""The Python definitions of what the runtime computes, with exactly the binding's signatures (``_kernel.pyi``).

``rvmon.kernel.impl`` is the compiled binding where it is built and this module otherwise (or with
``RVMON_NATIVE=0``); the monitor calls ``kernel.impl.f(...)`` and never asks which it got. Each function
here is the definition: the binding's twin restates its arithmetic in C99 (``runtime/rvmon_rt.c``) in
the same order, and tests/test_native.py holds every pair to each other on random inputs, as
tests/test_back_to_back.py does for whole drives.

Where the compiled function may hand a case back ("None: the caller's definition decides", a zone
of -1), this module either decides it (rows of any numbers) or hands it back the same way (a class
name not seen yet, every point inside the reach circle: ``zone_of`` decides); ``plain_structure``
never claims a line is plain, so the JSON structure's definition reads every line.

Rows are ``(distance, x, y, width, height, confidence)``; limits and differences are (distance,
position, width, height); stamps are integer nanoseconds. The temporal automata's reference is
``rvmon.temporal.stepping`` (the closures, held to the operators of ``rvmon.temporal.automata``):
``temporal_kernel`` has no twin here.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence
from typing import Any

Row = tuple[float, float, float, float, float, float]

# ---- objects ----------------------------------------------------------------------------------------


def rows_of(objects: list[Any], detected_object: type, /) -> list[Row]:
    """The rows of a list's objects; a distance not given is the range from the rear-axle centre,
    ``sqrt(x*x + y*y)`` (docs/semantics.md). Any numbers: Python's arithmetic decides ints."""
    sqrt = math.sqrt
    return [
        (sqrt(o.x * o.x + o.y * o.y) if o.distance is None else o.distance, o.x, o.y, o.width, o.height, o.confidence)
        for o in objects
    ]


_STATIC = (None, None, False)


def motion_of(objects: list[Any], detected_object: type, /) -> list[tuple] | None:
    """Per object (vx, vy, whether it gives its distance); None when every object is static and its distance is its range."""
    motion = [(o.vx, o.vy, o.distance is not None) for o in objects]
    return None if motion.count(_STATIC) == len(motion) else motion


def codes_of(objects: list[Any], detected_object: type, seen: dict[str, tuple[str, int]], /) -> list[int] | None:
    """The class codes of objects whose names the class table has seen; None when one is new (the table interns it)."""
    try:
        return [seen[o.class_][1] for o in objects]
    except KeyError:
        return None


def kept_index(rows: list[Row], floor: float, /) -> list[int]:
    """The indices of the rows whose confidence is at or above ``floor``."""
    return [k for k, row in enumerate(rows) if row[5] >= floor]


def ids_of(objects: list[Any], /) -> list[str]:
    """The ids as traces show them: the given id as text, else ``#index`` (an empty id is no id)."""
    return [f"#{k}" if o.id is None or o.id == "" else str(o.id) for k, o in enumerate(objects)]


# ---- zones ------------------------------------------------------------------------------------------


def zones(rows: list[Row], roi: tuple[Any, ...], /) -> list[int]:
    """Outside (0) for a point beyond the ROI's reach circle, else -1: ``RegionOfInterest.zone_of``,
    the definition, places it. ``roi`` as ``RegionOfInterest._kernel_roi``: (x0, reach_squared, ...)."""
    x0, reach_squared = roi[0], roi[1]
    return [-1 if (d := r[1] - x0) * d + r[2] * r[2] <= reach_squared else 0 for r in rows]


# ---- compatible pairs and the matching ---------------------------------------------------------------


def block(rows_a: list, codes_a: list, rows_b: list, codes_b: list, mine, theirs, limits, same_class: bool) -> list[tuple]:
    """The compatible (i, j, differences) of one block, mine x theirs, in that order: position first (the one
    definition of the pair test; the matching's window-query loop calls it too)."""
    limit_distance, limit_position, limit_width, limit_height = limits
    sqrt = math.sqrt
    found = []
    for i in mine:
        p = rows_a[i]
        for j in theirs:
            if same_class and codes_a[i] != codes_b[j]:
                continue
            q = rows_b[j]
            dx, dy = p[1] - q[1], p[2] - q[2]
            position = sqrt(dx * dx + dy * dy)
            if not position <= limit_position:
                continue
            distance, width, height = abs(p[0] - q[0]), abs(p[3] - q[3]), abs(p[4] - q[4])
            if distance <= limit_distance and width <= limit_width and height <= limit_height:
                found.append((i, j, (distance, position, width, height)))
    return found


def _sorted(found: list[tuple]) -> tuple[list[int], list[int], list[tuple], bool]:
    """The pairs in increasing (row, col) order as lists, and whether no row and no column occurs twice."""
    found.sort(key=lambda pair: (pair[0], pair[1]))
    rows, cols, diffs = [p[0] for p in found], [p[1] for p in found], [p[2] for p in found]
    return rows, cols, diffs, len(set(rows)) == len(rows) == len(set(cols))


def pairs(
    rows_a: list[Row], codes_a: list[int], rows_b: list[Row], codes_b: list[int], blocks: Sequence, limits: tuple, same_class: bool, /
) -> tuple[list[int], list[int], list[tuple], bool]:
    """The compatible pairs of the blocks (mine, theirs) under the limits (tolerance included), sorted,
    with their (distance, position, width, height) differences, and whether they are disjoint."""
    found = []
    for mine, theirs in blocks:
        found += block(rows_a, codes_a, rows_b, codes_b, mine, theirs, limits, same_class)
    return _sorted(found)


def largest(diffs: Sequence[tuple], /) -> tuple[tuple[float, int], ...]:
    """Per attribute, the largest difference and the first pair having it."""
    if not diffs:
        raise ValueError("largest() needs a non-empty list of differences")
    return tuple((top := max(values), values.index(top)) for values in zip(*diffs, strict=True))


def pair_records(
    pair: type, rows: list[int], cols: list[int], ids_a: tuple, ids_b: tuple, zones_a: list[int], zones_b: list[int],
    labels: tuple, differences: type | None = None, diffs: list | None = None, /,
) -> tuple:
    """The trace records of matched pairs: ids and zone labels, and their differences to the micrometre when asked."""
    if differences is None:
        return tuple(pair((ids_a[i], ids_b[j]), (labels[zones_a[i]], labels[zones_b[j]])) for i, j in zip(rows, cols, strict=True))
    return tuple(
        pair((ids_a[i], ids_b[j]), (labels[zones_a[i]], labels[zones_b[j]]), differences(*(round(v, 6) for v in d)))
        for i, j, d in zip(rows, cols, diffs, strict=True)
    )


def conflicts(
    rows: list[int], cols: list[int], diffs: list, inside_a: Sequence[int], inside_b: Sequence[int], scale: tuple, score: float, /
) -> tuple[list[int], int, int, bytes, bytes]:
    """The exact matching's input: the positions of the pairs isolated at both ends (forced, in pair
    order), and over the other pairs' distinct rows and columns (increasing) the score matrix,
    ``covered * score - closeness`` with ``closeness = ((d0*s0 + d1*s1) + d2*s2) + d3*s3`` and covered
    the number of the pair's ends inside, and the pair at each cell (-1: none), row-major, as bytes."""
    in_a, in_b = set(inside_a), set(inside_b)
    degree_r: dict[int, int] = {}
    degree_c: dict[int, int] = {}
    for i in rows:
        degree_r[i] = degree_r.get(i, 0) + 1
    for j in cols:
        degree_c[j] = degree_c.get(j, 0) + 1
    forced, rest = [], []
    for k, (i, j) in enumerate(zip(rows, cols, strict=True)):
        (forced if degree_r[i] == 1 and degree_c[j] == 1 else rest).append(k)
    row_at = {i: x for x, i in enumerate(sorted({rows[k] for k in rest}))}
    col_at = {j: y for y, j in enumerate(sorted({cols[k] for k in rest}))}
    n_rows, n_cols = len(row_at), len(col_at)
    scores, positions = array("d", [0.0]) * (n_rows * n_cols), array("q", [-1]) * (n_rows * n_cols)
    for k in rest:
        i, j, d = rows[k], cols[k], diffs[k]
        covered = (i in in_a) + (j in in_b)
        closeness = ((d[0] * scale[0] + d[1] * scale[1]) + d[2] * scale[2]) + d[3] * scale[3]
        cell = row_at[i] * n_cols + col_at[j]
        scores[cell] = covered * score - closeness
        positions[cell] = k
    return forced, n_rows, n_cols, scores.tobytes(), positions.tobytes()


def assignment(scores: bytes, n_rows: int, n_cols: int, /) -> list[int]:
    """The positive cells (row * n_cols + col), in row order, of a maximum-score assignment:
    ``scipy.optimize.linear_sum_assignment(score, maximize=True)``, whose choice among equally good
    ones is the definition."""
    if len(scores) != 8 * n_rows * n_cols or n_rows < 0 or n_cols < 0:
        raise ValueError("scores must hold n_rows x n_cols doubles")
    if not n_rows or not n_cols:
        return []
    import numpy as np
    from scipy.optimize import linear_sum_assignment  # imported on first use: 0.5-1 s that most commands never need

    score = np.frombuffer(scores, dtype=np.float64).reshape(n_rows, n_cols)
    if not np.isfinite(score).all():
        raise ValueError("the score matrix holds NaN or infinite entries, or has no finite assignment")
    r, c = linear_sum_assignment(score, maximize=True)
    return [int(i) * n_cols + int(j) for i, j in zip(r.tolist(), c.tolist(), strict=True) if score[i, j] > 0]


def _best(rows: list[int], cols: list[int], diffs: list, inside_a: list[int], inside_b: list[int], scale, score) -> list[int]:
    """The positions of a best matching's pairs, in row order: the forced ones and the exact assignment of the rest."""
    forced, n_rows, n_cols, scores, cells = conflicts(rows, cols, diffs, inside_a, inside_b, scale, score)
    position = memoryview(cells).cast("q")
    chosen = forced + [position[cell] for cell in assignment(scores, n_rows, n_cols)]
    return sorted(chosen, key=rows.__getitem__)  # a matching: each row once


def comparison(
    rows_a: list[Row], codes_a: list[int], zones_a: list[int], kept_a: list[int],
    rows_b: list[Row], codes_b: list[int], zones_b: list[int], kept_b: list[int],
    limits: tuple, same_class: bool, candidates: int, green: tuple | None, /,
) -> Any:
    """One comparison (matching.compare without an image-plane bound): the inside objects are the kept ones
    with a nonzero zone; the blocks inside-A x kept-B and, when B has inside objects, kept-A outside x
    inside-B. None beyond ``candidates`` candidate pairs; with ``green`` and every inside object of both
    lists matched (forced, else by a best matching), the consistent comparison's lean record; else
    (inside_a, inside_b, rows, cols, diffs, disjoint, matched) for ``decide``, matched the positions of
    the best matching in row order where it was computed here."""
    inside_a = [i for i in kept_a if zones_a[i]]
    inside_b = [j for j in kept_b if zones_b[j]]
    outside_a = [i for i in kept_a if not zones_a[i]] if inside_b else []
    if len(inside_a) * len(kept_b) + len(outside_a) * len(inside_b) > candidates:
        return None
    found = block(rows_a, codes_a, rows_b, codes_b, inside_a, kept_b, limits, same_class)
    found += block(rows_a, codes_a, rows_b, codes_b, outside_a, inside_b, limits, same_class)
    rows, cols, diffs, disjoint = _sorted(found)
    matched = None
    if green is not None:
        picked = range(len(rows)) if disjoint else (matched := _best(rows, cols, diffs, inside_a, inside_b, green[10], green[11]))
        covered_a = sum(1 for k in picked if zones_a[rows[k]])
        covered_b = sum(1 for k in picked if zones_b[cols[k]])
        if covered_a == len(inside_a) and covered_b == len(inside_b):
            return _green_record(green, [rows[k] for k in picked], [cols[k] for k in picked], [diffs[k] for k in picked],
                                 zones_a, zones_b, (len(inside_a), len(inside_b)))
    return inside_a, inside_b, rows, cols, diffs, disjoint, matched


def _green_record(green: tuple, rows: list[int], cols: list[int], diffs: list, zones_a: list[int], zones_b: list[int], inside: tuple):
    """Comparison(sources, inside, pairs as Pair(ids, zones), the largest difference per attribute, ())."""
    comparison_type, pair_type, largest_type, sources, ids_a, ids_b, labels, attributes, shown, lines, _, _ = green
    records = pair_records(pair_type, rows, cols, ids_a, ids_b, zones_a, zones_b, labels)
    tops = ()
    if rows:
        tops = tuple(
            largest_type(attributes[m], round(top, 6), shown[m], lines[m], (ids_a[rows[at]], ids_b[cols[at]]))
            for m, (top, at) in enumerate(largest(diffs))
        )
    return comparison_type(sources, inside, records, tops, ())


# ---- time alignment and 2.5D placement ---------------------------------------------------------------


def shift(states: list[tuple[int, float, float]], t0_ns: int, t1_ns: int, straight_turn: float, /) -> tuple[float, float, float]:
    """The vehicle's motion (dx, dy, dyaw) from t0_ns to t1_ns over its ego states (t_ns, speed, yaw
    rate) in time order (at least one, t0_ns < t1_ns): each state holds until the next, before the
    first the first; an arc of constant speed and yaw rate per stretch, a straight line where the
    turn is below ``straight_turn``."""
    if not states or t1_ns <= t0_ns:
        raise ValueError("the motion over a gap needs an ego state and t0_ns < t1_ns")
    x = y = yaw = 0.0
    last = len(states) - 1
    k = last  # the state in force at t0 (else the first one known): searched from the newest, as gaps are short
    while k > 0 and states[k][0] > t0_ns:
        k -= 1
    t = t0_ns
    sin, cos = math.sin, math.cos
    while t < t1_ns:
        while k < last and states[k + 1][0] <= t:
            k += 1
        end = min(states[k + 1][0], t1_ns) if k < last else t1_ns
        _, v, w = states[k]
        dt = (end - t) / 1e9
        turn = w * dt
        if abs(turn) < straight_turn:
            sx, sy = v * dt, 0.0
        else:
            sx, sy = v / w * sin(turn), v / w * (1.0 - cos(turn))
        c, s = cos(yaw), sin(yaw)
        x += c * sx - s * sy
        y += s * sx + c * sy
        yaw += turn
        t = end
    return x, y, yaw


def move(
    row: tuple, vx: float | None, vy: float | None, given_distance: bool, gap: float, dx: float, dy: float, c: float, s: float
) -> tuple:
    """A row at the evaluation time: predicted over ``gap`` seconds when it has a velocity, then seen
    from the vehicle moved by (dx, dy) and turned by the angle of cosine ``c`` and sine ``s``."""
    x0, y0 = row[1], row[2]
    ux = x0 + vx * gap - dx if vx is not None else x0 - dx
    uy = y0 + vy * gap - dy if vy is not None else y0 - dy
    x, y = c * ux + s * uy, c * uy - s * ux
    new_range = math.sqrt(x * x + y * y)
    distance = row[0] + (new_range - math.sqrt(x0 * x0 + y0 * y0)) if given_distance else new_range
    return (distance, x, y, row[3], row[4], row[5])


def align(
    states: list[tuple[int, float, float]], t0_ns: int, t1_ns: int, straight_turn: float, rows: list[Row], motion: list | None, /,
) -> tuple[float, float, float, list[tuple]]:
    """The shift over a gap and the rows moved by it (``motion`` per row (vx, vy, given_distance), or None: all static)."""
    dx, dy, dyaw = shift(states, t0_ns, t1_ns, straight_turn)
    gap, c, s = (t1_ns - t0_ns) / 1e9, math.cos(dyaw), math.sin(dyaw)
    if motion is None:
        return dx, dy, dyaw, [move(row, None, None, False, gap, dx, dy, c, s) for row in rows]
    return dx, dy, dyaw, [move(row, vx, vy, given, gap, dx, dy, c, s) for row, (vx, vy, given) in zip(rows, motion, strict=True)]


def place_boxes(detections: list[Any], camera: tuple[float, ...], /) -> tuple[list[tuple], int | None]:
    """Image detections placed in the vehicle frame as rows ``(range, x, y, width, height, confidence)``;
    ``([], k)`` for the first box k that leaves the image. ``camera``: (right, bottom, tolerance, fx,
    fy, cx, cy, x, y, r00, r01, r02, r10, r11, r12), the ray ``(1, -a, -b) * depth`` rotated."""
    right, bottom, tol, fx, fy, cx, cy, x0, y0, r00, r01, r02, r10, r11, r12 = camera
    sqrt = math.sqrt
    out = []
    for k, detection in enumerate(detections):
        box, d = detection.box, detection.depth
        left, top, width, height = box.left, box.top, box.width, box.height
        if left < -tol or top < -tol or left + width > right or top + height > bottom:
            return [], k
        a = (left + width / 2 - cx) / fx
        b = (top + height / 2 - cy) / fy
        x = x0 + d * (r00 - r01 * a - r02 * b)
        y = y0 + d * (r10 - r11 * a - r12 * b)
        out.append((sqrt(x * x + y * y), x, y, width * d / fx, height * d / fy, detection.confidence))
    return out, None


# ---- numbers and lines --------------------------------------------------------------------------------


def round6(value: float, /) -> float:
    """``round(value, 6)``: the one rounding rule of every trace number (docs/formats.md)."""
    return round(value, 6)


def plain_structure(text: bytes | str, /) -> bool:
    """Never claims a line is plain: the JSON structure's definition (monitor.json_structure) reads every line."""
    return False
