"""Statistics of the collected differences and the proposed limits.

For each attribute the proposal is the empirical ``q``-quantile of the
differences (the order statistic at rank ``ceil(q * n)``) times ``1 + margin``,
rounded up to the resolution. Its sampling error is stated as the
distribution-free 95 % interval of the ``q``-quantile from the binomial
distribution of ranks. With fewer than ``10 / (1 - q)`` samples (10 000 for
q = 0.999: ten expected exceedances) nothing is proposed: the quantile would
be an extrapolation. The same statistics are given per class, zone, speed band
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


def quantile_interval(values: np.ndarray, q: float, confidence: float = 0.95) -> tuple[float, float] | None:
    """Distribution-free interval of the q-quantile: order statistics at the binomial ranks."""
    from scipy.stats import binom

    n = len(values)
    if n == 0:
        return None
    ordered = np.sort(values)
    alpha = 1 - confidence
    low = int(binom.ppf(alpha / 2, n, q))
    high = int(binom.ppf(1 - alpha / 2, n, q)) + 1
    return float(ordered[max(0, min(n - 1, low - 1))]), float(ordered[max(0, min(n - 1, high - 1))])


def summary(values: np.ndarray, options: Options) -> dict:
    n = len(values)
    if n == 0:
        return {"n": 0}
    out = {
        "n": n,
        "mean": round(float(values.mean()), 6),
        "p50": round(quantile(values, 0.5), 6),
        "p90": round(quantile(values, 0.9), 6),
        "p99": round(quantile(values, 0.99), 6),
        f"q{options.quantile:g}": round(quantile(values, options.quantile), 6),
        "max": round(float(values.max()), 6),
    }
    interval = quantile_interval(values, options.quantile)
    if interval is not None:
        out["q_interval_95"] = [round(interval[0], 6), round(interval[1], 6)]
    return out


def propose(values: np.ndarray, options: Options) -> tuple[float | None, str | None]:
    """(proposed limit in m, or None and why)."""
    if len(values) < options.min_samples:
        return None, (
            f"too few samples to propose a limit at the {options.quantile:g} quantile: {len(values)}, need at least {options.min_samples}"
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
    bands = speed_bands(max_speed)
    if max_speed is not None:
        speeds = np.abs(speeds)
    out = {}
    for k, attribute in enumerate(ATTRIBUTES):
        v = values[k]
        proposal, reason = propose(v, options)
        entry = {"overall": summary(v, options), "proposal": proposal}
        if reason:
            entry["reason"] = reason
        entry["by_class"] = {}
        flagged = []
        for name in sorted(set(classes.tolist())):
            mine, rest = v[classes == name], v[classes != name]
            stats = summary(mine, options)
            stats["proposal"], why = propose(mine, options)
            if why:
                stats["reason"] = why
            if len(mine) >= 50 and len(rest) >= 50:
                p = float(ks_2samp(mine, rest).pvalue)
                stats["ks_p"] = float(f"{p:.3g}")
                if p < SIGNIFICANCE:
                    flagged.append(name)
            entry["by_class"][name] = stats
        entry["classes_that_differ"] = flagged
        entry["by_zone"] = {z: summary(v[zones == z], options) for z in sorted(set(zones.tolist()))}
        entry["by_speed"] = {_band(lo, hi, "m/s"): summary(v[(speeds >= lo) & (speeds < hi)], options) for lo, hi in bands}
        entry["by_range"] = {_band(lo, hi, "m"): summary(v[(ranges >= lo) & (ranges < hi)], options) for lo, hi in RANGE_BANDS}
        out[attribute] = entry
    return out


def _band(lo: float, hi: float, unit: str) -> str:
    return f"{lo:g}-{hi:g} {unit}" if hi != math.inf else f">= {lo:g} {unit}"
