"""Safe Zone geometry: standstill, straight at speed, curved and reversing paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rvmon.monitor.safe_zone import CLEAR, FOCUS, OUTSIDE, SafeZone


@pytest.fixture
def zone(model_car_spec) -> SafeZone:
    return SafeZone(model_car_spec.vehicle, model_car_spec.safe_zone)


def classify(roi, *points):
    xs, ys = zip(*points, strict=True)
    return roi.classify(np.array(xs, float), np.array(ys, float)).tolist()


def test_standstill_straight_zones_as_documented(zone):
    roi = zone.region(0.0, 0.0)
    assert roi.stopping_distance == 0.0
    assert roi.clear.bounds == pytest.approx((0.48, -0.20, 0.68, 0.20))
    assert roi.focus.bounds == pytest.approx((0.68, -0.45, 1.68, 0.45))
    # boundaries belong to the zone (corners included), the clear zone wins at the seam
    assert classify(roi, (0.48, 0.0), (0.48, 0.20), (0.68, -0.20), (0.58, 0.0)) == [CLEAR] * 4
    assert classify(roi, (0.68, 0.45), (1.68, -0.45), (1.2, 0.05), (0.68, 0.30)) == [FOCUS] * 4
    assert classify(roi, (0.47, 0.0), (1.69, 0.0), (0.6, 0.21), (1.2, 0.46), (0.0, 0.0), (-0.5, 0.0)) == [OUTSIDE] * 6


def test_stopping_distance_stretches_the_clear_zone(zone):
    v = 2.0
    d = v * 0.10 + v * v / (2 * 2.0)
    roi = zone.region(v, 0.0)
    assert roi.stopping_distance == pytest.approx(d)
    assert roi.clear.bounds == pytest.approx((0.48, -0.20, 0.48 + d + 0.20, 0.20))
    assert roi.focus.bounds == pytest.approx((0.48 + d + 0.20, -0.45, 0.48 + d + 1.20, 0.45))


def test_reversing_path_starts_at_the_rear_bumper(zone):
    roi = zone.region(-1.0, 0.0)
    d = 1.0 * 0.10 + 1.0 / 4.0
    assert roi.direction == "reverse"
    assert roi.clear.bounds == pytest.approx((-0.12 - d - 0.20, -0.20, -0.12, 0.20))
    assert classify(roi, (-0.2, 0.0), (0.6, 0.0)) == [CLEAR, OUTSIDE]


def test_curved_path_follows_constant_curvature(zone):
    steering = 0.3
    k = math.tan(steering) / 0.36
    roi = zone.region(1.0, steering)
    clear_len = roi.clear_length

    # points on the centre line of the arc, starting at the front bumper (0.48, 0)
    def on_arc(s, lateral=0.0):
        x = 0.48 + math.sin(k * s) / k - lateral * math.sin(k * s)
        y = (1 - math.cos(k * s)) / k + lateral * math.cos(k * s)
        return x, y

    assert classify(roi, on_arc(0.5 * clear_len), on_arc(0.5 * clear_len, 0.199), on_arc(0.5 * clear_len, -0.199)) == [CLEAR] * 3
    assert classify(roi, on_arc(0.5 * clear_len, 0.21), on_arc(0.5 * clear_len, -0.21)) == [OUTSIDE, OUTSIDE]
    assert classify(roi, on_arc(clear_len + 0.5), on_arc(clear_len + 0.5, 0.44)) == [FOCUS, FOCUS]
    assert classify(roi, on_arc(clear_len + 0.5, 0.46), on_arc(clear_len + 1.1)) == [OUTSIDE, OUTSIDE]
    # the straight-ahead point at the same distance is outside a left-curving band
    far = on_arc(clear_len + 0.9)
    assert classify(roi, (math.hypot(*far), 0.0)) == [OUTSIDE]
    # a right turn mirrors a left turn
    mirrored = zone.region(1.0, -steering)
    x, y = on_arc(clear_len + 0.5)
    assert classify(mirrored, (x, -y)) == [FOCUS]


def test_the_roi_is_the_union_of_the_zones(zone):
    roi = zone.region(0.5, 0.2)
    assert roi.roi.area == pytest.approx(roi.clear.area + roi.focus.area, rel=1e-6)


def test_tight_turns_and_long_paths_stay_valid(zone):
    for speed, steering in ((0.0, 1.4), (6.0, 1.2), (-6.0, -1.2), (30.0, 0.01)):
        roi = zone.region(speed, steering)
        assert roi.clear.is_valid and roi.focus.is_valid
        assert not roi.clear.is_empty


def test_roi_is_cached_per_ego_state(zone):
    assert zone.region(0.5, 0.1) is zone.region(0.5, 0.1)
    assert zone.region(0.5, 0.1) is not zone.region(0.5, 0.2)
