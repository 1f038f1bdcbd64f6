"""The spec's acceptance criteria judged on monitored runs: one place that counts what they need.

A bundle and a campaign (and, through its rows, a fleet) pass the runs they
made with each run's :class:`~rvmon.evidence.indicators.Indicators`; the
counts go to :func:`rvmon.evidence.acceptance.evaluate`, which holds the
statistics.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable

from rvmon.dsl import ir
from rvmon.evidence.acceptance import DriveResult, Exposure, RequirementResult, Results, evaluate
from rvmon.evidence.indicators import Indicators
from rvmon.evidence.run import InputRun

RED, BLACK, UNMONITORED = ("inconsistent", "violated"), ("no_data",), "unmonitored"


def monitored_hours(spec: ir.Spec, indicators: Iterable[Indicators]) -> float:
    """The exposure of a rate: the time every requirement was evaluated and not black (the least over the
    requirements, in hours); a gap without verdicts, or time without data, is no exposure."""
    ids = [r.id for r in spec.requirements] + [t.id for t in spec.temporal]
    covered = dict.fromkeys(ids, 0.0)
    for run in indicators:
        for rid, stats in run.requirements.items():
            if rid in covered:
                covered[rid] += sum(v for k, v in stats.seconds.items() if k not in BLACK)
    return min(covered.values(), default=0.0) / 3600


def requirement_results(spec: ir.Spec, indicators: Iterable[Indicators]) -> dict[str, RequirementResult]:
    """Per requirement of the spec, its counts over every run (zero where a run gave it no verdict)."""
    ids = [r.id for r in spec.requirements] + [t.id for t in spec.temporal]
    totals: dict[str, tuple[int, int, Counter, Counter]] = {rid: (0, 0, Counter(), Counter()) for rid in ids}
    for run in indicators:
        for rid, stats in run.requirements.items():
            if rid in totals:
                red, black, counts, seconds = totals[rid]
                stood = stats.seconds + Counter({UNMONITORED: stats.unmonitored})
                totals[rid] = (red + len(stats.episodes), black + stats.black_episodes, counts + stats.counts, seconds + stood)
    return {
        rid: RequirementResult(
            red_episodes=red,
            black_episodes=black,
            red_seconds=sum(seconds[k] for k in RED),
            black_seconds=sum(seconds[k] for k in (*BLACK, UNMONITORED)),  # time without evaluation has no data either
            verdicts=sum(counts.values()),
            red_verdicts=sum(counts[k] for k in RED),
            black_verdicts=sum(counts[k] for k in BLACK),
        )
        for rid, (red, black, counts, seconds) in totals.items()
    }


def judge(spec: ir.Spec, runs: list[tuple[str, InputRun, Indicators]]) -> list[dict]:
    """The acceptance criteria as evidence.json holds them (empty where the spec states none)."""
    if not spec.acceptance:
        return []
    span = sum((run.end or 0) - (run.start or 0) for _, run, _ in runs) / 3600
    km = sum(run.metres for _, run, _ in runs) / 1000
    lists = sum(run.summary.object_events for _, run, _ in runs)
    every = [indicators for _, _, indicators in runs]
    results = Results(
        requirement_results(spec, every),
        {label: DriveResult(rejected=indicators.rejected) for label, _, indicators in runs},
    )
    exposure = Exposure(hours=monitored_hours(spec, every), km=km, lists=lists, span_hours=span)
    return [criterion.to_dict() for criterion in evaluate(spec, exposure, results)]


def describe(criteria: list[dict]) -> list[str]:
    """One line per judged criterion: where, the result, the criterion, why (and the exposure needed)."""
    lines = []
    for c in criteria:
        needed = f"; {c['needed']:.4g} {c['exposure_unit']} in all would be needed" if c.get("needed") is not None else ""
        if needed and f"{c['needed']:.4g} {c['exposure_unit']}" in c["reason"]:
            needed = ""  # the reason says it already
        lines.append(f"acceptance, spec line {c['line']}: {c['status'].upper()} - {c['text']} ({c['reason']}{needed})")
    return lines
