"""The fault campaign of the self-test: the known answers come from an independent brute-force
evaluator (tests/oracle.py), rvmon reproduces them line by line, and no fault turns a verdict green."""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvmon
from rvmon.evidence import selftest
from rvmon.evidence.faults import FAULTS, Fault, inject

from . import oracle
from .conftest import MODEL_CAR, SPECS

SPEC = rvmon.load_spec(MODEL_CAR)
ANSWERS = json.loads((SPECS / "selftest" / "fault_answers.json").read_text())


def test_the_oracle_reads_the_same_numbers_as_the_spec():
    assert {s.name: s.stale_after_ns for s in SPEC.sources} == oracle.STALE_NS
    v = SPEC.vehicle
    assert (v.length, v.width, v.front_overhang, v.reaction_time, v.max_deceleration) == (
        oracle.LENGTH, oracle.WIDTH, oracle.FRONT, oracle.REACTION, oracle.DECELERATION,
    )  # fmt: skip
    z = SPEC.safe_zone
    assert (z.clear.length, z.clear.lateral_margin, z.focus.length, z.focus.lateral_margin) == (
        oracle.CLEAR_LENGTH, oracle.CLEAR_MARGIN, oracle.FOCUS_LENGTH, oracle.FOCUS_MARGIN,
    )  # fmt: skip
    (hazard,) = SPEC.hazards
    assert {t.attribute: t.limit for t in hazard.thresholds} == oracle.LIMITS and hazard.confidence_floor == oracle.FLOOR


@pytest.mark.parametrize(("name", "scenario", "fault"), [c[:3] for c in selftest.FAULT_CASES], ids=[c[0] for c in selftest.FAULT_CASES])
def test_each_known_answer_is_the_oracles_and_rvmon_reproduces_it(name, scenario, fault):
    lines = selftest.faulty_lines(scenario, fault)
    expected = oracle.outcomes(lines)
    assert ANSWERS[name] == expected, "specs/selftest/fault_answers.json is stale: run tools/make_fault_answers.py"
    actual = selftest.line_outcomes(SPEC, lines)
    assert actual == expected
    assert selftest.false_greens(expected, actual) == 0


def test_every_fault_kind_is_in_the_campaign_and_changes_its_drive():
    assert {fault.kind for _, _, fault, _ in selftest.FAULT_CASES} == set(FAULTS)
    for _, scenario, fault, _ in selftest.FAULT_CASES:
        nominal = selftest.faulty_lines(scenario, Fault("dropped", "radar"))  # a fault that hits nothing
        assert selftest.faulty_lines(scenario, fault) != nominal


def test_the_campaign_exercises_every_outcome():
    joined = "".join(ANSWERS.values())
    assert {"c", "i", "n", "r"} <= set(joined)


def test_inject_leaves_its_input_alone_and_refuses_unknown_faults():
    events = [{"kind": "ego", "t": 1.5, "speed": 0.0, "steering_angle": 0.0}]
    assert inject(events, Fault("nan_ego", "ego", 1.0, 2.0, 1e200)) == [{**events[0], "speed": 1e200}]
    assert events[0]["speed"] == 0.0
    with pytest.raises(ValueError, match="unknown fault 'melted'"):
        Fault("melted")


def test_a_monitor_that_ignored_staleness_would_be_caught(monkeypatch):
    """The campaign can fail: with staleness off, dropped lists would be green."""
    monkeypatch.setattr(rvmon.dsl.ir.Source, "stale_after_ns", property(lambda self: 10**15))
    spec = rvmon.load_spec(MODEL_CAR)
    name, scenario, fault, _ = selftest.FAULT_CASES[0]
    actual = selftest.line_outcomes(spec, selftest.faulty_lines(scenario, fault))
    assert selftest.false_greens(ANSWERS[name], actual) > 0


faults = st.builds(
    Fault,
    kind=st.sampled_from(FAULTS),
    source=st.sampled_from(["camera", "lidar"]),
    start=st.integers(0, 40).map(lambda k: k / 10),
    end=st.integers(5, 50).map(lambda k: k / 10),
    magnitude=st.sampled_from([0.004, 0.03, 0.12, 0.26, 1.0, -0.5, 1e200]),
    seed=st.integers(0, 1000),
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["ts1", "ts2", "ts3"]), st.lists(faults, min_size=1, max_size=3))
def test_rvmon_agrees_with_the_oracle_under_random_fault_combinations(scenario, combination):
    events = [json.loads(line) for line in selftest.faulty_lines(scenario, Fault("dropped", "radar"))]
    for fault in combination:
        if fault.kind == "nan_ego" and fault.magnitude < 1e100:
            fault = Fault("nan_ego", fault.source, fault.start, fault.end, 1e200)
        events = inject(events, fault)
    lines = [json.dumps(e) for e in events]
    expected, actual = oracle.outcomes(lines), selftest.line_outcomes(SPEC, lines)
    assert actual == expected
