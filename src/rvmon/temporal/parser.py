"""Formula text -> AST, with located errors (column within the formula text).

A formula nests at most :data:`MAX_DEPTH` operators deep, every number in it is
finite and every interval bound at most :data:`MAX_BOUND_NS`: past either, a
located error, so that no formula can exhaust the stack or overflow a clock.
"""

from __future__ import annotations

import math
from functools import cache

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from rvmon import grammars
from rvmon.temporal import ast
from rvmon.units import Dimension, UnitError, to_si


class FormulaError(ValueError):
    """A formula that cannot be compiled; knows the column and what was expected."""

    def __init__(self, message: str, column: int, expected: str | None = None, text: str = ""):
        self.message, self.column, self.expected, self.text = message, column, expected, text
        caret = f"\n  {text}\n  {' ' * (column - 1)}^" if text else ""
        hint = f"\n  expected: {expected}" if expected else ""
        super().__init__(f"column {column}: {message}{caret}{hint}")


@cache
def _parser() -> Lark:
    return grammars.load("rvmon.temporal", "formula.lark")


_NAMES = {
    "SIGNAL": "a signal name such as speed or consistent(SR-1)",
    "NUMBER": "a number",
    "UNIT": "a time unit (s, ms)",
    "OPEN": "'[' or '('",
    "CLOSE": "']' or ')'",
    "COMPARATOR": "a comparison (<, <=, >, >=, ==, !=)",
    "$END": "the end of the formula",
}


#: How deep operators may nest in one formula (the tree is checked iteratively before it is built).
MAX_DEPTH = 100
#: The largest finite interval bound: one day, in nanoseconds.
MAX_BOUND_NS = 86_400 * 1_000_000_000


class _Bound:
    def __init__(self, ns: int | None, column: int, unitless: bool = False):
        self.ns, self.column, self.unitless = ns, column, unitless


@v_args(meta=True)
class _ToAst(Transformer):
    def start(self, meta, items):
        return items[0]

    def _binary(cls):  # noqa: N805 - builds rule methods
        def method(self, meta, items):
            return cls(meta.column, items[0], items[1])

        return method

    implies = _binary(ast.Implies)
    or_ = _binary(ast.Or)
    and_ = _binary(ast.And)
    del _binary

    def since(self, meta, items):
        if len(items) == 3:
            return ast.Since(meta.column, items[1], items[0], items[2])
        return ast.Since(meta.column, None, items[0], items[1])

    def not_(self, meta, items):
        return ast.Not(meta.column, items[0])

    def prev(self, meta, items):
        return ast.Prev(meta.column, items[0])

    def once(self, meta, items):
        interval, operand = items if len(items) == 2 else (None, items[0])
        return ast.Once(meta.column, interval, operand)

    def historically(self, meta, items):
        interval, operand = items if len(items) == 2 else (None, items[0])
        return ast.Historically(meta.column, interval, operand)

    def compare(self, meta, items):
        signal, op, number = items
        return ast.Compare(meta.column, str(signal), str(op), _finite(number))

    def count(self, meta, items):
        interval, operand, op, number = items
        return ast.Count(meta.column, interval, operand, str(op), _finite(number))

    def atom(self, meta, items):
        return ast.Atom(meta.column, str(items[0]))

    def true(self, meta, items):
        return ast.Const(meta.column, True)

    def false(self, meta, items):
        return ast.Const(meta.column, False)

    def quantity(self, meta, items):
        number, unit = items
        try:
            seconds = to_si(_finite(number), str(unit), Dimension.TIME)
        except UnitError as error:
            raise FormulaError(str(error), unit.column, error.expected) from None
        if not abs(seconds) * 1e9 <= MAX_BOUND_NS:
            raise FormulaError(
                f"{number} {unit} is longer than the largest interval bound, 1 day", number.column, "at most 86400 s, or inf"
            )
        return _Bound(round(seconds * 1e9), meta.column)

    def infinity(self, meta, items):
        return _Bound(None, meta.column)

    def unitless(self, meta, items):
        return _Bound(None, meta.column, unitless=True)

    def interval(self, meta, items):
        open_, low, high, close = items
        for bound in (low, high):
            if bound.unitless:
                raise FormulaError("an interval bound needs a time unit", bound.column, "e.g. 200 ms, 1 s or inf")
        if low.ns is None:
            raise FormulaError("the lower bound of an interval must be finite", low.column, "e.g. 0 s")
        if low.ns < 0:
            raise FormulaError("an interval bound must not be negative", low.column)
        if high.ns is not None and high.ns < low.ns:
            raise FormulaError("inverted interval: the upper bound is below the lower bound", high.column)
        interval = ast.Interval(low.ns, high.ns, str(open_) == "(", str(close) == ")" or high.ns is None)
        if interval.high is not None and interval.closed_high is not None and interval.closed_high < interval.closed_low:
            raise FormulaError("empty interval", meta.column)
        return interval


def _finite(number: Token) -> float:
    value = float(number)
    if not math.isfinite(value):
        raise FormulaError(f"{number} is not a finite number", number.column)
    return value


def _check_depth(tree, text: str) -> None:
    """Refuse trees deeper than MAX_DEPTH, walking them without recursion."""
    stack = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_DEPTH:
            column = getattr(getattr(node, "meta", None), "column", 1) if not getattr(node.meta, "empty", True) else 1
            raise FormulaError(f"the formula nests more than {MAX_DEPTH} operators deep", column, "a flatter formula", text)
        stack.extend((child, depth + 1) for child in getattr(node, "children", ()) if hasattr(child, "children"))


def parse_formula(text: str) -> ast.Node:
    """Parse a formula or raise :class:`FormulaError` naming the column."""
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as error:
        raise _describe(error, text) from None
    _check_depth(tree, text)
    try:
        return _ToAst().transform(tree)
    except Exception as error:  # VisitError wraps our FormulaError
        cause = getattr(error, "orig_exc", error)
        if isinstance(cause, FormulaError):
            raise FormulaError(cause.message, cause.column, cause.expected, text) from None
        raise


def _describe(error: UnexpectedInput, text: str) -> FormulaError:
    if isinstance(error, UnexpectedEOF):
        expected = sorted(_word(n) for n in error.expected)
        return FormulaError("the formula ends too early", len(text) + 1, ", ".join(expected), text)
    if isinstance(error, UnexpectedToken):
        names = set(error.expected)
        if error.token.type == "$END":
            return FormulaError("the formula ends too early", len(text) + 1, ", ".join(sorted(_word(n) for n in names)), text)
        found = str(error.token)
    else:
        assert isinstance(error, UnexpectedCharacters)
        names = set(error.allowed or ())
        found = text[error.pos_in_stream]
    expected = ", ".join(sorted(_word(n) for n in names))
    if names == {"UNIT"} or (names and names <= {"UNIT", "COMMA", "CLOSE"} and "UNIT" in names):
        return FormulaError("an interval bound needs a time unit", error.column, "e.g. 200 ms, 1 s or inf", text)
    return FormulaError(f"unexpected '{found}'", error.column, expected or None, text)


def _word(name: str) -> str:
    if name in _NAMES:
        return _NAMES[name]
    terminal = next((t for t in _parser().terminals if t.name == name), None)
    if terminal is not None and terminal.pattern.type == "str":
        return f"'{terminal.pattern.value}'"
    return name.lower()


__all__ = ["FormulaError", "Token", "parse_formula"]
