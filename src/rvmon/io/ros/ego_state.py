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
from rvmon.monitor.events import EgoEvent, EventError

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
        steering = self._latest["steering_angle"][1]
        if not -_HALF_PI < steering < _HALF_PI:  # the one constraint of an ego record beyond finite numbers
            raise EventError(f"steering_angle: steering angle must lie strictly between -pi/2 and pi/2 rad (got {steering!r})")
        return EgoEvent(part.stamp_ns, self._latest["speed"][1], steering, 0.0 if acceleration is None else acceleration[1])
