"""Records in plain words, one line each, for people reading a run (``rvmon run --explain``).

Every line starts with the flag colour, the time and the requirement, then says
why, from the record's own trace::

    black 0.0040 s SR-1: no data: camera missing
    red 0.0200 s SR-1: camera c3 (pedestrian, focus zone) has no lidar partner; nearest l1 is 0.361 m away
        (class bicycle vs pedestrian, spec line 18; position 0.361 m > 0.25 m, spec line 20; ...)
    mode 2.2125 s: nominal -> degraded because SR-2 is violated (inconsistent continuously from ...)

By default (``--explain``) a run of identical verdicts of one requirement is
one episode line, with its start, end, count and the first verdict's reason::

    red 2.0123-2.6018 s SR-1: 24 inconsistent verdicts; the first: lidar l1 (pedestrian, focus zone) has no camera partner; ...

``--explain all`` gives one line per record. The JSON Lines records stay the
evidence; this is a reading aid derived from them.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from rvmon.monitor.records import ModeChange, Record, Rejection, Verdict
from rvmon.monitor.trace import Comparison, NoDataTrace, TemporalTrace, Unmatched

_LIMIT_NAMES = {"distance": "distance", "position": "position", "width": "width", "height": "height"}


def explain(record: Record) -> str:
    """One line that says what the record means."""
    if isinstance(record, Rejection):
        where = f"line {record.line}" if record.line is not None else "input"
        return f"rejected {where}: {record.reason}"
    if isinstance(record, ModeChange):
        because = record.because
        witness = f" ({because['witness']})" if "witness" in because else ""
        return (
            f"mode {record.t:.4f} s: {record.source} -> {record.target} because {because['requirement']} is {because['verdict']}{witness}"
        )
    return f"{record.verdict.colour} {record.t:.4f} s {record.requirement}: {_why(record)}"


def explain_all(records: Iterable[Record]) -> Iterator[str]:
    for record in records:
        yield explain(record)


class _Episode:
    """A run of one verdict value of one requirement: its first verdict, last instant and count."""

    __slots__ = ("count", "end", "first")

    def __init__(self, first: Verdict):
        self.first, self.end, self.count = first, first.t, 1

    def line(self) -> str:
        first = self.first
        span = f"{first.t:.4f} s" if self.count == 1 else f"{first.t:.4f}-{self.end:.4f} s"
        why = _why(first)
        if self.count > 1:
            why = f"{self.count} {first.verdict.value} verdicts; the first: {why.removeprefix(first.verdict.value + ': ')}"
        return f"{first.verdict.colour} {span} {first.requirement}: {why}"


def explain_episodes(records: Iterable[Record]) -> Iterator[str]:
    """One line per episode (a run of one verdict value of one requirement), said when it ends; mode
    changes and rejections one line each, as they come; episodes still open at the end, by requirement."""
    open_: dict[str, _Episode] = {}
    for record in records:
        if not isinstance(record, Verdict):
            yield explain(record)
            continue
        episode = open_.get(record.requirement)
        if episode is not None and episode.first.verdict == record.verdict:
            episode.end, episode.count = record.t, episode.count + 1
            continue
        if episode is not None:
            yield episode.line()
        open_[record.requirement] = _Episode(record)
    for requirement in sorted(open_):
        yield open_[requirement].line()


def _why(verdict: Verdict) -> str:
    trace = verdict.trace
    value = verdict.verdict.value
    if isinstance(trace, TemporalTrace):
        if trace.witness is not None:
            return f"{value}: {trace.witness}"
        if trace.missing == ("ego",):
            return f"{value}: the formula reads the ego state, which is missing or stale"
        if trace.missing:
            names = " and ".join(trace.missing)
            verb = "has" if len(trace.missing) == 1 else "have"
            return f"{value}: the formula holds only for want of evidence: it reads the verdict of {names}, which {verb} no data"
        if trace.error is not None:
            return f"{value}: {trace.error}"
        return f"{value}: {trace.formula}"
    if isinstance(trace, NoDataTrace):
        return "no data: " + _no_data(trace)
    comparisons = trace.comparisons
    if value == "consistent":
        inside = sum(sum(c.inside) for c in comparisons)
        pairs = sum(len(c.pairs) for c in comparisons)
        if not inside:
            return "consistent: no object inside the ROI"
        return f"consistent: every object inside the ROI is matched ({pairs} pair{'s' if pairs != 1 else ''})"
    reasons = [_unmatched(c, u) for c in comparisons for u in c.unmatched]
    return "; ".join(reasons) if reasons else "inconsistent"


def _no_data(trace: NoDataTrace) -> str:
    parts = [f"{name} missing" for name in trace.missing]
    for stale in trace.stale:
        age, limit, line = stale.age * 1000, stale.stale_after * 1000, stale.spec_line
        parts.append(f"{stale.source} stale ({age:.1f} ms old, stale after {limit:g} ms, spec line {line})")
    if trace.error is not None:
        parts.append(trace.error)
    return ", ".join(parts) or "no evidence"


def _beside(value: float, limit: float, below: bool, digits: int, unit: str = "") -> str:
    """``value < limit`` (or ``>``) with as many decimals as it takes for the printed value to compare as
    the value does (an IoU of 0.4995 is ``0.4995 < 0.5``, not ``0.50 < 0.5``); up to the trace's six, and
    past them ``just below`` / ``just above``."""
    for places in range(digits, 7):
        shown = f"{value:.{places}f}"
        if (float(shown) < limit) if below else (float(shown) > limit):
            return f"{shown}{unit} {'<' if below else '>'} {limit:g}{unit}"
    return f"{value:.6f}{unit}, just {'below' if below else 'above'} {limit:g}{unit}"


def _unmatched(comparison: Comparison, lonely: Unmatched) -> str:
    other = next(s for s in comparison.sources if s != lonely.source)
    head = f"{lonely.source} {lonely.id} ({lonely.class_}, {lonely.zone} zone) has no {other} partner"
    nearest = lonely.nearest
    if nearest is None or not nearest.violations:
        return f"{head}; {lonely.reason}"
    words = []
    for v in nearest.violations:
        if v.attribute == "iou":
            words.append(f"boxes overlap with an IoU of {_beside(v.value, v.limit, below=True, digits=2)}, spec line {v.spec_line}")
        elif v.attribute == "class":
            classes = v.values or {}
            words.append(f"class {classes[other]} vs {classes[lonely.source]}, spec line {v.spec_line}")
        else:
            shown = _beside(v.difference, v.limit, below=False, digits=3, unit=" m")
            words.append(f"{_LIMIT_NAMES[v.attribute]} {shown}, spec line {v.spec_line}")
    distance = nearest.difference.position
    return f"{head}; nearest {nearest.id} is {distance:.3f} m away ({'; '.join(words)})"
