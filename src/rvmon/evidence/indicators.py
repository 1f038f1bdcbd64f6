"""Statistics of a run as an assessor asks for them: counts, time fractions, violation episodes, health.

Observers of :func:`rvmon.evidence.run.run_input`, one per input; nothing is
kept per verdict beyond the running sums, so an hour of verdicts costs no
memory. Time fractions weight each verdict by how long it stood: from its
time to the next verdict of the same requirement, the last one until the end
of the input. A violation episode is a maximal run of ``inconsistent`` or
``violated`` verdicts of one requirement; it ends at the first verdict that is
neither (or at the end of the input).
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field

from rvmon.monitor.engine import Monitor
from rvmon.monitor.records import ModeChange, Record, Rejection, Verdict
from rvmon.monitor.trace import CheckedTrace, NoDataTrace, TemporalTrace, to_builtins

VIOLATING = ("inconsistent", "violated")


def witness(verdict: Verdict) -> dict:
    """What a violating verdict says went wrong: which objects, which thresholds, by how much, which spec line."""
    trace = verdict.trace
    if isinstance(trace, TemporalTrace):
        return {"t": verdict.t, "requirement": verdict.requirement, "text": trace.witness}
    objects = []
    for comparison in trace.comparisons if isinstance(trace, CheckedTrace) else ():
        for lonely in comparison.unmatched:
            nearest = lonely.nearest
            objects.append(
                {
                    "source": lonely.source,
                    "id": lonely.id,
                    "class": lonely.class_,
                    "x": lonely.x,
                    "y": lonely.y,
                    "zone": lonely.zone,
                    "reason": lonely.reason,
                    "nearest": None if nearest is None else nearest.id,
                    "violations": [] if nearest is None else to_builtins(nearest.violations),
                }
            )
    return {"t": verdict.t, "requirement": verdict.requirement, "objects": objects}


def severity(found: dict) -> tuple[int, float]:
    """How bad a witness is: unmatched objects first, then the largest threshold excess."""
    objects = found.get("objects", [])
    excess = max((v.get("excess", 0.0) for o in objects for v in o["violations"]), default=0.0)
    return len(objects), excess


@dataclass
class Episode:
    requirement: str
    start: float
    end: float | None = None
    verdicts: int = 0
    first: dict = field(default_factory=dict)
    worst: dict = field(default_factory=dict)

    def to_dict(self, input_label: str) -> dict:
        end = self.end if self.end is not None else self.start
        return {
            "input": input_label,
            "requirement": self.requirement,
            "start": self.start,
            "end": end,
            "duration": round(end - self.start, 9),
            "verdicts": self.verdicts,
            "first_witness": self.first,
            "worst_witness": self.worst,
        }


@dataclass
class RequirementStats:
    counts: Counter = field(default_factory=Counter)
    seconds: Counter = field(default_factory=Counter)  # verdict -> time it stood
    last: tuple[float, str] | None = None
    episodes: list[Episode] = field(default_factory=list)
    open: Episode | None = None
    black_episodes: int = 0  # runs of no_data verdicts
    unmonitored: float = 0.0  # seconds no verdict covered (a gap longer than the hold after a verdict)
    late_black: int = 0  # no_data verdicts after the first evaluation (not the start-up's)


class Indicators:
    """Observer: per-requirement statistics, mode changes and monitor health of one input."""

    def __init__(self, hold: float = float("inf")) -> None:
        """``hold``: how long a verdict stands at most (s): the spec's longest staleness limit (:func:`hold_of`);
        beyond it nothing was evaluated, and the time is unmonitored, never a verdict's."""
        self.hold = hold
        self.requirements: dict[str, RequirementStats] = {}
        self.mode_changes: list[dict] = []
        self.rejections: Counter = Counter()
        self.rejected = 0
        self.reorder_rejections = 0
        self.stale: Counter = Counter()  # source -> no_data verdicts that name it stale
        self.missing: Counter = Counter()

    def __call__(self, record: Record, monitor: Monitor) -> None:
        if isinstance(record, Verdict):
            self._verdict(record)
        elif isinstance(record, ModeChange):
            self.mode_changes.append({"t": record.t, "from": record.source, "to": record.target})
        elif isinstance(record, Rejection):
            self.rejected += 1
            self.rejections[_reason_kind(record.reason)] += 1
            if record.reason.startswith("out of order"):
                self.reorder_rejections += 1

    def _verdict(self, v: Verdict) -> None:
        stats = self.requirements.setdefault(v.requirement, RequirementStats())
        value = v.verdict.value
        stats.counts[value] += 1
        if value == "no_data" and (stats.last is None or stats.last[1] != "no_data"):
            stats.black_episodes += 1
        if value == "no_data" and any(k != "no_data" for k in stats.counts):
            stats.late_black += 1
        if stats.last is not None:
            self._stood(stats, v.t)
        stats.last = (v.t, value)
        if value == "no_data" and isinstance(v.trace, NoDataTrace):
            for entry in v.trace.stale:
                self.stale[entry.source] += 1
            for name in v.trace.missing:
                self.missing[name] += 1
        if value in VIOLATING:
            if stats.open is None:
                found = witness(v)
                stats.open = Episode(v.requirement, v.t, first=found, worst=found)
            else:
                found = witness(v)
                if severity(found) > severity(stats.open.worst):
                    stats.open.worst = found
            stats.open.verdicts += 1
        elif stats.open is not None:
            stats.open.end = v.t
            stats.episodes.append(stats.open)
            stats.open = None

    def _stood(self, stats: RequirementStats, until: float) -> None:
        """The last verdict stood until ``until``, for at most the hold; the rest was not monitored."""
        assert stats.last is not None
        span = max(0.0, until - stats.last[0])
        stats.seconds[stats.last[1]] += min(span, self.hold)
        stats.unmonitored += max(0.0, span - self.hold)

    def finish(self, end: float | None) -> None:
        """The input is over: the last verdicts stand until its end, open episodes end there."""
        for stats in self.requirements.values():
            if stats.last is not None and end is not None:
                self._stood(stats, end)
            if stats.open is not None:
                stats.open.end = end if end is not None else stats.open.start
                stats.episodes.append(stats.open)
                stats.open = None


def hold_of(spec) -> float:
    """How long a verdict stands at most: the spec's longest staleness limit (s)."""
    return max(source.stale_after for source in spec.sources)


def _reason_kind(reason: str) -> str:
    """A rejection reason without its numbers, so that like reasons count together."""
    return re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "N", reason)[:120]
