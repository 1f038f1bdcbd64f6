"""A spec never compiles to a check that cannot fail: every such spec is a located error,
and what is merely suspicious is a located warning."""

from __future__ import annotations

import pytest

import rvmon
from rvmon.dsl.loader import parse_spec_with_warnings
from rvmon.monitor.events import parse_event

from .conftest import MODEL_CAR, SPECS, ego, obj, objects
from .helpers import rvmon_cli

TEXT = MODEL_CAR.read_text()
MODES = (SPECS / "model_car_modes.rv").read_text()


def _variant(old: str, new: str, text: str = TEXT) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def _error(text: str) -> str:
    with pytest.raises(rvmon.SpecError) as info:
        rvmon.parse_spec(text, "bad.rv")
    return str(info.value)


def _line_of(text: str, needle: str) -> int:
    return next(k for k, line in enumerate(text.splitlines(), start=1) if needle in line)


def test_a_requirement_without_hazard_is_a_located_error():
    text = _variant(" mitigates H-01:\n  the perception", ":\n  the perception")
    message = _error(text)
    line = _line_of(text, "requirement SR-1")
    assert message.startswith(f"bad.rv:{line}:13: error: requirement SR-1 mitigates no hazard"), message
    assert "expected: 'requirement SR-1" in message


def test_without_a_hazard_a_pedestrian_never_matches_a_car_because_it_never_compiles():
    text = _variant(" mitigates H-01:\n  the perception", ":\n  the perception")
    with pytest.raises(rvmon.SpecError):
        rvmon.parse_spec(text)
    # and with the hazard, the pair of the issue is inconsistent
    monitor = rvmon.compile(rvmon.parse_spec(TEXT))
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.01, obj("c1", 1.0, 0.0, cls="pedestrian")))
    (v,) = monitor.feed(objects("lidar", 0.02, obj("l1", 1.5, 0.4, cls="car")))
    assert v.verdict.value == "inconsistent"


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ("reaction time 0.10 s", "reaction time 1e999 s", "1e999 s is not a finite number"),
        ("reaction time 0.10 s", "reaction time 11 s", "outside the physical range of a reaction time"),
        ("length 0.60 m", "length 1e306 km", "1e306 km is not a finite number"),
        ("length 0.60 m", "length 51 m", "outside the physical range of a vehicle length"),
        ("maximum deceleration 2.0 m/s^2", "maximum deceleration 0 m/s^2", "must be greater than zero"),
        ("extends 0.20 m beyond the stopping", "extends 1e999 m beyond the stopping", "not a finite number"),
        ("extends 0.20 m beyond the stopping", "extends 0 m beyond the stopping", "0 m must be greater than zero"),
        ("extends 1.00 m beyond the clear", "extends 0 m beyond the clear", "0 m must be greater than zero"),
        ("0.05 m to each side", "1e999 m to each side", "not a finite number"),
        ("width 0.30 m", "width 1e999 m", "not a finite number"),
        ("position may differ by at most 0.25 m", "position may differ by at most 1e999 m", "not a finite number"),
        ("position may differ by at most 0.25 m", "position may differ by at most 2 km", "outside the physical range of a threshold"),
        ("stale after 250 ms", "stale after 0 ms", "0 ms must be greater than zero"),
        ("stale after 250 ms", "stale after 1e999 ms", "not a finite number"),
        ("stale after 250 ms", "stale after 2 h", "unknown unit"),
        ("stale after 250 ms", "stale after 61 s", "outside the physical range of a staleness limit"),
        ("confidence below 0.30", "confidence below 1.5", "outside [0, 1]"),
        ("confidence below 0.30", "confidence below 1e999", "outside [0, 1]"),
    ],
)
def test_every_quantity_is_finite_and_physical_at_its_position(old, new, needle):
    text = _variant(old, new)
    message = _error(text)
    line = _line_of(text, new)
    number = next(word for word in new.split() if word[0].isdigit())  # the quantity's number: where the caret goes
    column = text.splitlines()[line - 1].index(new) + new.index(number) + 1
    assert needle in message, message
    assert message.startswith(f"bad.rv:{line}:"), message
    if "unknown unit" not in needle:
        assert f"bad.rv:{line}:{column}:" in message, message


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ("for at most 200 ms", "for at most 1e300 s", "outside the physical range of a duration"),
        ("for at most 200 ms", "for at most 1e999 s", "not a finite number"),
        ("silent for more than 300 ms", "silent for more than 1e999 ms", "not a finite number"),
        ("while speed is above 0.5 m/s", "while speed is above 1e999 m/s", "not a finite number"),
        ("while speed is above 0.5 m/s", "while speed is above 200 m/s", "outside the physical range of a speed"),
        ("at most 3 times", "at most 1e999 times", "whole number"),
        ("at most 3 times", "at most 1e300 times", "whole number"),
        ("with priority 1", "with priority 1e999", "priority 1e999 must be a whole number"),
        ("with priority 1", "with priority 0", "must be a whole number from 1"),
        ("consistent for 2 s", "consistent for 1e999 s", "not a finite number"),
    ],
)
def test_temporal_and_mode_quantities_are_finite_and_physical(old, new, needle):
    text = _variant(old, new, MODES)
    message = _error(text)
    assert needle in message, message
    assert message.startswith(f"bad.rv:{_line_of(text, new)}:"), message


@pytest.mark.parametrize("formula", ["true", "p or not p", "not false", "historically true", "(q -> q) and once true"])
def test_a_tautological_formula_is_refused(formula):
    formula = formula.replace("p", "consistent(SR-1)").replace("q", "silent(lidar)")
    text = MODES + f'requirement SR-9 "Always fine" mitigates H-01:\n  formula "{formula}"\n'
    message = _error(text)
    assert "requirement SR-9 can never be violated" in message, message
    assert message.startswith(f"bad.rv:{_line_of(text, 'formula')}:"), message


@pytest.mark.parametrize("formula", ["consistent(SR-1)", "prev true", "once[10 ms, 1 s] true", "speed > 1 -> consistent(SR-1)"])
def test_a_formula_that_some_trace_falsifies_is_accepted(formula):
    spec = rvmon.parse_spec(MODES + f'requirement SR-9 "Falsifiable" mitigates H-01:\n  formula "{formula}"\n')
    assert spec.temporal[-1].id == "SR-9"


def test_warnings_are_located_and_do_not_stop_compilation():
    text = TEXT + 'hazard H-02 "Unused" ASIL A:\n  class must be equal\n'
    spec, warnings = parse_spec_with_warnings(text, "w.rv")
    [warning] = warnings
    line = _line_of(text, "hazard H-02")
    assert warning.startswith(f"w.rv:{line}:8: warning: hazard H-02 is mitigated by no requirement"), warning
    assert "^^^^" in warning
    assert [h.id for h in spec.hazards] == ["H-01", "H-02"]


def test_a_mode_control_that_never_reacts_is_a_warning():
    text = _variant(
        "from nominal to degraded when SR-2 is violated with priority 1", "from degraded to degraded when SR-2 is violated", MODES
    )
    text = _variant(
        "from nominal to degraded when SR-4 is violated with priority 2", "from degraded to nominal when SR-4 is violated", text
    )
    text = _variant("from any mode to minimal risk when SR-3 is violated", "from degraded to minimal risk when SR-3 is violated", text)
    text = _variant("  from degraded to nominal when SR-1 has been consistent for 2 s\n", "", text)
    with pytest.raises(rvmon.SpecError, match="can never be reached"):
        rvmon.parse_spec(text)  # a mode that can never be entered stays an error
    text = _variant("modes nominal, degraded and minimal risk", "modes nominal", MODES)
    text = "\n".join(line for line in text.splitlines() if not line.strip().startswith("from")) + "\n"
    text = text.replace("  initially nominal\n", "  initially nominal\n  from nominal to nominal when SR-3 is violated\n")
    _, warnings = parse_spec_with_warnings(text, "m.rv")
    assert any("the initial mode 'nominal' can never be left" in w for w in warnings), warnings


def test_check_prints_warnings_and_strict_makes_them_errors(tmp_path):
    path = tmp_path / "w.rv"
    path.write_text(TEXT + 'hazard H-02 "Unused" ASIL A:\n  class must be equal\n')
    lenient = rvmon_cli("check", str(path))
    assert lenient.returncode == 0 and "warning: hazard H-02 is mitigated by no requirement" in lenient.stderr
    strict = rvmon_cli("check", "--strict", str(path))
    assert strict.returncode == 2 and "--strict makes them errors" in strict.stderr
    assert rvmon_cli("check", "--strict", str(MODEL_CAR)).returncode == 0


def test_every_shipped_spec_is_warning_free():
    for path in SPECS.glob("*.rv"):
        assert parse_spec_with_warnings(path.read_text(), str(path))[1] == [], path


def test_the_issue_reproducer_reaction_time_infinity_no_longer_turns_ts2_green():
    message = _error(_variant("reaction time 0.10 s", "reaction time 1e999 s"))
    assert "not a finite number" in message
    events = [parse_event(e) for e in (ego(0.0), objects("lidar", 0.01, obj("l1", 1.2, 0.0)), objects("camera", 0.02))]
    monitor = rvmon.compile(rvmon.parse_spec(TEXT))
    assert [r.verdict.value for e in events for r in monitor.feed(e)][-1] == "inconsistent"
