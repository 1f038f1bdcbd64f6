"""rvmon fleet: many drives on Dask, chunked results identical to rvmon run, Parquet tables, evidence, faults."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip("distributed")
import duckdb
import pandas as pd
from distributed import Client, LocalCluster

from .fleet_drives import random_drive
from .helpers import MODEL_CAR, MODES, PASSENGER, SPECS, fleet, run_output, rvmon_cli, sized

pytestmark = pytest.mark.slow  # under the dev profile: the command lines in this process, shorter and fewer drives

SCENARIOS = SPECS / "scenarios"
RECORDINGS = SPECS / "recordings"


@pytest.mark.parametrize(
    ("spec", "chunk"), [(MODEL_CAR, "0.5"), (MODES, "0.7"), (PASSENGER, "1.5")], ids=["model car", "modes", "passenger car"]
)
def test_chunked_results_are_byte_identical_to_rvmon_run_on_every_shipped_scenario(spec, chunk, scheduler, tmp_path):
    result = fleet(str(spec), str(SCENARIOS), "-o", str(tmp_path / "out"), "--chunk", chunk, "--scheduler", scheduler, "-q")
    assert result.returncode in ((4,) if spec == MODES else (0, 3)), result.stderr  # MODES: its acceptance criteria are not met
    for drive in sorted(SCENARIOS.glob("*.jsonl")):
        produced = (tmp_path / "out" / "drives" / drive.stem / "verdicts.jsonl").read_bytes()
        assert produced == run_output(spec, drive, tmp_path), drive.name


@pytest.mark.parametrize(("spec", "chunk"), [(MODEL_CAR, "0.5"), (MODES, "0.4")], ids=["model car", "modes"])
def test_recordings_in_chunks_are_byte_identical_to_rvmon_run(spec, chunk, scheduler, tmp_path):
    """The reorder window, the ego assembly and each topic's sequence numbers are rebuilt at every chunk too."""
    drives = [*sorted(RECORDINGS.glob("ts*.mcap")), RECORDINGS / "moving_vehicle.mcap"]
    binding = SPECS / "model_car.binding.yaml"
    args = [str(spec), *map(str, drives), "-b", str(binding), "-o", str(tmp_path / "out"), "--chunk", chunk, "--scheduler", scheduler, "-q"]
    result = fleet(*args)
    assert result.returncode == (4 if spec == MODES else 0), result.stderr
    evidence = json.loads((tmp_path / "out" / "evidence.json").read_text())
    assert len(evidence["drives"]) == len(drives)
    units = [json.loads(p.read_text()) for p in (tmp_path / "out" / "cache").glob("*.json")]
    assert max(u["index"] for u in units) >= 8  # each 5 s recording really is in chunks
    for drive in drives:
        expected = run_output(spec, drive, tmp_path, "-b", str(binding))
        assert (tmp_path / "out" / "drives" / drive.stem / "verdicts.jsonl").read_bytes() == expected


def test_the_highway_recording_in_two_second_chunks_is_identical(scheduler, tmp_path):
    drive = RECORDINGS / "highway.mcap"
    result = fleet(str(PASSENGER), str(drive), "-o", str(tmp_path / "out"), "--chunk", "2", "--scheduler", scheduler, "-q")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "drives" / "highway" / "verdicts.jsonl").read_bytes() == run_output(PASSENGER, drive, tmp_path)


@pytest.mark.parametrize("chunk", ["2", "5"])
def test_long_random_drives_with_modes_and_temporal_requirements_chunk_exactly(chunk, scheduler, tmp_path):
    drives = [random_drive(tmp_path / f"random{k}.jsonl", sized(90.0, 45.0), seed=k) for k in range(2)]
    result = fleet(str(MODES), *map(str, drives), "-o", str(tmp_path / "out"), "--chunk", chunk, "--scheduler", scheduler, "-q")
    assert result.returncode == 4, result.stderr  # the cut lines are rejected, so "every drive must be complete" is not met
    assert "drive random0:" in result.stderr and "rejected" in result.stderr
    for drive in drives:
        whole = run_output(MODES, drive, tmp_path)
        assert b'"kind":"mode"' in whole and b'"kind":"rejected"' in whole  # the drive exercises modes and bad lines
        assert (tmp_path / "out" / "drives" / drive.stem / "verdicts.jsonl").read_bytes() == whole


def test_a_drive_that_cannot_be_read_is_recorded_and_the_others_complete(scheduler, tmp_path):
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"not an mcap file")
    good = SCENARIOS / "ts2_pedestrian_inside_roi.jsonl"
    out = tmp_path / "out"
    result = fleet(str(MODEL_CAR), str(good), str(broken), str(tmp_path / "gone.jsonl"), "-o", str(out), "--scheduler", scheduler, "-q")
    assert result.returncode == 3 and "Traceback" not in result.stderr
    assert "drive broken: unreadable: cannot read the drive" in result.stderr and "drive gone: unreadable" in result.stderr
    drives = pd.read_parquet(out / "fleet.parquet" / "drives.parquet").set_index("drive")
    assert drives.loc["broken", "status"] == "failed" and "cannot" in drives.loc["broken", "reason"]
    assert drives.loc["gone", "status"] == "failed" and "no such file" in drives.loc["gone", "reason"]
    assert drives.loc["ts2_pedestrian_inside_roi", "status"] == "ok"
    assert not (out / "drives" / "broken").exists()  # nothing half-written is presented
    assert len(list((out / "cache").glob("*.json"))) == 1  # only the good drive's unit is cached: a failure is tried again
    assert "broken" in (out / "report.html").read_text()


def test_tables_answer_queries_with_duckdb_and_pandas(scheduler, tmp_path):
    manifest = tmp_path / "fleet.yaml"
    manifest.write_text(
        "drives:\n"
        f"  - {{path: {SCENARIOS / 'ts2_pedestrian_inside_roi.jsonl'}, id: ts2, vehicle: AV-1, km: 0.01, weather: dry}}\n"
        f"  - {{path: {SCENARIOS / 'moving_vehicle.jsonl'}, vehicle: AV-2, date: 2026-05-01, km: 0.02, weather: rain}}\n"
    )
    out = tmp_path / "out"
    result = fleet(str(MODEL_CAR), str(manifest), "-o", str(out), "--scheduler", scheduler, "-q")
    assert result.returncode == 0, result.stderr
    verdicts = str(out / "fleet.parquet" / "verdicts" / "*.parquet")
    counts = dict(duckdb.sql(f"SELECT requirement || ' ' || verdict, count(*) FROM '{verdicts}' GROUP BY ALL").fetchall())
    expected = [
        json.loads(line)
        for name in ("ts2_pedestrian_inside_roi", "moving_vehicle")
        for line in run_output(MODEL_CAR, SCENARIOS / f"{name}.jsonl", tmp_path).splitlines()
    ]
    assert sum(counts.values()) == sum(1 for r in expected if r["kind"] == "verdict")
    episodes = pd.read_parquet(out / "fleet.parquet" / "episodes")
    red = episodes[(episodes.drive == "moving_vehicle") & (episodes.kind == "red")]
    assert len(red) == 1 and 1.2 <= red.start.iloc[0] < 1.25 and red.zone.iloc[0] == "clear" and list(red.classes.iloc[0]) == ["pedestrian"]
    drives = pd.read_parquet(out / "fleet.parquet" / "drives.parquet").set_index("drive")
    assert drives.loc["moving_vehicle", "vehicle"] == "AV-2" and drives.loc["moving_vehicle", "date"] == "2026-05-01"
    assert drives.loc["ts2", "weather"] == "dry" and drives.loc["ts2", "hours"] > 0


def test_a_manifest_error_is_located(tmp_path):
    manifest = tmp_path / "fleet.yaml"
    manifest.write_text("drives:\n  - path: a.jsonl\n    km: -3\n")
    result = fleet(str(MODEL_CAR), str(manifest), "-o", str(tmp_path / "out"))
    assert result.returncode == 2 and f"{manifest}:3:" in result.stderr and "Traceback" not in result.stderr


def test_evidence_verifies_and_a_changed_drive_is_named(scheduler, tmp_path):
    out = tmp_path / "out"
    drives = [str(SCENARIOS / f"{n}.jsonl") for n in ("ts1_pedestrian_outside_roi", "ts2_pedestrian_inside_roi", "moving_vehicle")]
    assert fleet(str(MODEL_CAR), *drives, "-o", str(out), "--scheduler", scheduler, "-q").returncode == 0
    evidence = json.loads((out / "evidence.json").read_text())
    assert len(evidence["drives"]) == 3 and len(evidence["merkle_root"]) == 64
    checked = rvmon_cli("verify", str(out), "--rerun", "2")
    assert checked.returncode == 0, checked.stderr
    assert "2 re-run byte for byte" in checked.stdout
    target = out / "drives" / "ts2_pedestrian_inside_roi" / "verdicts.jsonl"
    target.write_bytes(target.read_bytes().replace(b'"inconsistent"', b'"consistent"', 1))
    checked = rvmon_cli("verify", str(out))
    assert (
        checked.returncode == 1
        and "drive ts2_pedestrian_inside_roi: drives/ts2_pedestrian_inside_roi/verdicts.jsonl has changed" in checked.stderr
    )
    assert "moving_vehicle" not in checked.stderr


def test_a_second_run_computes_only_what_is_missing(scheduler, tmp_path):
    out = tmp_path / "out"
    first = [str(SCENARIOS / "ts1_pedestrian_outside_roi.jsonl"), str(SCENARIOS / "moving_vehicle.jsonl")]
    once = fleet(str(MODEL_CAR), *first, "-o", str(out), "--chunk", "1", "--scheduler", scheduler)
    assert once.returncode == 0 and "(0 from the cache)" in once.stderr
    first_units = int(re.search(r"(\d+) units", once.stderr).group(1))
    again = fleet(
        str(MODEL_CAR), *first, str(SCENARIOS / "ts2_pedestrian_inside_roi.jsonl"), "-o", str(out), "--chunk", "1", "--scheduler", scheduler
    )
    units = json.loads((out / "evidence.json").read_text())
    assert again.returncode == 0 and len(units["drives"]) == 3
    total, cached = (int(x) for x in re.search(r"(\d+) units \((\d+) from the cache\)", again.stderr).groups())
    assert cached == first_units and total > first_units  # only the new drive's units were computed


def test_a_killed_worker_costs_only_its_units(tmp_path):
    from rvmon.fleet.manifest import discover
    from rvmon.fleet.runner import FleetOptions, run_fleet

    drives = discover([random_drive(tmp_path / f"d{k}.jsonl", sized(40.0, 20.0), seed=10 + k) for k in range(sized(4, 3))])
    spec_text = MODES.read_text()

    def run(out, scheduler, kill=None):
        options = FleetOptions(out, 4.0, "lean", scheduler)
        return run_fleet(MODES, spec_text, None, drives, options, kill, "test")

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50) as cluster:
        undisturbed = run(tmp_path / "a", cluster.scheduler_address)
        with Client(cluster.scheduler_address) as client:
            pids = list(client.run(os.getpid).values())
        killed = threading.Event()

        def kill(stage, done, total, extra):
            if stage == "units" and done == 3 and not killed.is_set():
                killed.set()
                os.kill(pids[0], signal.SIGKILL)

        disturbed = run(tmp_path / "b", cluster.scheduler_address, kill)
    assert killed.is_set()
    assert [r["result_sha256"] for r in disturbed.rows] == [r["result_sha256"] for r in undisturbed.rows]
    assert disturbed.evidence["merkle_root"] == undisturbed.evidence["merkle_root"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_real_scheduler_and_two_workers_started_as_separate_processes(tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    processes = [
        subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"], stderr=subprocess.DEVNULL)
    ]
    try:
        for _ in range(2):
            worker = [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"]
            processes.append(subprocess.Popen(worker, stderr=subprocess.DEVNULL))
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=60)
        out = tmp_path / "out"
        drive = SCENARIOS / "degrade_and_recover.jsonl"
        result = fleet(str(MODES), str(drive), "-o", str(out), "--chunk", "1", "--scheduler", address, "-q")
        assert result.returncode == 4, result.stderr  # written; MODES's acceptance criteria are not met by 6 s
        assert (out / "drives" / drive.stem / "verdicts.jsonl").read_bytes() == run_output(MODES, drive, tmp_path)
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            process.wait(timeout=30)


def test_the_default_local_cluster_starts_and_stops_with_the_command(tmp_path):
    start = time.perf_counter()
    args = [str(MODEL_CAR), str(SCENARIOS / "ts1_pedestrian_outside_roi.jsonl"), "-o", str(tmp_path / "out"), "--workers", "1"]
    result = rvmon_cli("fleet", *args, timeout=600)  # the command's own process, whatever the profile
    assert result.returncode == 0, result.stderr
    assert "1 drives" in result.stderr and time.perf_counter() - start < 120
    assert "Dask dashboard: http://" in result.stderr


def test_a_recording_read_with_a_binding_elsewhere_re_runs_with_that_binding(scheduler, tmp_path):
    binding = tmp_path / "elsewhere.binding.yaml"
    binding.write_text((SPECS / "model_car.binding.yaml").read_text())
    out = tmp_path / "out"
    drive = str(RECORDINGS / "ts2_pedestrian_inside_roi.mcap")
    assert fleet(str(MODES), drive, "-b", str(binding), "-o", str(out), "--scheduler", scheduler, "-q").returncode == 4  # acceptance
    checked = rvmon_cli("verify", str(out), "--rerun", "1")
    assert checked.returncode == 0 and "1 re-run byte for byte" in checked.stdout, checked.stderr
    missing = fleet(str(MODES), drive, "-b", str(tmp_path / "none.yaml"), "-o", str(tmp_path / "x"), "-q")
    assert missing.returncode == 2 and "cannot read the binding" in missing.stderr and "Traceback" not in missing.stderr


@pytest.mark.parametrize(
    "extra", ['"drives": 5', '"drives": [{"id": 3}]', '"drives": [{"id": "../..", "path": "x"}]', '"x": ' + "[" * 100_000 + "]" * 100_000]
)
def test_a_fleet_record_replaced_by_other_json_is_not_verified_and_says_why(tmp_path, extra):
    (tmp_path / "evidence.json").write_text('{"kind": "rvmon fleet evidence", ' + extra + "}")
    checked = rvmon_cli("verify", str(tmp_path))
    assert checked.returncode == 1 and "NOT verified" in checked.stderr, checked.stderr
    assert "evidence.json: " in checked.stderr and "Traceback" not in checked.stderr
