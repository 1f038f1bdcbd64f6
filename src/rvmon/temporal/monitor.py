"""Compiled formulas: online ``update`` and offline ``evaluate`` with one meaning."""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Mapping
from typing import TYPE_CHECKING

from rvmon.temporal import ast
from rvmon.temporal.automata import AtomOp, CompareOp, Operator, SignalError, build_network
from rvmon.temporal.dense import DenseNetwork
from rvmon.temporal.dense import _snapshot as _dense_snapshot
from rvmon.temporal.parser import FormulaError, parse_formula
from rvmon.temporal.stepping import load_native_state, native_kernel, step_functions

if TYPE_CHECKING:
    import numpy as np

SEMANTICS = ("points", "piecewise")


class FormulaMonitor:
    """A past-time MTL formula compiled into a network of operator automata.

    ``update(t, values)`` steps the automata to instant ``t`` (seconds, non-decreasing)
    and returns the formula's truth there; ``evaluate(times, signals)`` computes a
    whole trace at once, vectorised, without touching the online state.
    """

    def __init__(self, formula: ast.Node, semantics: str = "points"):
        if semantics not in SEMANTICS:
            raise FormulaError(f"unknown time semantics '{semantics}'", 1, " or ".join(SEMANTICS))
        self.formula = formula
        self.semantics = semantics
        self.text = ast.render(formula)
        self.signals = frozenset(ast.signals(formula))
        if semantics == "piecewise" and any(isinstance(n, ast.Count) for n in _walk(formula)):
            raise FormulaError("count is not defined in the piecewise semantics (it counts instants)", 1, "semantics='points'")
        self._network: list[Operator] = build_network(formula)
        self._dense = DenseNetwork(formula) if semantics == "piecewise" else None
        kinds = {op.node.name: False for op in self._network if isinstance(op, AtomOp)}
        kinds.update({op.node.signal: True for op in self._network if isinstance(op, CompareOp)})
        self._signal_kinds = tuple(kinds.items())  # (name, numeric) of each signal read
        self._kernel = step_functions(self._network)
        # The same automata compiled (rvmon.temporal.stepping.native_kernel): its state is copied into
        # the operators when something reads them (network), so explain() and state_key() see it.
        self._native = native_kernel(self._network) if self._dense is None else None
        self.reset()

    @property
    def network(self) -> list[Operator]:
        """The operator automata, children first, with their current state."""
        if not self._synced:
            load_native_state(self._network, self._native.state())
            self._synced = True
        return self._network

    def _to_closures(self) -> None:
        """Go on with the closures from here: the compiled state copied into the operators first."""
        self.network  # noqa: B018 - reading it copies the state
        self._native = None

    def reset(self) -> None:
        """Back to the empty trace."""
        for op in self._network:
            op.reset()
        if self._dense is not None:
            self._dense.reset()
        if self._native is not None:
            self._native.reset()
        self._synced = True
        self._t: int | None = None

    def update(self, t: float, values: Mapping[str, bool | float]) -> bool:
        """Step to instant ``t`` (seconds; the monitor itself uses :meth:`update_ns`)."""
        return self.update_ns(round(t * 1_000_000_000), values)

    def update_ns(self, ns: int, values: Mapping[str, bool | float]) -> bool:
        """Step to instant ``ns`` (integer nanoseconds, non-decreasing) and return the formula's truth there."""
        last = self._t
        if last is not None and ns < last:
            raise ValueError(f"time goes backwards: {ns / 1e9} s is before the previous instant {last / 1e9} s")
        compiled = self._native
        if compiled is not None:
            try:
                value = compiled.step(ns, values)
            except (OverflowError, TypeError):  # a time beyond 64-bit nanoseconds, or not an integer
                self._to_closures()
            else:
                if value is not None:
                    self._t, self._synced = ns, False
                    return value
                self._check_valuation(values)  # refused: raises the reason (the compiled state is unchanged)
                self._to_closures()  # accepted on a second reading after all
        self._check_valuation(values)
        dense = self._dense
        if dense is not None:
            value = dense.update(ns, values)
            self._network[-1].value = value
        else:
            value = self._kernel(ns, values)
        self._t = ns
        return value

    def _check_valuation(self, values: Mapping[str, bool | float]) -> None:
        """Every input checked before any state changes, so a bad valuation changes nothing."""
        for name, numeric in self._signal_kinds:
            try:
                value = values[name]
            except KeyError:
                raise SignalError(f"the valuation has no signal '{name}'") from None
            cls = value.__class__
            if cls is float:
                if not numeric or value != value:  # NaN is no number
                    raise SignalError(f"signal '{name}' must be {'a number' if numeric else 'a boolean'}, got {value!r}")
            elif cls is bool:
                if numeric:
                    raise SignalError(f"signal '{name}' must be a number, got {value!r}")
            elif not numeric or not isinstance(value, (int, float)) or value != value:
                raise SignalError(f"signal '{name}' must be {'a number' if numeric else 'a boolean'}, got {value!r}")

    def evaluate(self, times, signals: Mapping[str, np.ndarray]) -> np.ndarray:
        import numpy as np  # the offline evaluators are numpy's; the online monitor never needs it

        from rvmon.temporal.dense_offline import evaluate as evaluate_dense
        from rvmon.temporal.offline import evaluate as evaluate_offline

        t = np.round(np.asarray(times, dtype=np.float64) * 1e9).astype(np.int64)
        if len(t) and (np.diff(t) < 0).any():
            raise ValueError("times must be non-decreasing")
        if self.semantics == "piecewise":
            return evaluate_dense(self.formula, t, signals)
        return evaluate_offline(self.formula, t, signals)

    @property
    def value(self) -> bool:
        return self.network[-1].value

    def state_key(self) -> tuple:
        """Everything the automata remember, as plain values: two monitors with equal keys give the same
        verdicts and explanations from here on (rvmon.fleet compares them at chunk boundaries)."""
        ops = tuple(
            tuple(_frozen(getattr(op, name)) for name in op.__struct_fields__ if name not in ("node", "inputs")) for op in self.network
        )
        dense = None if self._dense is None else _frozen((_dense_snapshot(self._dense._stateful), self._dense._t, self._dense._values))
        return (self._t, ops, dense)

    def memory(self) -> int:
        """Timestamps and bits held by all automata together."""
        if self._dense is not None:
            return self._dense.memory()
        return sum(op.memory() for op in self.network)

    def explain(self) -> dict:
        """For the latest instant: every sub-formula's value and the instants that witness it."""
        if self._t is None:
            raise ValueError("nothing to explain before the first update")
        if self._dense is not None:  # sub-formula values; the dense network keeps no witnesses
            return {"t": self._t / 1e9, **self._dense.explain()}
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


def _frozen(value):
    """A hashable, repr-stable copy of an automaton's state value."""
    if isinstance(value, dict):
        return tuple(sorted((k, _frozen(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple, deque)):
        return tuple(_frozen(v) for v in value)
    if hasattr(value, "items") and not isinstance(value, dict):  # _Windows
        return _frozen(value.items)
    return value


def _walk(node: ast.Node):
    yield node
    for child in ast.children(node):
        yield from _walk(child)


#: Witness fields that are numbers of instants, not instants: never converted to seconds.
_COUNTS = frozenset({"count"})


def _seconds(value):
    """Witness instants (integer ns, possibly nested in dicts and lists) in seconds; counts stay counts."""
    if isinstance(value, dict):
        return {k: v if k in _COUNTS else _seconds(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_seconds(v) for v in value]
    return value / 1e9 if isinstance(value, int) and not isinstance(value, bool) else value


def _dot(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def compile_formula(text: str, semantics: str = "points") -> FormulaMonitor:
    """Parse and compile a formula; raise :class:`FormulaError` (with column) if it is malformed."""
    return FormulaMonitor(parse_formula(text), semantics)


__all__ = ["FormulaError", "FormulaMonitor", "SignalError", "compile_formula"]
