"""Time alignment: object lists moved from their stamps to the evaluation time by the ego motion.

At speed, lists stamped at different instants describe the world from
different vehicle poses: at 20 m/s a lidar list 100 ms old is 2 m behind the
camera list it is compared with. With ``lists are aligned to the evaluation
time by the ego motion`` in the spec, each list is expressed in the vehicle
frame (ISO 8855, rear-axle centre) at the evaluation time ``t_e`` — the stamp
of the list that triggered the evaluation — before the zones and thresholds
are tested. The model (docs/semantics.md):

* The ego motion between a list's stamp ``t_0`` and ``t_e`` is piecewise
  constant-turn-rate: from each ego state until the next one (or ``t_e``),
  speed ``v`` and yaw rate ``w`` of that state hold; ``w`` is the measured
  yaw rate, else the kinematic bicycle model's ``v * tan(steering) /
  wheelbase``. Over ``dt`` the rear axle moves, in the frame at the segment's
  start, by ``(v/w * sin(w dt), v/w * (1 - cos(w dt)))`` (``(v dt, 0)`` when
  ``|w dt| < 1e-9``) and turns by ``w dt``; the segments compose into the
  shift ``(dx, dy, dyaw)`` of the vehicle over the gap. Before the first ego
  state known, the first state's motion is assumed.
* An object at ``p`` in the frame at ``t_0`` is, at ``t_e``, at
  ``R(-dyaw) (p + v_obj * gap - (dx, dy))``: static unless it carries a
  velocity over ground ``(vx, vy)`` (vehicle frame at ``t_0``), then moved at
  that constant velocity.
* Its distance: the new range ``sqrt(x*x + y*y)`` by default; a distance the
  object gives changes by the change of range. Width and height stay.

Alignment never extends a list's life: staleness is judged on the stamp.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from rvmon import kernel
from rvmon.monitor.events import EgoEvent

#: Turns smaller than this over a segment are driven as straight lines (rad).
STRAIGHT_TURN = 1e-9


class Shift(NamedTuple):
    """The vehicle's motion from a list's stamp to the evaluation time, in the frame at the stamp
    (a named tuple: one is made per moved list and evaluation)."""

    gap_ns: int
    dx: float
    dy: float
    dyaw: float


class EgoHistory:
    """The ego states of the last ``horizon_ns`` (at most ``capacity``), for the motion over a gap.

    Each state is kept as its motion ``(t_ns, speed, yaw rate)``, the yaw rate
    derived once on arrival.
    """

    def __init__(self, horizon_ns: int, wheelbase: float, capacity: int = 100_000):
        self._states: list[tuple[int, float, float]] = []
        self._horizon_ns = horizon_ns
        self._wheelbase = wheelbase
        self._capacity = capacity

    def clear(self) -> None:
        self._states.clear()

    def state_key(self) -> tuple[int, ...]:
        """The stamps of the ego states kept (rvmon.monitor.engine.Monitor.state_key)."""
        return tuple(t_ns for t_ns, _, _ in self._states)

    def add(self, event: EgoEvent) -> None:
        states, rate = self._states, event.yaw_rate
        if rate is None:  # yaw_rate(), inlined: one call per ego state
            rate = event.speed * math.tan(event.steering_angle) / self._wheelbase
        states.append((event.t_ns, event.speed, rate))
        # Keep one state older than the horizon: it is in force at the start of the oldest gap.
        horizon = event.t_ns - self._horizon_ns
        while len(states) > 1 and states[1][0] <= horizon:
            del states[0]
        if len(states) > self._capacity:
            del states[: len(states) - self._capacity]

    def yaw_rate(self, state: EgoEvent) -> float:
        if state.yaw_rate is not None:
            return state.yaw_rate
        return state.speed * math.tan(state.steering_angle) / self._wheelbase

    def shift(self, t0_ns: int, t1_ns: int) -> Shift:
        """The vehicle's motion from ``t0_ns`` to ``t1_ns`` (``t0_ns <= t1_ns``)."""
        states = self._states
        if t1_ns <= t0_ns or not states:
            return Shift(max(0, t1_ns - t0_ns), 0.0, 0.0, 0.0)
        return Shift(t1_ns - t0_ns, *kernel.impl.shift(states, t0_ns, t1_ns, STRAIGHT_TURN))

    def moved(self, rows: list[tuple], motion: list | None, t0_ns: int, t1_ns: int) -> tuple[Shift, list[tuple]]:
        """The shift from ``t0_ns`` to ``t1_ns`` and object rows moved by it (:meth:`Mover.move` per row;
        ``motion`` per row ``(vx, vy, given_distance)``, or None when all are static: ObjectList.motion)."""
        if self._states and t0_ns < t1_ns:
            dx, dy, dyaw, moved = kernel.impl.align(self._states, t0_ns, t1_ns, STRAIGHT_TURN, rows, motion)
            return Shift(t1_ns - t0_ns, dx, dy, dyaw), moved
        shift = self.shift(t0_ns, t1_ns)
        move = Mover(shift).move
        if motion is None:
            return shift, [move(row, None, None, False) for row in rows]
        return shift, [move(row, vx, vy, given) for row, (vx, vy, given) in zip(rows, motion, strict=True)]


class Mover:
    """Moves object rows (distance, x, y, width, height, confidence) by one :class:`Shift`."""

    __slots__ = ("_cos", "_dx", "_dy", "_gap", "_sin")

    def __init__(self, shift: Shift):
        self._gap = shift.gap_ns / 1e9
        self._dx, self._dy = shift.dx, shift.dy
        self._cos, self._sin = math.cos(shift.dyaw), math.sin(shift.dyaw)

    def move(self, row: tuple, vx: float | None, vy: float | None, given_distance: bool) -> tuple:
        """The row at the evaluation time: predicted over the gap when it has a velocity, then seen from the moved vehicle."""
        return kernel.reference.move(row, vx, vy, given_distance, self._gap, self._dx, self._dy, self._cos, self._sin)
