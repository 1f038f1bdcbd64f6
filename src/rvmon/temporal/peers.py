"""Formulas in the syntax of peer tools (Reelay, RTAMT), for cross-checks and benchmarks.

The translations also bridge the conventions where the tools differ from
rvmon's definitions (docs/temporal.md), so that the same formula means the
same thing on both sides:

* Reelay's discrete monitors count bounds in samples: ``step_ns`` converts.
* Reelay's dense ``since`` wants its witness strictly in the past: ``p since q``
  with a zero lower bound becomes ``q or (p since q)``. Its dense monitors have
  no ``prev``.
* RTAMT's ``prev`` is true at the first sample, ours false: it is conjoined with
  "there was a previous sample" (``once[step, step]`` of any comparison that always holds).
"""

from __future__ import annotations

from rvmon.temporal import ast


def to_reelay(node: ast.Node, step_ns: int | None = None) -> str:
    """Reelay syntax: discrete-time with bounds in samples of ``step_ns``, or dense (seconds)."""

    def bounds(iv: ast.Interval | None) -> str:
        if iv is None:
            return ""
        if step_ns is None:
            low, high = iv.closed_low / 1e9, None if iv.closed_high is None else iv.closed_high / 1e9
        else:
            low, high = iv.closed_low // step_ns, None if iv.closed_high is None else iv.closed_high // step_ns
        return f"[{low}:]" if high is None else f"[{low}:{high}]"

    def visit(n: ast.Node) -> str:
        match n:
            case ast.Atom(name=name):
                return f"{{{name}}}"
            case ast.Compare(signal=s, op=op, value=v):
                return f"{{{s} {op} {v}}}"
            case ast.Not(operand=o):
                return f"not ({visit(o)})"
            case ast.And(left=a, right=b):
                return f"({visit(a)}) and ({visit(b)})"
            case ast.Or(left=a, right=b):
                return f"({visit(a)}) or ({visit(b)})"
            case ast.Implies(left=a, right=b):
                return f"({visit(a)}) implies ({visit(b)})"
            case ast.Prev(operand=o):
                if step_ns is None:
                    raise ValueError("Reelay's dense monitors have no prev")
                return f"pre({visit(o)})"
            case ast.Once(interval=iv, operand=o):
                return f"once{bounds(iv)}({visit(o)})"
            case ast.Historically(interval=iv, operand=o):
                return f"historically{bounds(iv)}({visit(o)})"
            case ast.Since(interval=iv, left=a, right=b):
                since = f"({visit(a)}) since{bounds(iv)} ({visit(b)})"
                if step_ns is None and (iv is None or iv.closed_low == 0):
                    return f"({visit(b)}) or ({since})"
                return since
        raise ValueError(f"Reelay has no counterpart for {ast.render(n)}")

    return visit(node)


def to_rtamt(node: ast.Node, step_ms: int, always_true: str) -> str:
    """RTAMT STL syntax; booleans are reals above 0.5, ``always_true`` a comparison that always holds."""

    def bounds(iv: ast.Interval | None) -> str:
        if iv is None:
            return ""
        if iv.closed_high is None:
            raise ValueError("RTAMT bounds must be finite")
        return f"[{iv.closed_low // 1_000_000}ms,{iv.closed_high // 1_000_000}ms]"

    def visit(n: ast.Node) -> str:
        match n:
            case ast.Atom(name=name):
                return f"({name}>0.5)"
            case ast.Compare(signal=s, op=op, value=v):
                return f"({s}{op}{v})"
            case ast.Not(operand=o):
                return f"not({visit(o)})"
            case ast.And(left=a, right=b):
                return f"({visit(a)}) and ({visit(b)})"
            case ast.Or(left=a, right=b):
                return f"({visit(a)}) or ({visit(b)})"
            case ast.Implies(left=a, right=b):
                return f"({visit(a)}) -> ({visit(b)})"
            case ast.Prev(operand=o):
                return f"(prev({visit(o)})) and (once[{step_ms}ms,{step_ms}ms]({always_true}))"
            case ast.Once(interval=iv, operand=o):
                return f"once{bounds(iv)}({visit(o)})"
            case ast.Historically(interval=iv, operand=o):
                return f"historically{bounds(iv)}({visit(o)})"
            case ast.Since(interval=iv, left=a, right=b):
                return f"({visit(a)}) since{bounds(iv)} ({visit(b)})"
        raise ValueError(f"RTAMT has no counterpart for {ast.render(n)}")

    return visit(node)
