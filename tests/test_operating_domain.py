"""The operating domain: checked at the clause, no_data with the reason beyond it, on every engine."""

from __future__ import annotations

import io
import math
from contextlib import nullcontext

import numpy as np
import pytest

import rvmon
from rvmon import kernel
from rvmon.calibration.propose import SPEED_BANDS, Options, speed_bands, statistics
from rvmon.dsl import ir
from rvmon.dsl.diff import diff
from rvmon.dsl.fmt import format_spec
from rvmon.evidence.bundle import canonical_spec
from rvmon.io.jsonl import parse_lines, write_records
from rvmon.io.replay import Summary, replay
from rvmon.monitor.domain import outside

from .conftest import MODEL_CAR, SPECS, ego, obj, objects
from .test_spec_language import _error, _located

TEXT = MODEL_CAR.read_text()
DOMAIN = "operating domain:\n  speed at most 3 m/s\n  steering angle at most 30 deg\n"
BARE = TEXT[: TEXT.index("# Where the model car drives")]
MODES = (SPECS / "model_car_modes.rv").read_text()


def _line_of(text: str, needle: str) -> int:
    return next(k for k, row in enumerate(text.splitlines(), start=1) if needle in row)


def _with(domain: str, base: str = BARE) -> str:
    return base + domain


def test_the_shipped_specs_state_their_domain():
    car = rvmon.load_spec(MODEL_CAR).domain
    assert car.max_speed == 3.0 and car.max_steering_angle == pytest.approx(math.radians(30))
    assert car.max_speed_line == _line_of(TEXT, "speed at most 3 m/s")
    assert rvmon.load_spec(SPECS / "passenger_car.rv").domain.max_speed == 30.0
    assert rvmon.parse_spec(BARE, "x.rv").domain is None


def test_a_spec_without_a_domain_dumps_and_hashes_as_before():
    spec = rvmon.parse_spec(BARE, "x.rv")
    assert "domain" not in ir.dump(spec)
    assert canonical_spec(spec) != canonical_spec(rvmon.parse_spec(_with(DOMAIN), "x.rv"))
    with_domain = rvmon.parse_spec(_with(DOMAIN), "x.rv")
    assert ir.dump(with_domain)["domain"]["max_speed"] == 3.0


def test_one_line_with_commas_and_units_of_its_own():
    spec = rvmon.parse_spec(_with("operating domain: speed at most 36 km/h, steering angle at most 0.5 rad\n"), "x.rv")
    assert spec.domain.max_speed == pytest.approx(10.0) and spec.domain.max_steering_angle == 0.5
    assert rvmon.parse_spec(_with("operating domain: speed at most 2 m/s\n"), "x.rv").domain.max_steering_angle is None


@pytest.mark.parametrize(
    ("clause", "needle", "where"),
    [
        ("speed at most 3 m", "wrong unit 'm': this is a length, but a speed is needed here", "m"),
        ("speed at most 3 furlongs", "unknown unit 'furlongs'", "furlongs"),
        ("speed at most 0 m/s", "0 m/s must be greater than zero", "0 m/s"),
        ("speed at most 200 m/s", "200 m/s is outside the physical range of a maximum speed", "200 m/s"),
        ("speed at most 1e999 m/s", "is not a finite number", "1e999 m/s"),
        ("speed at most 3 m/s, steering angle at most 90 deg", "outside the physical range of a maximum steering angle", "90 deg"),
        ("speed at most 3 m/s, steering angle at most 1 m/s", "wrong unit 'm/s'", "m/s"),
        ("speed at most 3 m/s\n  speed at most 4 m/s", "gives the speed twice (first on line", "speed at most 4"),
        ("steering angle at most 30 deg", "the operating domain needs a maximum speed", "operating domain"),
    ],
)
def test_located_errors_at_the_clause(clause, needle, where):
    text = _with(f"operating domain:\n  {clause}\n")
    message = _error(text)
    assert needle in message, message
    start = _line_of(text, "operating domain:")
    line = next(k for k, row in enumerate(text.splitlines(), start=1) if (k > start or "operating" in where) and where in row)
    _located(message, line, text.splitlines()[line - 1].rindex(where) + 1)


def test_a_missing_unit_names_the_dimension():
    text = _with("operating domain:\n  speed at most 3\n")
    message = _error(text)
    assert "missing unit: 3 needs its unit, e.g. 3 m/s" in message and "expected: a unit of speed" in message
    _located(message, _line_of(text, "speed at most 3"), 17)
    message = _error(_with("operating domain:\n  speed at most 3 m/s, steering angle at most 30\n"))
    assert "missing unit: 30 needs its unit, e.g. 30 deg" in message


def test_an_unknown_keyword_is_suggested():
    text = _with("operating domain:\n  sped at most 3 m/s\n")
    message = _error(text)
    assert "unknown keyword 'sped'; did you mean 'speed'?" in message
    _located(message, _line_of(text, "sped"), 3)


def test_a_domain_clause_outside_its_section_and_a_second_section():
    message = _error(BARE.replace("safe zone:\n", "safe zone:\n  speed at most 3 m/s\n"))
    assert "'speed ...' belongs inside an operating domain section, and this is not one" in message
    text = _with(DOMAIN + DOMAIN)
    message = _error(text)
    assert "duplicate 'operating domain' section (first on line" in message


def test_the_roi_must_be_defined_over_the_whole_domain():
    text = _with(DOMAIN).replace("maximum deceleration 2.0 m/s^2", "maximum deceleration 1e-310 m/s^2")
    message = _error(text)
    assert "the ROI is not defined over the whole operating domain" in message and "stopping distance is inf" in message
    _located(message, _line_of(text, "operating domain"), 1)
    # without a domain the same vehicle is accepted (its ROI fails only at run time, as no_data)
    assert rvmon.parse_spec(BARE.replace("maximum deceleration 2.0 m/s^2", "maximum deceleration 1e-310 m/s^2"), "x.rv")


def test_fmt_round_trips_the_clause():
    text = _with("operating domain: speed at most 3m/s ,steering angle at most 30deg\n")
    formatted = format_spec(text)
    assert "operating domain:\n  speed at most 3 m/s,\n  steering angle at most 30 deg\n" in formatted
    assert format_spec(formatted) == formatted
    before, after = rvmon.parse_spec(text, "x.rv").domain, rvmon.parse_spec(formatted, "x.rv").domain
    assert (after.max_speed, after.max_steering_angle) == (before.max_speed, before.max_steering_angle)


def test_diff_says_what_changed_in_the_domain():
    old, new = rvmon.parse_spec(_with(DOMAIN), "a.rv"), rvmon.parse_spec(_with(DOMAIN.replace("3 m/s", "2 m/s")), "b.rv")
    (change,) = diff(old, new)
    assert change.render() == f"operating domain: max speed 3 m/s -> 2 m/s (line {old.domain.max_speed_line})"
    (added,) = diff(rvmon.parse_spec(BARE, "a.rv"), old)
    assert added.render() == f"operating domain: added (line {old.domain.line})"


def test_outside_is_inclusive_and_fail_safe_on_nan():
    domain = rvmon.load_spec(MODEL_CAR).domain
    assert outside(domain, 3.0, math.radians(30)) is None and outside(domain, -3.0, 0.0) is None
    assert outside(None, 1e9, 1.0) is None
    line = domain.max_speed_line
    assert outside(domain, 31.2, 0.0) == f"outside the operating domain (speed 31.2 m/s > 3 m/s, spec line {line})"
    assert outside(domain, -3.5, 0.0) == f"outside the operating domain (speed -3.5 m/s < -3 m/s, spec line {line})"
    assert "steering angle -40 deg < -30 deg" in outside(domain, 0.0, math.radians(-40))
    assert outside(domain, math.nan, 0.0) is not None


def _drive(speed: float, steering: float = 0.0) -> list[dict]:
    return [
        ego(0.0, 1.0),
        objects("camera", 0.01, obj("c1", 1.0, 0.0)),
        objects("lidar", 0.02, obj("l1", 1.0, 0.0)),
        ego(0.03, speed, steering),
        objects("lidar", 0.04, obj("l1", 1.0, 0.0)),
        ego(0.05, 1.0),
        objects("lidar", 0.06, obj("l1", 1.0, 0.0)),
    ]


@pytest.mark.parametrize(("speed", "steering", "what"), [(31.2, 0.0, "speed 31.2 m/s > 3 m/s"), (1.0, 0.7, "steering angle 40.107 deg")])
def test_an_ego_state_outside_the_domain_is_no_data_with_the_reason(monitor, speed, steering, what):
    verdicts = [r for e in _drive(speed, steering) for r in monitor.feed(e) if isinstance(r, rvmon.Verdict)]
    assert [v.verdict.value for v in verdicts] == ["no_data", "consistent", "no_data", "consistent"]
    assert what in verdicts[2].trace.error and "outside the operating domain" in verdicts[2].trace.error
    assert verdicts[2].trace.ego.speed == speed  # the trace says which ego state


def test_a_tick_outside_the_domain_turns_a_green_requirement_black(monitor):
    for event in _drive(1.0)[:3]:
        monitor.feed(event)
    monitor.feed(ego(0.03, 5.0))
    (verdict,) = monitor.tick(0.035)
    assert verdict.verdict.value == "no_data" and "outside the operating domain" in verdict.trace.error


def test_temporal_requirements_are_no_data_outside_the_domain_too():
    spec = rvmon.parse_spec(MODES + DOMAIN, "modes.rv")
    monitor = rvmon.compile(spec)
    records = [r for e in _drive(31.2) for r in monitor.feed(e) if isinstance(r, rvmon.Verdict)]
    at = [r for r in records if r.t == 0.04]
    assert {r.requirement for r in at} == {"SR-1", "SR-2", "SR-3", "SR-4"}
    assert all(r.verdict.value == "no_data" and "speed 31.2 m/s" in r.trace.error for r in at)
    after = [r for r in records if r.t == 0.06 and r.requirement != "SR-1"]
    assert all(r.verdict.value == "satisfied" for r in after)


def _lines(speeds: list[float]) -> list[bytes]:
    out = []
    for k, speed in enumerate(speeds):
        t = k * 0.05
        out.append(f'{{"kind":"ego","t":{t:.3f},"speed":{speed},"steering_angle":0.0}}\n'.encode())
        out.append(f'{{"kind":"objects","source":"camera","t":{t + 0.01:.3f},"objects":[]}}\n'.encode())
        out.append(f'{{"kind":"objects","source":"lidar","t":{t + 0.02:.3f},"objects":[]}}\n'.encode())
    return out


def test_the_compiled_kernels_and_the_definitions_give_the_same_bytes(monkeypatch):
    lines = _lines([1.0, 31.2, 2.0, -4.0, 0.5, 9.0, 1.0])
    spec = rvmon.load_spec(MODEL_CAR)
    outputs = []
    for compiled in (True, False):
        with nullcontext() if compiled else kernel.python_definitions():
            out = io.BytesIO()
            write_records(replay(rvmon.compile(spec), parse_lines(lines), Summary()), out)
        outputs.append(out.getvalue())
    assert outputs[0].count(b"outside the operating domain") == 6
    assert outputs[1] == outputs[0]


def test_calibration_bins_speed_by_the_domain():
    assert speed_bands(None) == SPEED_BANDS
    bands = speed_bands(3.0)
    assert [lo for lo, _ in bands] == [0.0, 0.75, 1.5, 2.25] and bands[-1][1] > 3.0
    samples = [(0.01, 0.01, 0.0, 0.0, "car", "clear", speed, 5.0) for speed in (0.1, -0.8, 3.0)]
    by_speed = statistics(samples, Options(), 3.0)["distance"]["by_speed"]
    assert list(by_speed) == ["0-0.75 m/s", "0.75-1.5 m/s", "1.5-2.25 m/s", "2.25-3 m/s"]
    assert [entry["n"] for entry in by_speed.values()] == [1, 1, 0, 1]
    assert np.isfinite(bands[-1][1])
