"""Back to back: the compiled kernels give the Python definitions' records, byte for byte, on whole drives.

The Python code is the definition (docs/semantics.md); the compiled kernels are what runs. Every shipped
scenario under every shipped spec, and random drives with gaps, bad lines, blank lines, time going
back, unknown sources and lists over the capacity, run both ways: records and accounting must agree.
"""

from __future__ import annotations

import io
from contextlib import nullcontext

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvmon
from rvmon import kernel
from rvmon.io.jsonl import parse_lines, write_records
from rvmon.monitor.stream import Summary, drive

from .helpers import ROOT, examples

SPECS = [ROOT / "specs" / "model_car.rv", ROOT / "specs" / "model_car_modes.rv"]
SCENARIOS = sorted((ROOT / "specs" / "scenarios").glob("*.jsonl"))
LOADED = {path.name: rvmon.load_spec(path) for path in SPECS}
SLOW_OK = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture]

pytestmark = pytest.mark.skipif(kernel.compiled is None, reason="the compiled kernels are not built: nothing to compare")


def both(spec, lines: list[bytes], monkeypatch) -> tuple[tuple[bytes, dict], tuple[bytes, dict]]:
    """(records, accounting) of the compiled kernels, then of the Python definitions."""
    runs = []
    for compiled in (True, False):
        summary, out = Summary(), io.BytesIO()
        with nullcontext() if compiled else kernel.python_definitions():
            write_records(drive(rvmon.compile(spec), parse_lines(lines), summary), out)
        runs.append((out.getvalue(), summary.to_dict()))
    return runs[0], runs[1]


@pytest.mark.parametrize("spec", SPECS, ids=lambda p: p.name)
@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda p: p.name)
def test_every_shipped_scenario(spec, scenario, monkeypatch):
    compiled, reference = both(LOADED[spec.name], scenario.read_bytes().splitlines(True), monkeypatch)
    assert compiled[0] and compiled == reference


def _object(k: int, draw) -> str:
    x = draw(st.integers(50, 200)) / 100
    y = draw(st.integers(-50, 50)) / 100
    kind = draw(st.sampled_from(["pedestrian", "car"]))
    return f'{{"id": "o{k}", "class": "{kind}", "x": {x}, "y": {y}, "width": 0.3, "height": 0.9, "confidence": 0.8}}'


@st.composite
def drives(draw):
    """Drives with gaps (stale inputs), bad lines, blank lines, time going back, unknown sources, long lists."""
    lines, t = [], 0
    for _ in range(draw(st.integers(1, 120))):
        t += draw(st.sampled_from([0, 1, 5, 20, 40, 150, 400])) * 1_000_000
        kind = draw(st.sampled_from(["ego", "camera", "lidar", "camera", "lidar", "bad", "blank", "back", "radar", "long"]))
        if kind == "ego":
            speed, steering = draw(st.sampled_from([0.0, 0.6, 1.0, -0.5])), draw(st.sampled_from([0.0, 0.1, -0.25]))
            lines.append(f'{{"kind": "ego", "t_ns": {t}, "speed": {speed}, "steering_angle": {steering}}}\n')
        elif kind in ("camera", "lidar", "radar", "back", "long"):
            source = {"back": "camera", "long": "lidar"}.get(kind, kind)
            stamp = max(0, t - 10**9) if kind == "back" else t
            n = 1001 if kind == "long" else draw(st.integers(0, 8))
            objects = ", ".join(_object(k, draw) for k in range(n))
            lines.append(f'{{"kind": "objects", "source": "{source}", "t_ns": {stamp}, "objects": [{objects}]}}\n')
        elif kind == "bad":
            lines.append('{"kind": "objects", "source": "camera", "t": "soon"}\n')
        else:
            lines.append("\n")
    return [line.encode() for line in lines]


@settings(max_examples=examples(60), deadline=None, suppress_health_check=SLOW_OK)
@given(lines=drives(), spec=st.sampled_from(sorted(LOADED)))
def test_random_drives(monkeypatch, lines, spec):
    compiled, reference = both(LOADED[spec], lines, monkeypatch)
    assert compiled == reference
