"""A recording is evaluated from the copy that was hashed: what the bundle attests is what it evaluated.

A recording's reader (mcap, rosbags' sqlite3) seeks and reopens its file, so it cannot be hashed while
it is read; evidence copies it into a private directory while hashing, and the run reads the copy.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

import rvmon.io.ros.drive
from rvmon.dsl import load_spec
from rvmon.evidence.run import run_input
from rvmon.io.once import InputChanged, snapshot_recording

from .conftest import MODEL_CAR, SPECS

TS2 = SPECS / "recordings" / "ts2_pedestrian_inside_roi.mcap"
TS3 = SPECS / "recordings" / "ts3_traffic_light_inside_roi.mcap"


def test_the_run_reads_the_hashed_copy_even_when_the_original_is_replaced_meanwhile(tmp_path, monkeypatch):
    drive = tmp_path / "drive.mcap"
    shutil.copyfile(TS2, drive)
    real_open = rvmon.io.ros.drive.open_drive
    opened: list[Path] = []

    def open_then_replace(path, spec, binding):
        opened.append(path)
        reader = real_open(path, spec, binding)
        shutil.copyfile(TS3, drive)  # the original now holds other bytes; the run must not see them
        return reader

    monkeypatch.setattr(rvmon.io.ros.drive, "open_drive", open_then_replace)
    run = run_input(load_spec(MODEL_CAR), drive, binding=SPECS / "model_car.binding.yaml")
    assert opened and opened[0] != drive and opened[0].name == drive.name
    assert not opened[0].exists(), "the private copy is removed after the run"
    assert run.digest.sha256 == hashlib.sha256(TS2.read_bytes()).hexdigest()
    assert run.summary.verdicts["inconsistent"] == 199  # TS 2's verdicts, not TS 3's


def test_a_rosbag2_directory_is_copied_under_its_relative_names(tmp_path):
    bag = tmp_path / "bag"
    (bag / "sub").mkdir(parents=True)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (bag / "sub" / "part.mcap").write_bytes(b"\x89MCAP0\r\n")
    snapshot = snapshot_recording(bag)
    try:
        assert sorted(p.relative_to(snapshot.path).as_posix() for p in snapshot.path.rglob("*") if p.is_file()) == [
            "metadata.yaml", "sub/part.mcap"
        ]
        expected = hashlib.sha256()
        for name in ("metadata.yaml", "sub/part.mcap"):
            expected.update(name.encode() + b"\0" + hashlib.sha256((bag / name).read_bytes()).hexdigest().encode() + b"\n")
        assert snapshot.sha256 == expected.hexdigest()
    finally:
        snapshot.close()
    assert not snapshot.path.exists()


def test_a_symbolic_link_inside_a_recording_is_refused_and_nothing_is_left(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("x: 1\n")
    (bag / "data.mcap").symlink_to(TS2)
    before = set(Path(tempfile_dir()).glob("rvmon-recording-*"))
    with pytest.raises(InputChanged, match="symbolic link"):
        snapshot_recording(bag)
    assert set(Path(tempfile_dir()).glob("rvmon-recording-*")) == before


def tempfile_dir() -> str:
    import tempfile

    return tempfile.gettempdir()


def test_the_bundle_names_the_original_and_hashes_the_copy(tmp_path):
    from rvmon.evidence.bundle import BundleOptions, write_bundle_atomically

    drive = tmp_path / "drive.mcap"
    shutil.copyfile(TS2, drive)
    options = BundleOptions(spec=MODEL_CAR, inputs=[("drive.mcap", drive)], binding=SPECS / "model_car.binding.yaml")
    evidence, _ = write_bundle_atomically(options, tmp_path / "bundle")
    text = json.dumps(evidence)
    assert "rvmon-recording-" not in text and "rvmon-recording-" not in (tmp_path / "bundle" / "verdicts.jsonl").read_text()
    [entry] = evidence["inputs"]
    assert entry["sha256"] == hashlib.sha256(TS2.read_bytes()).hexdigest()


def test_a_recording_named_by_a_relative_dot_path_is_copied_inside_the_private_directory(tmp_path, monkeypatch):
    """snapshot_recording(Path('..')): the copy is named by what '..' is, inside its own directory, and gone
    after close()."""
    bag = tmp_path / "bag"
    (bag / "sub").mkdir(parents=True)
    shutil.copy(SPECS / "recordings" / "ts2_pedestrian_inside_roi.mcap", bag / "bag_0.mcap")
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))
    monkeypatch.setattr("tempfile.tempdir", None)
    monkeypatch.chdir(bag / "sub")
    snapshot = snapshot_recording(Path(".."))
    try:
        assert snapshot.path.name == "bag" and snapshot.path.parent.parent == scratch
        assert (snapshot.path / "bag_0.mcap").read_bytes() == (bag / "bag_0.mcap").read_bytes()
    finally:
        snapshot.close()
    assert list(scratch.iterdir()) == []
