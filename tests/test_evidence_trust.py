"""Evidence that cannot overstate: each input read once, and a verifier that trusts nothing it reads."""

from __future__ import annotations

import gc
import hashlib
import json
import os
import shutil
import sys
import tempfile
import threading
from pathlib import Path
from typing import ClassVar

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rvmon.dsl import load_spec
from rvmon.evidence.bundle import BundleOptions, verify_bundle, write_bundle, write_bundle_atomically
from rvmon.evidence.run import run_input
from rvmon.io.once import InputChanged, ReadOnce

from .conftest import MODEL_CAR, SPECS
from .helpers import rvmon_cli

TS2 = SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"  # 199 inconsistent
TS3 = SPECS / "scenarios" / "ts3_traffic_light_inside_roi.jsonl"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _feed(fifo: Path, source: Path) -> threading.Thread:
    def write() -> None:
        with open(fifo, "wb") as handle:
            handle.write(source.read_bytes())

    thread = threading.Thread(target=write, daemon=True)
    thread.start()
    return thread


def test_a_fifo_is_read_once_and_its_hash_is_of_the_bytes_evaluated(tmp_path):
    fifo = tmp_path / "drive.jsonl"
    os.mkfifo(fifo)
    _feed(fifo, TS2)
    out = tmp_path / "bundle"
    evidence, _ = write_bundle_atomically(BundleOptions(MODEL_CAR, [("drive", fifo)]), out)
    entry = evidence["inputs"][0]
    assert entry["sha256"] == _sha(TS2) and entry["size"] == TS2.stat().st_size
    assert evidence["requirements"]["SR-1"]["counts"]["inconsistent"] == 199  # what ts2 gives, from the same bytes


def test_a_file_that_grows_while_read_fails_the_run(tmp_path):
    drive = tmp_path / "drive.jsonl"
    shutil.copyfile(TS3, drive)
    grown = []

    def append_once(record, monitor) -> None:
        if not grown:
            with open(drive, "ab") as handle:
                handle.write(TS2.read_bytes()[:200])
            grown.append(True)

    with pytest.raises(InputChanged, match="while it was read"):
        run_input(load_spec(MODEL_CAR), drive, [append_once])


def test_a_file_replaced_while_read_fails_the_bundle_and_writes_nothing(tmp_path):
    drive = tmp_path / "drive.jsonl"
    shutil.copyfile(TS3, drive)
    out = tmp_path / "bundle"
    original = ReadOnce.__post_init__

    def then_replace(self) -> None:
        original(self)
        replacement = tmp_path / "other.jsonl"
        shutil.copyfile(TS2, replacement)
        os.replace(replacement, drive)

    ReadOnce.__post_init__ = then_replace
    try:
        with pytest.raises(InputChanged, match="changed while it was read"):
            write_bundle_atomically(BundleOptions(MODEL_CAR, [("drive", drive)]), out)
    finally:
        ReadOnce.__post_init__ = original
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["drive.jsonl"]


def test_a_device_is_refused_before_anything_is_written(tmp_path):
    result = rvmon_cli("evidence", str(MODEL_CAR), "/dev/zero", "-o", str(tmp_path / "b"))
    assert result.returncode != 0
    assert "/dev/zero is a character device" in result.stderr and "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_verify_of_a_bundle_made_from_a_fifo_says_it_cannot_re_read_it(tmp_path):
    fifo = tmp_path / "drive.jsonl"
    os.mkfifo(fifo)
    _feed(fifo, TS3)
    out = tmp_path / "bundle"
    write_bundle_atomically(BundleOptions(MODEL_CAR, [("drive", fifo)]), out)
    result = verify_bundle(out)
    assert not result.ok and any("cannot be read again" in p for p in result.problems)


# a verifier that trusts nothing ------------------------------------------------------------------


@pytest.fixture(scope="module")
def clean_bundle(tmp_path_factory):
    """A bundle whose input lies beside it, in one folder that a test may treat as 'inside'."""
    root = tmp_path_factory.mktemp("trust")
    drive = root / "drive.jsonl"
    shutil.copyfile(TS3, drive)
    write_bundle(BundleOptions(MODEL_CAR, [("drive", drive)]), root / "bundle")
    return root


def _copy(clean_bundle: Path, name: str) -> Path:
    """A copy of the clean bundle beside it, so that its recorded input path still holds."""
    target = Path(tempfile.mkdtemp(dir=clean_bundle, prefix=name.replace(" ", "_").replace(".", "dot") + "-")) / "bundle"
    shutil.copytree(clean_bundle / "bundle", target, symlinks=True)
    return target


def _edit(bundle: Path, change) -> None:
    record = json.loads((bundle / "evidence.json").read_text())
    change(record)
    (bundle / "evidence.json").write_text(json.dumps(record))
    _reseal(bundle)


def _reseal(bundle: Path) -> None:
    """Recompute SHA256SUMS, as a forger would."""
    lines = [
        f"{_sha(p)}  {p.relative_to(bundle).as_posix()}\n"
        for p in sorted(bundle.rglob("*"))
        if p.is_file() and not p.is_symlink() and p.name != "SHA256SUMS"
    ]
    (bundle / "SHA256SUMS").write_text("".join(lines))


SECRET = "s3cr3t-line-of-a-file-outside-the-bundle"


@pytest.fixture
def outside(tmp_path_factory):
    secret = tmp_path_factory.mktemp("outside") / "shadow"
    secret.write_text("\n".join([SECRET] * 20) + "\n")
    return secret


def _set_binding(target: str):
    def change(record: dict) -> None:
        record["options"]["binding"] = target
        record["sources"]["binding"] = {"file": target, "sha256": "0" * 64}

    return change


HOSTILE = {
    "binding absolute": lambda b, o: _edit(b, _set_binding(str(o))),
    "binding ..": lambda b, o: _edit(b, _set_binding(os.path.relpath(o, b))),
    "source absolute": lambda b, o: _edit(b, lambda r: r["sources"]["spec"].update(file=str(o))),
    "artefact ..": lambda b, o: _edit(b, lambda r: r["artefacts"].update({os.path.relpath(o, b): _sha(o)})),
    "sums ..": lambda b, o: (b / "SHA256SUMS").write_text((b / "SHA256SUMS").read_text() + f"{_sha(o)}  {os.path.relpath(o, b)}\n"),
    "sums absolute": lambda b, o: (b / "SHA256SUMS").write_text((b / "SHA256SUMS").read_text() + f"{_sha(o)}  {o}\n"),
    "symlinked report": lambda b, o: ((b / "report.html").unlink(), (b / "report.html").symlink_to(o), _reseal(b)),
    "symlinked spec folder": lambda b, o: (shutil.rmtree(b / "spec"), (b / "spec").symlink_to(o.parent), _reseal(b)),
    "symlinked evidence.json": lambda b, o: ((b / "evidence.json").unlink(), (b / "evidence.json").symlink_to(o)),
    "extra file": lambda b, o: ((b / "extra.txt").write_text("x"), _reseal(b)),
    "fifo in bundle": lambda b, o: os.mkfifo(b / "spec" / "pipe"),
    "duplicated sum": lambda b, o: (b / "SHA256SUMS").write_text((b / "SHA256SUMS").read_text() * 2),
}


class _Opens:
    """Every path opened while active (an audit hook cannot be removed, so one is installed once), by any
    thread but those already running elsewhere in the test process when watching began and those they
    start (a test worker's Dask client polls /proc from its own threads and from a garbage-collector
    callback, which is set aside while watching); threads verify starts are watched."""

    active = False
    paths: ClassVar[list[str]] = []
    installed = False

    @classmethod
    def install(cls) -> None:
        if not cls.installed:
            sys.addaudithook(cls._hook)
            cls.installed = True

    @classmethod
    def _hook(cls, event: str, args: tuple) -> None:
        watched = cls.active and not getattr(threading.current_thread(), "_rvmon_foreign", False)
        if watched and event == "open" and isinstance(args[0], str | bytes | os.PathLike):
            path = os.fsdecode(args[0])
            if os.path.isabs(path):  # a relative name is shutil.rmtree's, relative to a directory it holds open
                cls.paths.append(path)


def _verify_watching_opens(bundle: Path, inside: Path, monkeypatch):
    scratch = inside / "scratch"
    scratch.mkdir(exist_ok=True)
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    verify_bundle(bundle)  # imports done before watching
    _Opens.install()
    _Opens.paths = []
    for thread in threading.enumerate():  # already running elsewhere in the test process
        if thread is not threading.current_thread():
            thread._rvmon_foreign = True
    start = threading.Thread.start

    def started(thread: threading.Thread) -> None:  # a thread a foreign thread starts is foreign too
        if getattr(threading.current_thread(), "_rvmon_foreign", False):
            thread._rvmon_foreign = True  # before it runs: none of its opens is counted
        start(thread)

    monkeypatch.setattr(threading.Thread, "start", started)
    collecting = list(gc.callbacks)  # foreign too: distributed's, installed by a test worker's Dask client, reads /proc
    gc.callbacks.clear()
    _Opens.active = True
    try:
        result = verify_bundle(bundle)
    finally:
        _Opens.active = False
        gc.callbacks.extend(collecting)
        monkeypatch.setattr(threading.Thread, "start", start)
    roots = (str(inside.resolve()) + os.sep, str(Path(sys.prefix).resolve()), str(Path(sys.base_prefix).resolve()))
    outside = [p for p in _Opens.paths if not os.path.realpath(p).startswith(roots)]
    return result, outside


def test_the_clean_copy_verifies(clean_bundle):
    assert verify_bundle(_copy(clean_bundle, "clean")).ok


@pytest.mark.parametrize("attack", sorted(HOSTILE))
def test_a_hostile_bundle_is_not_verified_and_nothing_outside_it_is_opened(clean_bundle, outside, attack, monkeypatch):
    bundle = _copy(clean_bundle, attack)  # an untouched copy verifies: test_the_clean_copy_verifies
    HOSTILE[attack](bundle, outside)
    result, opened_outside = _verify_watching_opens(bundle, clean_bundle, monkeypatch)
    assert not result.ok, attack
    assert opened_outside == [], opened_outside
    assert all(SECRET not in problem for problem in result.problems + result.notes)


NAMES = st.one_of(
    st.sampled_from(["..", ".", "/etc/passwd", "../../x", "spec/../../x", "a//b", "spec/./x", "", "a\\b", "x\0y"]),
    st.text(alphabet="./\\ab\0", max_size=12),
)
FIELDS = st.sampled_from(["binding", "source", "artefact", "calibration", "sums"])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(field=FIELDS, name=NAMES)
def test_fuzzed_names_never_open_a_file_outside_the_bundle(clean_bundle, field, name, monkeypatch):
    bundle = _copy(clean_bundle, "fuzz")
    changes = {
        "binding": _set_binding(name),
        "source": lambda r: r["sources"]["spec"].update(file=name),
        "artefact": lambda r: r["artefacts"].update({name: "0" * 64}),
        "calibration": lambda r: r.update(calibration={"file": name, "sha256": "0" * 64, "lines": []}),
    }
    if field == "sums":
        (bundle / "SHA256SUMS").write_text((bundle / "SHA256SUMS").read_text() + f"{'0' * 64}  {name}\n")
    else:
        _edit(bundle, changes[field])
    result, opened_outside = _verify_watching_opens(bundle, clean_bundle, monkeypatch)
    assert opened_outside == []
    if name not in ("spec/model_car.rv",):
        assert not result.ok


def test_verify_says_not_complete_when_the_evidence_records_rejected_lines(tmp_path):
    drive = tmp_path / "drive.jsonl"
    drive.write_bytes(TS3.read_bytes() + b"{not json\n")
    write_bundle(BundleOptions(MODEL_CAR, [("drive", drive)]), tmp_path / "b")
    result = rvmon_cli("verify", str(tmp_path / "b"))
    assert result.returncode == 3, result.stdout + result.stderr
    assert "NOT verified as complete" in result.stdout and "1 input lines were rejected" in result.stdout


def test_a_bundle_keeps_no_verdict_sequence_so_memory_does_not_grow_with_the_drive(tmp_path, monkeypatch):
    seen = []
    run = run_input(load_spec(MODEL_CAR), TS2, [lambda record, monitor: seen.append(1)], keep_view=False)
    assert run.view.verdicts == [] and len(seen) == run.summary.verdicts_emitted == 200
    from rvmon.evidence import bundle

    asked = []
    monkeypatch.setattr(bundle, "run_input", lambda *a, **k: asked.append(k.get("keep_view", True)) or run_input(*a, **k))
    write_bundle(BundleOptions(MODEL_CAR, [("drive", TS2)]), tmp_path / "b")
    assert asked == [False]
    kept = run_input(load_spec(MODEL_CAR), TS2)
    assert len(kept.view.verdicts) == 200  # a campaign's hypotheses still see every verdict


def test_a_gap_in_the_drive_is_neither_exposure_nor_a_verdicts_time(tmp_path):
    """One ego state 10 000 h after the rest: the drive 'spans' 10 000 h, but only 5 s were monitored."""
    spec = tmp_path / "spec.rv"
    criterion = "SR-1 may be inconsistent at most once per 1000 h of driving, at 95 % confidence"
    spec.write_text(MODEL_CAR.read_text() + f"acceptance:\n  {criterion}\n")
    drive = tmp_path / "gap.jsonl"
    drive.write_bytes(TS3.read_bytes() + b'{"kind":"ego","t":36000000,"speed":0.5,"steering_angle":0.0,"acceleration":0.0}\n')
    evidence, _ = write_bundle_atomically(BundleOptions(spec, [("gap", drive)]), tmp_path / "b")
    assert evidence["operation"]["hours"] == 10000.0 and evidence["operation"]["monitored_hours"] < 0.002
    assert evidence["operation"]["km"] < 0.01  # no motion is integrated across the gap
    assert evidence["requirements"]["SR-1"]["time_fractions"]["unmonitored"] > 0.99
    assert [c["status"] for c in evidence["acceptance"]] == ["not enough exposure"]
    assert evidence["safety_case"]["top_goal"] == "not supported"


def test_a_goal_with_no_data_after_its_first_evaluation_is_not_supported(tmp_path):
    lines = TS3.read_text().splitlines()
    kept, camera = [], 0
    for line in lines:
        camera += '"source":"camera"' in line.replace(" ", "")
        if '"source":"camera"' in line.replace(" ", "") and camera > 3:
            continue
        kept.append(line)
    drive = tmp_path / "blind.jsonl"
    drive.write_text("\n".join(kept) + "\n")
    evidence, _ = write_bundle_atomically(BundleOptions(MODEL_CAR, [("blind", drive)]), tmp_path / "b")
    assert evidence["safety_case"]["top_goal"] == "not supported"
    assert "partly without evidence" in evidence["safety_case"]["reasons"][0]


def test_a_symbolic_link_inside_a_recording_is_refused(tmp_path):
    from rvmon.io.once import seal_recording

    recording = tmp_path / "rec"
    recording.mkdir()
    (recording / "metadata.yaml").write_text("x")
    (recording / "rec_0.mcap").symlink_to(SPECS / "recordings" / "ts2_pedestrian_inside_roi.mcap")
    with pytest.raises(InputChanged, match="symbolic link"):
        seal_recording(recording)


def test_two_inputs_of_one_file_name_are_refused(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        shutil.copyfile(TS3, tmp_path / folder / "x.jsonl")
    inputs = [str(tmp_path / folder / "x.jsonl") for folder in ("a", "b")]
    result = rvmon_cli("evidence", str(MODEL_CAR), *inputs, "-o", str(tmp_path / "o"))
    assert result.returncode == 2 and "same file name (x.jsonl)" in result.stderr
    assert not (tmp_path / "o").exists()


def test_verify_reads_no_directory_that_is_not_a_recording(clean_bundle, monkeypatch):
    bundle = _copy(clean_bundle, "dir input")
    _edit(bundle, lambda r: r["inputs"][0].update(path=str(SPECS)))
    result, opened_outside = _verify_watching_opens(bundle, clean_bundle, monkeypatch)
    assert not result.ok and any("not a recording; not read" in p for p in result.problems)
    assert opened_outside == []


def test_a_hard_link_in_a_bundle_is_not_verified(clean_bundle, outside, monkeypatch):
    bundle = _copy(clean_bundle, "hard link")
    (bundle / "report.html").unlink()
    os.link(outside, bundle / "report.html")
    _reseal(bundle)
    result, _ = _verify_watching_opens(bundle, clean_bundle, monkeypatch)
    assert not result.ok and any("hard links" in p for p in result.problems)
    assert all(SECRET not in p for p in result.problems)


@pytest.fixture(scope="module")
def campaign_bundle(tmp_path_factory):
    """A campaign bundle whose campaign, spec and inputs lie beside it (one folder a test treats as inside)."""
    root = tmp_path_factory.mktemp("campaign")
    for name in ("ts1_pedestrian_outside_roi.jsonl", "ts2_pedestrian_inside_roi.jsonl", "ts3_traffic_light_inside_roi.jsonl"):
        shutil.copyfile(SPECS / "scenarios" / name, root / name)
    shutil.copyfile(MODEL_CAR, root / "model_car.rv")
    text = (SPECS / "campaigns" / "paper.yaml").read_text().replace("../model_car.rv", "model_car.rv").replace("../scenarios/", f"{root}/")
    (root / "paper.yaml").write_text(text)
    from rvmon.evidence.campaign import load_campaign

    campaign = load_campaign(root / "paper.yaml")
    write_bundle(BundleOptions(root / "model_car.rv", list(campaign.inputs.items()), None, root / "paper.yaml"), root / "bundle")
    return root


def test_verify_re_runs_a_campaign_from_the_bundles_copy_and_opens_none_of_its_files(campaign_bundle, outside, monkeypatch):
    assert verify_bundle(campaign_bundle / "bundle").ok
    bundle = _copy(campaign_bundle, "campaign")
    copy = bundle / "spec" / "paper.yaml"
    copy.write_text(copy.read_text().replace("spec: model_car.rv", f"spec: {outside}").replace("binding:", "x:"))
    _edit(bundle, lambda r: (r["sources"]["campaign"].update(sha256=_sha(copy)), r["options"].update(campaign_path=str(copy))))
    result, opened_outside = _verify_watching_opens(bundle, campaign_bundle, monkeypatch)
    assert opened_outside == [] and not result.ok, (opened_outside, result.problems)
    assert all(SECRET not in p for p in result.problems)
