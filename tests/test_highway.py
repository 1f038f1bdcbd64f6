"""The simulated roads (highway-env) on the passenger car's spec: nominal stretches green, every fault caught."""

from __future__ import annotations

import functools
import json
import subprocess
import sys

import pytest

import rvmon

from .conftest import ROOT

SCENARIOS = ROOT / "specs" / "scenarios"
NAMES = ["highway", "merge"]
FAULTS = [(name, fault) for name in NAMES for fault in json.loads((SCENARIOS / f"{name}.faults.json").read_text())]
SPEC_TEXT = (ROOT / "specs" / "passenger_car.rv").read_text()
SPEC = rvmon.load_spec(ROOT / "specs" / "passenger_car.rv")
#: A fault is caught by the first evaluation after it starts (lists every 33 ms and 100 ms);
#: a silent sensor once its latest list is stale (100 ms) and the next evaluation comes.
WITHIN = {"missed vehicle": 0.1, "misclassification": 0.1, "silent sensor": 0.1 + 0.1}
RECOVERY = 0.3  # after a fault ends, until the lists agree again


@functools.cache
def verdicts(name: str) -> tuple[tuple[float, str], ...]:
    records = rvmon.compile(SPEC).run(rvmon.read_events(SCENARIOS / f"{name}.jsonl"))
    return tuple((r.t, r.verdict.value) for r in records if isinstance(r, rvmon.Verdict))


@pytest.mark.parametrize("name", NAMES)
def test_the_scenario_drives_at_road_speed_with_vehicles_inside_the_roi(name):
    lines = (SCENARIOS / f"{name}.jsonl").read_text().splitlines()
    speeds = [json.loads(line)["speed"] for line in lines if '"kind":"ego"' in line]
    assert 20.0 <= min(speeds) and max(speeds) <= 30.0
    records = list(rvmon.compile(SPEC).run(rvmon.read_events(SCENARIOS / f"{name}.jsonl")))
    inside = [sum(c.inside) for r in records if isinstance(r, rvmon.Verdict) for c in getattr(r.trace, "comparisons", ())]
    assert inside and min(inside) >= 1


@pytest.mark.parametrize("name", NAMES)
def test_the_camera_gives_whole_pixel_boxes_with_depth(name):
    camera_lists = [json.loads(line) for line in (SCENARIOS / f"{name}.jsonl").read_text().splitlines() if '"source":"camera"' in line]
    boxes = [d["box"] for event in camera_lists for d in event["boxes"]]
    assert boxes and all(float(v).is_integer() for box in boxes for v in box.values())


@pytest.mark.parametrize("name", NAMES)
def test_nominal_stretches_are_green(name):
    faults = [f for n, f in FAULTS if n == name]
    nominal = [(t, v) for t, v in verdicts(name) if t > 0.2 and not any(f["start"] <= t < f["end"] + RECOVERY for f in faults)]
    assert nominal and {v for _, v in nominal} == {"consistent"}


@pytest.mark.parametrize(("name", "fault"), FAULTS, ids=lambda f: f if isinstance(f, str) else f"{f['kind']} at {f['start']} s")
def test_every_injected_fault_is_red_or_black_within_one_evaluation(name, fault):
    window = [v for t, v in verdicts(name) if fault["start"] <= t <= fault["start"] + WITHIN[fault["kind"]]]
    assert {"inconsistent", "no_data"} & set(window), window


def test_the_image_plane_threshold_binds_on_the_road():
    """The IoU bound is checked across sensors: at 0.97 most nominal comparisons fail on the overlap alone."""
    strict = rvmon.parse_spec(SPEC_TEXT.replace("IoU of at least 0.5", "IoU of at least 0.97"), "strict.rv")
    records = [r for r in rvmon.compile(strict).run(rvmon.read_events(SCENARIOS / "highway.jsonl")) if isinstance(r, rvmon.Verdict)]
    red = [r for r in records if r.verdict.value == "inconsistent"]
    assert len(red) > len(records) / 2
    nearest = [u.nearest for r in red[:20] for c in r.trace.comparisons for u in c.unmatched if u.nearest]
    violations = {v.attribute for n in nearest for v in n.violations}
    assert violations == {"iou"}


def test_the_highway_campaign_holds(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "rvmon", "campaign", str(ROOT / "specs" / "campaigns" / "highway.yaml"), "-o", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Every cell is as expected." in result.stdout


def test_the_scenario_is_what_the_simulation_gives():
    pytest.importorskip("highway_env")
    result = subprocess.run([sys.executable, str(ROOT / "tools" / "make_highway.py"), "--check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
