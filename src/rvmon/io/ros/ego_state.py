"""The ego state assembled from the topics that carry its parts.

A ROS 2 stack publishes speed (odometry or twist) and the steering angle
(a steering report) on separate topics. The monitor needs both at once. An
assembled ego event is emitted at the stamp of each new part, but only when
every other part is fresh: younger than the spec's ego staleness limit.
Otherwise the part is rejected with the reason, so that a dead steering
topic makes the ego state go stale (``no_data``), never silently old.
"""

from __future__ import annotations

import math

from rvmon.io.ros.convert import EgoPart
from rvmon.monitor.events import MAX_YAW_RATE, EgoEvent, EventError

REQUIRED = ("speed", "steering_angle")
_HALF_PI = math.pi / 2


class EgoIncomplete(ValueError):
    """A part arrived but the ego state cannot be assembled; ``str()`` says what is missing."""


class EgoPending(EgoIncomplete):
    """A part arrived before any value of another part: it is kept and completes a later event."""


class EgoAssembler:
    def __init__(self, stale_after_ns: int):
        self.stale_after_ns = stale_after_ns
        self._latest: dict[str, tuple[int, float]] = {}  # quantity -> (stamp, value)

    def state_key(self) -> tuple:
        """The latest value of each ego quantity, with its stamp (rvmon.fleet)."""
        return tuple(sorted(self._latest.items()))

    def add(self, part: EgoPart) -> EgoEvent:
        """The ego state as of this part; raises :class:`EgoIncomplete` or ``EventError``."""
        for name, value in part.values.items():
            self._latest[name] = (part.stamp_ns, value)
        for name in REQUIRED:
            if name not in self._latest:
                raise EgoPending(f"ego state incomplete: no {name.replace('_', ' ')} has arrived yet")
            age_ns = part.stamp_ns - self._latest[name][0]
            if age_ns >= self.stale_after_ns:
                raise EgoIncomplete(
                    f"ego state incomplete: the latest {name.replace('_', ' ')} is {age_ns / 1e6:g} ms old "
                    f"(stale after {self.stale_after_ns / 1e6:g} ms)"
                )
        acceleration = self._latest.get("acceleration")
        yaw_rate = self._latest.get("yaw_rate")  # optional: used by time alignment when fresh
        if yaw_rate is not None and part.stamp_ns - yaw_rate[0] >= self.stale_after_ns:
            yaw_rate = None
        steering = self._latest["steering_angle"][1]
        if not -_HALF_PI < steering < _HALF_PI:  # the one constraint of an ego record beyond finite numbers
            raise EventError(f"steering_angle: steering angle must lie strictly between -pi/2 and pi/2 rad (got {steering!r})")
        if yaw_rate is not None and not -MAX_YAW_RATE <= yaw_rate[1] <= MAX_YAW_RATE:
            raise EventError(f"yaw_rate: expected a number within +-{MAX_YAW_RATE:g} rad/s (got {yaw_rate[1]!r})")
        speed = self._latest["speed"][1]
        return EgoEvent(
            part.stamp_ns, speed, steering, 0.0 if acceleration is None else acceleration[1], None if yaw_rate is None else yaw_rate[1]
        )
