"""The operating domain at run time: an ego state beyond it is never evidence.

A spec's ``operating domain:`` clause bounds ``|speed|`` and, optionally,
``|steering angle|``. While the latest fresh ego state lies beyond a bound,
every requirement's verdict is ``no_data`` with the reason
:func:`outside` gives (fail-safe: the zones were not sized for it, so nothing
there is green). The bounds are inclusive; a NaN is outside.
"""

from __future__ import annotations

import math

from rvmon.dsl import ir


def outside(domain: ir.OperatingDomain | None, speed: float, steering_angle: float) -> str | None:
    """Why the ego state (m/s, rad) lies outside ``domain``, or None when it is inside (or there is no domain)."""
    if domain is None:
        return None
    limit = domain.max_speed
    if not abs(speed) <= limit:
        relation = f"{speed:g} m/s < {-limit:g} m/s" if speed < 0 else f"{speed:g} m/s > {limit:g} m/s"
        return f"outside the operating domain (speed {relation}, spec line {domain.max_speed_line})"
    limit = domain.max_steering_angle
    if limit is not None and not abs(steering_angle) <= limit:
        angle, bound = math.degrees(steering_angle), math.degrees(limit)
        relation = f"{angle:g} deg < {-bound:g} deg" if angle < 0 else f"{angle:g} deg > {bound:g} deg"
        return f"outside the operating domain (steering angle {relation}, spec line {domain.max_steering_angle_line})"
    return None
