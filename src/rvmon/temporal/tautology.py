"""Syntactic validity: formulas that are true at every instant of every trace.

A requirement whose formula is valid can never be violated, so the spec checker
refuses it. The test is sound but not complete: the formula is abstracted to
propositional logic, each distinct temporal or comparison sub-formula (by its
rendered text) becoming one free variable, and the abstraction is valid when
every assignment makes it true (``true``, ``p or not p``,
``historically (q -> q)``). On top, a few temporal laws hold at every instant:
``historically V``, ``once[0, ...] V`` and ``X since[0, ...] V`` for a valid V.
A formula valid only for semantic reasons (``speed > 1 or speed <= 1``) is not
found; such formulas are rare in specs, and the check never refuses a formula
that some trace can falsify.
"""

from __future__ import annotations

from itertools import product

from rvmon.temporal import ast

#: Beyond this many free variables the truth table is not built (2^12 rows at most).
MAX_VARIABLES = 12


def is_tautology(formula: ast.Node) -> bool:
    """True when the formula holds at every instant of every trace (sound, syntactic)."""
    variables: dict[str, ast.Node] = {}
    _collect(formula, variables)
    if len(variables) > MAX_VARIABLES:
        return False
    names = list(variables)
    return all(_value(formula, dict(zip(names, row, strict=True))) for row in product((False, True), repeat=len(names)))


def _starts_at_zero(interval: ast.Interval | None) -> bool:
    return interval is None or (interval.low == 0 and not interval.low_open)


def _valid_temporal(node: ast.Node) -> bool:
    """Temporal operators that are true at every instant when their operand is valid."""
    if isinstance(node, ast.Historically):
        return is_tautology(node.operand)
    if isinstance(node, ast.Once):
        return _starts_at_zero(node.interval) and is_tautology(node.operand)
    if isinstance(node, ast.Since):
        return _starts_at_zero(node.interval) and is_tautology(node.right)
    return False


def _collect(node: ast.Node, variables: dict[str, ast.Node]) -> None:
    if isinstance(node, ast.Const):
        return
    if isinstance(node, (ast.Not, ast.And, ast.Or, ast.Implies)):
        for child in ast.children(node):
            _collect(child, variables)
        return
    if not _valid_temporal(node):
        variables.setdefault(ast.render(node), node)


def _value(node: ast.Node, assignment: dict[str, bool]) -> bool:
    if isinstance(node, ast.Const):
        return node.value
    if isinstance(node, ast.Not):
        return not _value(node.operand, assignment)
    if isinstance(node, ast.And):
        return _value(node.left, assignment) and _value(node.right, assignment)
    if isinstance(node, ast.Or):
        return _value(node.left, assignment) or _value(node.right, assignment)
    if isinstance(node, ast.Implies):
        return (not _value(node.left, assignment)) or _value(node.right, assignment)
    key = ast.render(node)
    return assignment[key] if key in assignment else True  # only valid temporal nodes are not variables
