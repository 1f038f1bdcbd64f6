"""The batch engine gives the streaming engine's records, byte for byte."""

from __future__ import annotations

import io
import subprocess
from unittest.mock import patch

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvmon
from rvmon.io.jsonl import parse_lines, write_records
from rvmon.io.replay import Summary, replay
from rvmon.monitor import batch, native
from rvmon.monitor.records import append_json_line

from .conftest import ROOT
from .helpers import rvmon_exe

SPECS = [ROOT / "specs" / "model_car.rv", ROOT / "specs" / "model_car_modes.rv"]
SCENARIOS = sorted((ROOT / "specs" / "scenarios").glob("*.jsonl"))
RECORDINGS = sorted((ROOT / "specs" / "recordings").glob("*.mcap"))
LOADED = {path.name: rvmon.load_spec(path) for path in SPECS}


def both(spec, lines: list[bytes], monkeypatch, chunk: int = 512) -> tuple[bytes, bytes, dict, dict]:
    """The streaming engine's records, and the batch engine's on the Python definitions: where the
    compiled comparison is built, the batch engine prepares nothing (rvmon.monitor.batch), so its
    columnar passes run only on the definitions."""
    monkeypatch.setattr(batch, "CHUNK_ITEMS", chunk)
    outputs, summaries = [], []
    for engine in ("stream", "batch"):
        summary, out = Summary(), io.BytesIO()
        with monkeypatch.context() as patch:
            if engine == "batch":
                patch.setattr(native, "kernel", None)
            write_records(replay(rvmon.compile(spec), parse_lines(lines), summary, engine=engine), out)
        outputs.append(out.getvalue())
        summaries.append(summary.to_dict())
    return outputs[0], outputs[1], summaries[0], summaries[1]


@pytest.mark.parametrize("spec", SPECS, ids=lambda p: p.name)
@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda p: p.name)
@pytest.mark.parametrize("chunk", [1, 37, 512])
def test_every_shipped_scenario(spec, scenario, chunk, monkeypatch):
    stream, batched, summary_stream, summary_batch = both(LOADED[spec.name], scenario.read_bytes().splitlines(True), monkeypatch, chunk)
    assert stream and batched == stream
    assert summary_batch == summary_stream


@pytest.mark.parametrize("recording", RECORDINGS, ids=lambda p: p.name)
def test_every_shipped_recording(recording, tmp_path):
    """Through the command line, the ROS 2 reader and its reorder window included."""
    outputs = []
    for engine in ("stream", "batch"):
        out = tmp_path / f"{engine}.jsonl"
        spec, binding = ROOT / "specs" / "model_car_modes.rv", ROOT / "specs" / "model_car.binding.yaml"
        if recording.name == "highway.mcap":
            spec, binding = ROOT / "specs" / "passenger_car.rv", ROOT / "specs" / "passenger_car.binding.yaml"
        command = [rvmon_exe(), "run", str(spec), str(recording), "--binding", str(binding), "--engine", engine, "-o", str(out), "-q"]
        result = subprocess.run(command, capture_output=True, text=True)
        assert result.returncode in (0, 3), result.stderr
        outputs.append(out.read_bytes())
    assert outputs[0] and outputs[1] == outputs[0]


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


SLOW_OK = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture]


@settings(max_examples=60, deadline=None, suppress_health_check=SLOW_OK)
@given(lines=drives(), spec=st.sampled_from(sorted(LOADED)), chunk=st.sampled_from([1, 7, 64, 512]))
def test_random_drives(monkeypatch, lines, spec, chunk):
    stream, batched, summary_stream, summary_batch = both(LOADED[spec], lines, monkeypatch, chunk)
    assert batched == stream
    assert summary_batch == summary_stream


@settings(max_examples=200, deadline=None)
@given(
    states=st.lists(
        st.tuples(st.sampled_from([0.0, 0.3, 1.0, -0.8, 4.0]), st.sampled_from([0.0, 0.05, -0.4, 1.2, -1.5])), min_size=1, max_size=5
    ),
    points=st.lists(st.tuples(st.integers(-150, 400), st.integers(-300, 300), st.integers(0, 4)), max_size=60),
)
def test_the_vectorised_zone_pass_is_zone_of_point_for_point(states, points):
    """Points on a centimetre grid land on zone boundaries; tight turns and reversing included."""
    import numpy as np

    from rvmon.monitor.safe_zone import classify_many

    safe_zone = rvmon.compile(LOADED["model_car.rv"]).safe_zone
    rois = [safe_zone.region(speed, steering) for speed, steering in states]
    x = np.array([px / 100 for px, _, _ in points], dtype=np.float64)
    y = np.array([py / 100 for _, py, _ in points], dtype=np.float64)
    which = np.array([k % len(rois) for _, _, k in points], dtype=np.intp)
    zones = classify_many(rois, x, y, which).tolist()
    assert zones == [rois[w].zone_of(float(a), float(b)) for a, b, w in zip(x, y, which, strict=True)]


@pytest.mark.skipif(native.kernel is None, reason="the compiled loops are not built")
def test_where_the_compiled_comparison_is_built_nothing_is_prepared(monkeypatch):
    """The compiled comparison beats any prepared pass; the columnar passes serve the Python definitions."""
    chunk = list(parse_lines(SCENARIOS[0].read_bytes().splitlines(True)))
    monitor = rvmon.compile(LOADED["model_car.rv"])
    batch.prepare(monitor, chunk)
    assert not monitor._prepared and not monitor._prebuilt
    monkeypatch.setattr(native, "kernel", None)
    batch.prepare(monitor, chunk)
    assert monitor._prepared and monitor._prebuilt


@pytest.mark.skipif(native.kernel is None, reason="the compiled loops are not built")
def test_where_nothing_is_prepared_the_batch_engine_takes_the_input_as_it_comes():
    """No chunk is held: each record is out before the next input item is read (on the definitions, a chunk is)."""
    items = list(parse_lines(SCENARIOS[0].read_bytes().splitlines(True)))
    pulled = 0

    def counted():
        nonlocal pulled
        for item in items:
            pulled += 1
            yield item

    records = replay(rvmon.compile(LOADED["model_car.rv"]), counted(), Summary(), engine="batch")
    first = next(records)
    assert first.trigger["line"] == pulled  # the line that triggered it is the last one read
    with patch.object(native, "kernel", None):
        pulled = 0
        next(replay(rvmon.compile(LOADED["model_car.rv"]), counted(), Summary(), engine="batch"))
        assert pulled == min(len(items), batch.CHUNK_ITEMS)


@pytest.mark.parametrize("scenario", SCENARIOS[:3], ids=lambda p: p.name)
def test_an_evidence_run_sees_the_records_of_the_streaming_engine(scenario, monkeypatch):
    """rvmon evidence and campaign run their inputs with the batch engine; on the Python definitions it
    prepares chunks columnar, and every observer still gets the streaming engine's records, in order."""
    from rvmon.evidence import run as evidence_run

    spec = LOADED["model_car_modes.rv"]
    seen: list[bytes] = []

    def observe(record, monitor):
        buffer = bytearray()
        append_json_line(record, buffer)
        seen.append(bytes(buffer))

    solved = []
    solve = batch._solve
    monkeypatch.setattr(batch, "_solve", lambda monitor, jobs: solved.append(len(jobs)) or solve(monitor, jobs))
    monkeypatch.setattr(native, "kernel", None)
    monkeypatch.setattr(batch, "CHUNK_ITEMS", 37)
    run = evidence_run.run_input(spec, scenario, [observe])
    assert sum(solved) > 0  # comparisons were prepared columnar
    out = io.BytesIO()
    write_records(replay(rvmon.compile(spec), parse_lines(scenario.read_bytes().splitlines(True)), Summary()), out)
    assert seen and b"".join(seen) == out.getvalue()
    assert run.summary.lines == len(scenario.read_bytes().splitlines())
