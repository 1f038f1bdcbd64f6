"""The simulated highway (highway-env) on the passenger car's spec: nominal stretches green, every fault caught."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import rvmon

from .conftest import ROOT

SCENARIO = ROOT / "specs" / "scenarios" / "highway.jsonl"
FAULTS = json.loads((ROOT / "specs" / "scenarios" / "highway.faults.json").read_text())
SPEC = rvmon.load_spec(ROOT / "specs" / "passenger_car.rv")
#: A fault is caught by the first evaluation after it starts (lists every 33 ms and 100 ms);
#: a silent sensor once its latest list is stale (100 ms) and the next evaluation comes.
WITHIN = {"missed vehicle": 0.1, "misclassification": 0.1, "silent sensor": 0.1 + 0.1}
RECOVERY = 0.3  # after a fault ends, until the lists agree again


def verdicts(spec=SPEC) -> list[tuple[float, str]]:
    records = rvmon.compile(spec).run(rvmon.read_events(SCENARIO))
    return [(r.t, r.verdict.value) for r in records if isinstance(r, rvmon.Verdict)]


def test_the_scenario_drives_at_road_speed_with_vehicles_inside_the_roi():
    speeds = [json.loads(line)["speed"] for line in SCENARIO.read_text().splitlines() if '"kind":"ego"' in line]
    assert 20.0 <= min(speeds) and max(speeds) <= 30.0
    records = list(rvmon.compile(SPEC).run(rvmon.read_events(SCENARIO)))
    inside = [sum(c.inside) for r in records if isinstance(r, rvmon.Verdict) for c in getattr(r.trace, "comparisons", ())]
    assert inside and min(inside) >= 1


def test_nominal_stretches_are_green():
    nominal = [(t, v) for t, v in verdicts() if t > 0.2 and not any(f["start"] <= t < f["end"] + RECOVERY for f in FAULTS)]
    assert nominal and {v for _, v in nominal} == {"consistent"}


@pytest.mark.parametrize("fault", FAULTS, ids=lambda f: f"{f['kind']} at {f['start']} s")
def test_every_injected_fault_is_red_or_black_within_one_evaluation(fault):
    window = [v for t, v in verdicts() if fault["start"] <= t <= fault["start"] + WITHIN[fault["kind"]]]
    assert {"inconsistent", "no_data"} & set(window), window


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
