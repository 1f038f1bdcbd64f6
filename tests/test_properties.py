"""Invariants of the monitor, checked on generated object lists and event streams."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

import rvmon

from .conftest import MODEL_CAR, ego, objects

# Same staleness for both lists, so that swapping their roles is a pure relabelling.
SYMMETRIC = MODEL_CAR.read_text().replace("stale after 100 ms", "stale after 250 ms")
MONITOR = rvmon.compile(rvmon.parse_spec(SYMMETRIC, "symmetric.rv"))

grid = st.integers(-20, 60).map(lambda k: k * 0.05)
lateral = st.integers(-20, 20).map(lambda k: k * 0.05)


@st.composite
def detection(draw, x=grid, y=lateral):
    return {
        "class": draw(st.sampled_from(["pedestrian", "car", "traffic_light"])),
        "x": draw(x),
        "y": draw(y),
        "width": draw(st.sampled_from([0.1, 0.3, 0.35, 0.5])),
        "height": draw(st.sampled_from([0.4, 0.9, 1.0, 1.5])),
        "confidence": draw(st.sampled_from([0.1, 0.3, 0.6, 0.95])),
    }


def named(prefix: str, items: list[dict]) -> list[dict]:
    return [{"id": f"{prefix}{i}", **item} for i, item in enumerate(items)]


lists = st.lists(detection(), max_size=6)
ego_states = st.tuples(st.floats(-2.0, 2.0), st.floats(-0.5, 0.5))


def verdict(camera: list[dict], lidar: list[dict], ego_state) -> str:
    MONITOR.reset()
    MONITOR.feed(ego(0.0, *ego_state))
    MONITOR.feed(objects("camera", 0.01, *named("c", camera)))
    (v,) = MONITOR.feed(objects("lidar", 0.02, *named("l", lidar)))
    return v.verdict.value


@settings(max_examples=300, deadline=None)
@given(lists, lists, ego_states)
def test_swapping_the_sources_never_changes_the_verdict(a, b, state):
    assert verdict(a, b, state) == verdict(b, a, state)


@settings(max_examples=300, deadline=None)
@given(lists, lists, ego_states, detection(x=st.floats(8.0, 50.0), y=st.floats(-30.0, 30.0)), st.booleans())
def test_an_object_far_outside_the_roi_never_changes_the_verdict(a, b, state, far, to_camera):
    before = verdict(a, b, state)
    after = verdict([*a, far], b, state) if to_camera else verdict(a, [*b, far], state)
    assert before == after


@settings(max_examples=300, deadline=None)
@given(lists, lists, ego_states, detection(), st.integers(0, 6), st.integers(0, 6))
def test_a_perfectly_matched_pair_never_breaks_consistency(a, b, state, pair, i, j):
    if verdict(a, b, state) == "consistent":
        assert verdict([*a[:i], pair, *a[i:]], [*b[:j], pair, *b[j:]], state) == "consistent"


@st.composite
def streams(draw):
    """Interleaved ego and object-list events with irregular gaps, in time order."""
    t, events = 0.0, []
    for _ in range(draw(st.integers(1, 25))):
        t = round(t + draw(st.sampled_from([0.0, 0.01, 0.033, 0.1, 0.2, 0.3])), 3)
        kind = draw(st.sampled_from(["ego", "camera", "lidar"]))
        if kind == "ego":
            events.append(ego(t, *draw(ego_states)))
        else:
            events.append(objects(kind, t, *named(kind[0], draw(st.lists(detection(), max_size=3)))))
    return events


@settings(max_examples=200, deadline=None)
@given(streams())
def test_never_green_without_fresh_evidence(events):
    monitor = rvmon.compile(rvmon.load_spec(MODEL_CAR))
    limits = {"camera": 0.1, "lidar": 0.25, "ego": 0.2}
    last: dict[str, float] = {}
    for event in events:
        key = event["kind"] if event["kind"] == "ego" else event["source"]
        last[key] = event["t"]
        for v in monitor.feed(event):
            fresh = all(k in last and round(event["t"] - last[k], 9) < limits[k] for k in limits)
            if not fresh:
                assert v.verdict.value == "no_data"
            else:
                assert v.verdict.value != "no_data"


@settings(max_examples=50, deadline=None)
@given(streams())
def test_replay_is_deterministic(events):
    spec = rvmon.load_spec(MODEL_CAR)
    first = [rvmon.to_json(r) for r in rvmon.compile(spec).run(events)]
    second = [rvmon.to_json(r) for r in rvmon.compile(spec).run(events)]
    assert first == second
