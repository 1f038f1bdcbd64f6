"""Temporal requirements at runtime: formulas over the core monitor's verdicts.

At every instant of the core monitor (each accepted ``objects`` event, after
its consistency verdicts, and each timer tick), each temporal requirement reads
a valuation of the core signals and steps its formula automata:

* ``consistent(R)``, ``inconsistent(R)``, ``no_data(R)``: the latest verdict of the
  consistency requirement R (``no_data`` before its first evaluation);
* ``silent(S)``: the latest list of source S is missing or stale; ``age(S)``: its
  age in seconds; before S's first list, the time since the first instant of
  monitoring (a source has been silent for 0 s when monitoring starts);
* ``speed``, ``steering_angle``, ``acceleration``: the latest ego state, if fresh.

A formula that reads the ego state while it is missing or stale gives
``no_data`` for that instant, which is then not part of its trace; so does
every formula while the fresh ego state lies outside the spec's operating
domain (:mod:`rvmon.monitor.domain`).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from rvmon.dsl import ir, signals
from rvmon.monitor.records import Verdict, VerdictValue, freeze
from rvmon.monitor.trace import TemporalTrace
from rvmon.temporal import FormulaMonitor, compile_formula, patterns

if TYPE_CHECKING:
    from rvmon.monitor.records import Evaluation

EGO_SIGNALS = frozenset(signals.EGO_SIGNALS)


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

    @functools.cached_property
    def needs_verdicts(self) -> tuple[str, ...]:
        """The consistency requirements whose verdict the formula reads, ``consistent(R)`` or
        ``inconsistent(R)``, without saying itself what R's missing data means (``no_data(R)``). While R
        has no data those signals are false for want of evidence, so the formula's holding at such an
        instant is no evidence: it is reported ``no_data`` (fail-safe: never satisfied without evidence).
        The automata still step at that instant, with those signals false as always, so the trace keeps
        every instant (a no-data instant interrupts an inconsistent run, counts are not merged) and a
        violation is reported as one."""
        read = self.monitor.signals
        statuses = ("consistent(", "inconsistent(")
        named = {name[name.index("(") + 1 : -1] for name in read if name.startswith(statuses)}
        return tuple(sorted(r for r in named if signals.signal("no_data", r) not in read))

    def step(
        self,
        t_ns: int,
        values: dict,
        ego_fresh: bool,
        trigger: Mapping,
        never_received: frozenset[str] = frozenset(),
        evaluation: Evaluation | None = None,
        outside: str | None = None,
    ) -> Verdict:
        """The requirement's verdict at ``t_ns`` (``never_received``: sources without any list yet;
        ``outside``: why the ego state lies outside the operating domain, which makes it ``no_data``)."""
        req = self.requirement
        t = t_ns / 1e9

        def verdict(value: VerdictValue, **details) -> Verdict:
            trace = TemporalTrace(self.monitor.text, req.line, semantics, **details)
            return Verdict(t, req.id, value, trigger, trace, evaluation, t_ns)

        semantics = req.semantics if req.semantics != "points" else None
        if outside is not None:  # not stepped: like a missing ego state, the instant is not part of the trace
            return verdict(VerdictValue.NO_DATA, error=outside)
        if self.needs_ego and not ego_fresh:
            return verdict(VerdictValue.NO_DATA, missing=("ego",))
        try:
            holds = self.monitor.update_ns(t_ns, values)
        except Exception as error:  # fail-safe: never satisfied on a fault
            return verdict(VerdictValue.NO_DATA, error=f"internal error while evaluating: {type(error).__name__}: {error}")
        if holds:
            blind = tuple(r for r in self.needs_verdicts if values.get(signals.signal("no_data", r)))
            return verdict(VerdictValue.NO_DATA, missing=blind) if blind else verdict(VerdictValue.SATISFIED)
        explanation = self.monitor.explain()
        source_age = None
        if req.kind == "never_silent":
            source_age = None if req.target in never_received else values.get(signals.signal("age", req.target))
        witness = patterns.witness(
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
            return verdict(VerdictValue.VIOLATED, witness=witness, explanation=freeze(explanation))
        return verdict(VerdictValue.VIOLATED, witness=witness)
