"""rvmon run --jobs: one drive in pieces on several processes, with the bytes of one process."""

from __future__ import annotations

import io
import json
import os
import subprocess
import threading
import time
from pathlib import Path
from unittest.mock import patch

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rvmon
from rvmon.fleet import parallel_replay
from rvmon.fleet.parallel_replay import replay_file, split_points

from .conftest import ROOT
from .fleet_drives import random_drive
from .helpers import rvmon_exe
from .processes import running
from .test_back_to_back import LOADED, SCENARIOS, SLOW_OK, SPECS, drives

MODES = ROOT / "specs" / "model_car_modes.rv"


def replayed(spec, path: Path, jobs: int) -> tuple[bytes, dict, parallel_replay.FileRun]:
    out = io.BytesIO()
    run = replay_file(spec, path, out, jobs)
    return out.getvalue(), run.summary.to_dict(), run


@settings(max_examples=200, deadline=None)
@given(
    lengths=st.lists(st.integers(0, 300), min_size=1, max_size=60),
    pieces=st.integers(2, 7),
    last_newline=st.booleans(),
    block=st.sampled_from([1, 7, 4096]),
)
def test_pieces_start_at_line_starts_with_their_line_numbers(tmp_path_factory, lengths, pieces, last_newline, block):
    """Read a block at a time (blocks shorter than a line included): no line is ever read whole."""
    data = b"\n".join(b"x" * n for n in lengths) + (b"\n" if last_newline else b"")
    path = tmp_path_factory.mktemp("split") / "drive.jsonl"
    path.write_bytes(data)
    with patch.object(parallel_replay, "BLOCK", block):
        points = split_points(path, pieces)
    offsets = [offset for offset, _ in points]
    assert offsets == sorted(set(offsets)) and len(points) <= pieces - 1
    for offset, line in points:
        assert 0 < offset < len(data) and data[offset - 1 : offset] == b"\n"
        assert line == data[:offset].count(b"\n") + 1
    if len(data) >= pieces * 302:  # lines shorter than a piece: every piece gets a start
        assert len(points) == pieces - 1


@pytest.mark.parametrize("spec", SPECS, ids=lambda p: p.name)
@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda p: p.name)
def test_every_shipped_scenario_in_three_pieces_is_identical(spec, scenario):
    whole, summary, _ = replayed(LOADED[spec.name], scenario, 1)
    pieces, pieces_summary, run = replayed(LOADED[spec.name], scenario, 3)
    assert run.pieces == 3
    assert whole and pieces == whole
    assert pieces_summary == summary


@settings(max_examples=25, deadline=None, suppress_health_check=SLOW_OK)
@given(lines=drives(), spec=st.sampled_from(sorted(LOADED)), jobs=st.sampled_from([2, 3, 5]))
def test_random_drives_in_pieces_are_identical(tmp_path_factory, lines, spec, jobs):
    """Gaps, bad and blank lines, time going back, unknown sources, lists over the limit."""
    path = tmp_path_factory.mktemp("drive") / "drive.jsonl"
    path.write_bytes(b"".join(lines))
    whole, summary, _ = replayed(LOADED[spec], path, 1)
    pieces, pieces_summary, _ = replayed(LOADED[spec], path, jobs)
    assert pieces == whole
    assert pieces_summary == summary


def test_long_drives_are_taken_from_the_workers(tmp_path):
    path = random_drive(tmp_path / "drive.jsonl", 60.0, seed=3)
    whole, summary, _ = replayed(LOADED["model_car.rv"], path, 1)
    assert b'"inconsistent"' in whole and b'"no_data"' in whole and b'"kind":"rejected"' in whole
    pieces, pieces_summary, run = replayed(LOADED["model_car.rv"], path, 4)
    assert (run.pieces, run.recomputed) == (4, ())
    assert pieces == whole and pieces_summary == summary


def test_a_mode_held_from_before_the_warm_up_is_recomputed_here(tmp_path):
    """Minimal risk, entered about 5 s before the last piece starts and held: older than the warm-up horizon (2.5 s)."""
    spec = rvmon.load_spec(MODES)
    path = random_drive(tmp_path / "drive.jsonl", 60.0, seed=3)
    whole, summary, _ = replayed(spec, path, 1)
    assert b'"to":"minimal risk"' in whole
    pieces, pieces_summary, run = replayed(spec, path, 4)
    assert run.recomputed == (3,)
    assert pieces == whole and pieces_summary == summary


def _event(**fields) -> str:
    return json.dumps(fields) + "\n"


def test_a_state_older_than_the_warm_up_makes_this_process_recompute_the_piece(tmp_path):
    """The lidar delivers once, then falls silent: its stale list is part of the state (the no-data
    traces cite it), and a worker's warm-up over the last second cannot know it."""
    ped = {"id": "p", "class": "pedestrian", "x": 1.0, "y": 0.0, "width": 0.3, "height": 0.9, "confidence": 0.9}
    lines = [_event(kind="objects", source="lidar", t=0.0, objects=[ped])]
    for k in range(1, 2000):
        t = round(k * 0.02, 2)
        lines.append(_event(kind="ego", t=t, speed=0.5, steering_angle=0.0))
        lines.append(_event(kind="objects", source="camera", t=t, objects=[ped]))
    path = tmp_path / "drive.jsonl"
    path.write_text("".join(lines))
    spec = LOADED["model_car.rv"]
    whole, summary, _ = replayed(spec, path, 1)
    pieces, pieces_summary, run = replayed(spec, path, 2)
    assert run.recomputed == (1,)
    assert pieces == whole and pieces_summary == summary


def test_a_worker_whose_warm_up_has_not_settled_leaves_its_piece_to_this_process(tmp_path):
    """SR-1 consistent from the first list on: the run that the held transition 'consistent for 2 s' dates
    (its witness names when it began) is older than any warm-up, so warm-ups over the horizon and over
    twice the horizon end in different states. The worker then evaluates nothing (its core stays free);
    without a held transition the same drive is evaluated by the worker."""
    ped = {"id": "p", "class": "pedestrian", "x": 1.0, "y": 0.0, "width": 0.3, "height": 0.9, "confidence": 0.9}
    lines = []
    for k in range(1500):
        t = round(k * 0.02, 2)
        lines.append(_event(kind="ego", t=t, speed=0.5, steering_angle=0.0))
        lines += [_event(kind="objects", source=source, t=t, objects=[ped]) for source in ("camera", "lidar")]
    path = tmp_path / "drive.jsonl"
    path.write_text("".join(lines))
    [start] = split_points(path, 2)
    for spec, settled in ((rvmon.load_spec(MODES), False), (LOADED["model_car.rv"], True)):
        part = tmp_path / f"{settled}.jsonl"
        horizon = parallel_replay.warmup_ns(spec)
        result = parallel_replay._evaluate_piece(spec, "lean", str(path), start, None, horizon, str(part))
        assert (result.start_key is not None, part.exists()) == (settled, settled)
        whole, summary, _ = replayed(spec, path, 1)
        pieces, pieces_summary, run = replayed(spec, path, 2)
        assert run.recomputed == (() if settled else (1,))
        assert pieces == whole and pieces_summary == summary
    # A piece shorter than twice the longer warm-up's input is evaluated unchecked (the check would cost more than it saves).
    spec, part = rvmon.load_spec(MODES), tmp_path / "short.jsonl"
    short_end = path.read_bytes().index(b"\n", start[0] + 2000) + 1
    horizon = parallel_replay.warmup_ns(spec)
    result = parallel_replay._evaluate_piece(spec, "lean", str(path), start, short_end, horizon, str(part))
    assert result.start_key is not None and part.stat().st_size > 0


def test_workers_started_by_spawn_give_the_same_records(tmp_path, monkeypatch):
    """Where fork is not safe (other threads, or not Linux) the workers are spawned: the spec travels pickled."""
    monkeypatch.setattr(parallel_replay, "_start_method", lambda: "spawn")
    path = random_drive(tmp_path / "drive.jsonl", 20.0, seed=8)
    whole, summary, _ = replayed(LOADED["model_car.rv"], path, 1)
    pieces, pieces_summary, run = replayed(LOADED["model_car.rv"], path, 2)
    assert (run.pieces, run.recomputed) == (2, ())  # the worker's records were taken
    assert pieces == whole and pieces_summary == summary


def _failing_piece(*args):
    raise OSError("No space left on device")


def test_a_failed_worker_costs_time_not_records(tmp_path, monkeypatch):
    monkeypatch.setattr(parallel_replay, "_evaluate_piece", _failing_piece)
    monkeypatch.setattr(parallel_replay, "_start_method", lambda: "fork")  # so that the workers inherit the failure
    spec = LOADED["model_car.rv"]
    path = random_drive(tmp_path / "drive.jsonl", 20.0, seed=5)
    whole, summary, _ = replayed(spec, path, 1)
    pieces, pieces_summary, run = replayed(spec, path, 3)
    assert run.recomputed == (1, 2)
    assert pieces == whole and pieces_summary == summary


def _run(*args: str, stdin: bytes | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([rvmon_exe(), "run", *args], capture_output=True, input=stdin, timeout=300)


def test_the_command_with_jobs_writes_and_reports_what_one_process_does(tmp_path):
    path = random_drive(tmp_path / "drive.jsonl", 40.0, seed=11)
    one = _run(str(MODES), str(path), "--jobs", "1")
    three = _run(str(MODES), str(path), "--jobs", "3")
    assert one.returncode == three.returncode == 3  # the drive's cut lines are rejected
    assert one.stdout and three.stdout == one.stdout
    assert three.stderr == one.stderr  # each rejection reported in input order, then the same summary
    assert one.stderr.count(b": rejected: ") == 3


def test_jobs_that_cannot_split_the_input_are_refused(tmp_path):
    drive = ROOT / "specs" / "scenarios" / "ts1_pedestrian_outside_roi.jsonl"
    spec = str(ROOT / "specs" / "model_car.rv")
    piped = _run(spec, "-", "--jobs", "2", stdin=drive.read_bytes())
    assert piped.returncode == 2
    assert b"--jobs applies to a JSON Lines file written as JSON Lines" in piped.stderr
    explained = _run(spec, str(drive), "--jobs", "2", "--explain")
    assert explained.returncode == 2
    zero = _run(spec, str(drive), "--jobs", "0")
    assert zero.returncode == 2 and b"expected a whole number of at least 1, got '0'" in zero.stderr


def test_a_named_pipe_is_read_once_in_one_piece(tmp_path):
    drive = ROOT / "specs" / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"
    spec = str(ROOT / "specs" / "model_car.rv")
    pipe = tmp_path / "drive.fifo"
    os.mkfifo(pipe)
    writer = threading.Thread(target=pipe.write_bytes, args=(drive.read_bytes(),))
    writer.start()
    piped = _run(spec, str(pipe), "--jobs", "2")
    writer.join()
    whole = _run(spec, str(drive), "--jobs", "1")
    assert piped.returncode == whole.returncode == 0, piped.stderr
    assert piped.stdout and piped.stdout == whole.stdout


class _ClosedPipe(io.RawIOBase):
    """An output whose reader has gone (``rvmon run ... | head``)."""

    def writable(self) -> bool:
        return True

    def write(self, data) -> int:
        raise BrokenPipeError(32, "Broken pipe")


def _endless_piece(*args):
    time.sleep(600)


def test_a_closed_output_ends_the_workers_at_once(tmp_path, monkeypatch):
    """The workers are stopped, not waited for: here they would take ten minutes."""
    monkeypatch.setattr(parallel_replay, "_evaluate_piece", _endless_piece)
    monkeypatch.setattr(parallel_replay, "_start_method", lambda: "fork")
    path = random_drive(tmp_path / "drive.jsonl", 60.0, seed=2)
    workers: list = []  # exactly this replay's workers (other tests' processes may come and go meanwhile)
    stop = parallel_replay._stop_workers
    monkeypatch.setattr(parallel_replay, "_stop_workers", lambda pool: (workers.extend((pool._processes or {}).values()), stop(pool)))
    start = time.monotonic()
    with pytest.raises(BrokenPipeError):
        replay_file(LOADED["model_car.rv"], path, _ClosedPipe(), 3, scratch=tmp_path)
    assert time.monotonic() - start < 120
    assert len(workers) == 2
    for worker in workers:  # stopped, not waited for: within seconds (the executor's thread may reap one, so /proc decides)
        deadline = time.monotonic() + 10
        while running(worker.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not running(worker.pid), worker
    assert not list(tmp_path.glob(".rvmon-run-*"))
