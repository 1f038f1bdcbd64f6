"""Compiled formulas: online ``update`` and offline ``evaluate`` with one meaning."""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np

from rvmon.temporal import ast
from rvmon.temporal.automata import AtomOp, CompareOp, Operator, SignalError, build_network
from rvmon.temporal.offline import evaluate as evaluate_offline
from rvmon.temporal.parser import FormulaError, parse_formula

SEMANTICS = ("points",)


def to_ns(t: float) -> int:
    return round(float(t) * 1_000_000_000)


class FormulaMonitor:
    """A past-time MTL formula compiled into a network of operator automata.

    ``update(t, values)`` steps the automata to instant ``t`` (seconds, non-decreasing)
    and returns the formula's truth there; ``evaluate(times, signals)`` computes a
    whole trace at once, vectorised, without touching the online state.
    """

    def __init__(self, formula: ast.Node, semantics: str = "points"):
        if semantics == "piecewise":
            raise FormulaError("the piecewise (dense-time) semantics is not implemented yet", 1, "semantics='points'")
        if semantics not in SEMANTICS:
            raise FormulaError(f"unknown time semantics '{semantics}'", 1, " or ".join(SEMANTICS))
        self.formula = formula
        self.semantics = semantics
        self.text = ast.render(formula)
        self.signals = frozenset(ast.signals(formula))
        self.network: list[Operator] = build_network(formula)
        self._readers = [(k, op) for k, op in enumerate(self.network) if isinstance(op, (AtomOp, CompareOp))]
        self._steppers = [(k, op, op.inputs) for k, op in enumerate(self.network) if not isinstance(op, (AtomOp, CompareOp))]
        self.reset()

    def reset(self) -> None:
        """Back to the empty trace."""
        for op in self.network:
            op.reset()
        self._t: int | None = None

    def update(self, t: float, values: Mapping[str, bool | float]) -> bool:
        ns = to_ns(t)
        if self._t is not None and ns < self._t:
            raise ValueError(f"time goes backwards: {t} s is before the previous instant {self._t / 1e9} s")
        results = [False] * len(self.network)
        # Read every input before changing any state, so a bad valuation changes nothing.
        for k, op in self._readers:
            results[k] = op.value = op.read(values)
        for k, op, inputs in self._steppers:
            results[k] = op.value = op.step(ns, [results[i] for i in inputs])
        self._t = ns
        return results[-1]

    def evaluate(self, times, signals: Mapping[str, np.ndarray]) -> np.ndarray:
        t = np.round(np.asarray(times, dtype=np.float64) * 1e9).astype(np.int64)
        if len(t) and (np.diff(t) < 0).any():
            raise ValueError("times must be non-decreasing")
        return evaluate_offline(self.formula, t, signals)

    @property
    def value(self) -> bool:
        return self.network[-1].value

    def memory(self) -> int:
        """Timestamps and bits held by all automata together."""
        return sum(op.memory() for op in self.network)

    def explain(self) -> dict:
        """For the latest instant: every sub-formula's value and the instants that witness it."""
        if self._t is None:
            raise ValueError("nothing to explain before the first update")
        t = self._t

        def visit(k: int) -> dict:
            op = self.network[k]
            entry = {"formula": ast.render(op.node), "operator": op.kind, "value": op.value}
            witness = op.witness(t)
            if witness:
                entry["witness"] = _seconds(witness)
            if op.inputs:
                entry["children"] = [visit(i) for i in op.inputs]
            return entry

        return {"t": t / 1e9, **visit(len(self.network) - 1)}

    def describe(self) -> dict:
        """The automaton network as data: one node per operator, its inputs and state."""
        return {
            "formula": self.text,
            "semantics": self.semantics,
            "nodes": [
                {
                    "id": k,
                    "operator": op.kind,
                    "formula": ast.render(op.node),
                    "interval": getattr(op.node, "interval", None).render() if getattr(op.node, "interval", None) else None,
                    "inputs": list(op.inputs),
                    "state": op.state(),
                }
                for k, op in enumerate(self.network)
            ],
            "output": len(self.network) - 1,
        }

    def to_json(self) -> str:
        return json.dumps(self.describe(), indent=2)

    def to_dot(self, name: str = "formula") -> str:
        """Graphviz DOT of the network: operators as boxes, data flowing to the output."""
        head = [f'digraph "{_dot(name)}" {{', "  rankdir=BT;", '  node [shape=box, fontname="Helvetica"];']
        return "\n".join([*head, *self.dot_body(), "}"]) + "\n"

    def dot_body(self, prefix: str = "n", indent: str = "  ") -> list[str]:
        """The DOT statements of the network, node ids prefixed, for embedding in a larger graph."""
        lines = []
        for k, op in enumerate(self.network):
            interval = getattr(op.node, "interval", None)
            label = op.kind + (interval.render() if interval else "")
            if isinstance(op, (AtomOp, CompareOp)):
                label = ast.render(op.node)
            shape = ", shape=doubleoctagon" if k == len(self.network) - 1 else ", shape=ellipse" if not op.inputs else ""
            lines.append(f'{indent}{prefix}{k} [label="{_dot(label)}"{shape}];')
            for i in op.inputs:
                lines.append(f"{indent}{prefix}{i} -> {prefix}{k};")
        return lines


def _seconds(value):
    """Witness instants (integer ns, possibly nested in dicts and lists) in seconds."""
    if isinstance(value, dict):
        return {k: _seconds(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_seconds(v) for v in value]
    return value / 1e9 if isinstance(value, int) and not isinstance(value, bool) else value


def _dot(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def compile_formula(text: str, semantics: str = "points") -> FormulaMonitor:
    """Parse and compile a formula; raise :class:`FormulaError` (with column) if it is malformed."""
    return FormulaMonitor(parse_formula(text), semantics)


__all__ = ["FormulaError", "FormulaMonitor", "SignalError", "compile_formula"]
