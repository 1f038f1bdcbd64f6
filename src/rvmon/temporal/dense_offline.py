"""Vectorised offline evaluation in the piecewise (dense-time) semantics.

A boolean signal over the trace [t_0, t_end] (1 ns grid) is a run-length
encoding: ``starts`` (sorted int64) and the value of each run, run k covering
[starts[k], starts[k+1] - 1]. Every operator maps run encodings to run
encodings with a few numpy passes; the result is read at the sample instants.
The online network (``dense.py``) defines the same function, and the tests
hold both to the dense definitions.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from rvmon.temporal import ast
from rvmon.temporal.automata import SignalError
from rvmon.temporal.offline import boolean_signal, compared_signal


class Runs:
    """A boolean signal on [t0, end] as runs of constant value."""

    __slots__ = ("end", "starts", "values")

    def __init__(self, starts: np.ndarray, values: np.ndarray, end: int):
        self.starts, self.values, self.end = starts, values, end

    def at(self, times: np.ndarray) -> np.ndarray:
        return self.values[np.searchsorted(self.starts, times, side="right") - 1]

    def intervals(self) -> tuple[np.ndarray, np.ndarray]:
        """[lo, hi] of the true runs."""
        ends = np.append(self.starts[1:] - 1, self.end)
        return self.starts[self.values], ends[self.values]

    @classmethod
    def from_intervals(cls, lo: np.ndarray, hi: np.ndarray, t0: int, end: int) -> Runs:
        """True exactly on the union of [lo, hi] (sorted by lo), clipped to [t0, end]."""
        keep = (hi >= t0) & (lo <= end)
        lo, hi = np.maximum(lo[keep], t0), np.minimum(hi[keep], end)
        if len(lo) == 0:
            return cls(np.array([t0], dtype=np.int64), np.array([False]), end)
        order = np.argsort(lo, kind="stable")
        lo, hi = lo[order], hi[order]
        reach = np.maximum.accumulate(hi)
        new = np.ones(len(lo), dtype=bool)
        new[1:] = lo[1:] > reach[:-1] + 1  # a gap: a new merged interval starts
        group = np.cumsum(new) - 1
        merged_lo = lo[new]
        merged_hi = np.maximum.reduceat(hi, np.flatnonzero(new))
        del group
        starts = np.empty(2 * len(merged_lo) + 1, dtype=np.int64)
        values = np.empty(2 * len(merged_lo) + 1, dtype=bool)
        starts[0], values[0] = t0, False
        starts[1::2], values[1::2] = merged_lo, True
        starts[2::2], values[2::2] = merged_hi + 1, False
        return cls(*_normalise(starts, values, t0, end), end)


def _normalise(starts: np.ndarray, values: np.ndarray, t0: int, end: int) -> tuple[np.ndarray, np.ndarray]:
    """Sorted, within [t0, end], no empty runs, no two equal neighbours."""
    keep = starts <= end
    starts, values = starts[keep], values[keep]
    # later entries win at equal starts (empty runs vanish)
    last = np.append(starts[1:] != starts[:-1], True)
    starts, values = starts[last], values[last]
    change = np.append(True, values[1:] != values[:-1])
    starts, values = starts[change], values[change]
    starts[0] = t0
    return starts, values


def _combine(a: Runs, b: Runs, op) -> Runs:
    starts = np.union1d(a.starts, b.starts)
    values = op(a.at(starts), b.at(starts))
    return Runs(*_normalise(starts, values, starts[0], a.end), a.end)


def evaluate(formula: ast.Node, t: np.ndarray, signals: Mapping[str, np.ndarray]) -> np.ndarray:
    """Truth of ``formula`` at every sample instant (int64 ns), piecewise semantics."""
    n = len(t)
    if n == 0:
        return np.zeros(0, dtype=bool)
    t0, end = int(t[0]), int(t[-1])
    # A signal holds each sample's value from its instant on; the last sample of an instant wins.
    last_of_instant = np.append(t[1:] != t[:-1], True)
    sample_starts = t[last_of_instant]

    def sampled(values: np.ndarray) -> Runs:
        return Runs(*_normalise(sample_starts.copy(), values[last_of_instant], t0, end), end)

    def visit(node: ast.Node) -> Runs:
        match node:
            case ast.Const(value=v):
                return Runs(np.array([t0], dtype=np.int64), np.array([v]), end)
            case ast.Atom(name=name):
                return sampled(boolean_signal(signals, name, n))
            case ast.Compare(signal=name, op=op, value=value):
                return sampled(compared_signal(signals, name, op, value, n))
            case ast.Not(operand=o):
                r = visit(o)
                return Runs(r.starts, ~r.values, end)
            case ast.And(left=a, right=b):
                return _combine(visit(a), visit(b), np.logical_and)
            case ast.Or(left=a, right=b):
                return _combine(visit(a), visit(b), np.logical_or)
            case ast.Implies(left=a, right=b):
                return _combine(visit(a), visit(b), lambda x, y: ~x | y)
            case ast.Prev(operand=o):  # the value just before: a shift by one grid step
                r = visit(o)
                starts = np.concatenate([[t0], r.starts + 1])
                values = np.concatenate([[False], r.values])
                return Runs(*_normalise(starts, values, t0, end), end)
            case ast.Once(interval=i, operand=o):
                return _once(visit(o), i, t0, end)
            case ast.Historically(interval=i, operand=o):
                r = visit(o)
                failed = _once(Runs(r.starts, ~r.values, end), i, t0, end)
                return Runs(failed.starts, ~failed.values, end)
            case ast.Since(interval=i, left=a, right=b):
                return _since(visit(a), visit(b), i, t0, end)
            case ast.Count():
                raise SignalError("count is not defined in the piecewise semantics (it counts instants)")
        raise TypeError(node)

    return visit(formula).at(t).astype(bool)


def _bounds(interval: ast.Interval | None, end: int, t0: int) -> tuple[int, int]:
    interval = interval or ast.Interval(0, None)
    high = interval.closed_high
    return interval.closed_low, (end - t0 + 1) if high is None else high


def _once(r: Runs, interval, t0: int, end: int) -> Runs:
    low, high = _bounds(interval, end, t0)
    lo, hi = r.intervals()
    return Runs.from_intervals(lo + low, hi + high, t0, end)


def _since(p: Runs, q: Runs, interval, t0: int, end: int) -> Runs:
    """p since[a, b] q: a q-instant sigma with tau - sigma in [a, b] and p on (sigma, tau]."""
    low, high = _bounds(interval, end, t0)
    p_lo, p_hi = p.intervals()
    q_lo, q_hi = q.intervals()
    # sigma may sit one step before a p-run and tau must stay inside it: intersect q with
    # the extended p-runs [p_lo - 1, p_hi] (disjoint), remembering each piece's run.
    ext_lo = p_lo - 1
    pieces_lo, pieces_hi, run_hi = [], [], []
    if len(ext_lo) and len(q_lo):
        first = np.searchsorted(p_hi, q_lo, side="left")  # first extended run that may overlap
        last = np.searchsorted(ext_lo, q_hi, side="right") - 1
        counts = np.maximum(last - first + 1, 0)
        if counts.sum():
            q_index = np.repeat(np.arange(len(q_lo)), counts)
            offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
            run = np.repeat(first, counts) + offsets
            lo = np.maximum(q_lo[q_index], ext_lo[run])
            hi = np.minimum(q_hi[q_index], p_hi[run])
            ok = lo <= hi
            pieces_lo, pieces_hi, run_hi = lo[ok], hi[ok], p_hi[run][ok]
    out_lo = [np.asarray(pieces_lo, dtype=np.int64) + low]
    out_hi = [np.minimum(np.asarray(pieces_hi, dtype=np.int64) + high, np.asarray(run_hi, dtype=np.int64))]
    if low == 0:  # sigma = tau: q now suffices, whatever p does
        out_lo.append(q_lo)
        out_hi.append(q_hi)
    lo, hi = np.concatenate(out_lo), np.concatenate(out_hi)
    ok = lo <= hi
    return Runs.from_intervals(lo[ok], hi[ok], t0, end)
