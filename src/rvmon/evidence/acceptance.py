"""The spec's acceptance criteria, judged on the results of a drive, a campaign or a fleet.

A pure function of the checked spec, the exposure and the counted results: no I/O, no clock,
the same answer for the same numbers. How to call it::

    from rvmon.evidence.acceptance import DriveResult, Exposure, RequirementResult, Results, evaluate

    results = Results(
        requirements={"SR-1": RequirementResult(red_episodes=2, black_episodes=1, black_seconds=0.25,
                                                verdicts=4000, red_verdicts=9, black_verdicts=3)},
        drives={"ts2": DriveResult(rejected=0), "hw1": DriveResult(rejected=4)},
    )
    for criterion in evaluate(spec, Exposure(hours=12.5, km=310.0, lists=45_000), results):
        criterion.status        # "met" | "not met" | "not enough exposure"
        criterion.to_dict()     # for evidence.json

``results.requirements`` must hold every requirement a criterion names (a ValueError
otherwise: a missing count is never read as zero). Anything but ``"met"`` is not met:
a caller that gates on the criteria (an exit status) passes only when all are ``"met"``.

Statistics (docs/semantics.md, "Acceptance criteria"): a rate ``at most k per E`` is met
when the exact one-sided Poisson upper bound on the episode rate at the confidence,
``chi2.ppf(c, 2n + 2) / 2 / exposure``, is at most ``k / E``; not met when the lower
bound ``chi2.ppf(1 - c, 2n) / 2 / exposure`` exceeds it; otherwise there is not enough
exposure, and ``needed`` is the total exposure at which the upper bound would reach
``k / E`` if no further episode occurred (with none at all ``-ln(1 - c) * E / k``:
2996 h for once per 1000 h at 95 %). A share of the verdicts uses the exact binomial
(Clopper-Pearson) bounds the same way; a share of the driving time is measured, not
estimated, and compared as it is.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

from rvmon.dsl import ir

MET, NOT_MET, NOT_ENOUGH = "met", "not met", "not enough exposure"


@dataclass(frozen=True)
class Exposure:
    """What was driven: monitored hours, kilometres (None: not known) and object lists evaluated."""

    hours: float
    km: float | None = None
    lists: int = 0
    span_hours: float | None = None  # the time the drives span, monitored or not (shares of the driving time); None: ``hours``


@dataclass(frozen=True)
class RequirementResult:
    """One requirement's counts over all drives: red (inconsistent or violated) and black (no_data)."""

    red_episodes: int = 0
    black_episodes: int = 0
    red_seconds: float = 0.0
    black_seconds: float = 0.0
    verdicts: int = 0
    red_verdicts: int = 0
    black_verdicts: int = 0


@dataclass(frozen=True)
class DriveResult:
    """One drive's processing: rejected input lines, and whether it was read and evaluated to its end."""

    rejected: int = 0
    complete: bool = True


@dataclass(frozen=True)
class Results:
    requirements: Mapping[str, RequirementResult] = field(default_factory=dict)
    drives: Mapping[str, DriveResult] = field(default_factory=dict)


@dataclass(frozen=True)
class CriterionResult:
    """The judgement of one criterion. ``observed``, ``bound`` and ``allowed`` are in ``unit``."""

    text: str
    line: int
    status: str  # met | not met | not enough exposure
    observed: float | None  # the point estimate (rate, share) or the count of failing drives
    bound: float | None  # the one-sided upper bound at ``confidence`` (None: measured, not estimated)
    allowed: float
    unit: str  # e.g. "per 1000 h", "%", "drives"
    confidence: float | None = None
    events: int | None = None  # episodes, verdicts or seconds counted
    exposure: float | None = None  # in ``exposure_unit``
    exposure_unit: str | None = None  # h | km | lists | verdicts | s | drives
    needed: float | None = None  # not enough exposure: the total exposure that would do (no further event)
    reason: str = ""

    def to_dict(self) -> dict:
        """Plain data for evidence.json (keys in declaration order)."""
        return asdict(self)


# exact bounds ------------------------------------------------------------------------------
def poisson_upper(events: int, confidence: float) -> float:
    """One-sided upper bound on a Poisson mean after ``events`` events (0 at 95 %: 2.9957)."""
    from scipy.stats import chi2

    return float(chi2.ppf(confidence, 2 * events + 2)) / 2


def poisson_lower(events: int, confidence: float) -> float:
    """One-sided lower bound on a Poisson mean after ``events`` events (0 for none)."""
    from scipy.stats import chi2

    return 0.0 if events == 0 else float(chi2.ppf(1 - confidence, 2 * events)) / 2


def binomial_upper(successes: int, trials: int, confidence: float) -> float:
    """One-sided Clopper-Pearson upper bound on a proportion (1 when every trial succeeded)."""
    from scipy.stats import beta

    return 1.0 if successes >= trials else float(beta.ppf(confidence, successes + 1, trials - successes))


def binomial_lower(successes: int, trials: int, confidence: float) -> float:
    """One-sided Clopper-Pearson lower bound on a proportion (0 when none succeeded)."""
    from scipy.stats import beta

    return 0.0 if successes == 0 else float(beta.ppf(1 - confidence, successes, trials - successes + 1))


def trials_needed(successes: int, trials: int, confidence: float, share: float) -> int:
    """The fewest trials (at least ``trials``) whose upper bound is at most ``share`` with no further success."""
    low, high = max(trials, successes + 1), max(trials, successes + 1)
    while binomial_upper(successes, high, confidence) > share:
        low, high = high + 1, high * 2
    while low < high:
        middle = (low + high) // 2
        low, high = (middle + 1, high) if binomial_upper(successes, middle, confidence) > share else (low, middle)
    return high


# criteria ----------------------------------------------------------------------------------
def evaluate(spec: ir.Spec, exposure: Exposure, results: Results) -> list[CriterionResult]:
    """Every acceptance criterion of ``spec``, in spec order, judged on ``results`` over ``exposure``."""
    judge = {"rate": _rate, "fraction": _fraction, "complete": _complete}
    return [judge[criterion.kind](criterion, exposure, results) for criterion in spec.acceptance]


def _counts(criterion: ir.Criterion, results: Results) -> RequirementResult:
    counts = results.requirements.get(criterion.requirement)
    if counts is None:
        raise ValueError(f"the results hold no counts for requirement {criterion.requirement} (criterion on spec line {criterion.line})")
    return counts


def _rate(criterion: ir.Criterion, exposure: Exposure, results: Results) -> CriterionResult:
    counts = _counts(criterion, results)
    events = counts.black_episodes if criterion.verdict == "no_data" else counts.red_episodes
    driven = {"h": exposure.hours, "km": exposure.km, "lists": exposure.lists}[criterion.exposure]
    c, allowed_rate = criterion.confidence, criterion.count / criterion.per
    unit = f"per {criterion.per:g} {criterion.exposure}"
    base = {
        "text": criterion.text, "line": criterion.line, "allowed": float(criterion.count), "unit": unit,
        "confidence": c, "events": events, "exposure": driven, "exposure_unit": criterion.exposure,
    }  # fmt: skip
    needed = poisson_upper(events, c) / allowed_rate
    if driven is None or driven <= 0:
        why = "the distance driven is not known" if driven is None else f"no exposure ({criterion.exposure})"
        return CriterionResult(status=NOT_ENOUGH, observed=None, bound=None, needed=needed, reason=why, **base)
    scale, seen = criterion.per / driven, f"{events} episode{'' if events == 1 else 's'} in {driven:g} {criterion.exposure}"
    observed, bound = events * scale, poisson_upper(events, c) * scale
    if bound <= criterion.count:
        status, reason = MET, f"{seen}: upper bound {bound:.4g} {unit}"
    elif poisson_lower(events, c) * scale > criterion.count:
        status, reason = NOT_MET, f"{seen}: more than allowed, at {c * 100:g} % confidence"
    else:
        status, reason = (
            NOT_ENOUGH,
            f"{seen}: {needed:.4g} {criterion.exposure} would show it",
        )
    return CriterionResult(status=status, observed=observed, bound=bound, needed=needed if status == NOT_ENOUGH else None, reason=reason,
                           **base)  # fmt: skip


def _fraction(criterion: ir.Criterion, exposure: Exposure, results: Results) -> CriterionResult:
    counts = _counts(criterion, results)
    black = criterion.verdict == "no_data"
    if criterion.of == "time":
        return _time_share(criterion, exposure, counts.black_seconds if black else counts.red_seconds)
    return _verdict_share(criterion, counts.black_verdicts if black else counts.red_verdicts, counts.verdicts)


def _time_share(criterion: ir.Criterion, exposure: Exposure, seconds: float) -> CriterionResult:
    total = (exposure.span_hours if exposure.span_hours is not None else exposure.hours) * 3600
    base = {"text": criterion.text, "line": criterion.line, "allowed": criterion.fraction * 100, "unit": "%", "bound": None,
            "events": None, "exposure": total, "exposure_unit": "s"}  # fmt: skip
    if not total > 0:
        return CriterionResult(status=NOT_ENOUGH, observed=None, reason="no driving time", **base)
    share = seconds / total * 100
    status = MET if seconds <= criterion.fraction * total else NOT_MET
    return CriterionResult(status=status, observed=share, reason=f"{seconds:g} s of {total:g} s driven", **base)


def _verdict_share(criterion: ir.Criterion, hits: int, verdicts: int) -> CriterionResult:
    c, share = criterion.confidence, criterion.fraction
    base = {"text": criterion.text, "line": criterion.line, "allowed": share * 100, "unit": "%", "confidence": c, "events": hits,
            "exposure": float(verdicts), "exposure_unit": "verdicts"}  # fmt: skip
    if verdicts <= 0:
        needed = float(trials_needed(0, 0, c, share))
        return CriterionResult(status=NOT_ENOUGH, observed=None, bound=None, needed=needed, reason="no verdicts", **base)
    bound = binomial_upper(hits, verdicts, c)
    if bound <= share:
        status, needed = MET, None
    elif binomial_lower(hits, verdicts, c) > share:
        status, needed = NOT_MET, None
    else:
        status, needed = NOT_ENOUGH, float(trials_needed(hits, verdicts, c, share))
    reason = f"{hits} of {verdicts} verdicts: upper bound {bound * 100:.4g} %"
    return CriterionResult(status=status, observed=hits / verdicts * 100, bound=bound * 100, needed=needed, reason=reason, **base)


def _complete(criterion: ir.Criterion, exposure: Exposure, results: Results) -> CriterionResult:
    drives = results.drives
    failing = {name: d for name, d in sorted(drives.items()) if not d.complete or (criterion.without_rejections and d.rejected > 0)}
    base = {"text": criterion.text, "line": criterion.line, "allowed": 0.0, "unit": "drives", "bound": None,
            "exposure": float(len(drives)), "exposure_unit": "drives"}  # fmt: skip
    if not drives:
        return CriterionResult(status=NOT_ENOUGH, observed=None, events=None, reason="no drive", **base)
    named = ", ".join(f"{n} ({'incomplete' if not d.complete else f'{d.rejected} rejected lines'})" for n, d in list(failing.items())[:5])
    reason = f"{len(failing)} of {len(drives)} drives: {named}" + (", ..." if len(failing) > 5 else "") if failing else "every drive"
    status = NOT_MET if failing else MET
    return CriterionResult(status=status, observed=float(len(failing)), events=len(failing), reason=reason, **base)
