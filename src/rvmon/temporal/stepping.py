"""Specialised step functions for the point-based automata (no tree walk per instant).

``step_functions(network)`` turns the operator network into one nest of
closures, built once per formula: each closure has its operator's constants
(bounds, comparison, child functions) bound as cell variables and its state in
the operator object, so one update is a handful of direct calls. No code is
generated from text: a spec stays data.
"""

from __future__ import annotations

from collections.abc import Callable

from rvmon import kernel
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

# The node kinds of the compiled automata (runtime/rvmon_rt.h's RVMON_T_* codes, in this order).
_T_ATOM, _T_COMPARE, _T_CONST, _T_NOT, _T_AND, _T_OR, _T_IMPLIES, _T_PREV = range(8)
_T_ONCE_EVER, _T_ONCE_SINCE, _T_ONCE_WINDOW, _T_HISTORICALLY_EVER, _T_HISTORICALLY_WINDOW, _T_SINCE = range(8, 14)
_COMPARISONS = {"<": 0, "<=": 1, "==": 2, "!=": 3, ">": 4, ">=": 5}  # Python's rich comparison codes


def step_functions(network: list[Operator]) -> Kernel:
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


def native_kernel(network: list[Operator]):
    """The network's automata stepped by the runtime (``runtime/rvmon_rt.c``, bound as ``TemporalKernel``), or None where the
    kernel is not built or a count operator is in the network (its instants stay in Python).

    The same transitions as the closures above, node by node; FormulaMonitor uses it for
    ``update_ns`` and copies its state back into the operators before anything reads them.
    """
    if kernel.compiled is None:
        return None
    program = []
    for op in network:
        node = op.node
        a, b = [*op.inputs, -1, -1][:2]
        signal, comparison, constant, low, high = "", 0, None, 0, None
        if isinstance(op, AtomOp):
            kind, signal = _T_ATOM, node.name
        elif isinstance(op, CompareOp):
            kind, signal, comparison, constant = _T_COMPARE, node.signal, _COMPARISONS[node.op], node.value
        elif isinstance(op, ConstOp):
            kind, constant = _T_CONST, bool(node.value)
        elif isinstance(op, (NotOp, AndOp, OrOp, ImpliesOp, PrevOp)):
            kind = {NotOp: _T_NOT, AndOp: _T_AND, OrOp: _T_OR, ImpliesOp: _T_IMPLIES, PrevOp: _T_PREV}[type(op)]
        elif isinstance(op, (OnceOp, HistoricallyOp)):
            interval = node.interval
            low = 0 if interval is None else interval.closed_low
            once = isinstance(op, OnceOp)
            if interval is None or not interval.bounded:
                kind = (_T_ONCE_SINCE if low else _T_ONCE_EVER) if once else _T_HISTORICALLY_EVER
            else:
                kind, high = (_T_ONCE_WINDOW if once else _T_HISTORICALLY_WINDOW), interval.closed_high
        elif isinstance(op, SinceOp):
            interval = node.interval or ast.Interval(0, None)
            kind, low, high = _T_SINCE, interval.closed_low, interval.closed_high
        else:  # count keeps its instants in Python
            return None
        program.append((kind, a, b, signal, comparison, constant, low, high))
    return kernel.compiled.temporal_kernel(tuple(program))  # bounds are at most a day (the parser's limit)


def load_native_state(network: list[Operator], state: list[tuple]) -> None:
    """Write a TemporalKernel's state (``state()``) into the network's operators, as the closures keep it."""
    for op, (value, inner, seen, previous, last, windows) in zip(network, state, strict=True):
        op.value = value
        if isinstance(op, PrevOp):
            op.seen, op.previous = seen, previous
        elif isinstance(op, HistoricallyOp):
            op.once.value, op.once.last = inner, last
            _load_windows(op.once.windows.items, windows)
        elif isinstance(op, OnceOp):
            op.last = last
            _load_windows(op.windows.items, windows)
        elif isinstance(op, SinceOp):
            _load_windows(op.windows.items, windows)


def _load_windows(items, windows: list[list]) -> None:
    """In place: the closures hold this deque."""
    items.clear()
    items.extend(windows)
