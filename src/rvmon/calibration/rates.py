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
    """Whether a maximum-weight assignment over the pairs within (each scoring the number of its ends inside)
    covers every inside object: the kernel's assignment (rvmon.kernel), as the monitor's matching uses it."""
    from rvmon import kernel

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
    cells = kernel.impl.assignment(weight.tobytes(), len(rows), len(cols))  # the cells of positive weight: an inside end each
    matched = [(rows[cell // len(cols)], cols[cell % len(cols)]) for cell in cells]
    return {r for r, _ in matched} >= inside_a and {c for _, c in matched} >= inside_b


class _Stacked:
    """Every pair of a drive's other graphs in one array, so that which pairs lie within some limits is one
    comparison for the whole drive, and each graph's set of pairs within them one integer (its key)."""

    def __init__(self, data: DriveData):
        graphs = [(k, g) for k, gs in data.graphs.items() for g in gs]
        self.graphs = graphs
        sizes = np.asarray([len(g.rows) for _, g in graphs], dtype=np.int64)
        self.diffs = np.concatenate([g.diffs for _, g in graphs]) if graphs else np.zeros((0, 4))
        self.verdict = np.repeat(np.asarray([k for k, _ in graphs], dtype=np.int64), sizes)
        self.starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if graphs else np.zeros(0, dtype=np.int64)
        position = np.arange(len(self.diffs)) - np.repeat(self.starts, sizes)
        self.small = bool(np.all((sizes <= 62) & (sizes > 0))) if graphs else True  # every key fits in 63 bits (reduceat: no empty graph)
        self.weight = (np.int64(1) << np.minimum(position, 62)).astype(np.int64) if len(self.diffs) else np.zeros(0, dtype=np.int64)
        self.sizes = sizes


def _stacked(data: DriveData) -> _Stacked:
    stacked = data.__dict__.get("_stacked")
    if stacked is None:
        stacked = data.__dict__["_stacked"] = _Stacked(data)
    return stacked


def red_mask(data: DriveData, limits) -> np.ndarray:
    """Which of the drive's verdicts are red at ``limits``: one (distance, position, width, height) vector in m
    for every requirement, or a (requirements, 4) array, one row per requirement."""
    need, evaluable, requirement = data.arrays
    limits = np.asarray(limits, dtype=np.float64)
    per_verdict = limits[requirement] if limits.ndim == 2 else limits
    red = evaluable & np.any(need > per_verdict + THRESHOLD_TOLERANCE, axis=1) if len(need) else np.zeros(0, dtype=bool)
    if not data.graphs:
        return red
    stacked = _stacked(data)
    if not stacked.small:  # a graph of more than 62 pairs: each decided on its own
        for k, graphs in data.graphs.items():
            row = per_verdict[k] if limits.ndim == 2 else limits
            if not red[k] and any(not covered(g, row) for g in graphs):
                red[k] = True
        return red
    bounds = per_verdict[stacked.verdict] if limits.ndim == 2 else limits
    within = np.all(stacked.diffs <= bounds + THRESHOLD_TOLERANCE, axis=1)
    keys = np.add.reduceat(np.where(within, stacked.weight, 0), stacked.starts) if len(stacked.diffs) else np.zeros(0, dtype=np.int64)
    for (k, graph), key, start, size in zip(stacked.graphs, keys.tolist(), stacked.starts.tolist(), stacked.sizes.tolist(), strict=True):
        if red[k]:
            continue
        known = graph.decided.get(key)
        if known is None:
            known = graph.decided[key] = _covered(graph, within[start : start + size])
        if not known:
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
