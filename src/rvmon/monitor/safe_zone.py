"""The Safe Zone component: the region of interest (ROI) from the ego state.

Stopping distance ``d = v * t_r + v^2 / (2 * a_max)`` with ``v = |speed|``. The
predicted path starts at the front-bumper centre (the rear-bumper centre when
reversing) and follows the constant curvature ``tan(steering) / wheelbase``.
The clear zone is the band around the path of half-width ``width / 2 +
clear margin`` for a path length of ``d + clear length``; the focus zone
continues along the same path for ``focus length`` with its own half-width.

Arcs are polygons whose vertices lie exactly on the offset circles, with a
chord error of at most :data:`CHORD_TOLERANCE`; straight zones are exact
rectangles. Everything here depends only on the ego state, so the monitor
computes one :class:`RegionOfInterest` per ego state and reuses it.

An ego state whose ROI is not finite (a speed so large that ``v^2`` overflows,
say) has no ROI: :class:`RoiError`, which the monitor reports as ``no_data``
with the reason. NaN geometry never reaches a point test.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import TYPE_CHECKING

import msgspec

from rvmon import kernel
from rvmon.dsl import ir
from rvmon.monitor.trace import RoiSummary, ZoneExtent

if TYPE_CHECKING:
    import numpy as np
    import shapely

#: Largest distance between an arc and the polygon chord approximating it (metres).
CHORD_TOLERANCE = 1e-4
#: Zone boundaries belong to the zone; points this close (metres) to a boundary count
#: as on it, so that decimal inputs such as 0.45 m survive floating-point rounding.
BOUNDARY_TOLERANCE = 1e-9
#: Curvatures below this (1/m) are treated as a straight path.
STRAIGHT_CURVATURE = 1e-9
_MAX_SEGMENTS = 720

OUTSIDE, CLEAR, FOCUS = 0, 1, 2


class RoiError(ValueError):
    """No ROI can be computed from an ego state (a non-finite result); ``str()`` says which value."""


_TWO_PI = 2 * math.pi
ZONE_NAMES = {CLEAR: "clear", FOCUS: "focus"}


class Path(msgspec.Struct, frozen=True, gc=False):
    """A constant-curvature path in the vehicle frame, parametrised by arc length.

    Starts at (x0, 0) with heading ``heading0`` (0 forward, pi reversing) and
    signed ``curvature`` (positive turns left). On a curve the centre, radius and
    start vector are derived once, since every point test needs them: build one
    with :meth:`along` (a frozen struct, as one is made per ego state).
    """

    x0: float
    heading0: float
    curvature: float
    straight: bool
    radius: float
    centre: tuple[float, float]

    @classmethod
    def along(cls, x0: float, heading0: float, curvature: float) -> Path:
        """The path from ``(x0, 0)`` at ``heading0`` with ``curvature``, its derived values computed."""
        if abs(curvature) < STRAIGHT_CURVATURE:
            return cls(x0, heading0, curvature, True, math.inf, (math.nan, math.nan))
        centre = (x0 - math.sin(heading0) / curvature, math.cos(heading0) / curvature)
        return cls(x0, heading0, curvature, False, 1 / abs(curvature), centre)

    def pose(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Points and headings at arc lengths ``s``."""
        import numpy as np

        k = self.curvature
        if abs(k) < STRAIGHT_CURVATURE:
            heading = np.full_like(s, self.heading0)
            return self.x0 + s * math.cos(self.heading0), s * math.sin(self.heading0), heading
        heading = self.heading0 + k * s
        x = self.x0 + (np.sin(heading) - math.sin(self.heading0)) / k
        y = -(np.cos(heading) - math.cos(self.heading0)) / k
        return x, y, heading

    def band(self, s_from: float, s_to: float, half_width: float) -> shapely.Geometry:
        """The set of points within ``half_width`` of the path between two arc lengths."""
        import numpy as np
        import shapely

        if s_to <= s_from:
            return shapely.Polygon()
        k = abs(self.curvature)
        if k >= STRAIGHT_CURVATURE and k * (s_to - s_from) >= 2 * math.pi:
            return self._annulus(half_width)
        segments = 1
        if k >= STRAIGHT_CURVATURE:
            outer = 1 / k + half_width
            step = 2 * math.acos(max(-1.0, 1 - CHORD_TOLERANCE / outer))
            segments = min(_MAX_SEGMENTS, max(1, math.ceil(k * (s_to - s_from) / step)))
        s = np.linspace(s_from, s_to, segments + 1)
        x, y, heading = self.pose(s)
        nx, ny = -np.sin(heading), np.cos(heading)
        # The side towards the centre of curvature is the inner side (left on a left turn).
        side = 1.0 if self.curvature >= 0 else -1.0
        outer = np.column_stack([x - side * half_width * nx, y - side * half_width * ny])
        if k >= STRAIGHT_CURVATURE and half_width >= self.radius:
            # A turn tighter than the half-width: the inner side collapses to the centre,
            # and the far side of the vehicle sweeps a disc around it (over-approximated).
            band = shapely.union(
                _polygon(np.vstack([outer, [self.centre]])),
                shapely.Point(self.centre).buffer(half_width - self.radius, quad_segs=32),
            )
        else:
            inner = np.column_stack([x + side * half_width * nx, y + side * half_width * ny])
            band = _polygon(np.vstack([outer, inner[::-1]]))
        return band

    def _annulus(self, half_width: float) -> shapely.Geometry:
        import shapely

        radius = 1 / abs(self.curvature)
        centre = shapely.Point(self.centre)
        outer = centre.buffer(radius + half_width, quad_segs=64)
        if half_width >= radius:
            return outer
        return outer.difference(centre.buffer(radius - half_width, quad_segs=64))


def _polygon(ring: np.ndarray) -> shapely.Geometry:
    """A polygon from a ring, repaired if the ring touches itself, keeping only areas."""
    import shapely

    polygon = shapely.Polygon(ring)
    if polygon.is_valid:
        return polygon
    parts = [g for g in shapely.get_parts(shapely.make_valid(polygon)) if g.geom_type in ("Polygon", "MultiPolygon")]
    return shapely.union_all(parts)


class RegionOfInterest:
    """Clear and focus zone for one ego state.

    Points are classified exactly, in path coordinates (arc length along the
    path and lateral offset from it), which is both faster and more precise
    than a polygon test; the shapely polygons are built on first use, for the
    union, display and export.
    """

    __slots__ = (
        "_curve",
        "_description",
        "_kernel_roi",
        "_polygons",
        "_reach_squared",
        "_test",
        "clear_half_width",
        "clear_length",
        "direction",
        "focus_half_width",
        "focus_length",
        "path",
        "speed",
        "steering_angle",
        "stopping_distance",
    )

    def __init__(self, speed, steering_angle, direction, stopping_distance, path, clear_length, focus_length, clear_hw, focus_hw):
        self.speed = speed
        self.steering_angle = steering_angle
        self.direction = direction
        self.stopping_distance = stopping_distance
        self.path = path
        self.clear_length = clear_length
        self.focus_length = focus_length
        self.clear_half_width = clear_hw
        self.focus_half_width = focus_hw
        self._polygons: tuple[shapely.Geometry, shapely.Geometry] | None = None
        self._description: RoiSummary | None = None
        reach = clear_length + focus_length + max(clear_hw, focus_hw) + 1e-6
        reach_squared = self._reach_squared = reach * reach
        tol, nothing = BOUNDARY_TOLERANCE, -math.inf
        radius = path.radius
        clear_end = clear_length + tol if clear_length > 0 else nothing  # clear zone: s in [0, clear_end]
        focus_start = clear_length - tol if focus_length > 0 else math.inf  # focus zone: s in [focus_start, focus_end]
        focus_end = clear_length + focus_length + tol if focus_length > 0 else nothing
        clear_disc = clear_hw - radius + tol if clear_length > 0 else nothing  # the discs of very tight turns
        focus_disc = focus_hw - radius + tol if focus_length > 0 else nothing
        circumference = 2 * math.pi * radius
        test = (clear_end, focus_start, focus_end, clear_hw + tol, focus_hw + tol, circumference, clear_disc, focus_disc)
        self._test = test
        if path.straight:
            self._curve = compiled_curve = None
        else:
            cx, cy = path.centre
            curve = self._curve = (cx, cy, path.x0 - cx, -cy, radius, path.curvature > 0, -BOUNDARY_TOLERANCE / radius)
            # special: every point near the curve is left to zone_of, where a zone comes within a millimetre
            # of a full turn or the turn is tighter than a half-width (zone_of wraps the arc length or adds a disc)
            special = max(clear_end, focus_end) >= circumference - 1e-3 or clear_disc >= -1e-3 or focus_disc >= -1e-3
            compiled_curve = (*curve, special)
        # The tests in the form of the compiled zones (rvmon.kernel).
        self._kernel_roi = (path.x0, reach_squared, path.heading0 != 0.0, *test[:5], compiled_curve)

    def classify(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Zone of each point: 1 clear, 2 focus, 0 outside; boundaries belong to the zone.

        A vectorised pre-test discards the points out of reach of the path (most
        of a list); the few left are placed exactly with :meth:`zone_of`.
        """
        import numpy as np

        zones = np.zeros(len(x), dtype=np.int8)
        if len(x) == 0:
            return zones
        dx = x - self.path.x0
        for k in np.flatnonzero(dx * dx + y * y <= self._reach_squared).tolist():
            zones[k] = self.zone_of(float(x[k]), float(y[k]))
        return zones

    def classify_rows(self, rows: list[tuple]) -> list[int]:
        """:meth:`classify` for object rows (distance, x, y, ...), without numpy.

        For the list sizes of perception (tens of objects) a comprehension beats
        the fixed cost of numpy calls; :func:`rvmon.monitor.objects.zones_of`
        switches to the vectorised form for long lists.
        """
        zones = kernel.impl.zones(rows, self._kernel_roi)
        if -1 in zones:  # undecided by the kernel's pre-test: zone_of, the definition, decides
            zone_of = self.zone_of
            zones = [zone_of(r[1], r[2]) if z < 0 else z for z, r in zip(zones, rows, strict=True)]
        return zones

    def zone_of(self, x: float, y: float) -> int:
        """Zone of one point in the vehicle frame (exact, in path coordinates).

        Path coordinates: the arc length ``s`` of the point's nearest path point,
        its unsigned lateral offset from the path and, on a curve, its distance
        ``r`` from the centre of curvature. Behind the start ``s`` is negative
        (straight) or close to one full turn (curved), so such points fall outside
        every zone. The hot path of the monitor: everything that depends only on the
        ROI is precomputed (``_test``, ``_curve``; limits already widened by the
        boundary tolerance).
        """
        clear_end, focus_start, focus_end, clear_hw, focus_hw, circumference, clear_disc, focus_disc = self._test
        curve = self._curve
        if curve is None:
            s, offset, r = (x - self.path.x0 if self.path.heading0 == 0.0 else self.path.x0 - x), abs(y), None
        else:
            cx, cy, vx, vy, radius, left, wrap = curve
            ux, uy = x - cx, y - cy
            angle = math.atan2(vx * uy - vy * ux, vx * ux + vy * uy)
            if not left:
                angle = -angle
            if angle < wrap:
                angle += _TWO_PI
            r = math.hypot(ux, uy)
            s, offset = angle * radius, abs(r - radius)
        if s >= -BOUNDARY_TOLERANCE:
            if s <= clear_end and offset <= clear_hw:
                return CLEAR
            if r is not None and s < focus_start:
                # A path longer than one turn passes the point again, one circumference on.
                s += math.ceil((focus_start - s) / circumference) * circumference
            if focus_start <= s <= focus_end and offset <= focus_hw:
                return FOCUS
        if r is not None:
            # On a turn tighter than the half-width, the band also covers a disc around
            # the centre of curvature (an over-approximation: the safe side).
            if r <= clear_disc:
                return CLEAR
            if r <= focus_disc:
                return FOCUS
        return OUTSIDE

    def _zones(self) -> tuple[shapely.Geometry, shapely.Geometry]:
        if self._polygons is None:
            self._polygons = (
                self.path.band(0.0, self.clear_length, self.clear_half_width),
                self.path.band(self.clear_length, self.clear_length + self.focus_length, self.focus_half_width),
            )
        return self._polygons

    @property
    def clear(self) -> shapely.Geometry:
        """The clear zone as a shapely polygon."""
        return self._zones()[0]

    @property
    def focus(self) -> shapely.Geometry:
        """The focus zone as a shapely polygon."""
        return self._zones()[1]

    @property
    def roi(self) -> shapely.Geometry:
        """Clear zone union focus zone."""
        import shapely

        return shapely.union(self.clear, self.focus)

    def describe(self) -> RoiSummary:
        """A compact, exact description of the ROI for traces (it determines the zones).

        Computed once per ROI and shared by every verdict that uses it: read-only.
        """
        if self._description is None:
            self._description = self._describe()
        return self._description

    def _describe(self) -> RoiSummary:
        r6 = kernel.round6
        return RoiSummary(
            direction=self.direction,
            stopping_distance=r6(self.stopping_distance),
            path_start_x=r6(self.path.x0),
            curvature=r6(self.path.curvature),
            clear=ZoneExtent(length=r6(self.clear_length), half_width=r6(self.clear_half_width)),
            focus=ZoneExtent(length=r6(self.focus_length), half_width=r6(self.focus_half_width)),
        )


class SafeZone:
    """Computes the ROI of a vehicle; keeps a small cache keyed by (speed, steering angle)."""

    def __init__(self, vehicle: ir.Vehicle, zones: ir.SafeZone, cache_size: int = 256):
        self.vehicle = vehicle
        self.zones = zones
        self._cache: OrderedDict[tuple[float, float], RegionOfInterest] = OrderedDict()
        self._cache_size = cache_size

    def stopping_distance(self, speed: float) -> float:
        v = abs(speed)
        return v * self.vehicle.reaction_time + v * v / (2 * self.vehicle.max_deceleration)

    def region(self, speed: float, steering_angle: float) -> RegionOfInterest:
        key = (float(speed), float(steering_angle))
        cached = self._cache.get(key)
        if cached is not None:
            self._cache.move_to_end(key)
            return cached
        roi = self._compute(*key)
        self._cache[key] = roi
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return roi

    def _compute(self, speed: float, steering_angle: float) -> RegionOfInterest:
        vehicle, zones = self.vehicle, self.zones
        curvature = math.tan(steering_angle) / vehicle.wheelbase
        if speed < 0:
            path = Path.along(vehicle.rear_bumper_x, math.pi, -curvature)
            direction = "reverse"
        else:
            path = Path.along(vehicle.front_overhang, 0.0, curvature)
            direction = "forward"
        d = self.stopping_distance(speed)
        clear_length = d + zones.clear.length
        focus_length = zones.focus.length
        clear_hw = vehicle.width / 2 + zones.clear.lateral_margin
        focus_hw = vehicle.width / 2 + zones.focus.lateral_margin
        # A sum of finite values is finite, unless it overflows (then the loop finds nothing to report).
        if not math.isfinite(speed + steering_angle + curvature + d + clear_length + focus_length + clear_hw + focus_hw):
            values = (speed, steering_angle, curvature, d, clear_length, focus_length, clear_hw, focus_hw)
            for name, value in zip(_ROI_VALUES, values, strict=True):
                if not math.isfinite(value):
                    raise RoiError(
                        f"no ROI for this ego state (speed {speed:g} m/s, steering angle {steering_angle:g} rad): the {name} is {value}"
                    )
        return RegionOfInterest(speed, steering_angle, direction, d, path, clear_length, focus_length, clear_hw, focus_hw)


#: The values of an ROI that must be finite, in the order _compute checks them.
_ROI_VALUES = (
    "speed",
    "steering angle",
    "curvature",
    "stopping distance",
    "clear zone length",
    "focus zone length",
    "clear zone half-width",
    "focus zone half-width",
)
