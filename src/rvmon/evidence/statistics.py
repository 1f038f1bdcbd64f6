"""Rates an assessor can sign: exact intervals, and the exposure they rest on.

A count of episodes over a short drive says little about the rate of a fleet:
2 episodes in 10 s "are" 720 /h, and also anything from 87 /h to 2600 /h at
95 %. Every rate rvmon reports carries its exact (Garwood) Poisson interval,
and a rate over less than :data:`MIN_HOURS` of driving is marked as resting
on too little exposure.
"""

from __future__ import annotations

CONFIDENCE = 0.95
#: Below this exposure a rate per hour is shown with the mark that it rests on too little driving.
MIN_HOURS = 1.0


def poisson_interval(count: int, exposure: float, confidence: float = CONFIDENCE) -> tuple[float, float] | None:
    """The exact (Garwood) two-sided interval of a Poisson rate: ``count`` events over ``exposure`` (None without exposure)."""
    from scipy.stats import chi2

    if exposure <= 0:
        return None
    alpha = 1 - confidence
    low = 0.0 if count == 0 else float(chi2.ppf(alpha / 2, 2 * count)) / 2
    high = float(chi2.ppf(1 - alpha / 2, 2 * count + 2)) / 2
    return low / exposure, high / exposure


def rate(count: int, exposure: float, digits: int = 6) -> dict:
    """``{"rate", "interval", "confidence"}`` of ``count`` events over ``exposure`` (rate and interval None without exposure)."""
    interval = poisson_interval(count, exposure)
    if interval is None:
        return {"rate": None, "interval": None, "confidence": CONFIDENCE}
    return {"rate": round(count / exposure, digits), "interval": [round(v, digits) for v in interval], "confidence": CONFIDENCE}
