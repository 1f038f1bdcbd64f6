"""The spec language: grammar, parser, AST and checks (text -> IR)."""

from rvmon.diagnostics import Diagnostic, SpecError
from rvmon.dsl.loader import load_spec, parse_spec

__all__ = ["Diagnostic", "SpecError", "load_spec", "parse_spec"]
