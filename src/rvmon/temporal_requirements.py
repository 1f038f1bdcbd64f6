"""Temporal requirements at runtime: formulas over the core monitor's verdicts.

At every accepted ``objects`` event (the instants of the core monitor), after
the consistency verdicts, each temporal requirement reads a valuation of the
core signals and steps its formula automata:

* ``consistent(R)``, ``inconsistent(R)``, ``no_data(R)``: the latest verdict of the
  consistency requirement R (``no_data`` before its first evaluation);
* ``silent(S)``: the latest list of source S is missing or stale; ``age(S)``: its
  age in seconds (infinite when none has arrived);
* ``speed``, ``steering_angle``, ``acceleration``: the latest ego state, if fresh.

A formula that reads the ego state while it is missing or stale gives
``no_data`` for that instant, which is then not part of its trace.
"""

from __future__ import annotations

from dataclasses import dataclass

from rvmon import ir
from rvmon.temporal import FormulaMonitor, compile_formula, patterns
from rvmon.verdict import Verdict, VerdictValue

EGO_SIGNALS = frozenset({"speed", "steering_angle", "acceleration"})


@dataclass
class CompiledTemporal:
    requirement: ir.TemporalRequirement
    monitor: FormulaMonitor

    @classmethod
    def build(cls, requirement: ir.TemporalRequirement) -> CompiledTemporal:
        return cls(requirement, compile_formula(requirement.formula, requirement.semantics))

    @property
    def needs_ego(self) -> bool:
        return bool(self.monitor.signals & EGO_SIGNALS)

    def step(self, t: float, values: dict, ego_fresh: bool, trigger: dict) -> Verdict:
        req = self.requirement
        trace: dict = {"formula": self.monitor.text, "spec_line": req.line}
        if req.semantics != "points":
            trace["semantics"] = req.semantics
        if self.needs_ego and not ego_fresh:
            trace["missing"] = ["ego"]
            return Verdict(t, req.id, VerdictValue.NO_DATA, trigger, trace)
        try:
            holds = self.monitor.update(t, values)
        except Exception as error:  # fail-safe: never satisfied on a fault
            trace["error"] = f"internal error while evaluating: {type(error).__name__}: {error}"
            return Verdict(t, req.id, VerdictValue.NO_DATA, trigger, trace)
        if holds:
            return Verdict(t, req.id, VerdictValue.SATISFIED, trigger, trace)
        explanation = self.monitor.explain()
        source_age = values.get(f"age({req.target})") if req.kind == "never_silent" else None
        trace["witness"] = patterns.witness(
            req.kind,
            explanation,
            t,
            req.line,
            verdict=req.verdict,
            seconds=req.duration,
            times=req.times,
            target=req.target,
            age=source_age,
        )
        if req.kind == "formula":
            trace["explanation"] = explanation
        return Verdict(t, req.id, VerdictValue.VIOLATED, trigger, trace)
