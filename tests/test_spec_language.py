"""The spec language: what parses, what it means, and how errors are reported."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

import rvmon
from rvmon.units import Dimension, UnitError, to_si

from .conftest import MODEL_CAR


def test_shipped_spec_has_the_issue_values(model_car_spec):
    v = model_car_spec.vehicle
    assert (v.length, v.width, v.wheelbase, v.front_overhang) == (0.60, 0.30, 0.36, 0.48)
    assert (v.reaction_time, v.max_deceleration) == (0.10, 2.0)
    assert {s.name: s.stale_after for s in model_car_spec.sources} == {"camera": 0.1, "lidar": 0.25, "ego": 0.2}
    z = model_car_spec.safe_zone
    assert (z.clear.length, z.clear.lateral_margin, z.focus.length, z.focus.lateral_margin) == (0.2, 0.05, 1.0, 0.3)
    (h,) = model_car_spec.hazards
    assert (h.id, h.asil, h.confidence_floor) == ("H-01", "B", 0.3)
    assert {t.attribute: t.limit for t in h.thresholds} == {"distance": 0.15, "position": 0.25, "width": 0.10, "height": 0.15}
    (r,) = model_car_spec.requirements
    assert (r.id, r.mitigates, r.sources) == ("SR-1", ("H-01",), ("camera", "lidar"))


def test_ir_records_spec_lines(model_car_spec, model_car_text):
    lines = model_car_text.splitlines()
    (h,) = model_car_spec.hazards
    for threshold in h.thresholds:
        assert lines[threshold.line - 1].strip().startswith(threshold.attribute)
    assert "class must be equal" in lines[h.class_equal_line - 1]
    assert "confidence below" in lines[h.confidence_floor_line - 1]


@pytest.mark.parametrize(
    ("value", "unit", "dimension", "si"),
    [
        (15, "cm", Dimension.LENGTH, 0.15),
        (150, "mm", Dimension.LENGTH, 0.15),
        (100, "ms", Dimension.TIME, 0.1),
        (36, "km/h", Dimension.SPEED, 10.0),
        (2, "m/s^2", Dimension.ACCELERATION, 2.0),
        (180, "deg", Dimension.ANGLE, math.pi),
    ],
)
def test_units_convert_to_si(value, unit, dimension, si):
    assert to_si(value, unit, dimension) == pytest.approx(si)


def test_wrong_dimension_is_refused():
    with pytest.raises(UnitError, match="wrong unit 'ms'"):
        to_si(1, "ms", Dimension.LENGTH)


RICH = """
# comments are allowed anywhere
spec "Rich" version 2.1.3
vehicle "car":
  length 4.5 m width 180 cm wheelbase 2700 mm rear axle to front bumper 3.6 m
  reaction time 200 ms maximum deceleration 6 m/s^2
sources:
  camera object list, stale after 100 ms
  lidar object list, stale after 0.25 s
  radar object list, stale after 80 ms
  ego state, stale after 50 ms
safe zone:
  clear zone extends 50 cm beyond the stopping distance, 10 cm to each side
  focus zone extends 5 m beyond the clear zone, 1 m to each side
classes:
  treat "car" and "vehicle" as the same class
  treat "Truck", "lorry" and "VEHICLE" as the same class
hazard H-01 "Missed obstacle" ASIL D:
  class must be equal
  distance may differ by at most 50 cm
hazard H-02 "Mis-sized obstacle" ASIL QM:
  width may differ by at most 0.3 m
  distance may differ by at most 0.3 m
  ignore detections with confidence below 0.5
requirement SR-1 "Camera and lidar agree" mitigates H-01 and H-02:
  the perception system must always consistently detect the objects located
  inside the region of interest using camera and lidar
requirement SR-2 "All three agree" mitigates H-01:
  the environment and self-perception system must always consistently detect the objects
  located inside the region of interest using camera, lidar and radar
"""


def test_several_sources_hazards_requirements_and_synonyms():
    spec = rvmon.parse_spec(RICH, "rich.rv")
    assert spec.version == "2.1.3"
    assert spec.vehicle.width == pytest.approx(1.8)
    assert spec.vehicle.wheelbase == pytest.approx(2.7)
    assert spec.safe_zone.clear.length == pytest.approx(0.5)
    assert [r.id for r in spec.requirements] == ["SR-1", "SR-2"]
    assert spec.requirements[1].sources == ("camera", "lidar", "radar")
    # synonym groups merge transitively through "vehicle"; names compare case-insensitively
    assert spec.class_synonyms == {"lorry": "car", "truck": "car", "vehicle": "car"}


def test_strictest_threshold_binds_across_hazards():
    spec = rvmon.parse_spec(RICH, "rich.rv")
    rule = rvmon.compile(spec).requirements[0].rule
    assert rule.limits[0] == pytest.approx(0.3)  # distance: min(0.5, 0.3)
    assert rule.limits[2] == pytest.approx(0.3)  # width from H-02
    assert rule.class_equal_line is not None
    assert rule.confidence_floor == 0.5


def _error(text: str) -> str:
    with pytest.raises(rvmon.SpecError) as info:
        rvmon.parse_spec(text, "bad.rv")
    return str(info.value)


def _variant(model_car_text: str, old: str, new: str) -> str:
    assert old in model_car_text
    return model_car_text.replace(old, new, 1)


def _located(message: str, line: int, column: int) -> None:
    assert message.startswith(f"bad.rv:{line}:{column}: error: "), message
    rows = message.splitlines()
    assert rows[2].strip().startswith("^"), message
    assert rows[2].index("^") - 2 == column - 1, message


def test_unknown_keyword_points_at_it_and_suggests(model_car_text):
    message = _error(_variant(model_car_text, "wheelbase 0.36 m", "wheelbse 0.36 m"))
    line = model_car_text.splitlines().index("  wheelbase 0.36 m,") + 1
    _located(message, line, 3)
    assert "unknown keyword 'wheelbse'" in message
    assert "did you mean 'wheelbase'" in message
    assert "expected:" in message


def test_missing_unit(model_car_text):
    message = _error(_variant(model_car_text, "width 0.30 m,", "width 0.30,"))
    assert "missing unit: 0.30 needs its unit, e.g. 0.30 m" in message
    assert "expected: a unit of length" in message
    _located(message, 5, 9)  # at the number, not at what follows it


@pytest.mark.parametrize(
    ("old", "new", "suggestion"),
    [
        ("stale after 250 ms", "stale after 250", "250 ms"),
        ("maximum deceleration 2.0 m/s^2", "maximum deceleration 2.0", "2.0 m/s^2"),
        ("position may differ by at most 0.25 m", "position may differ by at most 0.25", "0.25 m"),
        ("reaction time 0.10 s", "reaction time 0.10", "0.10 s"),
    ],
)
def test_a_missing_unit_at_the_end_of_a_line_is_reported_at_the_number(model_car_text, old, new, suggestion):
    text = _variant(model_car_text, old, new)
    message = _error(text)
    line = next(k for k, row in enumerate(text.splitlines(), start=1) if row.endswith(new) or new + "," in row)
    column = text.splitlines()[line - 1].index(new) + len(new) - len(new.split()[-1]) + 1
    assert f"missing unit: {new.split()[-1]} needs its unit, e.g. {suggestion}" in message, message
    _located(message, line, column)


def test_wrong_unit(model_car_text):
    message = _error(_variant(model_car_text, "stale after 250 ms", "stale after 250 m"))
    assert "wrong unit 'm'" in message and "time" in message
    _located(message, 12, 38)
    assert "expected: a time unit: s, ms" in message


def test_unknown_unit(model_car_text):
    message = _error(_variant(model_car_text, "0.15 m\n  position", "0.15 meters\n  position"))
    assert "unknown unit 'meters'" in message
    assert "expected: a length unit: m, cm, mm, km" in message


def test_duplicate_id(model_car_text):
    extra = '\nhazard SR-1 "clash" ASIL A:\n  class must be equal\n'
    message = _error(model_car_text + extra)
    assert "duplicate id 'SR-1'" in message
    assert "first declared on line 24" in message


def test_requirement_naming_undeclared_source(model_car_text):
    message = _error(_variant(model_car_text, "using camera and lidar", "using camera and lidr"))
    assert "undeclared source 'lidr'; did you mean 'lidar'?" in message
    _located(message, 26, 60)


def test_requirement_naming_undeclared_hazard(model_car_text):
    message = _error(_variant(model_car_text, "mitigates H-01:", "mitigates H-02:"))
    assert "undeclared hazard 'H-02'" in message
    assert "expected: one of the declared hazards: H-01" in message


def test_every_problem_is_reported_in_line_order(model_car_text):
    text = _variant(model_car_text, "stale after 250 ms", "stale after 250 m")
    text = _variant(text, "using camera and lidar", "using camera and sonar")
    message = _error(text)
    assert message.index("wrong unit") < message.index("undeclared source 'sonar'")


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ("  ego state, stale after 200 ms\n", "", "needs the ego state"),
        ("  lidar object list, stale after 250 ms\n", "", "at least two object-list sources"),
        ("using camera and lidar", "using camera and camera", "named twice"),
        ("using camera and lidar", "using camera and ego", "ego state is not an object list"),
        (" wheelbase 0.36 m,", "", "the vehicle is missing: wheelbase"),
        ("ignore detections with confidence below 0.30", "ignore detections with confidence below 1.30", "outside [0, 1]"),
        ("maximum deceleration 2.0 m/s^2", "maximum deceleration 0 m/s^2", "must be greater than zero"),
        ("  focus zone extends 1.00 m beyond the clear zone, 0.30 m to each side\n", "", "no focus zone"),
        ("width may differ by at most 0.10 m", "width may differ by at most 0.10 m\n  width may differ by at most 0.2 m", "given twice"),
        ('hazard H-01 "Undetected or misclassified obstacle in the driving path" ASIL B', 'hazard H-01 "x" ASIL E', "an ASIL"),
        ("version 1.0", "", "'vehicle' cannot appear here"),
    ],
)
def test_other_located_errors(model_car_text, old, new, needle):
    text = model_car_text.replace(old, new, 1)
    assert text != model_car_text
    message = _error(text)
    assert needle in message
    assert message.startswith("bad.rv:")


def test_keyword_prefix_is_reported_as_the_whole_word(model_car_text):
    message = _error(_variant(model_car_text, "camera object list", "camera objects list"))
    assert "unknown keyword 'objects'; did you mean 'object'?" in message
    _located(message, 11, 10)


def test_spec_is_never_evaluated_as_python(tmp_path):
    # A title that would do something if it were ever evaluated stays inert text.
    text = MODEL_CAR.read_text().replace('"Model car perception consistency"', '"__import__(\\"os\\").system(\\"touch pwned\\")"')
    spec = rvmon.parse_spec(text, "x.rv")
    assert spec.name == '__import__("os").system("touch pwned")'
    assert not (tmp_path / "pwned").exists()


def test_check_cli_exit_codes(tmp_path, model_car_text):
    ok = subprocess.run([sys.executable, "-m", "rvmon", "check", str(MODEL_CAR)], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert "requirement SR-1" in ok.stdout
    bad = tmp_path / "bad.rv"
    bad.write_text(model_car_text.replace("0.36 m", "0.36"))
    result = subprocess.run([sys.executable, "-m", "rvmon", "check", str(bad)], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.startswith(f"{bad}:6:")
    assert "Traceback" not in result.stderr
    missing = subprocess.run([sys.executable, "-m", "rvmon", "check", str(tmp_path / "nope.rv")], capture_output=True, text=True)
    assert missing.returncode == 2
    assert "cannot read the spec" in missing.stderr and "Traceback" not in missing.stderr
    binary = tmp_path / "binary.rv"
    binary.write_bytes(b"spec \xff\xfe")
    result = subprocess.run([sys.executable, "-m", "rvmon", "check", str(binary)], capture_output=True, text=True)
    assert result.returncode == 2 and "not valid UTF-8" in result.stderr
