"""Vectorised offline evaluation of a formula over a whole trace (point-based semantics).

Each operator becomes a few numpy passes over the trace: windows of past
instants are index ranges found by binary search on the (sorted) timestamps,
and "p held somewhere in the window" is a difference of prefix counts. The
result is the same as stepping the online automata instant by instant.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from rvmon.temporal import ast
from rvmon.temporal.automata import SignalError

_COMPARE = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal, "==": np.equal, "!=": np.not_equal}


def evaluate(formula: ast.Node, t: np.ndarray, signals: Mapping[str, np.ndarray]) -> np.ndarray:
    """Truth of ``formula`` at every instant of ``t`` (int64 nanoseconds, non-decreasing)."""
    n = len(t)
    index = np.arange(n)

    def window(interval: ast.Interval | None) -> tuple[np.ndarray, np.ndarray]:
        """For each instant i, the index range [lo, hi] of past instants j <= i in the window."""
        interval = interval or ast.Interval(0, None)
        high, low = interval.closed_high, interval.closed_low
        lo = np.zeros(n, dtype=np.int64) if high is None else np.searchsorted(t, t - high, side="left")
        # With a zero lower bound the window ends at i itself (j <= i); else at the last j with t_j <= t_i - low.
        hi = index if low == 0 else np.minimum(np.searchsorted(t, t - low, side="right") - 1, index)
        return lo, hi

    def any_in(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        # prefix counts are non-decreasing, so an empty window (hi < lo) counts <= 0 by itself
        counts = np.concatenate([[0], np.cumsum(values, dtype=np.int64)])
        return counts[hi + 1] - counts[lo] > 0

    def visit(node: ast.Node) -> np.ndarray:
        match node:
            case ast.Const(value=v):
                return np.full(n, v)
            case ast.Atom(name=name):
                return boolean_signal(signals, name, n)
            case ast.Compare(signal=name, op=op, value=value):
                return compared_signal(signals, name, op, value, n)
            case ast.Not(operand=o):
                return ~visit(o)
            case ast.And(left=a, right=b):
                return visit(a) & visit(b)
            case ast.Or(left=a, right=b):
                return visit(a) | visit(b)
            case ast.Implies(left=a, right=b):
                return ~visit(a) | visit(b)
            case ast.Prev(operand=o):
                values = visit(o)
                return np.concatenate([[False], values[:-1]]) if n else values
            case ast.Once(interval=i, operand=o):
                return any_in(visit(o), *window(i))
            case ast.Historically(interval=i, operand=o):
                return ~any_in(~visit(o), *window(i))
            case ast.Count(interval=i, operand=o, op=op, value=value):
                values = visit(o)
                lo, hi = window(i)
                counts = np.concatenate([[0], np.cumsum(values, dtype=np.int64)])
                inside = np.maximum(counts[hi + 1] - counts[lo], 0)
                return _COMPARE[op](inside, value)
            case ast.Since(interval=i, left=a, right=b):
                left, right = visit(a), visit(b)
                lo, hi = window(i)
                # j must not precede the last instant at which the left side failed
                last_failure = np.maximum.accumulate(np.where(~left, index, -1)) if n else index
                return any_in(right, np.maximum(lo, last_failure), hi)
        raise TypeError(node)

    return visit(formula).astype(bool)


def boolean_signal(signals: Mapping[str, np.ndarray], name: str, n: int) -> np.ndarray:
    """A boolean signal of the trace, checked (shared by both offline evaluators)."""
    values = _signal(signals, name, n)
    if values.dtype != np.bool_:
        raise SignalError(f"signal '{name}' must be boolean, got {values.dtype}")
    return values


def compared_signal(signals: Mapping[str, np.ndarray], name: str, op: str, value: float, n: int) -> np.ndarray:
    """A numeric signal of the trace compared with a constant, checked (no booleans, no NaN)."""
    values = _signal(signals, name, n)
    if values.dtype == np.bool_ or not np.issubdtype(values.dtype, np.number):
        raise SignalError(f"signal '{name}' must be numeric, got {values.dtype}")
    if np.isnan(values.astype(np.float64)).any():
        raise SignalError(f"signal '{name}' has NaN values")
    return _COMPARE[op](values, value)


def _signal(signals: Mapping[str, np.ndarray], name: str, n: int) -> np.ndarray:
    if name not in signals:
        raise SignalError(f"the trace has no signal '{name}'")
    values = np.asarray(signals[name])
    if values.shape != (n,):
        raise SignalError(f"signal '{name}' has shape {values.shape}, the trace has {n} instants")
    return values
