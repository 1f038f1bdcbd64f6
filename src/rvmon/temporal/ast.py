"""Formula syntax tree: immutable nodes with their source column for errors and evidence."""

from __future__ import annotations

import msgspec

INF = None  # an unbounded upper end of an interval


class Interval(msgspec.Struct, frozen=True):
    """A time interval in integer nanoseconds; ``high`` is None for infinity."""

    low: int
    high: int | None
    low_open: bool = False
    high_open: bool = False

    @property
    def bounded(self) -> bool:
        return self.high is not None

    def contains(self, ns: int) -> bool:
        if ns < self.low or (self.low_open and ns == self.low):
            return False
        if self.high is None:
            return True
        return ns < self.high or (not self.high_open and ns == self.high)

    @property
    def closed_low(self) -> int:
        """Smallest integer ns in the interval."""
        return self.low + 1 if self.low_open else self.low

    @property
    def closed_high(self) -> int | None:
        """Largest integer ns in the interval (None: unbounded)."""
        if self.high is None:
            return None
        return self.high - 1 if self.high_open else self.high

    def render(self) -> str:
        def fmt(ns: int) -> str:
            if ns % 1_000_000_000 == 0:
                return f"{ns // 1_000_000_000} s"
            if ns % 1_000_000 == 0:
                return f"{ns // 1_000_000} ms"
            if ns % 1000 == 0:
                return f"{ns // 1000} us"
            return f"{ns} ns"

        high = "inf" if self.high is None else fmt(self.high)
        return f"{'(' if self.low_open else '['}{fmt(self.low)}, {high}{')' if self.high_open or self.high is None else ']'}"


class Node(msgspec.Struct, frozen=True):
    column: int


class Const(Node):
    value: bool


class Atom(Node):
    name: str


class Compare(Node):
    signal: str
    op: str
    value: float


class Not(Node):
    operand: Node


class And(Node):
    left: Node
    right: Node


class Or(Node):
    left: Node
    right: Node


class Implies(Node):
    left: Node
    right: Node


class Prev(Node):
    operand: Node


class Once(Node):
    interval: Interval | None
    operand: Node


class Historically(Node):
    interval: Interval | None
    operand: Node


class Count(Node):
    """``count[a, b] p OP n``: how many past instants in the window had p, compared to n."""

    interval: Interval
    operand: Node
    op: str
    value: float


class Since(Node):
    interval: Interval | None
    left: Node
    right: Node


def render(node: Node) -> str:
    """The formula in the concrete syntax (fully parenthesised where needed)."""
    match node:
        case Const(value=v):
            return "true" if v else "false"
        case Atom(name=n):
            return n
        case Compare(signal=s, op=op, value=v):
            return f"{s} {op} {v:g}"
        case Not(operand=o):
            return f"not {_wrap(o)}"
        case Prev(operand=o):
            return f"prev {_wrap(o)}"
        case Once(interval=i, operand=o):
            return f"once{i.render() if i else ''} {_wrap(o)}"
        case Historically(interval=i, operand=o):
            return f"historically{i.render() if i else ''} {_wrap(o)}"
        case Since(interval=i, left=l, right=r):
            return f"{_wrap(l)} since{i.render() if i else ''} {_wrap(r)}"
        case Count(interval=i, operand=o, op=op, value=v):
            operand = o.name if isinstance(o, Atom) else f"({render(o)})"  # the grammar counts an atom or (...)
            return f"count{i.render()} {operand} {op} {v:g}"
        case And(left=l, right=r):
            return f"{_wrap(l)} and {_wrap(r)}"
        case Or(left=l, right=r):
            return f"{_wrap(l)} or {_wrap(r)}"
        case Implies(left=l, right=r):
            return f"{_wrap(l)} -> {_wrap(r)}"
    raise TypeError(node)


def _wrap(node: Node) -> str:
    text = render(node)
    return text if isinstance(node, (Atom, Const, Compare, Not, Prev, Once, Historically, Count)) else f"({text})"


def children(node: Node) -> tuple[Node, ...]:
    match node:
        case Not(operand=o) | Prev(operand=o) | Once(operand=o) | Historically(operand=o) | Count(operand=o):
            return (o,)
        case And(left=l, right=r) | Or(left=l, right=r) | Implies(left=l, right=r) | Since(left=l, right=r):
            return (l, r)
    return ()


def signals(node: Node) -> set[str]:
    """Every signal name a formula reads."""
    own = {node.name} if isinstance(node, Atom) else {node.signal} if isinstance(node, Compare) else set()
    return own.union(*(signals(c) for c in children(node)))
