"""rvmon calibrate and rvmon inject: known-answer proposals, exact rates without re-running, faults detected."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rvmon
from rvmon.calibration import rates as rates_module
from rvmon.calibration.collect import collect
from rvmon.calibration.propose import Options
from rvmon.calibration.run import calibrate, split
from rvmon.dsl import ir

from .calibration_drives import SIGMA, WIDTH_SPREAD, noisy_drive
from .conftest import SPECS
from .helpers import rvmon_cli

SPEC_PATH = SPECS / "model_car.rv"
SPEC = rvmon.load_spec(SPEC_PATH)
TEXT = SPEC_PATH.read_text()


@pytest.fixture(scope="module")
def drives(tmp_path_factory):
    base = tmp_path_factory.mktemp("drives")
    return [noisy_drive(base / f"nominal{k}.jsonl", 40.0, seed=k) for k in range(3)]


def test_proposals_sit_at_the_known_quantiles(drives):
    """Position differences are Rayleigh(sigma): q = sigma * sqrt(-2 ln(1 - q)); widths uniform(0, spread): q * spread.
    Sampling error: the true quantile lies inside the stated distribution-free 95 % interval."""
    result = calibrate(SPEC, TEXT, drives, Options(quantile=0.99))
    stats = result.record["statistics"]
    truth = {"position": SIGMA * math.sqrt(-2 * math.log(0.01)), "width": 0.99 * WIDTH_SPREAD}
    for attribute, true_q in truth.items():
        low, high = stats[attribute]["overall"]["q_interval_95"]
        assert low <= true_q <= high, (attribute, low, true_q, high)
        empirical = stats[attribute]["overall"]["q0.99"]
        assert result.record["proposals"][attribute] == pytest.approx(math.ceil(round(empirical * 1.1 / 0.01, 9)) * 0.01)


def test_too_few_samples_propose_nothing_and_say_why(drives):
    result = calibrate(SPEC, TEXT, drives[:1], Options(quantile=0.9999))
    assert result.record["proposals"]["position"] is None
    assert (
        "too few samples" in result.record["statistics"]["position"]["reason"]
        and "need at least 100000" in result.record["statistics"]["position"]["reason"]
    )


@pytest.mark.parametrize("scale", [0.4, 0.7, 1.0])
def test_rates_at_other_limits_equal_a_real_run_with_those_limits(drives, scale):
    """The red verdicts predicted from the gated run are those of the monitor compiled with the limits
    (the spec's hazards looked up first: a copy with other limits must not reuse the lookup)."""
    SPEC.hazard(SPEC.hazards[0].id)
    data = collect(SPEC, "d", rvmon.read_events(drives[0]), 3.0)
    limits = np.array([[0.15 * scale, 0.25 * scale, 0.10 * scale, 0.15 * scale]])
    predicted = rates_module.red_mask(data, limits)
    hazards = tuple(ir.replace(h, thresholds=tuple(ir.replace(t, limit=t.limit * scale) for t in h.thresholds)) for h in SPEC.hazards)
    real = [r for r in rvmon.compile(ir.replace(SPEC, hazards=hazards)).run(rvmon.read_events(drives[0])) if isinstance(r, rvmon.Verdict)]
    assert [r.verdict.value == "inconsistent" for r in real] == predicted.tolist()
    assert predicted.any() or scale == 1.0


def test_the_validation_split_never_uses_a_calibration_drive(drives):
    chosen, held = split(drives, 0.34, seed=3)
    assert held and not set(chosen) & set(held) and sorted(chosen + held) == sorted(drives)
    with_split = calibrate(SPEC, TEXT, drives, Options(quantile=0.99), validate=0.34, seed=3)
    alone = calibrate(SPEC, TEXT, chosen, Options(quantile=0.99))
    assert with_split.record["proposals"] == alone.record["proposals"]
    assert {d["drive"] for d in with_split.record["drives"]["held_out"]} == {p.stem for p in held}
    assert "held_out_proposed" in with_split.record["rates"]


def test_injected_faults_above_the_limit_are_detected(drives, tmp_path):
    faulty = tmp_path / "faulty.jsonl"
    result = rvmon_cli("inject", str(drives[0]), "--fault", "shift=0.5", "--fault", "dropped", "--fault", "misclassified",
                       "--fault", "size=0.3", "--fault", "ghost=0.2", "--count", "3", "-o", str(faulty))  # fmt: skip
    assert result.returncode == 0, result.stderr
    labels = json.loads((tmp_path / "faulty.faults.json").read_text())
    assert len(labels["faults"]) == 15 and labels["faulty"] == str(faulty)
    out = tmp_path / "cal"
    result = rvmon_cli(
        "calibrate", str(SPEC_PATH), str(drives[1]), "-o", str(out), "--quantile", "0.99", "--faults", str(tmp_path / "faulty.faults.json")
    )
    assert result.returncode == 0, result.stderr
    record = json.loads((out / "calibration.json").read_text())
    assert {r["kind"]: r["rate"] for r in record["faults"]["at_proposal"]} == dict.fromkeys(
        ("dropped", "ghost", "misclassified", "shift", "size"), 1.0
    )
    assert set(record["faults"]["roc"]) == {"distance", "position", "width", "height"}


def test_inject_is_seeded_and_labels_what_it_changed(drives, tmp_path):
    runs = []
    for k in range(2):
        out = tmp_path / f"f{k}.jsonl"
        assert rvmon_cli("inject", str(drives[0]), "--fault", "dropped", "--count", "2", "--seed", "7", "-o", str(out)).returncode == 0
        runs.append(out.read_bytes())
    assert runs[0] == runs[1] and runs[0] != drives[0].read_bytes()
    labels = json.loads((tmp_path / "f0.faults.json").read_text())["faults"]
    lines = [json.loads(line) for line in runs[0].splitlines()]
    for label in labels:
        hit = [e for e in lines if e.get("source") == label["source"] and label["start"] <= e["t_ns"] / 1e9 < label["end"]]
        assert hit and all(o["id"] != label["object"] for e in hit for o in e["objects"])


def test_write_spec_changes_each_limit_line_and_cites_the_calibration(drives, tmp_path):
    out, new = tmp_path / "cal", tmp_path / "new.rv"
    command = ("calibrate", str(SPEC_PATH), *map(str, drives), "-o", str(out), "--quantile", "0.99", "--write-spec", str(new))
    result = rvmon_cli(*command, "--force")  # these noisy drives: a tighter proposal raises the false alarms (tested below)
    assert result.returncode == 0, result.stderr
    record = json.loads((out / "calibration.json").read_text())
    written = rvmon.load_spec(new)
    limits = {t.attribute: t.limit for t in written.hazards[0].thresholds}
    assert limits == pytest.approx(record["proposals"])
    changed = [line for line in new.read_text().splitlines() if record["id"] in line]
    assert len(changed) == 4 and all("(was " in line for line in changed)


def test_bad_options_are_refused_without_a_traceback(tmp_path):
    result = rvmon_cli("calibrate", str(SPEC_PATH), str(tmp_path / "none.jsonl"), "-o", str(tmp_path / "x"), "--validate", "150%")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    result = rvmon_cli("inject", str(tmp_path / "none.jsonl"), "--fault", "melted", "-o", str(tmp_path / "y.jsonl"))
    assert result.returncode == 2 and "unknown fault 'melted'" in result.stderr


def test_holding_out_a_share_of_one_drive_is_an_error_that_says_what_to_do(tmp_path):
    """Issue 34: --validate 30% with one drive exited 0 with held_out: [] and no word."""
    drive = SPECS / "drives" / "d01.jsonl"
    result = rvmon_cli("calibrate", str(SPEC_PATH), str(drive), "--validate", "30%", "--quantile", "0.9", "-o", str(tmp_path / "out"))
    assert result.returncode == 2 and "needs at least two drives" in result.stderr and "--validate 0%" in result.stderr
    assert not (tmp_path / "out").exists()
    with pytest.raises(ValueError, match="at least two"):
        split([drive], 0.3, seed=0)
    assert split([drive], 0.0, seed=0) == ([drive], [])


def test_a_fault_count_that_does_not_fit_says_the_largest_that_does(tmp_path):
    """Issue 34: --count 10 on a 5 s drive said only 'room for 4'."""
    drive = SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"
    result = rvmon_cli("inject", str(drive), "--fault", "dropped", "--count", "10", "-o", str(tmp_path / "f.jsonl"))
    assert result.returncode == 2 and "--count 4 fits" in result.stderr, result.stderr
    assert rvmon_cli("inject", str(drive), "--fault", "dropped", "--count", "4", "-o", str(tmp_path / "f.jsonl")).returncode == 0
    result = rvmon_cli("inject", str(drive), "--fault", "dropped", "--fault", "ghost", "--count", "3", "-o", str(tmp_path / "g.jsonl"))
    assert result.returncode == 2 and "--count 2 fits" in result.stderr, result.stderr


@pytest.mark.parametrize(
    ("labels", "message"),
    [
        ('{"drive": 5}', ": error: not fault labels as rvmon inject writes them: Expected `str`, got `int` - at `$.drive`"),
        ("nope", ":1:1: error: the fault labels file is not valid JSON: Expecting value"),
        (
            '{"drive": "a", "faulty": "b", "faults": [{"kind": "drop"}]}',
            ": error: not fault labels as rvmon inject writes them: Object missing required field `source`",
        ),
        (
            '{"drive": "a", "faulty": "b", "faults": [], "x": ' + "[" * 50_000 + "]" * 50_000 + "}",
            ": error: the fault labels file is not valid JSON: nested too deeply",
        ),
    ],
)
def test_a_bad_labels_file_is_a_located_error(tmp_path, labels, message):
    drive = SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"
    path = tmp_path / "bad.faults.json"
    path.write_text(labels)
    result = rvmon_cli("calibrate", str(SPEC_PATH), str(drive), "-o", str(tmp_path / "cal"), "--faults", str(path))
    assert result.returncode == 2 and f"{path}{message}" in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize(
    ("record", "message"),
    [
        ("garbage", ":1:1: error: the calibration record is not valid JSON"),
        ("[]", ": error: not a calibration record"),
        ('{"id": "cal-0", "proposals": {"position": "far"}}', ": error: not a calibration record"),
    ],
)
def test_evidence_with_a_bad_calibration_record_is_a_located_error(tmp_path, record, message):
    path = tmp_path / "calibration.json"
    path.write_text(record)
    drive = SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"
    result = rvmon_cli("evidence", str(SPEC_PATH), str(drive), "-o", str(tmp_path / "bundle"), "--calibration", str(path))
    assert result.returncode == 2 and f"{path}{message}" in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert not (tmp_path / "bundle").exists()


def test_inject_never_writes_over_its_drive(tmp_path):
    drive = tmp_path / "drive.jsonl"
    drive.write_bytes((SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl").read_bytes())
    for extra in (("-o", str(drive)), ("-o", str(tmp_path / "faulty.jsonl"), "--labels", str(drive))):
        result = rvmon_cli("inject", str(drive), "--fault", "dropped", "--count", "1", *extra)
        assert result.returncode == 1 and "would overwrite the input" in result.stderr, result.stderr
    assert drive.read_bytes() == (SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl").read_bytes()


@pytest.mark.parametrize(
    ("fault", "said"),
    [
        ("shift=abc", "--fault shift=abc: the magnitude must be a positive number, e.g. shift=0.3 (got 'abc')"),
        ("shift=-1", "fault shift: the magnitude must be a positive number (got -1)"),
        ("melt", "unknown fault 'melt'; known:"),
    ],
)
def test_a_bad_fault_is_said_in_the_users_words(tmp_path, fault, said):
    drive = SPECS / "drives" / "d01.jsonl"
    result = rvmon_cli("inject", str(drive), "--fault", fault, "-o", str(tmp_path / "f.jsonl"))
    assert result.returncode == 2 and said in result.stderr and "could not convert" not in result.stderr, result.stderr


def test_an_evidence_bundle_carries_the_calibration_and_verify_checks_it(drives, tmp_path):
    cal, new, bundle = tmp_path / "cal", tmp_path / "new.rv", tmp_path / "bundle"
    options = ("-o", str(cal), "--quantile", "0.99", "--write-spec", str(new), "--force")
    written = rvmon_cli("calibrate", str(SPEC_PATH), *map(str, drives), *options)
    assert written.returncode == 0, written.stderr
    result = rvmon_cli("evidence", str(new), str(drives[0]), "-o", str(bundle), "--calibration", str(cal))
    assert result.returncode in (0, 3), result.stderr
    evidence = json.loads((bundle / "evidence.json").read_text())
    record = json.loads((cal / "calibration.json").read_text())
    assert evidence["calibration"]["id"] == record["id"] and len(evidence["calibration"]["lines"]) == 4
    assert all(line["agrees"] for line in evidence["calibration"]["lines"])
    assert "calibration/report.html" in (bundle / "report.html").read_text()
    assert rvmon_cli("verify", str(bundle)).returncode == 0
    copy = bundle / "calibration" / "calibration.json"
    copy.write_text(copy.read_text().replace('"margin": 0.1', '"margin": 0.2'))
    checked = rvmon_cli("verify", str(bundle))
    assert checked.returncode == 1 and "does not match its id" in checked.stderr


def test_faults_in_a_recording_are_written_as_the_same_message_types(tmp_path):
    from rvmon.io.ros.recording import open_recording

    source = SPECS / "recordings" / "moving_vehicle.mcap"
    faulty = tmp_path / "faulty.mcap"
    result = rvmon_cli("inject", str(source), "--spec", str(SPEC_PATH), "--fault", "shift=0.3", "--fault", "dropped", "--count", "2",
                       "--duration", "0.2", "-o", str(faulty))  # fmt: skip
    assert result.returncode == 0, result.stderr
    original, changed = open_recording(source), open_recording(faulty)
    assert changed.topics == original.topics and changed.counts == original.counts
    before = {(m.topic, m.log_ns): bytes(m.data) for m in original.messages(set(original.topics))}
    after = {(m.topic, m.log_ns): bytes(m.data) for m in changed.messages(set(changed.topics))}
    differ = {key for key in before if before[key] != after[key]}
    assert differ and {topic for topic, _ in differ} <= {"/perception/camera/detections", "/perception/lidar/objects"}
    out = tmp_path / "cal"
    result = rvmon_cli(
        "calibrate", str(SPEC_PATH), str(source), "-o", str(out), "--quantile", "0.9", "--faults", str(tmp_path / "faulty.faults.json")
    )
    assert result.returncode == 0, result.stderr
    record = json.loads((out / "calibration.json").read_text())
    assert record["faults"]["at_proposal"] and all(r["rate"] == 1.0 for r in record["faults"]["at_proposal"])


def test_a_manifest_gives_the_km_of_the_per_km_rates(drives, tmp_path):
    manifest = tmp_path / "fleet.yaml"
    manifest.write_text("drives:\n" + "".join(f"  - {{path: {p}, km: 0.5}}\n" for p in drives))
    out = tmp_path / "cal"
    assert rvmon_cli("calibrate", str(SPEC_PATH), str(manifest), "-o", str(out), "--quantile", "0.99").returncode == 0
    rates = json.loads((out / "calibration.json").read_text())["rates"]["current"]
    assert rates["km"] == 1.5 and rates["red_episodes_per_km"] == pytest.approx(rates["red_episodes"] / 1.5)


BAD_LINES = [
    '{"kind":"objects"}',
    "not json",
    '{"kind":"objects","source":"camera","t":"x","objects":[]}',
    "[1,2]",
    '{"kind":"ego","t":1e400,"speed":0,"steering_angle":0}',
    "",
    "\u00ff",
]


@settings(max_examples=30, deadline=None)
@given(st.lists(st.sampled_from(BAD_LINES), min_size=1, max_size=8))
def test_inject_copies_every_line_rvmon_would_reject_and_never_fails_on_it(bad_lines):
    import tempfile
    from pathlib import Path

    from rvmon.calibration.inject import inject_file

    with tempfile.TemporaryDirectory() as tmp:
        good = noisy_drive(Path(tmp) / "d.jsonl", 8.0, seed=1).read_text().splitlines()
        lines = good[:100] + bad_lines + good[100:]
        drive, out = Path(tmp) / "mixed.jsonl", Path(tmp) / "out.jsonl"
        drive.write_text("\n".join(lines) + "\n")
        labels = inject_file(drive, out, [("dropped", None)], 2, 0.5, seed=3)
        written = out.read_text().splitlines()
        assert len(written) == len(lines) and written[100 : 100 + len(bad_lines)] == bad_lines and len(labels) == 2


def test_a_proposal_that_worsens_the_false_alarms_is_said_and_written_only_with_force(tmp_path):
    """Issue 34: --quantile 0.9 gave many times the red episodes of the current limits without a word."""
    drives = sorted(str(p) for p in (SPECS / "drives").glob("d0*.jsonl"))
    out, new = tmp_path / "out", tmp_path / "new.rv"
    result = rvmon_cli("calibrate", str(SPEC_PATH), *drives, "--quantile", "0.9", "-o", str(out), "--write-spec", str(new))
    assert result.returncode == 1 and "raises the false alarms" in result.stderr and "--force" in result.stderr
    assert not new.exists() and (out / "calibration.json").exists()
    record = json.loads((out / "calibration.json").read_text())
    worse = record["worsens_false_alarms"]
    assert worse["proposed_episodes"] > 2 * worse["current_episodes"] and worse["drives"] == "calibration"
    assert "raises the false alarms" in (out / "report.html").read_text()
    forced = rvmon_cli("calibrate", str(SPEC_PATH), *drives, "--quantile", "0.9", "-o", str(out), "--write-spec", str(new), "--force")
    assert forced.returncode == 0 and new.exists()
    rvmon.load_spec(new)


@pytest.mark.slow
def test_the_quantile_interval_covers_the_known_quantile_on_drives_with_known_noise(tmp_path):
    """Issue 34: each camera list is compared twice, so the samples come in dependent pairs; an interval that took them
    as independent covered the true quantile ~83 % of the time. The camera's position noise is known (Rayleigh(SIGMA)):
    the 95 % interval must cover its 0.9 quantile in at least 93 of 100 seeded drives, and the minimum-sample rule
    counts each camera measurement once."""
    q = 0.9
    true = SIGMA * math.sqrt(-2 * math.log(1 - q))
    covered = 0
    for seed in range(100):
        drive = noisy_drive(tmp_path / f"d{seed}.jsonl", 20, seed)
        overall = calibrate(SPEC, TEXT, [drive], Options(quantile=q)).record["statistics"]["position"]["overall"]
        low, high = overall["q_interval_95"]
        covered += low <= true <= high
        assert overall["draws"] * 2 == overall["n"] or overall["draws"] * 2 == overall["n"] + 1  # compared twice, counted once
    assert covered >= 93, covered


def test_dependent_samples_widen_the_interval_and_the_minimum_counts_distinct_draws():
    from rvmon.calibration.propose import dependence, propose, quantile_interval

    rng = np.random.default_rng(7)
    values = np.hypot(*rng.normal(0, SIGMA, (2, 2000)))
    twice = np.repeat(values, 2)
    assert dependence(values, 0.99) == pytest.approx(1.0, abs=0.3) and dependence(twice, 0.99) > 1.3  # 2 in truth; 40 exceedances
    low, high = quantile_interval(values, 0.9)
    low2, high2 = quantile_interval(twice, 0.9)
    assert high2 - low2 >= 0.8 * (high - low)  # about as wide (as independent samples, twice as many would give 0.71x)
    groups = np.repeat([0, 1], len(twice) // 2)
    assert dependence(twice, 0.99, groups) > 1.3  # within each drive; never across the seam
    many = np.repeat(np.hypot(*rng.normal(0, SIGMA, (2, 6000))), 2)  # 12 000 comparisons of 6 000 draws
    options = Options(quantile=0.999)
    assert propose(many, options)[0] is not None
    limit, why = propose(many, options, draws=6000)
    assert limit is None and "6000 distinct draws (12000 comparisons)" in why


def test_a_drive_named_twice_is_one_drive():
    drive = SPECS / "drives" / "d01.jsonl"
    with pytest.raises(ValueError, match="at least two"):
        split([drive, drive], 0.5, seed=0)
    assert split([drive, drive], 0.0, seed=0) == ([drive], [])


def test_a_repeat_many_samples_apart_is_dependence_and_an_unbounded_end_is_said():
    """From a review: a list of m objects compared twice repeats m samples apart (Geyer's sequence stopped before
    lag m and took them as independent), and an upper rank beyond the samples was cut to the maximum."""
    from rvmon.calibration.propose import dependence, quantile_interval

    rng = np.random.default_rng(3)
    for m in (3, 8):
        lists = rng.random((1500, m))
        values = np.concatenate([np.concatenate([row, row]) for row in lists])
        assert dependence(values, 0.9) > 1.6, m
    low, high = quantile_interval(rng.random(500), 0.999)
    assert high is None and low is not None  # 500 samples do not bound the 0.999 quantile from above
