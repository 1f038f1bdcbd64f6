"""AST -> IR: name resolution, units, duplicates and value ranges, one module per kind of check.

The checker collects every problem it finds (not just the first), each with
the position of the offending token, and only builds the IR when there are
none. Values are converted to SI here and nowhere else, and every quantity
must be finite and inside the physical range of what it states
(:data:`RANGES`): a spec never compiles to a check that cannot fail.
Warnings (a hazard no requirement mitigates, a Mode Control that can never
react) do not stop compilation; ``rvmon check --strict`` treats them as errors.

The modules: :mod:`.spatial` (the driver, the vehicle, sources, zones, hazards, thresholds and
consistency requirements), :mod:`.names` (what sentences may refer to), :mod:`.formulas` (a
formula's names and whether it compiles), :mod:`.temporal` (temporal requirements),
:mod:`.modes` (Mode Control and its reachability), :mod:`.conflicts` (transitions that can fire
at once) and :mod:`.acceptance` (acceptance criteria).
"""

from __future__ import annotations

from rvmon.diagnostics import Diagnostic, SpecError
from rvmon.dsl import ast, ir
from rvmon.dsl.check.spatial import Checker


def check(tree: ast.SpecFile, text: str, path: str = "<spec>") -> ir.Spec:
    """Check an AST and build the IR, or raise :class:`SpecError` listing every problem."""
    return check_with_warnings(tree, text, path)[0]


def check_with_warnings(tree: ast.SpecFile, text: str, path: str = "<spec>") -> tuple[ir.Spec, list[Diagnostic]]:
    """:func:`check`, and the warnings of a spec that compiles (in line order)."""
    checker = Checker(path)
    spec = checker.check(tree)
    if checker.problems or spec is None:
        raise SpecError(path, text, checker.problems or [Diagnostic("the spec is incomplete", 1, 1)])
    return spec, sorted(checker.warnings, key=lambda d: (d.line, d.column))
