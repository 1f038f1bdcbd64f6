"""The AI Perception Validator: one-to-one matching inside the ROI, thresholds, traces."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rvmon

from .conftest import obj, verdict_after
from .helpers import examples

P = "pedestrian"


def comparison(verdict):
    """The verdict's one comparison, as written to JSON (docs/formats.md)."""
    (c,) = verdict.to_dict()["trace"]["comparisons"]
    return c


def test_both_empty_is_consistent(monitor):
    assert verdict_after(monitor, [], []).verdict.value == "consistent"


def test_objects_outside_the_roi_do_not_matter(monitor):
    v = verdict_after(monitor, [], [obj("l1", 2.1, 0.05)])
    assert v.verdict.value == "consistent"
    assert comparison(v)["inside"] == [0, 0]


def test_object_inside_seen_by_one_sensor_only_is_inconsistent(monitor):
    v = verdict_after(monitor, [], [obj("l1", 1.2, 0.05)])
    assert v.verdict.value == "inconsistent"
    (u,) = comparison(v)["unmatched"]
    assert (u["source"], u["id"], u["zone"], u["nearest"]) == ("lidar", "l1", "focus", None)
    assert "camera list has no object" in u["reason"]


def test_agreeing_pair_inside_is_consistent_with_differences(monitor):
    v = verdict_after(monitor, [obj("c1", 1.2, 0.05)], [obj("l1", 1.25, 0.05, width=0.35)])
    assert v.verdict.value == "consistent"
    c = comparison(v)
    (m,) = c["pairs"]
    assert m == {"ids": ["c1", "l1"], "zones": ["focus", "focus"]}  # lean: ids and zones
    largest = {x["attribute"]: x for x in c["largest"]}
    assert largest["position"]["difference"] == pytest.approx(0.05)
    assert largest["width"]["difference"] == pytest.approx(0.05)
    assert (largest["width"]["limit"], largest["width"]["spec_line"], largest["width"]["pair"]) == (0.1, 21, ["c1", "l1"])


def test_a_full_trace_has_every_pairs_differences(model_car_spec):
    monitor = rvmon.compile(model_car_spec, trace="full")
    v = verdict_after(monitor, [obj("c1", 1.2, 0.05)], [obj("l1", 1.25, 0.05, width=0.35)])
    (m,) = comparison(v)["pairs"]
    assert m["ids"] == ["c1", "l1"]
    assert m["difference"]["position"] == pytest.approx(0.05)
    assert m["difference"]["width"] == pytest.approx(0.05)


def test_a_red_verdict_always_has_every_pairs_differences(monitor):
    camera = [obj("c1", 1.20, 0.00), obj("c2", 1.20, 0.10)]
    v = verdict_after(monitor, camera, [obj("l1", 1.20, 0.05)])
    assert v.verdict.value == "inconsistent"
    (m,) = comparison(v)["pairs"]
    assert set(m["difference"]) == {"distance", "position", "width", "height"}


@pytest.mark.parametrize(
    ("change", "attribute", "limit", "spec_line"),
    [
        ({"height": 1.06}, "height", 0.15, 22),
        ({"width": 0.41}, "width", 0.10, 21),
        ({"x": 1.5}, "distance", 0.15, 19),
        ({"distance": 1.0}, "distance", 0.15, 19),
    ],
)
def test_each_threshold_is_enforced_and_cited(monitor, change, attribute, limit, spec_line):
    lidar = obj("l1", 1.2, 0.05) | change
    v = verdict_after(monitor, [obj("c1", 1.2, 0.05)], [lidar])
    assert v.verdict.value == "inconsistent"
    violations = {x["attribute"]: x for u in comparison(v)["unmatched"] for x in u["nearest"]["violations"]}
    assert attribute in violations
    assert violations[attribute]["limit"] == pytest.approx(limit)
    assert violations[attribute]["spec_line"] == spec_line
    assert violations[attribute]["excess"] == pytest.approx(violations[attribute]["difference"] - limit, abs=1e-6)


def test_position_threshold_is_euclidean(monitor):
    # same distance from the origin, but 0.3 m apart laterally: distance agrees, position does not
    v = verdict_after(monitor, [obj("c1", 1.2, 0.15)], [obj("l1", 1.2, -0.15)])
    assert v.verdict.value == "inconsistent"
    violations = {x["attribute"] for u in comparison(v)["unmatched"] for x in u["nearest"]["violations"]}
    assert violations == {"position"}


def test_threshold_boundary_is_inclusive(monitor):
    # exactly 0.15 m apart in height (1.05 - 0.90): at most 0.15 m holds
    v = verdict_after(monitor, [obj("c1", 1.2, 0.0, height=0.90)], [obj("l1", 1.2, 0.0, height=1.05)])
    assert v.verdict.value == "consistent"


def test_class_must_be_equal(monitor):
    v = verdict_after(monitor, [obj("c1", 1.2, 0.0, cls="car")], [obj("l1", 1.2, 0.0)])
    assert v.verdict.value == "inconsistent"
    (u, *_) = comparison(v)["unmatched"]
    (violation,) = u["nearest"]["violations"]
    assert violation == {"attribute": "class", "values": {"camera": "car", "lidar": "pedestrian"}, "spec_line": 18}


def test_class_synonyms_and_case(model_car_text):
    text = model_car_text.replace("hazard H-01", 'classes:\n  treat "car" and "vehicle" as the same class\nhazard H-01')
    monitor = rvmon.compile(rvmon.parse_spec(text, "syn.rv"))
    assert verdict_after(monitor, [obj("c1", 1.2, 0.0, cls="Vehicle")], [obj("l1", 1.2, 0.0, cls="car")]).verdict.value == "consistent"
    assert verdict_after(monitor, [obj("c1", 1.2, 0.0, cls="truck")], [obj("l1", 1.2, 0.0, cls="car")]).verdict.value == "inconsistent"


def test_matching_is_one_to_one(monitor):
    # two camera pedestrians next to each other, one lidar pedestrian compatible with both
    camera = [obj("c1", 1.20, 0.00), obj("c2", 1.20, 0.10)]
    v = verdict_after(monitor, camera, [obj("l1", 1.20, 0.05)])
    assert v.verdict.value == "inconsistent"
    c = comparison(v)
    assert len(c["pairs"]) == 1
    (u,) = c["unmatched"]
    assert u["source"] == "camera"
    assert "matched to another object" in u["reason"]
    assert u["nearest"]["violations"] == []


def test_matching_finds_the_assignment_a_greedy_choice_would_miss(monitor):
    # c1 is compatible with l1 and l2, c2 only with l1: only c1-l2, c2-l1 covers both
    camera = [obj("c1", 1.20, 0.00), obj("c2", 1.20, -0.20)]
    lidar = [obj("l1", 1.20, -0.05), obj("l2", 1.20, 0.20)]
    v = verdict_after(monitor, camera, lidar)
    assert v.verdict.value == "consistent"
    pairs = {tuple(m["ids"]) for m in comparison(v)["pairs"]}
    assert pairs == {("c1", "l2"), ("c2", "l1")}


def test_partner_just_outside_the_roi_matches(monitor):
    # the focus zone ends at x = 1.68: seen just inside by the camera, just outside by the lidar
    v = verdict_after(monitor, [obj("c1", 1.66, 0.0)], [obj("l1", 1.71, 0.0)])
    assert v.verdict.value == "consistent"
    (m,) = comparison(v)["pairs"]
    assert m["zones"] == ["focus", "outside"]


def test_low_confidence_detections_are_ignored_and_listed(monitor):
    v = verdict_after(monitor, [obj("c1", 1.2, 0.0, confidence=0.29)], [])
    assert v.verdict.value == "consistent"
    (ignored,) = v.trace.ignored
    assert (ignored.source, ignored.id, ignored.confidence, ignored.floor, ignored.spec_line) == ("camera", "c1", 0.29, 0.3, 23)
    # exactly at the floor is kept
    assert verdict_after(monitor, [obj("c1", 1.2, 0.0, confidence=0.30)], []).verdict.value == "inconsistent"


def test_three_sources_are_compared_pairwise(model_car_text):
    text = model_car_text.replace("  ego state", "  radar object list, stale after 100 ms\n  ego state").replace(
        "using camera and lidar", "using camera, lidar and radar"
    )
    monitor = rvmon.compile(rvmon.parse_spec(text, "three.rv"))
    monitor.feed({"kind": "ego", "t": 0.0, "speed": 0.0, "steering_angle": 0.0})
    monitor.feed({"kind": "objects", "source": "camera", "t": 0.01, "objects": [obj("c1", 1.2, 0.0)]})
    monitor.feed({"kind": "objects", "source": "lidar", "t": 0.02, "objects": [obj("l1", 1.2, 0.0)]})
    (v,) = monitor.feed({"kind": "objects", "source": "radar", "t": 0.03, "objects": []})
    assert v.verdict.value == "inconsistent"
    assert [c.sources for c in v.trace.comparisons] == [("camera", "lidar"), ("camera", "radar"), ("lidar", "radar")]


def test_long_lists_take_the_vectorised_zone_path(monitor):
    # 100 objects per list (beyond VECTORISE_FROM): the same verdicts as for the short lists
    from rvmon.monitor.objects import VECTORISE_FROM

    far = [obj(f"f{i}", 5.0 + 0.1 * i, -3.0 + 0.05 * i, cls="car") for i in range(99)]
    assert len(far) + 1 > VECTORISE_FROM
    camera = [obj("c1", 1.2, 0.0), *far]
    lidar = [obj("l1", 1.22, 0.01), *[o | {"id": "g" + o["id"]} for o in far]]
    assert verdict_after(monitor, camera, lidar).verdict.value == "consistent"
    v = verdict_after(monitor, camera, [obj("l1", 1.6, 0.3), *far])
    assert v.verdict.value == "inconsistent"
    assert {u["id"] for u in comparison(v)["unmatched"]} == {"c1", "l1"}


def test_a_trace_number_is_rounded_one_way_wherever_it_appears(monitor):
    """0.2734275 m is written 0.273427 both as the nearest candidate's difference and as its violation's,
    and the excess is the difference shown minus the limit shown (docs/formats.md)."""
    v = verdict_after(monitor, [obj("c1", 1.2, 0.05, width=0.3)], [obj("l1", 1.2, 0.05, width=0.3 + 0.2734275)])
    (unmatched, *_) = comparison(v)["unmatched"]
    nearest = unmatched["nearest"]
    (violation,) = [x for x in nearest["violations"] if x["attribute"] == "width"]
    assert nearest["difference"]["width"] == violation["difference"] == round(0.3 + 0.2734275 - 0.3, 6)
    assert violation["excess"] == round(violation["difference"] - violation["limit"], 6)


@settings(max_examples=examples(200), deadline=None)
@given(st.floats(0.05, 3.0), st.floats(0.0, 0.1), st.floats(0.0, 0.3))
def test_every_trace_difference_is_the_rounded_difference(model_car_spec, width, dw, dh):
    """Pairs, largest differences and nearest candidates, compiled or not, all round with round(x, 6)."""
    monitor = rvmon.compile(model_car_spec)
    camera, lidar = obj("c1", 1.2, 0.05, width=width, height=0.9), obj("l1", 1.2, 0.05, width=width + dw, height=0.9 + dh)
    v = verdict_after(monitor, [camera], [lidar])
    c = comparison(v)
    want_w, want_h = round(abs(width + dw - width), 6), round(abs(0.9 + dh - 0.9), 6)
    shown = [p["difference"] for p in c["pairs"] if "difference" in p] + [u["nearest"]["difference"] for u in c["unmatched"]]
    for d in shown:
        assert (d["width"], d["height"]) == (want_w, want_h)
    for largest in c["largest"]:
        assert largest["difference"] == {"width": want_w, "height": want_h}.get(largest["attribute"], largest["difference"])
