"""Every matching path gives the same verdicts and bytes, and the verdict the definition requires.

The paths: the window-query loop, the numpy block broadcast, the pair arrays
of long lists, and the compiled pair loop (where it is built) with lists
and with arrays. The reference is independent of all of
them: every pair tested with the documented arithmetic (``|a - b|`` and
``sqrt(dx*dx + dy*dy)``), then an exhaustive search over one-to-one
matchings for short lists, and two augmenting-path passes
(Mendelsohn-Dulmage) for long ones.
"""

from __future__ import annotations

import io
import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvmon
from rvmon import kernel
from rvmon.io.replay import Summary, replay
from rvmon.monitor import matching
from rvmon.monitor.markers import LocatedEvent
from rvmon.monitor.records import to_json_bytes

from .conftest import MODEL_CAR

SPEC = rvmon.load_spec(MODEL_CAR)
LIMITS = {"distance": 0.15, "position": 0.25, "width": 0.10, "height": 0.15}
TOLERANCE = 1e-9
#: Multiples of 0.05 m: differences land on the limits (0.15, 0.25) and just beyond them.
STEP = 0.05


@st.composite
def scene(draw):
    crowded = draw(st.booleans())
    span = 6 if crowded else 40  # grid steps: 0.3 m square, or 2 m
    small = draw(st.booleans())  # short lists reach the exhaustive reference
    n_camera, n_lidar = (
        (draw(st.integers(0, 7)), draw(st.integers(0, 7))) if small else (draw(st.integers(0, 60)), draw(st.integers(0, 60)))
    )

    def detection(prefix: str, k: int) -> dict:
        return {
            "id": f"{prefix}{k}",
            "class": draw(st.sampled_from(["pedestrian", "car"])),
            "x": round(0.9 + STEP * draw(st.integers(0, span)), 4),
            "y": round(STEP * draw(st.integers(-span // 2, span // 2)), 4),
            "width": draw(st.sampled_from([0.3, 0.4, 0.41])),
            "height": draw(st.sampled_from([0.9, 1.05, 1.06])),
            "confidence": 0.9,
        }

    camera = [detection("c", k) for k in range(n_camera)]
    lidar = [detection("l", k) for k in range(n_lidar)]
    speed = draw(st.sampled_from([0.0, 0.5, 1.0]))
    steering = draw(st.sampled_from([0.0, 0.2, -0.3]))
    return camera, lidar, speed, steering


def events(camera: list[dict], lidar: list[dict], speed: float, steering: float) -> list[dict]:
    return [
        {"kind": "ego", "t": 0.0, "speed": speed, "steering_angle": steering},
        {"kind": "objects", "source": "camera", "t": 0.01, "objects": camera},
        {"kind": "objects", "source": "lidar", "t": 0.02, "objects": lidar},
    ]


def run(stream: list[dict]) -> bytes:
    items = [LocatedEvent(k + 1, rvmon.parse_event(e)) for k, e in enumerate(stream)]
    out = io.BytesIO()
    for record in replay(rvmon.compile(SPEC, trace="full"), items, Summary()):
        out.write(to_json_bytes(record))
    return out.getvalue()


def compatible(p: dict, q: dict) -> bool:
    """The documented check of one pair, written out independently."""
    dp, dq = math.sqrt(p["x"] * p["x"] + p["y"] * p["y"]), math.sqrt(q["x"] * q["x"] + q["y"] * q["y"])
    dx, dy = p["x"] - q["x"], p["y"] - q["y"]
    return (
        p["class"] == q["class"]
        and abs(dp - dq) <= LIMITS["distance"] + TOLERANCE
        and math.sqrt(dx * dx + dy * dy) <= LIMITS["position"] + TOLERANCE
        and abs(p["width"] - q["width"]) <= LIMITS["width"] + TOLERANCE
        and abs(p["height"] - q["height"]) <= LIMITS["height"] + TOLERANCE
    )


def covering_matching_exists(camera, lidar, inside_c: set[int], inside_l: set[int]) -> bool:
    edges = {i: [j for j, q in enumerate(lidar) if compatible(p, q)] for i, p in enumerate(camera)}
    if len(camera) <= 7 and len(lidar) <= 7:
        # exhaustive: every one-to-one assignment of camera objects to lidar objects or to nothing
        def search(i: int, used: frozenset[int]) -> bool:
            if i == len(camera):
                return inside_l <= used
            if any(search(i + 1, used | {j}) for j in edges[i] if j not in used):
                return True
            return i not in inside_c and search(i + 1, used)

        return search(0, frozenset())
    reverse = {j: [i for i in edges if j in edges[i]] for j in range(len(lidar))}
    return _saturates(inside_c, edges) and _saturates(inside_l, reverse)  # Mendelsohn-Dulmage


def _saturates(rows: set[int], edges: dict[int, list[int]]) -> bool:
    partner: dict[int, int] = {}

    def augment(i: int, seen: set[int]) -> bool:
        for j in edges.get(i, ()):
            if j not in seen:
                seen.add(j)
                if j not in partner or augment(partner[j], seen):
                    partner[j] = i
                    return True
        return False

    return all(augment(i, set()) for i in sorted(rows))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(scene())
def test_every_path_agrees_with_the_definition(case):
    camera, lidar, speed, steering = case
    stream = events(camera, lidar, speed, steering)
    compiled = run(stream)  # the compiled pair loop where it is built (rvmon.kernel)
    defaults = (matching.VECTORISE_PAIRS, matching.ARRAY_PAIRS, matching.KERNEL_CANDIDATES)
    try:
        with kernel.python_definitions():
            loop = run(stream)  # the kernel's Python definitions
            matching.KERNEL_CANDIDATES = -1  # past the kernel: the window query, its loop and numpy blocks
            matching.VECTORISE_PAIRS, matching.ARRAY_PAIRS = 10**9, 10**9
            window_loop = run(stream)
            matching.VECTORISE_PAIRS = 0
            numpy_blocks = run(stream)
            matching.ARRAY_PAIRS = 0
            arrays = run(stream)
        compiled_arrays = run(stream)
    finally:
        matching.VECTORISE_PAIRS, matching.ARRAY_PAIRS, matching.KERNEL_CANDIDATES = defaults
    assert window_loop == loop
    assert numpy_blocks == loop
    assert arrays == loop
    assert compiled == loop
    assert compiled_arrays == loop

    # the verdict the definition requires, with rvmon's zones (tested against the geometry elsewhere)
    monitor = rvmon.compile(SPEC)
    *_, verdict = [r for e in stream for r in monitor.feed(e)]
    roi = monitor.safe_zone.region(speed, steering)
    inside_c = {k for k, o in enumerate(camera) if roi.zone_of(o["x"], o["y"])}
    inside_l = {k for k, o in enumerate(lidar) if roi.zone_of(o["x"], o["y"])}
    expected = covering_matching_exists(camera, lidar, inside_c, inside_l)
    assert verdict.verdict.value == ("consistent" if expected else "inconsistent")
