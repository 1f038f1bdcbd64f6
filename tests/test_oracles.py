"""Cross-checks against independent formulations of the same semantics.

* the exact ROI test in path coordinates against shapely polygons of the zones;
* the vectorised ROI pre-test against the per-row one;
* the matching against an exhaustive search over all one-to-one matchings.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import rvmon
from rvmon.monitor.safe_zone import CLEAR, FOCUS, OUTSIDE, SafeZone

from .conftest import MODEL_CAR, ego, objects

SPEC = rvmon.load_spec(MODEL_CAR)
ZONE = SafeZone(SPEC.vehicle, SPEC.safe_zone)

speeds = st.floats(-3.0, 3.0)
steerings = st.floats(-1.2, 1.2)
points = st.lists(st.tuples(st.floats(-4.0, 6.0), st.floats(-4.0, 4.0)), min_size=1, max_size=40)


@settings(max_examples=200, deadline=None)
@given(speeds, steerings, points)
def test_exact_zone_test_agrees_with_the_polygons(speed, steering, pts):
    roi = ZONE.region(speed, steering)
    xs, ys = np.array(pts).T
    zones = roi.classify(xs, ys)
    clear, focus = roi.clear, roi.focus
    for (x, y), zone in zip(pts, zones.tolist(), strict=True):
        p = shapely.Point(x, y)
        # Arcs are chords in the polygons (error <= 0.1 mm): skip points that close to an edge.
        if min(_edge_distance(clear, p), _edge_distance(focus, p)) < 1e-3:
            continue
        in_clear, in_focus = clear.contains(p), focus.contains(p)
        expected = CLEAR if in_clear else FOCUS if in_focus else OUTSIDE
        assert zone == expected, (speed, steering, x, y)


def _edge_distance(geometry, point) -> float:
    return math.inf if geometry.is_empty else geometry.boundary.distance(point)


@settings(max_examples=200, deadline=None)
@given(speeds, steerings, points)
def test_vectorised_and_row_pre_tests_agree(speed, steering, pts):
    roi = ZONE.region(speed, steering)
    xs, ys = np.array(pts).T
    rows = [(0.0, x, y, 0.0, 0.0, 1.0) for x, y in pts]
    assert roi.classify(xs, ys).tolist() == roi.classify_rows(rows)


def _compatible(p: dict, q: dict) -> bool:
    dp, dq = math.hypot(p["x"], p["y"]), math.hypot(q["x"], q["y"])
    return (
        p["class"] == q["class"]
        and abs(dp - dq) <= 0.15 + 1e-9
        and math.hypot(p["x"] - q["x"], p["y"] - q["y"]) <= 0.25 + 1e-9
        and abs(p["width"] - q["width"]) <= 0.10 + 1e-9
        and abs(p["height"] - q["height"]) <= 0.15 + 1e-9
    )


def _exists_covering_matching(a: list[dict], b: list[dict], inside_a: set[int], inside_b: set[int]) -> bool:
    """Exhaustive search: is there a one-to-one matching covering every inside object?"""

    def search(i: int, used: frozenset[int]) -> bool:
        if i == len(a):
            return inside_b <= {j for j in used}
        options = [j for j in range(len(b)) if j not in used and _compatible(a[i], b[j])]
        if any(search(i + 1, used | {j}) for j in options):
            return True
        return i not in inside_a and search(i + 1, used)

    return search(0, frozenset())


cluster = st.fixed_dictionaries(
    {
        "class": st.sampled_from(["pedestrian", "car"]),
        "x": st.integers(14, 20).map(lambda k: k * 0.1),
        "y": st.integers(-5, 5).map(lambda k: k * 0.1),
        "width": st.sampled_from([0.3, 0.35]),
        "height": st.sampled_from([0.9, 1.0]),
        "confidence": st.just(0.9),
    }
)


@settings(max_examples=300, deadline=None)
@given(st.lists(cluster, max_size=5), st.lists(cluster, max_size=5))
def test_matching_agrees_with_exhaustive_search(a, b):
    # Objects cluster around the end of the focus zone (x = 1.68 m) so that some are
    # inside, some outside, and many have several compatible partners.
    monitor = rvmon.compile(SPEC)
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.01, *[{"id": f"c{i}", **o} for i, o in enumerate(a)]))
    (v,) = monitor.feed(objects("lidar", 0.02, *[{"id": f"l{i}", **o} for i, o in enumerate(b)]))
    roi = ZONE.region(0.0, 0.0)
    inside = lambda items: {k for k, o in enumerate(items) if roi.zone_of(o["x"], o["y"]) != OUTSIDE}  # noqa: E731
    expected = _exists_covering_matching(a, b, inside(a), inside(b))
    assert (v.verdict.value == "consistent") == expected
