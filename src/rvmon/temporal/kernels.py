"""Specialised step functions for the point-based automata (no tree walk per instant).

``compile_kernel(network)`` turns the operator network into one nest of
closures, built once per formula: each closure has its operator's constants
(bounds, comparison, child functions) bound as cell variables and its state in
the operator object, so one update is a handful of direct calls. No code is
generated from text: a spec stays data.
"""

from __future__ import annotations

from collections.abc import Callable

from rvmon.temporal import ast
from rvmon.temporal.automata import (
    _COMPARE,
    AndOp,
    AtomOp,
    CompareOp,
    ConstOp,
    CountOp,
    HistoricallyOp,
    ImpliesOp,
    NotOp,
    OnceOp,
    Operator,
    OrOp,
    PrevOp,
    SinceOp,
)

Kernel = Callable[[int, object], bool]


def compile_kernel(network: list[Operator]) -> Kernel:
    """The root's step function; every operator still records its value for explain()."""
    built: list[Kernel] = []
    for op in network:
        built.append(_kernel(op, [built[i] for i in op.inputs]))
    return built[-1]


def _kernel(op: Operator, kids: list[Kernel]) -> Kernel:
    node = op.node
    if isinstance(op, AtomOp):
        name = node.name

        def atom(t, v):
            op.value = result = v[name]
            return result

        return atom
    if isinstance(op, CompareOp):
        name, compare, constant = node.signal, _COMPARE[node.op], node.value

        def comparison(t, v):
            op.value = result = compare(v[name], constant)
            return result

        return comparison
    if isinstance(op, ConstOp):
        value = node.value

        def const(t, v):
            op.value = value
            return value

        return const
    if isinstance(op, NotOp):
        (a,) = kids

        def not_(t, v):
            op.value = result = not a(t, v)
            return result

        return not_
    if isinstance(op, (AndOp, OrOp, ImpliesOp)):
        a, b = kids
        if isinstance(op, AndOp):

            def and_(t, v):
                x = a(t, v)
                y = b(t, v)  # both sides step: their automata must see every instant
                op.value = result = x and y
                return result

            return and_
        if isinstance(op, OrOp):

            def or_(t, v):
                x = a(t, v)
                y = b(t, v)
                op.value = result = x or y
                return result

            return or_

        def implies(t, v):
            x = a(t, v)
            y = b(t, v)
            op.value = result = (not x) or y
            return result

        return implies
    if isinstance(op, PrevOp):
        (a,) = kids

        def prev(t, v):
            current = a(t, v)
            op.value = result = op.seen and op.previous
            op.seen, op.previous = True, current
            return result

        return prev
    if isinstance(op, OnceOp):
        return _once_kernel(op, kids[0], node.interval)
    if isinstance(op, HistoricallyOp):
        return _historically_kernel(op, kids[0], node.interval)
    if isinstance(op, SinceOp):
        a, b = kids
        interval = node.interval or ast.Interval(0, None)
        low, high = interval.closed_low, interval.closed_high
        windows = op.windows
        items = windows.items
        add, holds = windows.add, windows.holds

        def since(t, v):
            left = a(t, v)
            right = b(t, v)
            if not left:
                items.clear()
            if right:
                add(t + low, None if high is None else t + high, t)
            op.value = result = holds(t) is not None
            return result

        return since
    if isinstance(op, CountOp):
        (a,) = kids

        def count(t, v):
            op.value = result = op.step(t, [a(t, v)])
            return result

        return count
    raise TypeError(op)


def _once_kernel(op: OnceOp, child: Kernel, interval: ast.Interval | None) -> Kernel:
    if interval is None or not interval.bounded:
        low = 0 if interval is None else interval.closed_low
        if low == 0:

            def once_ever(t, v):
                if child(t, v):
                    op.last = t
                op.value = result = op.last is not None
                return result

            return once_ever

        def once_since(t, v):
            if child(t, v) and op.last is None:
                op.last = t
            op.value = result = op.last is not None and t - op.last >= low
            return result

        return once_since
    low, high = interval.closed_low, interval.closed_high
    windows = op.windows
    add, items, popleft = windows.add, windows.items, windows.items.popleft

    def once_window(t, v):
        if child(t, v):
            add(t + low, t + high, t)
        while items and items[0][1] < t:  # bounded windows always have an upper end
            popleft()
        op.value = result = bool(items) and items[0][0] <= t
        return result

    return once_window


def _historically_kernel(op: HistoricallyOp, child: Kernel, interval: ast.Interval | None) -> Kernel:
    """historically[a, b] p: once[a, b] over the failures of p, negated (one closure)."""
    inner = op.once
    if interval is None or not interval.bounded:
        low = 0 if interval is None else interval.closed_low

        def historically_ever(t, v):
            if not child(t, v) and (low == 0 or inner.last is None):
                inner.last = t
            inner.value = failed = inner.last is not None and t - inner.last >= low
            op.value = result = not failed
            return result

        return historically_ever
    low, high = interval.closed_low, interval.closed_high
    windows = inner.windows
    add, items, popleft = windows.add, windows.items, windows.items.popleft

    def historically_window(t, v):
        if not child(t, v):
            add(t + low, t + high, t)
        while items and items[0][1] < t:
            popleft()
        inner.value = failed = bool(items) and items[0][0] <= t
        op.value = result = not failed
        return result

    return historically_window
