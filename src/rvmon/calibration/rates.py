"""The red verdicts and episodes of collected drives at any limits within the gate, without re-running.

An evaluation is red at limits ``L`` when its disjoint-pair part needs more
than ``L`` in some attribute, or one of its other graphs has no matching
within ``L`` that covers every inside object (rvmon.calibration.collect). An
episode is a maximal run of red verdicts of one requirement, as in the fleet
tables (rvmon.fleet.results).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rvmon.calibration.collect import DriveData, Graph
from rvmon.monitor.plan import THRESHOLD_TOLERANCE


@dataclass(frozen=True)
class Rates:
    red_verdicts: int
    red_episodes: int
    hours: float
    km: float | None

    @property
    def per_hour(self) -> float | None:
        return self.red_episodes / self.hours if self.hours > 0 else None

    @property
    def per_km(self) -> float | None:
        return self.red_episodes / self.km if self.km else None

    def to_dict(self) -> dict:
        return {
            "red_verdicts": self.red_verdicts,
            "red_episodes": self.red_episodes,
            "hours": round(self.hours, 6),
            "km": self.km,
            "red_episodes_per_hour": None if self.per_hour is None else round(self.per_hour, 6),
            "red_episodes_per_km": None if self.per_km is None else round(self.per_km, 6),
        }


def covered(graph: Graph, limits: np.ndarray) -> bool:
    """Whether the pairs within ``limits`` have a matching that covers every inside object. The answer
    depends on the limits only through which pairs are within them: it is decided once per such set (a
    sensitivity sweep tries many limits that keep the same pairs)."""
    within = np.all(graph.diffs <= limits + THRESHOLD_TOLERANCE, axis=1) if len(graph.rows) else np.zeros(0, dtype=bool)
    key = np.packbits(within).tobytes()
    if (known := graph.decided.get(key)) is None:
        known = graph.decided[key] = _covered(graph, within)
    return known


def _covered(graph: Graph, within: np.ndarray) -> bool:
    from scipy.optimize import linear_sum_assignment

    rows = sorted(set(graph.rows) | set(graph.inside_a))
    cols = sorted(set(graph.cols) | set(graph.inside_b))
    if not rows or not cols:
        return not graph.inside_a and not graph.inside_b
    r_at, c_at = {r: k for k, r in enumerate(rows)}, {c: k for k, c in enumerate(cols)}
    weight = np.full((len(rows), len(cols)), -1e9)
    inside_a, inside_b = set(graph.inside_a), set(graph.inside_b)
    for r, c, ok in zip(graph.rows, graph.cols, within.tolist(), strict=True):
        if ok:
            weight[r_at[r], c_at[c]] = (r in inside_a) + (c in inside_b)
    picked_r, picked_c = linear_sum_assignment(weight, maximize=True)
    matched = [(rows[i], cols[j]) for i, j in zip(picked_r, picked_c, strict=True) if weight[i, j] > -1]
    return {r for r, _ in matched} >= inside_a and {c for _, c in matched} >= inside_b


def red_mask(data: DriveData, limits) -> np.ndarray:
    """Which of the drive's verdicts are red at ``limits``: one (distance, position, width, height) vector in m
    for every requirement, or a (requirements, 4) array, one row per requirement."""
    need, evaluable, requirement = data.arrays
    limits = np.asarray(limits, dtype=np.float64)
    per_verdict = limits[requirement] if limits.ndim == 2 else limits
    red = evaluable & np.any(need > per_verdict + THRESHOLD_TOLERANCE, axis=1) if len(need) else np.zeros(0, dtype=bool)
    for k, graphs in data.graphs.items():
        row = per_verdict[k] if limits.ndim == 2 else limits
        if not red[k] and any(not covered(g, row) for g in graphs):
            red[k] = True
    return red


def episodes(data: DriveData, red: np.ndarray) -> int:
    """Maximal runs of red verdicts per requirement (a non-red verdict of that requirement ends a run)."""
    _, _, requirement = data.arrays
    count = 0
    for r in range(len(data.requirements)):
        mine = red[requirement == r]
        if len(mine):
            count += int(mine[0]) + int(np.count_nonzero(mine[1:] & ~mine[:-1]))
    return count


def rates(drives: list[DriveData], limits) -> Rates:
    red_verdicts = red_episodes = 0
    for data in drives:
        red = red_mask(data, limits)
        red_verdicts += int(red.sum())
        red_episodes += episodes(data, red)
    kms = [d.km for d in drives]
    km = sum(kms) if kms and all(k is not None for k in kms) else None
    return Rates(red_verdicts, red_episodes, sum(d.hours for d in drives), km)
