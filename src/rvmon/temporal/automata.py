"""Online monitor automata for past-time MTL, point-based semantics.

A compiled formula is a network of small state machines, one per operator,
listed children first. Each keeps its state explicitly and bounded:

==============================  =====================================================
operator                        state
==============================  =====================================================
atom, comparison, not/and/or    none
prev p                          the previous value of p (1 bit) and whether there was one
once p, once[a, inf) p          one timestamp (the last / first instant p held)
once[a, b] p (b finite)         a deque of disjoint intervals of instants at which
                                ``once`` holds: each p-instant tau adds [tau+a, tau+b],
                                overlapping ones merge; at most about b/(b-a) + 1 stay
                                alive (for a = b: one per p-instant inside the window)
historically[a, b] p            once[a, b] over not p
count[a, b] p OP n              the p-instants of the last b (rate x b timestamps)
p since q                       1 bit
p since[a, b] q                 the same interval deque as once, cleared when p fails
==============================  =====================================================

Times are integer nanoseconds, so open and closed bounds are exact.

Each operator's ``step`` is the readable reference of its transition function,
and :func:`step_network` steps a network with them. ``update`` runs the same
transitions through the specialised closures of :mod:`rvmon.temporal.stepping`;
the tests hold the two to each other on random formulas and traces.
"""

from __future__ import annotations

import operator
from collections import deque

import msgspec

from rvmon.temporal import ast


class SignalError(ValueError):
    """A valuation that lacks a signal the formula reads, or gives it the wrong type."""


class Operator(msgspec.Struct):
    """One node of the network: ``step`` computes its value at the current instant."""

    node: ast.Node
    inputs: tuple[int, ...]  # positions of the children in the network
    value: bool = False

    kind = "operator"

    def step(self, t: int, args: list[bool]) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError

    def reset(self) -> None:
        self.value = False

    def memory(self) -> int:
        """Number of timestamps or bits kept (the automaton's state size)."""
        return 0

    def state(self) -> dict:
        return {}

    def witness(self, t: int) -> dict | None:
        return None


class AtomOp(Operator):
    kind = "atom"

    def read(self, values) -> bool:
        name = self.node.name
        try:
            value = values[name]
        except KeyError:
            raise SignalError(f"the valuation has no signal '{name}'") from None
        if not isinstance(value, bool):
            raise SignalError(f"signal '{name}' must be a boolean, got {value!r}")
        return value


class CompareOp(Operator):
    kind = "compare"

    def read(self, values) -> bool:
        node = self.node
        try:
            value = values[node.signal]
        except KeyError:
            raise SignalError(f"the valuation has no signal '{node.signal}'") from None
        # Plain floats (the usual case) skip the type tests; bool is an int but not a number here.
        is_number = value.__class__ is float or (isinstance(value, (int, float)) and not isinstance(value, bool))
        if not is_number or value != value:
            raise SignalError(f"signal '{node.signal}' must be a number, got {value!r}")
        return _COMPARE[node.op](value, node.value)


_COMPARE = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge, "==": operator.eq, "!=": operator.ne}


class ConstOp(Operator):
    kind = "const"

    def step(self, t, args):
        return self.node.value


class NotOp(Operator):
    kind = "not"

    def step(self, t, args):
        return not args[0]


class AndOp(Operator):
    kind = "and"

    def step(self, t, args):
        return args[0] and args[1]


class OrOp(Operator):
    kind = "or"

    def step(self, t, args):
        return args[0] or args[1]


class ImpliesOp(Operator):
    kind = "implies"

    def step(self, t, args):
        return (not args[0]) or args[1]


class PrevOp(Operator):
    kind = "prev"
    seen: bool = False
    previous: bool = False

    def step(self, t, args):
        value = self.seen and self.previous
        self.seen, self.previous = True, args[0]
        return value

    def reset(self):
        super().reset()
        self.seen = self.previous = False

    def memory(self):
        return 1

    def state(self):
        return {"seen": self.seen, "previous": self.previous}


class _Windows(msgspec.Struct):
    """Disjoint, sorted integer intervals [lo, hi] of instants at which a result holds,
    each remembering the first and last instant (tau) that produced it."""

    items: deque = msgspec.field(default_factory=deque)

    def add(self, lo: int, hi: int | None, tau: int) -> None:
        """Add [lo, hi] (hi None: unbounded); ``lo`` never decreases between calls."""
        items = self.items
        if items:
            last = items[-1]
            if last[1] is None or lo <= last[1] + 1:  # overlaps or touches the last window
                if last[1] is not None:
                    last[1] = None if hi is None else max(last[1], hi)
                last[3] = tau
                return
        items.append([lo, hi, tau, tau])

    def holds(self, t: int) -> list | None:
        items = self.items
        while items and items[0][1] is not None and items[0][1] < t:
            items.popleft()
        return items[0] if items and items[0][0] <= t else None

    def clear(self) -> None:
        self.items.clear()


class OnceOp(Operator):
    kind = "once"
    windows: _Windows = msgspec.field(default_factory=_Windows)
    last: int | None = None  # unbounded: the latest instant p held (low 0) or the first (low > 0)

    def step(self, t, args):
        interval = self.node.interval
        if interval is None or not interval.bounded:
            low = 0 if interval is None else interval.closed_low
            if args[0] and (low == 0 or self.last is None):
                self.last = t
            return self.last is not None and t - self.last >= low
        if args[0]:
            self.windows.add(t + interval.closed_low, t + interval.closed_high, t)
        return self.windows.holds(t) is not None

    def reset(self):
        super().reset()
        self.windows.clear()
        self.last = None

    def memory(self):
        return len(self.windows.items) + (self.last is not None)

    def state(self):
        if self.node.interval is None or not self.node.interval.bounded:
            return {"last": self.last}
        return {"windows": [[lo, hi] for lo, hi, _, _ in self.windows.items]}

    def witness(self, t):
        interval = self.node.interval
        if not self.value:
            return None
        if interval is None or not interval.bounded:
            return {"instant": self.last}
        window = self.windows.holds(t)
        if window is None:
            return None
        low, high = interval.closed_low, interval.closed_high
        if window[3] <= t - low:  # the latest contributing instant is old enough: exact
            return {"instant": window[3]}
        return {"between": [max(window[2], t - high), t - low]}


class HistoricallyOp(Operator):
    """historically[a, b] p is not once[a, b] not p: it keeps the instants p failed."""

    kind = "historically"
    once: OnceOp | None = None

    def __post_init__(self):
        self.once = OnceOp(ast.Once(self.node.column, self.node.interval, self.node.operand), ())

    def step(self, t, args):
        self.once.value = self.once.step(t, [not args[0]])
        return not self.once.value

    def reset(self):
        super().reset()
        self.once.reset()

    def memory(self):
        return self.once.memory()

    def state(self):
        return {"failures": self.once.state()}

    def witness(self, t):
        if self.value:
            return None
        failed = self.once.witness(t)
        return {"failed": failed} if failed else None


class SinceOp(Operator):
    kind = "since"
    windows: _Windows = msgspec.field(default_factory=_Windows)

    def step(self, t, args):
        left, right = args
        interval = self.node.interval or ast.Interval(0, None)
        if not left:
            self.windows.clear()
        if right:
            high = interval.closed_high
            self.windows.add(t + interval.closed_low, None if high is None else t + high, t)
        return self.windows.holds(t) is not None

    def reset(self):
        super().reset()
        self.windows.clear()

    def memory(self):
        return len(self.windows.items)

    def state(self):
        return {"windows": [[lo, hi] for lo, hi, _, _ in self.windows.items]}

    def witness(self, t):
        if not self.value:
            return None
        window = self.windows.holds(t)
        interval = self.node.interval or ast.Interval(0, None)
        high = interval.closed_high
        earliest = window[2] if high is None else max(window[2], t - high)
        return {"from": earliest, "until": min(window[3], t - interval.closed_low)}


class CountOp(Operator):
    """count[a, b] p: keeps the p-instants of the last b (bounded by the sample rate times b)."""

    kind = "count"
    instants: deque = msgspec.field(default_factory=deque)
    count: int = 0

    def step(self, t, args):
        interval = self.node.interval
        if args[0]:
            self.instants.append(t)
        high = interval.closed_high
        while high is not None and self.instants and self.instants[0] < t - high:
            self.instants.popleft()
        limit = t - interval.closed_low
        self.count = sum(1 for tau in self.instants if tau <= limit)
        return _COMPARE[self.node.op](self.count, self.node.value)

    def reset(self):
        super().reset()
        self.instants.clear()
        self.count = 0

    def memory(self):
        return len(self.instants)

    def state(self):
        return {"instants": list(self.instants)}

    def witness(self, t):
        return {"count": self.count}


_OPERATORS: dict[type, type[Operator]] = {
    ast.Atom: AtomOp,
    ast.Compare: CompareOp,
    ast.Const: ConstOp,
    ast.Not: NotOp,
    ast.And: AndOp,
    ast.Or: OrOp,
    ast.Implies: ImpliesOp,
    ast.Prev: PrevOp,
    ast.Once: OnceOp,
    ast.Historically: HistoricallyOp,
    ast.Since: SinceOp,
    ast.Count: CountOp,
}


def build_network(formula: ast.Node) -> list[Operator]:
    """The operators of a formula in evaluation order (children before parents)."""
    network: list[Operator] = []

    def visit(node: ast.Node) -> int:
        inputs = tuple(visit(child) for child in ast.children(node))
        network.append(_OPERATORS[type(node)](node, inputs))
        return len(network) - 1

    visit(formula)
    return network


def step_network(network: list[Operator], t: int, values) -> bool:
    """Step every operator to instant ``t`` with the reference transitions (see module doc)."""
    results = [False] * len(network)
    for k, op in enumerate(network):  # read every input first: a bad valuation changes nothing
        if isinstance(op, (AtomOp, CompareOp)):
            results[k] = op.read(values)
    for k, op in enumerate(network):
        if not isinstance(op, (AtomOp, CompareOp)):
            results[k] = op.step(t, [results[i] for i in op.inputs])
        op.value = results[k]
    return results[-1]
