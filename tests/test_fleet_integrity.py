"""rvmon fleet: results that cannot be laundered or lost, and reports and exits that never overstate (issue 29)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")
import duckdb
import pandas as pd

from .helpers import MODEL_CAR, MODES, SPECS, fleet, run_output, rvmon_cli

pytestmark = pytest.mark.slow  # under the dev profile: the command lines in this process

SCENARIOS = SPECS / "scenarios"
TS2 = SCENARIOS / "ts2_pedestrian_inside_roi.jsonl"


def temporary_files(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.name.endswith(".tmp")]


# ---- the cache -------------------------------------------------------------------------------------


def test_an_edited_cache_entry_is_computed_again_and_said(scheduler, tmp_path):
    out = tmp_path / "out"
    args = [str(MODEL_CAR), str(TS2), "-o", str(out), "--chunk", "2", "--scheduler", scheduler, "-q"]
    assert fleet(*args).returncode == 0
    part = next(p for p in (out / "cache").glob("*.jsonl") if b'"inconsistent"' in p.read_bytes())
    part.write_bytes(part.read_bytes().replace(b'"inconsistent"', b'"consistent"', 1))
    checked = rvmon_cli("verify", str(out))  # the entry the results were made of no longer matches
    assert checked.returncode == 1 and f"cache entry {part.stem[:16]}" in checked.stderr, checked.stderr
    again = fleet(*args)
    assert again.returncode == 0, again.stderr
    assert f"cache entry {part.stem[:16]}" in again.stderr and "computed again" in again.stderr
    assert (out / "drives" / TS2.stem / "verdicts.jsonl").read_bytes() == run_output(MODEL_CAR, TS2, tmp_path)
    checked = rvmon_cli("verify", str(out))
    assert checked.returncode == 0, checked.stderr


def test_a_cache_entry_without_its_records_is_computed_again(scheduler, tmp_path):
    out = tmp_path / "out"
    args = [str(MODEL_CAR), str(TS2), "-o", str(out), "--chunk", "2", "--scheduler", scheduler, "-q"]
    assert fleet(*args).returncode == 0
    for part in (out / "cache").glob("*.jsonl"):
        part.unlink()
    for _ in range(2):  # and stays healthy
        again = fleet(*args)
        assert again.returncode == 0 and "its records file is missing" in again.stderr, again.stderr
        assert (out / "drives" / TS2.stem / "verdicts.jsonl").read_bytes() == run_output(MODEL_CAR, TS2, tmp_path)
        for part in (out / "cache").glob("*.jsonl"):
            part.unlink()


def test_the_cache_key_is_the_content_not_the_paths(tmp_path):
    from rvmon.fleet.work import RunContext, Unit

    spec = MODEL_CAR.read_text()
    here = RunContext(spec, "/a/spec.rv", "binding", "/a/b.yaml", "lean", "1")
    there = RunContext(spec, "/elsewhere/other.rv", "binding", "/c/d.yaml", "lean", "1")
    assert here.digest() == there.digest()
    assert here.digest() != RunContext(spec + "\n", "/a/spec.rv", "binding", "/a/b.yaml", "lean", "1").digest()
    unit = Unit("a", "/x/a.jsonl", "jsonl", 0, 1, 0, None, 1, 5, "f" * 64)
    moved = Unit("b", "/y/b.jsonl", "jsonl", 0, 1, 0, None, 1, 5, "f" * 64)
    assert unit.key(here.digest()) == moved.key(there.digest())
    assert unit.key(here.digest()) != Unit("a", "/x/a.jsonl", "jsonl", 0, 1, 0, None, 1, 5, "e" * 64).key(here.digest())


def test_drives_with_the_same_bytes_share_a_cache_entry_and_both_complete(scheduler, tmp_path):
    copy = tmp_path / "copy.jsonl"
    copy.write_bytes(TS2.read_bytes())
    out = tmp_path / "out"
    result = fleet(str(MODEL_CAR), str(TS2), str(copy), "-o", str(out), "--scheduler", scheduler)
    assert result.returncode == 0, result.stderr
    expected = run_output(MODEL_CAR, TS2, tmp_path)
    assert (out / "drives" / "copy" / "verdicts.jsonl").read_bytes() == expected
    assert (out / "drives" / TS2.stem / "verdicts.jsonl").read_bytes() == expected
    assert len(list((out / "cache").glob("*.json"))) == 1


# ---- stamps the reader rejects --------------------------------------------------------------------


@pytest.mark.parametrize("where", ["first", "last"])
@pytest.mark.parametrize("stamp", ["1e300", "-1e300"])
def test_a_stamp_the_reader_rejects_places_no_chunks_and_is_a_rejection(where, stamp, scheduler, tmp_path):
    bad = b'{"kind": "ego", "t": %s, "speed": 0.5, "steering_angle": 0.0}\n' % stamp.encode()
    drive = tmp_path / "huge.jsonl"
    drive.write_bytes(bad + TS2.read_bytes() if where == "first" else TS2.read_bytes() + bad)
    out = tmp_path / "out"
    result = fleet(str(MODEL_CAR), str(drive), "-o", str(out), "--scheduler", scheduler, timeout=180)
    assert result.returncode == 3, result.stderr  # as rvmon run: the line is rejected
    assert "drive huge: 1 of" in result.stderr and "exit status 3: 1 drives with rejected input" in result.stderr
    assert (out / "drives" / "huge" / "verdicts.jsonl").read_bytes() == run_output(MODEL_CAR, drive, tmp_path)


def test_chunk_placement_is_bounded_by_the_input_whatever_the_stamps(tmp_path):
    """Three lines 2^64 ns apart in chunks of 1 ns: as many boundaries as the bytes allow (a chunk is at least
    MIN_CHUNK_BYTES: three of them here), at once, in little memory."""
    from rvmon.fleet.work import MIN_CHUNK_BYTES

    drive = tmp_path / "span.jsonl"
    lines = [{"kind": "ego", "t_ns": t, "speed": 0.0, "steering_angle": 0.0} for t in (-(2**63) + 1, 0, 2**63 - 1)]
    drive.write_text("".join(json.dumps(line) + "\n" * (MIN_CHUNK_BYTES + 1) for line in lines))
    code = f"from rvmon.fleet.work import index_drive; print(len(index_drive('s', {str(drive)!r}, 1e-9).boundaries))"
    limit = "import resource; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30)); "
    done = subprocess.run([sys.executable, "-c", limit + code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "2", done.stderr[-500:]


# ---- ids and the results directory ----------------------------------------------------------------


def test_a_results_directory_inside_an_input_directory_is_never_read_as_drives(scheduler, tmp_path):
    drives = tmp_path / "drives"
    drives.mkdir()
    for name in ("a", "b"):
        (drives / f"{name}.jsonl").write_bytes(TS2.read_bytes())
    out = drives / "results"
    for _ in range(2):
        result = fleet(str(MODEL_CAR), str(drives), "-o", str(out), "--scheduler", scheduler)
        assert result.returncode == 0, result.stderr
        assert result.stderr.count("2 drives") == 1
    assert f"note: {out} is inside the results directory" in result.stderr
    assert sorted(d["id"] for d in json.loads((out / "evidence.json").read_text())["drives"]) == ["a", "b"]


@pytest.mark.parametrize(("drive_id", "column"), [(".", 9), ("..", 9), ("a/b", 9), ("a\\\\b", 9)])
def test_a_drive_id_that_is_not_a_file_name_is_a_located_error(drive_id, column, tmp_path):
    manifest = tmp_path / "fleet.yaml"
    manifest.write_text(f'drives:\n  - path: {TS2}\n    id: "{drive_id}"\n')
    result = fleet(str(MODEL_CAR), str(manifest), "-o", str(tmp_path / "out"))
    assert result.returncode == 2 and f"{manifest}:3:{column}:" in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert "drive id" in result.stderr and not (tmp_path / "out").exists()


def test_ids_starting_with_an_underscore_or_a_dot_are_seen_by_every_parquet_reader(scheduler, tmp_path):
    manifest = tmp_path / "fleet.yaml"
    manifest.write_text(f"drives:\n  - {{path: {TS2}, id: _under}}\n  - {{path: {TS2}, id: .dot}}\n  - {{path: {TS2}, id: plain}}\n")
    out = tmp_path / "out"
    result = fleet(str(MODEL_CAR), str(manifest), "-o", str(out), "--scheduler", scheduler, "-q")
    assert result.returncode == 0, result.stderr
    tables = out / "fleet.parquet"
    verdicts = duckdb.sql(f"SELECT drive, count(*) FROM '{tables / 'verdicts' / '*.parquet'}' GROUP BY ALL ORDER BY ALL").fetchall()
    by_pandas = pd.read_parquet(tables / "verdicts").groupby("drive").size()
    assert dict(verdicts) == by_pandas.to_dict() and sorted(by_pandas.index) == [".dot", "_under", "plain"]
    assert len(pd.read_parquet(tables / "episodes").drive.unique()) == 3
    assert rvmon_cli("verify", str(out), "--rerun", "3").returncode == 0


def test_results_of_drives_no_longer_in_the_run_are_removed(scheduler, tmp_path):
    out = tmp_path / "out"
    other = SCENARIOS / "moving_vehicle.jsonl"
    assert fleet(str(MODEL_CAR), str(TS2), str(other), "-o", str(out), "--scheduler", scheduler, "-q").returncode == 0
    result = fleet(str(MODEL_CAR), str(TS2), "-o", str(out), "--scheduler", scheduler)
    assert result.returncode == 0 and "removed the files of 1 earlier drives" in result.stderr, result.stderr
    drives = duckdb.sql(f"SELECT DISTINCT drive FROM '{out / 'fleet.parquet' / 'verdicts' / '*.parquet'}'").fetchall()
    assert drives == [(TS2.stem,)] and not (out / "drives" / "moving_vehicle").exists()


# ---- temporary files ------------------------------------------------------------------------------


def test_no_temporary_file_survives_an_unreadable_drive_or_a_killed_run(scheduler, tmp_path):
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"not an mcap file")
    out = tmp_path / "out"
    args = [str(MODEL_CAR), str(TS2), str(broken), "-o", str(out), "--scheduler", scheduler, "-q"]
    assert fleet(*args).returncode == 3
    assert temporary_files(out) == []
    left = [out / "cache" / ".abc.jsonl.123.tmp", out / "drives" / TS2.stem / ".verdicts.jsonl.9.tmp", out / "fleet.parquet" / ".x.tmp"]
    for path in left:  # what a killed worker leaves
        path.write_bytes(b"half")
    assert fleet(*args).returncode == 3
    assert temporary_files(out) == []


def test_a_second_run_into_the_same_directory_is_refused_while_one_runs(tmp_path):
    import fcntl

    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".rvmon-fleet.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        result = rvmon_cli("fleet", str(MODEL_CAR), str(TS2), "-o", str(out), "--workers", "1", "-q")  # another process
    assert result.returncode == 1 and "in use by another rvmon fleet run" in result.stderr and "Traceback" not in result.stderr


# ---- a mode that cannot be left -------------------------------------------------------------------


def lidar_dies_early(path: Path, seconds: float) -> Path:
    """A clean drive (one pedestrian ahead, seen by both) whose lidar is silent from 5 to 6 s: minimal
    risk, which Mode Control never leaves, from 5.3 s to the end."""
    events = []
    for source, period, order in (("ego", 20_000_000, 0), ("lidar", 100_000_000, 1), ("camera", 33_333_333, 2)):
        for k in range(int(seconds * 1e9 // period)):
            t = k * period
            if source == "ego":
                events.append((t, order, {"kind": "ego", "t_ns": t, "speed": 0.8, "steering_angle": 0.0}))
            elif not (source == "lidar" and 5e9 <= t < 6e9):
                thing = {"id": "p", "class": "pedestrian", "x": 1.2, "y": 0.05, "width": 0.3, "height": 0.9, "confidence": 0.8}
                events.append((t, order, {"kind": "objects", "source": source, "t_ns": t, "seq": k, "objects": [thing]}))
    path.write_text("".join(json.dumps(e) + "\n" for _, _, e in sorted(events, key=lambda e: e[:2])))
    return path


def test_after_a_mode_that_cannot_be_left_chunks_resume_in_it(tmp_path):
    from rvmon.fleet.manifest import discover
    from rvmon.fleet.runner import FleetOptions, run_fleet

    drive = lidar_dies_early(tmp_path / "d.jsonl", 40.0)
    whole = run_output(MODES, drive, tmp_path)
    assert whole.count(b'"kind":"mode"') == 1 and b'"to":"minimal risk"' in whole
    options = FleetOptions(tmp_path / "out", 3.0, "lean", workers=1)
    result = run_fleet(MODES, MODES.read_text(), None, discover([drive]), options, None, "test")
    assert (tmp_path / "out" / "drives" / "d" / "verdicts.jsonl").read_bytes() == whole
    assert result.units == 14  # every chunk is still a chunk: none was replayed from the start
    assert result.reruns <= 14  # once each after minimal risk (and a longer warm-up before it), not 3 widenings each


# ---- verify and the console on a fleet that did not evaluate everything ---------------------------


def test_verify_never_passes_a_fleet_whose_inputs_were_not_evaluated(scheduler, tmp_path):
    out = tmp_path / "results"
    result = fleet(str(MODEL_CAR), str(tmp_path / "missing_dir"), "-o", str(out), "--scheduler", scheduler, "-q")
    assert result.returncode == 3
    checked = rvmon_cli("verify", str(out))
    assert checked.returncode == 1 and "verified -" not in checked.stdout
    assert "NOT verified - 0 of 1 drives" in checked.stderr and "drive missing_dir: was not evaluated" in checked.stderr
    both = tmp_path / "both"
    assert fleet(str(MODEL_CAR), str(TS2), str(tmp_path / "gone.jsonl"), "-o", str(both), "--scheduler", scheduler, "-q").returncode == 3
    checked = rvmon_cli("verify", str(both))
    assert (
        checked.returncode == 1 and "NOT verified - 1 of 2 drives" in checked.stderr and "drive gone: was not evaluated" in checked.stderr
    )


def test_processing_and_outcome_are_apart_in_the_console_and_the_report(scheduler, tmp_path):
    out = tmp_path / "out"
    drives = [SCENARIOS / "highway.jsonl", TS2, SCENARIOS / "ts1_pedestrian_outside_roi.jsonl", tmp_path / "gone.jsonl"]
    result = fleet(str(MODEL_CAR), *map(str, drives), "-o", str(out), "--scheduler", scheduler)
    assert result.returncode == 3
    assert "processing: 2 complete, 1 complete with rejections, 1 unreadable" in result.stderr, result.stderr
    assert "outcome: 1 red, 2 black, 1 not evaluated" in result.stderr
    assert "drive highway: 584 of 1783 lines rejected: 584 x the camera list is a bird's-eye list" in result.stderr
    assert "exit status 3: 1 drives with rejected input, 1 drives not evaluated" in result.stderr
    html = (out / "report.html").read_text()
    rows = {m.group(1): m.group(0) for m in re.finditer(r"<tr><td>(?:<a [^>]*>)?([\w.-]+)(?:</a>)?</td>.*?</tr>", html)}
    assert "proc-rejections" in rows["highway"] and "out-black" in rows["highway"] and "out-green" not in rows["highway"]
    assert "584 x the camera list" in rows["highway"]
    assert "proc-complete" in rows[TS2.stem] and "out-red" in rows[TS2.stem] and "out-green" not in rows[TS2.stem]
    assert "out-black" in rows["ts1_pedestrian_outside_roi"] and "proc-unreadable" in rows["gone"]  # one no_data at the start
    table = pd.read_parquet(out / "fleet.parquet" / "drives.parquet").set_index("drive")
    assert table.loc["highway", "processing"] == "complete with rejections" and table.loc["highway", "outcome"] == "black"
    assert table.loc[TS2.stem, "outcome"] == "red" and table.loc["gone", "processing"] == "unreadable"


def test_a_drive_that_changes_after_its_index_fails_its_units_and_is_never_cached(tmp_path):
    """The fleet hashes a drive once, when it indexes it; a unit that then finds another file there (size,
    inode or modification time) fails with the reason, so no result rests on bytes the hash is not of."""
    import os
    import shutil

    from rvmon.fleet.work import RunContext, index_drive, plan_units, run_unit

    spec = MODEL_CAR.read_text()
    drive = tmp_path / "drive.jsonl"
    shutil.copyfile(SCENARIOS / "ts3_traffic_light_inside_roi.jsonl", drive)
    context = RunContext(spec, str(MODEL_CAR), None, None, "lean", "1")
    (unit,) = plan_units(index_drive("d", str(drive), None, context), 0)
    with open(drive, "ab") as handle:
        handle.write(TS2.read_bytes())
    (tmp_path / "cache").mkdir()
    meta = run_unit(unit, context, str(tmp_path / "cache"))
    assert "changed while the fleet read it" in meta["failed"], meta
    assert not [p for p in (tmp_path / "cache").rglob("*") if p.is_file()]  # nothing cached
    fifo = tmp_path / "pipe.jsonl"
    os.mkfifo(fifo)
    info = index_drive("p", str(fifo), None, context)
    assert info.kind == "missing" and "is a FIFO" in info.problem


def test_a_fleet_judges_the_specs_acceptance_criteria_and_gates_on_them(scheduler, tmp_path):
    import shutil

    spec = tmp_path / "spec.rv"
    criterion = "SR-1 may be inconsistent at most once per 1000 h of driving, at 95 % confidence"
    spec.write_text(MODEL_CAR.read_text() + f"acceptance:\n  {criterion}\n")
    drives = tmp_path / "drives"
    drives.mkdir()
    shutil.copyfile(SCENARIOS / "ts3_traffic_light_inside_roi.jsonl", drives / "ts3.jsonl")
    result = fleet(str(spec), str(drives), "-o", str(tmp_path / "out"), "--scheduler", scheduler)
    assert result.returncode == 4, result.stderr
    assert "acceptance, spec line 32: NOT ENOUGH EXPOSURE" in result.stderr and "2996 h would show it" in result.stderr
    record = json.loads((tmp_path / "out" / "evidence.json").read_text())
    assert [c["status"] for c in record["acceptance"]] == ["not enough exposure"]
    assert "Acceptance criteria" in (tmp_path / "out" / "report.html").read_text()


def test_verify_of_a_fleet_with_rejected_input_says_it_is_not_complete(scheduler, tmp_path):
    out = tmp_path / "out"
    result = fleet(str(MODEL_CAR), str(SCENARIOS / "highway.jsonl"), str(TS2), "-o", str(out), "--scheduler", scheduler, "-q")
    assert result.returncode == 3, result.stderr
    checked = rvmon_cli("verify", str(out))
    assert checked.returncode == 3, checked.stdout + checked.stderr
    assert "NOT verified as complete evidence" in checked.stdout and "drive highway: 584 lines" in checked.stdout


def test_fleet_verify_follows_no_link_out_of_the_results(scheduler, tmp_path):
    out = tmp_path / "out"
    assert fleet(str(MODEL_CAR), str(TS2), "-o", str(out), "--scheduler", scheduler, "-q").returncode == 0
    summary = out / "drives" / TS2.stem / "summary.json"
    secret = tmp_path / "secret"
    secret.write_text(summary.read_text())  # the same bytes: only the link itself can give it away
    summary.unlink()
    summary.symlink_to(secret)
    checked = rvmon_cli("verify", str(out))
    assert checked.returncode == 1 and "a symbolic link; only regular files are verified" in checked.stderr


def test_a_fleet_run_with_relative_paths_verifies_and_re_runs_from_any_directory(scheduler, tmp_path, monkeypatch):
    """evidence.json names the spec (and binding) by absolute path, as it names the drives."""
    root = SPECS.parent
    monkeypatch.chdir(root)
    out = tmp_path / "out"
    made = fleet("specs/model_car.rv", "specs/drives/d01.jsonl", "-o", str(out), "--scheduler", scheduler, "-q")
    assert made.returncode == 0, made.stderr
    recorded = json.loads((out / "evidence.json").read_text())["spec"]["path"]
    assert Path(recorded).is_absolute() and Path(recorded) == MODEL_CAR.resolve()
    monkeypatch.chdir(tmp_path)
    checked = rvmon_cli("verify", str(out), "--rerun", "1")
    assert checked.returncode == 0, checked.stdout + checked.stderr


@pytest.mark.parametrize(
    ("value", "said"), [("abc", "drives.0.km: expected a number, got 'abc'"), ("[1, 2]", "drives.0.km: expected a number")]
)
def test_a_manifest_value_of_the_wrong_type_is_said_in_plain_words(tmp_path, value, said):
    (tmp_path / "d01.jsonl").write_bytes((SPECS / "drives" / "d01.jsonl").read_bytes())
    manifest = tmp_path / "fleet.yaml"
    manifest.write_text(f"drives:\n  - path: d01.jsonl\n    km: {value}\n")
    result = rvmon_cli("calibrate", str(MODEL_CAR), str(manifest), "-o", str(tmp_path / "out"))
    assert result.returncode == 2 and f"fleet.yaml:3:9: error: {said}" in result.stderr, result.stderr
    assert "Input should be" not in result.stderr
