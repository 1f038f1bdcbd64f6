"""One gated run over a drive: the attribute differences of associated objects, and each evaluation's
compatible graph, from which the verdict at any tighter limits follows exactly.

The drive runs through the spec's own monitor (staleness, ROI, time alignment,
cameras, the class rule and confidence floor unchanged) with every distance
limit widened by the gate factor. Each comparison's optimal matching under the
gate gives the samples: per matched pair with an end inside the ROI, its four
differences, the class, the zone, the ego speed and the range. Each
evaluation also keeps its compatible graph under the gate. At limits ``L``
within the gate a comparison is consistent exactly when a matching of the
pairs within ``L`` covers every inside object (docs/semantics.md); where the
graph is a set of disjoint pairs (each object one candidate, the usual case)
that is ``max over the pairs of each difference <= L``, kept as one vector per
evaluation, and the other graphs are kept whole and decided by an assignment.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from rvmon.dsl import ir
from rvmon.monitor.matching import Side, compatible_graph
from rvmon.monitor.objects import DISTANCE

ATTRIBUTES = ir.ATTRIBUTES
INF = math.inf


def gated_spec(spec: ir.Spec, gate: float) -> ir.Spec:
    """The spec with every threshold's limit multiplied by ``gate`` (unbounded attributes stay unbounded)."""
    hazards = tuple(ir.replace(h, thresholds=tuple(ir.replace(t, limit=t.limit * gate) for t in h.thresholds)) for h in spec.hazards)
    return ir.replace(spec, hazards=hazards)


@dataclass
class Graph:
    """An evaluation's compatible graph that is not a set of disjoint pairs: decided exactly at each limit."""

    inside_a: list[int]
    inside_b: list[int]
    rows: list[int]
    cols: list[int]
    diffs: np.ndarray  # (pairs, 4)
    decided: dict[bytes, bool] = field(default_factory=dict, repr=False, compare=False)  # covered(), by the pairs within


@dataclass
class DriveData:
    """Everything calibration needs from one drive, independent of the limits being tried."""

    drive: str
    hours: float
    km: float | None
    requirements: list[str] = field(default_factory=list)
    # one entry per consistency verdict, in time order
    t_ns: list[int] = field(default_factory=list)
    requirement: list[int] = field(default_factory=list)
    evaluable: list[bool] = field(default_factory=list)  # False: no_data whatever the limits
    need: list[tuple] = field(default_factory=list)  # per evaluation: the 4-vector a disjoint-pair graph needs (inf: red always)
    graphs: dict[int, list[Graph]] = field(default_factory=dict)  # evaluation index -> its other graphs
    # samples: one row per matched pair with an end inside the ROI
    # (distance, position, width, height, class, zone, speed, range, drive, draw): draw = (source, stamp, id) of side a
    samples: list[tuple] = field(default_factory=list)
    lonely: int = 0  # inside objects left unmatched even under the gate
    inside: list[frozenset] | None = None  # per verdict, the (source, id) inside the ROI (kept when asked)

    @functools.cached_property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(need, evaluable, requirement) as arrays, for the rates at many limits (once the run is complete)."""
        need = np.asarray(self.need, dtype=np.float64).reshape(-1, 4)
        return need, np.asarray(self.evaluable, dtype=bool), np.asarray(self.requirement, dtype=np.int64)


_ZONE = {1: "clear", 2: "focus"}


class _Seen(NamedTuple):
    """What the observer saw of one evaluation, until its verdict arrives."""

    need: tuple
    graphs: list[Graph]
    inside: frozenset


class Collector:
    """The monitor's observer during a gated run (rvmon.monitor.engine.Monitor.observer)."""

    def __init__(self, data: DriveData, requirements: list[str]):
        self.data = data
        self._index = {r: k for k, r in enumerate(requirements)}
        self._pending: _Seen | None = None

    def __call__(self, requirement, t_ns, ego, roi, rule, pairs_of_lists, results) -> None:
        need = [0.0, 0.0, 0.0, 0.0]
        graphs: list[Graph] = []
        seen: set = set()
        for (a, b), (_, comparison) in zip(pairs_of_lists, results, strict=True):
            side_a = Side(a, a.kept(rule.confidence_floor), a.zones(roi))
            side_b = Side(b, b.kept(rule.confidence_floor), b.zones(roi))
            inside_a, inside_b, pairs = compatible_graph(rule, side_a, side_b)
            if self.data.inside is not None:
                seen.update((a.source, a.ids[i]) for i in inside_a)
                seen.update((b.source, b.ids[j]) for j in inside_b)
            rows = list(pairs.rows.tolist() if pairs.vectorised else pairs.rows)
            cols = list(pairs.cols.tolist() if pairs.vectorised else pairs.cols)
            diffs = np.asarray(pairs.diffs, dtype=np.float64).reshape(-1, 4)
            if _disjoint(rows, cols):
                covered = set(rows) >= set(inside_a) and set(cols) >= set(inside_b)
                if not covered:
                    need = [INF] * 4
                elif len(rows):
                    need = np.maximum(need, diffs.max(axis=0)).tolist()
            else:
                graphs.append(Graph(inside_a, inside_b, rows, cols, diffs))
            self._samples(a, b, side_a, side_b, comparison, ego.speed)
            self.data.lonely += len(comparison.unmatched)
        self._pending = _Seen(tuple(need), graphs, frozenset(seen))

    def _samples(self, a, b, side_a, side_b, comparison, speed: float) -> None:
        index_a = {name: k for k, name in enumerate(a.ids)}
        index_b = {name: k for k, name in enumerate(b.ids)}
        classes = a.classes
        for pair in comparison.pairs:
            if pair.difference is None:
                continue
            i, j = index_a[pair.ids[0]], index_b[pair.ids[1]]
            zone = _ZONE.get(side_a.zones[i]) or _ZONE.get(side_b.zones[j]) or "outside"
            d = pair.difference
            drive = self.data.drive
            draw = (drive, a.source, a.t_ns, pair.ids[0])  # one measurement of the first source, however often it is compared
            self.data.samples.append((d.distance, d.position, d.width, d.height, classes[i], zone, speed, a.rows[i][DISTANCE], drive, draw))

    def verdict(self, verdict) -> None:
        """After each consistency verdict: record its evaluation (the observer saw it, unless it is no_data)."""
        data = self.data
        pending, self._pending = self._pending, None
        data.t_ns.append(verdict.t_ns)
        data.requirement.append(self._index[verdict.requirement])
        if data.inside is not None:
            data.inside.append(pending.inside if pending is not None else frozenset())
        if pending is None or verdict.verdict.value == "no_data":
            data.evaluable.append(False)
            data.need.append((INF,) * 4)
            return
        data.evaluable.append(True)
        data.need.append(pending.need)
        if pending.graphs:
            data.graphs[len(data.t_ns) - 1] = pending.graphs


def _disjoint(rows: list[int], cols: list[int]) -> bool:
    return len(set(rows)) == len(rows) and len(set(cols)) == len(cols)


def collect(spec: ir.Spec, drive_id: str, events, gate: float, km: float | None = None, track_inside: bool = False) -> DriveData:
    """Run one drive (located input items) through the gated spec's monitor and keep what calibration needs."""
    from rvmon.io.replay import Summary, replay
    from rvmon.monitor.engine import compile_spec
    from rvmon.monitor.records import Verdict

    monitor = compile_spec(gated_spec(spec, gate), "full")
    requirements = [r.id for r in monitor.requirements]
    data = DriveData(drive_id, 0.0, km, requirements, inside=[] if track_inside else None)
    collector = Collector(data, requirements)
    monitor.observer = collector
    consistency = set(requirements)
    for record in replay(monitor, events, Summary()):
        if isinstance(record, Verdict) and record.requirement in consistency:
            collector.verdict(record)
    first, last = monitor._first_t_ns, monitor._last_t_ns
    data.hours = (last - first) / 3.6e12 if first is not None and last is not None else 0.0
    return data
