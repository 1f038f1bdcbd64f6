"""Past-time metric temporal logic: formulas compiled into monitor automata.

from rvmon.temporal import compile_formula
m = compile_formula("historically[0 s, 200 ms] (a > 0.5 -> once[0 s, 50 ms] b)")
m.update(0.00, {"a": 0.7, "b": True})
"""

from rvmon.temporal.automata import SignalError
from rvmon.temporal.monitor import FormulaMonitor, compile_formula
from rvmon.temporal.parser import FormulaError, parse_formula

__all__ = ["FormulaError", "FormulaMonitor", "SignalError", "compile_formula", "parse_formula"]
