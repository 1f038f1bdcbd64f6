"""Chaos at the process's edges: kills, signals, closed pipes and streams, full disks.

Each case runs the real ``rvmon`` command. What must hold: no torn output file
(the previous one or none), no process outliving rvmon, no scratch left behind,
an exit status that never reads as success, and no traceback.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from .conftest import MODEL_CAR, SPECS
from .fleet_drives import random_drive
from .helpers import rvmon_exe
from .processes import group_alive

TS2 = SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"
PAPER = SPECS / "campaigns" / "paper.yaml"


def _shell(command: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", command], capture_output=True, text=True, cwd=cwd, timeout=180)


@pytest.fixture(scope="module")
def long_drive(tmp_path_factory) -> Path:
    """A drive long enough for two worker pieces and a few seconds of work."""
    return random_drive(tmp_path_factory.mktemp("chaos") / "long.jsonl", 240.0, seed=7)


def test_a_reader_that_goes_away_is_not_a_success(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text("{bad\n" * 5000)
    result = _shell(f"'{rvmon_exe()}' run '{MODEL_CAR}' '{bad}' | true; echo \"status ${{PIPESTATUS[0]}}\"", tmp_path)
    assert result.stdout.strip() == "status 141"
    assert "Traceback" not in result.stderr


def test_a_campaign_whose_reader_goes_away_still_writes_its_results(tmp_path):
    result = _shell(f"'{rvmon_exe()}' campaign '{PAPER}' -o out | head -1 > /dev/null; echo \"status ${{PIPESTATUS[0]}}\"", tmp_path)
    assert (tmp_path / "out" / "campaign.json").is_file() and (tmp_path / "out" / "campaign.md").is_file()
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize(
    ("redirect", "message"),
    [(">&-", "standard output is closed"), ("<&-", "standard input is closed")],
)
def test_a_closed_standard_stream_is_one_line_and_a_failure(tmp_path, redirect, message):
    source = "-" if redirect == "<&-" else str(TS2)
    result = _shell(f"'{rvmon_exe()}' run '{MODEL_CAR}' {source} {redirect}", tmp_path)
    assert result.returncode == 1
    assert result.stderr.strip() == f"rvmon: {message}"


def _start_run(drive: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [rvmon_exe(), "run", "-q", str(MODEL_CAR), str(drive), "-o", str(out), *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )


def _wait_for_workers(process: subprocess.Popen, count: int, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while len(group_alive(process.pid)) < 1 + count:
        assert time.monotonic() < deadline, "the workers did not start"
        time.sleep(0.05)


def _no_survivors(pgid: int, timeout: float = 10) -> list[int]:
    deadline = time.monotonic() + timeout
    while (alive := group_alive(pgid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="counts processes through /proc")
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_a_killed_run_leaves_no_worker_no_scratch_and_no_torn_output(long_drive, tmp_path, how):
    out = tmp_path / "verdicts.jsonl"
    out.write_bytes(b"previous\n")
    process = _start_run(long_drive, out, "--jobs", "2")
    _wait_for_workers(process, 1)
    time.sleep(0.3)
    process.send_signal(how)
    process.wait(timeout=60)
    stderr = process.stderr.read().decode() if process.stderr else ""
    assert _no_survivors(process.pid) == []
    assert out.read_bytes() == b"previous\n"  # the earlier file, untouched
    assert not list(tmp_path.glob(".rvmon-run-*"))
    if how == signal.SIGKILL:
        return
    assert process.returncode == {signal.SIGTERM: 143, signal.SIGINT: 130}[how], stderr
    assert "outputs not finished were not written" in stderr and "Traceback" not in stderr
    assert [p.name for p in tmp_path.iterdir()] == ["verdicts.jsonl"]  # no temporary file either


@pytest.fixture
def full_disk(tmp_path):
    """A 64 KiB tmpfs (skipped where this process may not mount one)."""
    mount = tmp_path / "small"
    mount.mkdir()
    if shutil.which("mount") is None or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)]).returncode:
        pytest.skip("cannot mount a small tmpfs here")
    yield mount
    subprocess.run(["umount", str(mount)], check=False)


def test_a_full_disk_names_the_file_and_leaves_no_torn_output(full_disk, tmp_path):
    out = full_disk / "verdicts.jsonl"
    result = subprocess.run([rvmon_exe(), "run", str(MODEL_CAR), str(TS2), "-o", str(out)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert f"rvmon: {out}: No space left on device" in result.stderr
    assert list(full_disk.iterdir()) == []


def test_a_qualification_report_that_cannot_be_written_is_a_failure(full_disk):
    (full_disk / "fill").write_bytes(b"\0" * 50_000)
    result = subprocess.run([rvmon_exe(), "selftest", "-o", str(full_disk / "q")], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1
    assert "No space left on device" in result.stderr and "known answers reproduced" not in result.stdout
    assert not (full_disk / "q" / "qualification.json").exists()


def test_an_output_that_is_a_device_or_a_fifo_is_written_in_place_never_replaced(tmp_path):
    import stat
    import threading

    from rvmon.io.atomic import atomic_output

    with atomic_output(os.devnull) as handle:
        handle.write(b"x\n")
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)
    assert not [p for p in Path(os.devnull).parent.glob(".null.*")]
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    with atomic_output(fifo) as handle:
        handle.write(b"records\n")
    reader.join(10)
    assert got == [b"records\n"] and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_an_evidence_bundle_on_a_full_disk_is_named_and_nothing_is_left(full_disk):
    out = full_disk / "bundle"
    command = [rvmon_exe(), "evidence", str(MODEL_CAR), str(TS2), "-o", str(out)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 1
    assert f"rvmon: {out} (nothing was written): No space left on device" in result.stderr
    assert list(full_disk.iterdir()) == []


def test_what_a_sigkill_left_behind_is_removed_by_the_next_run(tmp_path):
    child = subprocess.Popen(["true"])  # a process id that has surely ended
    child.wait()
    stale_tmp = tmp_path / f".verdicts.jsonl.{child.pid}-abcd.tmp"
    stale_tmp.write_bytes(b"torn")
    stale_bundle = tmp_path / f".bundle.partial-{child.pid}-abcd"
    stale_bundle.mkdir()
    (stale_bundle / "evidence.json").write_text("{")
    assert subprocess.run([rvmon_exe(), "run", str(MODEL_CAR), str(TS2), "-o", str(tmp_path / "verdicts.jsonl")]).returncode == 0
    assert subprocess.run([rvmon_exe(), "evidence", str(MODEL_CAR), str(TS2), "-o", str(tmp_path / "bundle")]).returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle", "verdicts.jsonl"]


def test_an_output_that_is_a_symbolic_link_writes_its_target_and_keeps_its_mode(tmp_path):
    from rvmon.io.atomic import write_text_atomically

    real = tmp_path / "real.jsonl"
    real.write_text("old\n")
    real.chmod(0o600)
    link = tmp_path / "link.jsonl"
    link.symlink_to(real)
    write_text_atomically(link, "new\n")
    assert link.is_symlink() and real.read_text() == "new\n"
    assert real.stat().st_mode & 0o777 == 0o600


def test_an_output_whose_directory_refuses_files_names_the_users_path(tmp_path):
    """-o into a directory where no file can be made (here: read-only) names the path given, never the
    temporary one beside it that rvmon writes first."""
    if os.geteuid() == 0:
        target = Path("/proc/version")  # root writes anywhere but here: /proc takes no new file
    else:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        target = locked / "v.jsonl"
    result = subprocess.run(
        [rvmon_exe(), "run", "-q", str(MODEL_CAR), str(SPECS / "scenarios" / "ts1_pedestrian_outside_roi.jsonl"), "-o", str(target)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 1 and result.stderr.startswith(f"rvmon: {target}: "), result.stderr
    assert ".tmp" not in result.stderr


def test_a_full_scratch_disk_for_a_recordings_copy_is_said_of_the_copy(full_disk, tmp_path):
    """evidence copies a recording into $TMPDIR to hash and read the same bytes: with no room there, the
    message names the recording, the scratch directory and the room needed, never the bundle."""
    recording = SPECS / "recordings" / "ts2_pedestrian_inside_roi.mcap"
    bundle = tmp_path / "bundle"
    result = subprocess.run(
        [rvmon_exe(), "evidence", str(MODEL_CAR), str(recording), "-o", str(bundle)],
        capture_output=True, text=True, timeout=120, env={**os.environ, "TMPDIR": str(full_disk)},
    )  # fmt: skip
    assert result.returncode == 1, result.stderr
    assert f"rvmon: {recording}: No space left on device: copying it into {full_disk}" in result.stderr, result.stderr
    assert f"needs {recording.stat().st_size} bytes free there" in result.stderr
    assert not bundle.exists() and list(full_disk.iterdir()) == []


def test_a_signal_during_an_import_waits_for_its_end_so_no_extension_prints_a_traceback(monkeypatch):
    """numpy's initialisation prints an exception raised inside it as a traceback: a SIGTERM handled while
    an import runs is raised once the import is over (polled on SIGALRM), never inside it."""
    from rvmon.cli import streams

    monkeypatch.setattr(streams, "received", [])
    importing = {}
    exec(compile("import sys\ndef inside():\n    return sys._getframe()\n", "<frozen importlib._bootstrap>", "exec"), importing)
    frame = importing["inside"]()
    previous = signal.getsignal(signal.SIGALRM)
    try:
        streams._terminate(signal.SIGTERM, frame)  # deferred: no exception inside the import
        assert signal.getitimer(signal.ITIMER_REAL)[0] > 0
        signal.setitimer(signal.ITIMER_REAL, 0)
        with pytest.raises(streams.Terminated):  # outside any import: at once
            streams._stop(None)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
