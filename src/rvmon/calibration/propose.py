"""Statistics of the collected differences and the proposed limits.

For each attribute the proposal is the empirical ``q``-quantile of the
differences (the order statistic at rank ``ceil(q * n)``) times ``1 + margin``,
rounded up to the resolution. Its sampling error is stated as a 95 % interval
of the ``q``-quantile that holds for dependent samples: the order statistics at
the binomial ranks of an effective sample size, ``n / tau``, where ``tau`` is
the batch-means variance inflation of the exceedance indicator ``x > quantile``
in time order within each drive (:func:`dependence`). Samples
are dependent twice over: a measurement compared with two lists of the other
source gives two samples, and real drives are correlated frame to frame; an
interval that took the samples as independent would be too narrow. With fewer
than ``10 / (1 - q)`` distinct draws (10 000 for q = 0.999: ten expected
exceedances; a draw is one object of one list of the requirement's first
source, counted once however often it was compared) nothing is proposed: the
quantile would be an extrapolation. The same statistics are given per class, zone, speed band
and range band (the speed bands are quarters of the spec's operating domain
when it states one, else fixed road-speed bands); a class whose differences differ significantly from the
others' (two-sample Kolmogorov-Smirnov, p < 0.01, enough samples of both) is
flagged: one limit in the spec must cover it.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from rvmon.calibration.collect import ATTRIBUTES

SPEED_BANDS = ((0.0, 5.0), (5.0, 15.0), (15.0, 25.0), (25.0, math.inf))  # m/s
RANGE_BANDS = ((0.0, 10.0), (10.0, 30.0), (30.0, 60.0), (60.0, math.inf))  # m
SIGNIFICANCE = 0.01


@dataclass(frozen=True)
class Options:
    quantile: float = 0.999
    margin: float = 0.10
    resolution: float = 0.01  # m
    gate: float = 3.0

    @property
    def min_samples(self) -> int:
        return math.ceil(round(10 / (1 - self.quantile), 6))


def quantile(values: np.ndarray, q: float) -> float:
    """The order statistic at rank ceil(q * n) (1-based): an upper empirical quantile."""
    ordered = np.sort(values)
    return float(ordered[max(0, math.ceil(q * len(ordered)) - 1)])


def dependence(values: np.ndarray, q: float, groups: np.ndarray | None = None) -> float:
    """``tau``: the variance of the empirical distribution at the q-quantile, as a multiple of what independent
    samples give, by batch means: the exceedance indicator ``x > quantile`` in consecutive batches of
    ``sqrt(n)`` samples within each group (a drive, in time order; never across two), ``tau`` the variance of
    the batch sums over ``batch length * the indicator's variance``. A batch longer than the dependence sees
    any of it, a repeat many samples apart included (a list of many objects compared twice). At least 1."""
    n = len(values)
    if n < 3:
        return 1.0
    indicator = (values > quantile(values, q)).astype(np.float64)
    centred = indicator - indicator.mean()
    variance = float(centred @ centred) / n
    if variance == 0.0:
        return 1.0
    length = max(2, math.isqrt(n))
    groups = np.zeros(n, dtype=np.int64) if groups is None else np.asarray(groups)
    edges = np.flatnonzero(np.diff(groups)) + 1  # where one drive's samples end and the next one's begin
    sums = []
    for part in np.split(centred, edges):
        whole = len(part) // length * length
        if whole:
            sums.append(part[:whole].reshape(-1, length).sum(axis=1))
    if not sums or sum(len(s) for s in sums) < 2:
        return 1.0
    batch_sums = np.concatenate(sums)
    return max(float(batch_sums @ batch_sums) / len(batch_sums) / (length * variance), 1.0)


def quantile_interval(
    values: np.ndarray, q: float, confidence: float = 0.95, groups: np.ndarray | None = None
) -> tuple[float | None, float | None] | None:
    """The q-quantile's interval for dependent samples: the order statistics at the binomial ranks of the
    effective sample size ``n / tau`` (:func:`dependence`), scaled back to ranks among all ``n`` samples.
    An end whose rank lies beyond the samples is None: the data do not bound it (too few samples for q)."""
    from scipy.stats import binom

    n = len(values)
    if n == 0:
        return None
    ordered = np.sort(values)
    alpha = 1 - confidence
    effective = max(1, int(n / dependence(values, q, groups)))
    scale = n / effective
    low = math.floor(binom.ppf(alpha / 2, effective, q) * scale)
    high = math.ceil((binom.ppf(1 - alpha / 2, effective, q) + 1) * scale)
    return (float(ordered[min(n - 1, low - 1)]) if low >= 1 else None), (float(ordered[high - 1]) if high <= n else None)


def summary(values: np.ndarray, options: Options, groups: np.ndarray | None = None, draws: int | None = None) -> dict:
    n = len(values)
    if n == 0:
        return {"n": 0}
    out = {
        "n": n,
        "draws": n if draws is None else draws,
        "mean": round(float(values.mean()), 6),
        "p50": round(quantile(values, 0.5), 6),
        "p90": round(quantile(values, 0.9), 6),
        "p99": round(quantile(values, 0.99), 6),
        f"q{options.quantile:g}": round(quantile(values, options.quantile), 6),
        "max": round(float(values.max()), 6),
    }
    interval = quantile_interval(values, options.quantile, groups=groups)
    if interval is not None:
        out["q_interval_95"] = [None if end is None else round(end, 6) for end in interval]  # None: not bounded by the data
    return out


def propose(values: np.ndarray, options: Options, draws: int | None = None) -> tuple[float | None, str | None]:
    """(proposed limit in m, or None and why); ``draws``: the distinct draws among the samples (see the module docstring)."""
    draws = len(values) if draws is None else draws
    if draws < options.min_samples:
        return None, (
            f"too few samples to propose a limit at the {options.quantile:g} quantile: {draws} distinct draws"
            f"{f' ({len(values)} comparisons)' if draws != len(values) else ''}, need at least {options.min_samples}"
        )
    raw = quantile(values, options.quantile) * (1 + options.margin)
    steps = math.ceil(round(raw / options.resolution, 9))
    return round(max(steps, 1) * options.resolution, 9), None


def speed_bands(max_speed: float | None) -> tuple[tuple[float, float], ...]:
    """Four equal bands of |speed| up to the operating domain's maximum (the last one includes it), or :data:`SPEED_BANDS`."""
    if max_speed is None:
        return SPEED_BANDS
    edges = [max_speed * k / 4 for k in range(4)] + [math.nextafter(max_speed, math.inf)]
    return tuple(itertools.pairwise(edges))


def statistics(samples: list[tuple], options: Options, max_speed: float | None = None) -> dict:
    """Per attribute: overall, per class, zone, speed band, range band; proposals; flagged classes.

    ``max_speed``: the spec's operating domain (m/s), whose quarters are the speed bands.
    """
    from scipy.stats import ks_2samp

    if not samples:
        return {a: {"overall": {"n": 0}, "proposal": None, "reason": "no associated pairs inside the ROI"} for a in ATTRIBUTES}
    columns = list(zip(*samples, strict=True))
    values = np.asarray(columns[:4], dtype=np.float64)
    classes, zones = np.asarray(columns[4]), np.asarray(columns[5])
    speeds, ranges = np.asarray(columns[6], dtype=np.float64), np.asarray(columns[7], dtype=np.float64)
    drive_of = {name: k for k, name in enumerate(dict.fromkeys(columns[8]))} if len(columns) > 8 else {}
    groups = np.asarray([drive_of[d] for d in columns[8]], dtype=np.int64) if drive_of else None
    draw_index: dict = {}
    draws = np.asarray([draw_index.setdefault(d, len(draw_index)) for d in columns[9]], dtype=np.int64) if len(columns) > 9 else None

    def counted(mask: np.ndarray | None = None) -> int | None:
        """The distinct draws among the samples (of a mask)."""
        if draws is None:
            return None
        return len(draw_index) if mask is None else int(np.unique(draws[mask]).size)

    def part(v: np.ndarray, mask: np.ndarray) -> dict:
        return summary(v[mask], options, None if groups is None else groups[mask], counted(mask))

    bands = speed_bands(max_speed)
    if max_speed is not None:
        speeds = np.abs(speeds)
    out = {}
    every = counted()
    for k, attribute in enumerate(ATTRIBUTES):
        v = values[k]
        proposal, reason = propose(v, options, every)
        entry = {"overall": summary(v, options, groups, every), "proposal": proposal}
        if reason:
            entry["reason"] = reason
        entry["by_class"] = {}
        flagged = []
        for name in sorted(set(classes.tolist())):
            mine, rest = v[classes == name], v[classes != name]
            stats = part(v, classes == name)
            stats["proposal"], why = propose(mine, options, counted(classes == name))
            if why:
                stats["reason"] = why
            if len(mine) >= 50 and len(rest) >= 50:
                p = float(ks_2samp(mine, rest).pvalue)
                stats["ks_p"] = float(f"{p:.3g}")
                if p < SIGNIFICANCE:
                    flagged.append(name)
            entry["by_class"][name] = stats
        entry["classes_that_differ"] = flagged
        entry["by_zone"] = {z: part(v, zones == z) for z in sorted(set(zones.tolist()))}
        entry["by_speed"] = {_band(lo, hi, "m/s"): part(v, (speeds >= lo) & (speeds < hi)) for lo, hi in bands}
        entry["by_range"] = {_band(lo, hi, "m"): part(v, (ranges >= lo) & (ranges < hi)) for lo, hi in RANGE_BANDS}
        out[attribute] = entry
    return out


def _band(lo: float, hi: float, unit: str) -> str:
    return f"{lo:g}-{hi:g} {unit}" if hi != math.inf else f">= {lo:g} {unit}"
