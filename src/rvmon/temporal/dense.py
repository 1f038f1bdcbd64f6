"""Piecewise-constant (dense-time) semantics, online.

Signals hold their last sampled value until the next sample, and temporal
operators look at every moment in between, as Reelay's dense-time monitors and
RTAMT's dense-time mode do. Time is a 1 ns grid (the resolution of rvmon's
clock): at each update every operator receives its inputs over the elapsed
segment (t_prev, t] as runs of constant value, and emits its own runs. State
is bounded exactly as in the point-based automata: ``once`` and ``since`` keep
merged windows of the times at which they hold, ``prev`` the last value.

A second sample at the same timestamp replaces the first at that instant: the
network state from before the instant is kept for that purpose.
"""

from __future__ import annotations

from collections.abc import Mapping

from rvmon.temporal import ast
from rvmon.temporal.automata import _COMPARE, SignalError

Run = tuple[int, int, bool]  # [lo, hi] (integer ns, inclusive) and the value there


def _merge(runs: list[Run]) -> list[Run]:
    out: list[Run] = []
    for lo, hi, v in runs:
        if out and out[-1][2] == v and out[-1][1] + 1 >= lo:
            out[-1] = (out[-1][0], hi, v)
        else:
            out.append((lo, hi, v))
    return out


def _combine(a: list[Run], b: list[Run], op) -> list[Run]:
    """Pointwise op of two run lists covering the same segment."""
    out, i, j = [], 0, 0
    while i < len(a) and j < len(b):
        lo = max(a[i][0], b[j][0])
        hi = min(a[i][1], b[j][1])
        out.append((lo, hi, op(a[i][2], b[j][2])))
        if a[i][1] == hi:
            i += 1
        if b[j][1] == hi:
            j += 1
    return _merge(out)


class _Windows:
    """Disjoint sorted integer intervals [lo, hi] at which a once/since result holds, each with
    the span [first, last] of the instants sigma that produced it (for witnesses)."""

    def __init__(self):
        self.items: list[list] = []

    def add(self, lo: int, hi: int | None, first: int, last: int) -> None:
        if self.items and (self.items[-1][1] is None or lo <= self.items[-1][1] + 1):
            window = self.items[-1]
            if window[1] is not None:
                window[1] = None if hi is None else max(window[1], hi)
            window[3] = last
            return
        self.items.append([lo, hi, first, last])

    def witness(self, t: int, low: int, high: int | None) -> list[int] | None:
        """Some sigma in [first, last] with t - sigma in [low, high], as a range [from, to]."""
        for lo, hi, first, last in self.items:
            if lo <= t and (hi is None or t <= hi):
                return [first if high is None else max(first, t - high), min(last, t - low)]
        return None

    def runs(self, lo: int, hi: int) -> list[Run]:
        """The result over [lo, hi], dropping windows that ended before lo."""
        self.items = [w for w in self.items if w[1] is None or w[1] >= lo]
        out, t = [], lo
        for wlo, whi, _, _ in self.items:
            if wlo > hi:
                break
            start, end = max(wlo, t), hi if whi is None else min(whi, hi)
            if start > t:
                out.append((t, start - 1, False))
            if end >= start:
                out.append((start, end, True))
                t = end + 1
        if t <= hi:
            out.append((t, hi, False))
        return _merge(out)


class _Node:
    def __init__(self, node: ast.Node, children: list[_Node]):
        self.node, self.children = node, children
        self.windows = _Windows()
        self.last: bool | None = None  # prev: the input's value at the end of the last segment
        self.value = False  # at the latest instant, for explain()

    def step(self, lo: int, hi: int, start: bool, values, previous) -> list[Run]:
        """Runs over [lo, hi]; ``start``: lo is the first instant of the trace."""
        runs = self._step(lo, hi, start, values, previous)
        self.value = runs[-1][2]
        return runs

    def _step(self, lo: int, hi: int, start: bool, values, previous) -> list[Run]:
        node = self.node
        match node:
            case ast.Const(value=v):
                return [(lo, hi, v)]
            case ast.Atom() | ast.Compare():
                return self._sampled(lo, hi, values, previous)
            case ast.Not():
                return [(a, b, not v) for a, b, v in self.children[0].step(lo, hi, start, values, previous)]
            case ast.And() | ast.Or() | ast.Implies():
                left = self.children[0].step(lo, hi, start, values, previous)
                right = self.children[1].step(lo, hi, start, values, previous)
                op = {ast.And: lambda x, y: x and y, ast.Or: lambda x, y: x or y, ast.Implies: lambda x, y: (not x) or y}[type(node)]
                return _combine(left, right, op)
            case ast.Prev():
                runs = self.children[0].step(lo, hi, start, values, previous)
                first = False if start or self.last is None else self.last
                shifted = [(lo, lo, first)] + [(a + 1, b + 1, v) for a, b, v in runs]
                self.last = runs[-1][2]
                return _merge([(a, min(b, hi), v) for a, b, v in shifted if a <= hi])
            case ast.Once(interval=i):
                return self._once(i, self.children[0].step(lo, hi, start, values, previous), lo, hi)
            case ast.Historically(interval=i):
                negated = [(a, b, not v) for a, b, v in self.children[0].step(lo, hi, start, values, previous)]
                return [(a, b, not v) for a, b, v in self._once(i, negated, lo, hi)]
            case ast.Since(interval=i):
                left = self.children[0].step(lo, hi, start, values, previous)
                right = self.children[1].step(lo, hi, start, values, previous)
                return self._since(i, left, right, lo, hi)
            case ast.Count():
                raise SignalError("count is not defined in the piecewise semantics (it counts instants)")
        raise TypeError(node)

    def _sampled(self, lo, hi, values, previous) -> list[Run]:
        """An input holds the previous sample's value until the new sample at hi.

        The valuation was checked by the caller (FormulaMonitor.update) before any step.
        """
        node = self.node
        if isinstance(node, ast.Atom):
            new, old = values[node.name], previous[node.name] if previous is not None else None
        else:
            compare = _COMPARE[node.op]
            new = compare(values[node.signal], node.value)
            old = compare(previous[node.signal], node.value) if previous is not None else None
        if previous is None or lo == hi:
            return [(lo, hi, new)]
        return [(lo, hi, new)] if old == new else [(lo, hi - 1, old), (hi, hi, new)]

    def _once(self, interval, runs, lo, hi) -> list[Run]:
        interval = interval or ast.Interval(0, None)
        low, high = interval.closed_low, interval.closed_high
        for a, b, v in runs:
            if v:
                self.windows.add(a + low, None if high is None else b + high, a, b)
        return self.windows.runs(lo, hi)

    def _since(self, interval, left, right, lo, hi) -> list[Run]:
        interval = interval or ast.Interval(0, None)
        low, high = interval.closed_low, interval.closed_high
        out: list[Run] = []
        for a, b, (p, q) in _combine(left, right, lambda x, y: (x, y)):
            if not p:
                # p fails everywhere here: only sigma = tau (a zero window) can witness
                out.append((a, b, q and low == 0))
                self.windows.items.clear()
                if q:
                    self.windows.add(b + low, None if high is None else b + high, b, b)
                continue
            if q:
                self.windows.add(a + low, None if high is None else b + high, a, b)
            out.extend(self.windows.runs(a, b))
        return _merge(out)


def _build(node: ast.Node) -> _Node:
    return _Node(node, [_build(c) for c in ast.children(node)])


class DenseNetwork:
    """The online dense-time evaluator behind ``compile_formula(..., semantics="piecewise")``."""

    def __init__(self, formula: ast.Node):
        self.formula = formula
        self.reset()

    def reset(self) -> None:
        self.root = _build(self.formula)
        # only these carry state between segments (windows, or the last value for prev)
        self._stateful = [n for n in _nodes(self.root) if isinstance(n.node, ast.Once | ast.Historically | ast.Since | ast.Prev)]
        self._t: int | None = None
        self._values: Mapping | None = None
        self._before: tuple | None = None  # (root, t, values) just before the last instant

    def update(self, ns: int, values: Mapping) -> bool:
        """Advance to ``ns``; the caller has checked the valuation (a bad one changes nothing)."""
        if self._t is not None and ns == self._t:
            # A second sample at the same instant replaces the first one there.
            _restore(self._stateful, self._before[0])
            self._t, self._values = self._before[1], self._before[2]
        self._before = (_snapshot(self._stateful), self._t, self._values)
        start = self._t is None
        lo = ns if start else self._t + 1
        runs = self.root.step(lo, ns, start, values, None if start else self._values)
        self._t, self._values = ns, dict(values)  # a copy: callers may reuse their mapping
        return runs[-1][2]

    def explain(self) -> dict:
        """Every sub-formula's value at the latest instant, with the instants that witness it."""

        def visit(n: _Node) -> dict:
            entry = {"formula": ast.render(n.node), "value": n.value}
            witness = self._witness(n)
            if witness is not None:
                entry["witness"] = witness
            if n.children:
                entry["children"] = [visit(c) for c in n.children]
            return entry

        return visit(self.root)

    def _witness(self, n: _Node) -> dict | None:
        node, t = n.node, self._t
        if not isinstance(node, ast.Once | ast.Historically | ast.Since) or t is None:
            return None
        interval = node.interval or ast.Interval(0, None)
        span = n.windows.witness(t, interval.closed_low, interval.closed_high)
        if span is None:
            return None
        seconds = [x / 1e9 for x in span]
        if isinstance(node, ast.Historically):  # its windows hold the failures of the operand
            return None if n.value else {"failed": {"between": seconds}}
        return {"between": seconds} if n.value else None

    def memory(self) -> int:
        def size(n: _Node) -> int:
            return len(n.windows.items) + (n.last is not None) + sum(size(c) for c in n.children)

        return size(self.root)


def _nodes(root: _Node) -> list[_Node]:
    out, stack = [], [root]
    while stack:
        node = stack.pop()
        out.append(node)
        stack.extend(node.children)
    return out


def _snapshot(nodes: list[_Node]) -> list:
    return [([list(w) for w in n.windows.items], n.last) for n in nodes]


def _restore(nodes: list[_Node], state: list) -> None:
    for node, (windows, last) in zip(nodes, state, strict=True):
        node.windows.items = [list(w) for w in windows]
        node.last = last
