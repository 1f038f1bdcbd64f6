"""A formula's names, and whether it compiles under its semantics."""

from __future__ import annotations

import difflib
import math
from typing import TYPE_CHECKING

from rvmon.diagnostics import Diagnostic
from rvmon.dsl import ast
from rvmon.temporal import ast as fast
from rvmon.temporal import compile_formula
from rvmon.temporal.parser import FormulaError, parse_formula

if TYPE_CHECKING:
    from rvmon.dsl.check.spatial import Checker
from rvmon.dsl.check.names import Names


def compiles(checker: Checker, formula: str, semantics: str, pos: ast.Pos) -> bool:
    """Compile the formula as :func:`rvmon.compile` will, so that a spec ``check`` accepts always compiles."""
    try:
        compile_formula(formula, semantics)
    except FormulaError as error:
        checker.error(f"the formula cannot be compiled: {error.message}", pos, error.expected)
        return False
    except (ValueError, OverflowError, RecursionError, MemoryError) as error:
        checker.error(f"the formula cannot be compiled: {error}", pos)
        return False
    return True


def check_formula(checker: Checker, text: str, pos: ast.Pos, names: Names) -> str | None:
    """Parse a ``formula "..."`` escape; errors point into the quoted text."""
    try:
        tree = parse_formula(text)
    except FormulaError as error:
        checker.problems.append(Diagnostic(error.message, pos.line, pos.column + error.column, 1, error.expected))
        return None
    known = names.signals()
    ok = True

    def visit(node) -> None:
        nonlocal ok
        if isinstance(node, fast.Atom | fast.Compare):
            name = node.name if isinstance(node, fast.Atom) else node.signal
            column = pos.column + node.column
            kind = known.get(name)
            if kind is None:
                close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
                message = f"unknown signal '{name}'" + (f"; did you mean '{close[0]}'?" if close else "")
                checker.problems.append(Diagnostic(message, pos.line, column, len(name), ", ".join(sorted(known))))
                ok = False
            elif isinstance(node, fast.Atom) and kind == "number":
                checker.problems.append(Diagnostic(f"'{name}' is a number: compare it", pos.line, column, len(name), f"e.g. {name} > 0.5"))
                ok = False
            elif isinstance(node, fast.Compare) and kind == "bool":
                checker.problems.append(Diagnostic(f"'{name}' is true or false, not a number", pos.line, column, len(name), name))
                ok = False
            elif isinstance(node, fast.Compare) and not math.isfinite(node.value):
                checker.problems.append(Diagnostic(f"'{name}' is compared with a number that is not finite", pos.line, column, len(name)))
                ok = False
        for child in fast.children(node):
            visit(child)

    visit(tree)
    return fast.render(tree) if ok else None


