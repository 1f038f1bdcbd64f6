"""The AI Perception Validator's core: one-to-one matching of two object lists.

Every object inside the ROI, in either list, must be matched to a distinct
object of the other list that satisfies every threshold of the rule; the
partner itself may lie outside the ROI. Whether such a matching exists is a
maximum-weight bipartite matching where each pair scores the number of its
ends that lie inside the ROI: a matching covering every inside object exists
exactly when the best score equals the number of inside objects (a
consequence of the Mendelsohn-Dulmage theorem). Ties are broken towards the
closest pairs, which also makes the trace deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from rvmon.ir import ATTRIBUTES
from rvmon.object_list import ObjectList
from rvmon.safe_zone import ZONE_NAMES

#: Absolute slack (metres) in threshold comparisons, so "at most 0.15 m" admits 1.35 - 1.20.
THRESHOLD_TOLERANCE = 1e-9
_SCORE = 1e6  # one more inside object covered outweighs any closeness tie-break


@dataclass(frozen=True, slots=True)
class MatchRule:
    """The thresholds a pair must satisfy, with the spec lines that set them."""

    class_equal_line: int | None
    limits: np.ndarray  # per ATTRIBUTES; inf where the spec sets no threshold
    limit_lines: tuple[int | None, ...]
    confidence_floor: float | None
    confidence_floor_line: int | None


def _r(value: float) -> float:
    return round(float(value), 6)


@dataclass(frozen=True, slots=True)
class Side:
    """The objects of one list that take part: kept indices and their zones."""

    objects: ObjectList
    index: np.ndarray
    zones: np.ndarray

    @property
    def inside(self) -> np.ndarray:
        return self.zones > 0


def differences(a: Side, b: Side) -> np.ndarray:
    """Attribute differences of every pair, shape (4, len(a), len(b)) in ATTRIBUTES order."""
    oa, ob, ia, ib = a.objects, b.objects, a.index, b.index
    ax, ay, bx, by = oa.x[ia], oa.y[ia], ob.x[ib], ob.y[ib]
    return np.stack(
        [
            np.abs(oa.distance[ia][:, None] - ob.distance[ib][None, :]),
            np.hypot(ax[:, None] - bx[None, :], ay[:, None] - by[None, :]),
            np.abs(oa.width[ia][:, None] - ob.width[ib][None, :]),
            np.abs(oa.height[ia][:, None] - ob.height[ib][None, :]),
        ]
    )


def compare(rule: MatchRule, a: Side, b: Side) -> tuple[bool, dict]:
    """Check two sides against each other; return (consistent, trace of the comparison)."""
    in_a, in_b = a.inside, b.inside
    names = (a.objects.source, b.objects.source)
    trace: dict = {"sources": list(names), "inside": {names[0]: int(in_a.sum()), names[1]: int(in_b.sum())}, "matched": [], "unmatched": []}
    if not in_a.any() and not in_b.any():
        return True, trace

    diff = differences(a, b)
    ok = np.all(diff <= rule.limits[:, None, None] + THRESHOLD_TOLERANCE, axis=0)
    same_class = a.objects.class_codes[a.index][:, None] == b.objects.class_codes[b.index][None, :]
    if rule.class_equal_line is not None:
        ok &= same_class
    weight = (in_a[:, None].astype(np.int64) + in_b[None, :]) * ok

    match_of_a = np.full(len(a.index), -1)
    match_of_b = np.full(len(b.index), -1)
    rows = np.flatnonzero(weight.any(axis=1))
    cols = np.flatnonzero(weight.any(axis=0))
    if len(rows):
        sub = weight[np.ix_(rows, cols)]
        finite = np.isfinite(rule.limits) & (rule.limits > 0)
        closeness = (diff[finite][:, rows][:, :, cols] / rule.limits[finite][:, None, None]).sum(axis=0) if finite.any() else 0.0
        score = np.where(sub > 0, sub * _SCORE - closeness, 0.0)
        r, c = linear_sum_assignment(score, maximize=True)
        keep = sub[r, c] > 0
        match_of_a[rows[r[keep]]] = cols[c[keep]]
        match_of_b[cols[c[keep]]] = rows[r[keep]]

    for i in np.flatnonzero(match_of_a >= 0):
        j = match_of_a[i]
        trace["matched"].append(_pair(names, a, b, i, j, diff[:, i, j]))
    consistent = True
    for i in np.flatnonzero(in_a & (match_of_a < 0)):
        consistent = False
        trace["unmatched"].append(_unmatched(rule, a, b, i, diff[:, i, :], ok[i, :], same_class[i, :], match_of_b))
    for j in np.flatnonzero(in_b & (match_of_b < 0)):
        consistent = False
        trace["unmatched"].append(_unmatched(rule, b, a, j, diff[:, :, j], ok[:, j], same_class[:, j], match_of_a))
    return consistent, trace


def _zone(side: Side, k: int) -> str:
    return ZONE_NAMES.get(int(side.zones[k]), "outside")


def _pair(names, a: Side, b: Side, i: int, j: int, diff: np.ndarray) -> dict:
    return {
        names[0]: a.objects.ids[a.index[i]],
        names[1]: b.objects.ids[b.index[j]],
        "zones": {names[0]: _zone(a, i), names[1]: _zone(b, j)},
        "difference": {attr: _r(d) for attr, d in zip(ATTRIBUTES, diff, strict=True)},
    }


def _unmatched(
    rule: MatchRule, own: Side, other: Side, k: int, diff: np.ndarray, ok: np.ndarray, same_class: np.ndarray, partner_of_other: np.ndarray
) -> dict:
    """Why object k of ``own`` has no partner: its nearest candidate and what it violates."""
    obj = own.objects
    n = own.index[k]
    entry: dict = {
        "source": obj.source,
        "id": obj.ids[n],
        "class": obj.classes[n],
        "x": _r(obj.x[n]),
        "y": _r(obj.y[n]),
        "zone": _zone(own, k),
    }
    if diff.shape[1] == 0:
        entry["nearest"] = None
        entry["reason"] = f"the {other.objects.source} list has no object to match"
        return entry
    compatible = np.flatnonzero(ok)
    if len(compatible):
        # Every candidate that satisfies the thresholds is the partner of another object.
        m = compatible[np.argmin(diff[1, compatible])]
        taken_by = partner_of_other[m]
        entry["nearest"] = {
            "id": other.objects.ids[other.index[m]],
            "difference": {a: _r(d) for a, d in zip(ATTRIBUTES, diff[:, m], strict=True)},
            "violations": [],
        }
        entry["reason"] = "every compatible candidate is matched to another object" + (
            f" (nearest to {obj.ids[own.index[taken_by]]})" if taken_by >= 0 else ""
        )
        return entry
    m = int(np.argmin(diff[1]))
    violations = []
    if rule.class_equal_line is not None and not same_class[m]:
        violations.append(
            {
                "attribute": "class",
                "values": {obj.source: obj.classes[n], other.objects.source: other.objects.classes[other.index[m]]},
                "spec_line": rule.class_equal_line,
            }
        )
    for a_idx, attr in enumerate(ATTRIBUTES):
        limit = rule.limits[a_idx]
        value = diff[a_idx, m]
        if value > limit + THRESHOLD_TOLERANCE:
            violations.append(
                {
                    "attribute": attr,
                    "difference": _r(value),
                    "limit": _r(limit),
                    "excess": _r(value - limit),
                    "spec_line": rule.limit_lines[a_idx],
                }
            )
    entry["nearest"] = {
        "id": other.objects.ids[other.index[m]],
        "difference": {a: _r(d) for a, d in zip(ATTRIBUTES, diff[:, m], strict=True)},
        "violations": violations,
    }
    entry["reason"] = "no object of the " + other.objects.source + " list satisfies every threshold"
    return entry
