"""Evidence bundles: contents, the verdict chain, traceability exports, reproducibility and tampering."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from rvmon.dsl import load_spec, parse_spec
from rvmon.evidence.bundle import BundleOptions, canonical_spec, verify_bundle, write_bundle
from rvmon.evidence.chain import verify_chain

from .conftest import MODEL_CAR, SPECS
from .helpers import rvmon_cli

MODES_SPEC = SPECS / "model_car_modes.rv"
DEGRADE = SPECS / "scenarios" / "degrade_and_recover.jsonl"
MOVING = SPECS / "recordings" / "moving_vehicle.mcap"


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    """One bundle of a temporal spec over a JSON Lines log and an MCAP recording (built once)."""
    out = tmp_path_factory.mktemp("bundle") / "evidence"
    options = BundleOptions(MODES_SPEC, [("degrade", DEGRADE), ("moving", MOVING)], SPECS / "model_car.binding.yaml")
    write_bundle(options, out)
    return out


def _evidence(directory):
    return json.loads((directory / "evidence.json").read_text())


def test_evidence_json_accounts_for_everything(bundle):
    e = _evidence(bundle)
    assert e["environment"]["tool"] == "rvmon" and e["environment"]["dependencies"]["numpy"]
    assert [i["label"] for i in e["inputs"]] == ["degrade", "moving"]
    degrade, moving = e["inputs"]
    assert degrade["summary"]["lines"] == 540 and moving["summary"]["lines"] == 700  # 700 messages
    assert len(degrade["sha256"]) == 64 and degrade["size"] == DEGRADE.stat().st_size
    sr1 = e["requirements"]["SR-1"]
    # SR-1 is evaluated at every object list of both inputs
    assert sr1["evaluations"] == sum(sr1["counts"].values()) == sum(i["summary"]["events"]["objects"] for i in e["inputs"])
    assert abs(sum(sr1["time_fractions"].values()) - 1) < 1e-5
    # episodes: the camera misses the pedestrian 2.0-2.6 s in one log, the lidar 1.2-1.6 s in the other
    starts = sorted((ep["input"], round(ep["start"], 1)) for ep in sr1["violation_episodes"])
    assert starts == [("degrade", 2.0), ("moving", 1.2)]
    first = next(ep for ep in sr1["violation_episodes"] if ep["input"] == "moving")
    assert first["first_witness"]["objects"][0]["class"] == "pedestrian" and first["duration"] > 0.3
    assert sr1["rates"]["violations_per_hour"] == pytest.approx(2 / e["operation"]["hours"], rel=1e-4)
    assert e["operation"]["km"] > 0.004  # the moving vehicle drives about 5 m
    assert e["requirements"]["SR-2"]["kind"] == "temporal" and e["requirements"]["SR-2"]["episodes"] >= 1
    assert [m["to"] for m in e["modes"] if m["input"] == "degrade"][:2] == ["degraded", "nominal"]
    assert e["health"]["lines_rejected"] == 0 and e["verdict_log"]["records"] == sum(
        i["summary"]["verdicts"]["total"] + i["summary"]["mode_changes"] + i["summary"]["rejected"] for i in e["inputs"]
    )


def test_the_verdict_log_is_chained(bundle):
    e = _evidence(bundle)
    check = verify_chain(bundle / "verdicts.jsonl", e["verdict_log"]["genesis"])
    assert check.ok and check.head == e["verdict_log"]["head"] and check.records == e["verdict_log"]["records"]
    first = json.loads((bundle / "verdicts.jsonl").read_text().splitlines()[0])
    assert set(first) == {"seq", "input", "record", "prev", "hash"} and first["record"]["kind"] == "verdict"


def test_bundles_are_byte_identical_and_verify(bundle, tmp_path):
    again = tmp_path / "again"
    write_bundle(BundleOptions(MODES_SPEC, [("degrade", DEGRADE), ("moving", MOVING)], SPECS / "model_car.binding.yaml"), again)
    for path in sorted(p for p in bundle.rglob("*") if p.is_file()):
        assert (again / path.relative_to(bundle)).read_bytes() == path.read_bytes(), path.name
    assert verify_bundle(bundle).ok


def _copy(bundle, tmp_path):
    target = tmp_path / "copy"
    shutil.copytree(bundle, target)
    return target


def _lines(path):
    return path.read_text().splitlines(keepends=True)


TAMPERING = {
    "evidence.json": lambda d: (d / "evidence.json").write_text(
        (d / "evidence.json").read_text().replace('"lines_rejected": 0', '"lines_rejected": 1')
    ),
    "report.html": lambda d: (d / "report.html").write_text((d / "report.html").read_text().replace("Evidence report", "Evidence rapport")),
    "trace.lobster": lambda d: (d / "trace.lobster").write_text((d / "trace.lobster").read_text().replace('"fail"', '"ok"')),
    "requirements.lobster": lambda d: (d / "requirements.lobster").write_text(
        (d / "requirements.lobster").read_text().replace("violated", "holds")
    ),
    "safety-case.gsn.yaml": lambda d: (d / "safety-case.gsn.yaml").write_text((d / "safety-case.gsn.yaml").read_text() + "# hello\n"),
    "spec copy": lambda d: (d / "spec" / "model_car_modes.rv").write_text(
        (d / "spec" / "model_car_modes.rv").read_text().replace("0.15 m", "0.50 m")
    ),
    "SHA256SUMS": lambda d: (d / "SHA256SUMS").write_text((d / "SHA256SUMS").read_text()[:-80]),
}


@pytest.mark.parametrize("kind", sorted(TAMPERING))
def test_tampering_with_any_file_is_detected(bundle, tmp_path, kind):
    copy = _copy(bundle, tmp_path)
    before = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    TAMPERING[kind](copy)
    assert before != {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}  # the tampering took
    result = verify_bundle(copy)
    assert not result.ok and result.problems


@pytest.mark.parametrize(
    "record",
    ["[" * 100_000 + "]" * 100_000, "[]", '{"artefacts": 5}', '{"sources": {"spec": "x"}}', '{"inputs": [1]}', "\udcff"],
)
def test_an_evidence_record_replaced_by_other_json_is_not_verified_and_says_why(bundle, tmp_path, record):
    copy = _copy(bundle, tmp_path)
    (copy / "evidence.json").write_text(record, encoding="utf-8", errors="surrogateescape")
    result = verify_bundle(copy)
    assert not result.ok and any(problem.startswith("evidence.json: ") for problem in result.problems), result.problems


@pytest.mark.parametrize("how", ["alter", "remove", "insert", "swap", "truncate"])
def test_tampering_with_a_single_verdict_record_is_detected(bundle, tmp_path, how):
    copy = _copy(bundle, tmp_path)
    log = copy / "verdicts.jsonl"
    lines = _lines(log)
    if how == "alter":
        lines[100] = (
            lines[100]
            .replace('"inconsistent"', '"consistent"')
            .replace('"satisfied"', '"violated"')
            .replace('"consistent"', '"inconsistent"', 1)
        )
    elif how == "remove":
        del lines[100]
    elif how == "insert":
        lines.insert(100, lines[99])
    elif how == "swap":
        lines[100], lines[101] = lines[101], lines[100]
    else:
        lines = lines[:-3]
    log.write_text("".join(lines))
    check = verify_chain(log, _evidence(copy)["verdict_log"]["genesis"])
    result = verify_bundle(copy)
    assert not result.ok
    if how == "truncate":
        assert check.ok and any("ends elsewhere" in p for p in result.problems)
    else:
        assert not check.ok and "line 101" in check.problem


def test_an_altered_input_is_detected(bundle, tmp_path):
    drive = tmp_path / "drive.jsonl"
    shutil.copyfile(DEGRADE, drive)
    out = tmp_path / "b"
    write_bundle(BundleOptions(MODEL_CAR, [("drive", drive)]), out)
    assert verify_bundle(out).ok
    drive.write_text(drive.read_text().replace('"speed":0.0', '"speed":0.5', 1))
    result = verify_bundle(out)
    assert not result.ok and "differs from the recorded input" in result.problems[0]


def test_verify_reports_the_first_difference_of_a_rerun(bundle, tmp_path):
    """A bundle whose hashes were all fixed up after an edit: only the re-run can tell."""
    copy = _copy(bundle, tmp_path)
    path = copy / "report.html"
    path.write_text(path.read_text().replace("Evidence report", "Evidence rapport"))
    e = _evidence(copy)
    from rvmon.evidence.bundle import _write_sums, sha256_file

    e["artefacts"]["report.html"] = sha256_file(path)
    (copy / "evidence.json").write_text(json.dumps(e, indent=2, ensure_ascii=False) + "\n")
    _write_sums(copy)
    result = verify_bundle(copy)
    assert any(p.startswith("report.html: differs from the re-run at line") for p in result.problems)


def test_the_command_line(bundle, tmp_path):
    out = tmp_path / "cli"
    made = rvmon_cli("evidence", str(MODEL_CAR), str(SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"), "-o", str(out))
    assert made.returncode == 0, made.stderr
    assert "SR-1: 200 evaluations (199 inconsistent, 1 no_data); 1 violation episode" in made.stderr
    assert "\x1b[" not in made.stderr  # no progress bar when not on a terminal
    ok = rvmon_cli("verify", str(out))
    assert ok.returncode == 0 and "verified" in ok.stdout
    (out / "verdicts.jsonl").write_text((out / "verdicts.jsonl").read_text().replace('"inconsistent"', '"consistent"', 1))
    bad = rvmon_cli("verify", str(out))
    assert bad.returncode == 1 and "the hash chain breaks at line 2" in bad.stderr
    again = rvmon_cli("evidence", str(MODEL_CAR), str(DEGRADE), "-o", str(out))
    assert again.returncode == 2 and "not empty" in again.stderr


def test_campaign_evidence_carries_the_matrix(tmp_path):
    out = tmp_path / "campaign"
    result = rvmon_cli("campaign", str(SPECS / "campaigns" / "paper.yaml"), "--evidence", str(out), "-o", str(tmp_path / "m"))
    assert result.returncode == 0, result.stderr
    e = _evidence(out)
    assert e["campaign"]["passed"] and [i["label"] for i in e["inputs"]] == ["TS 1", "TS 2", "TS 3"]
    assert "every cell as expected" in (out / "report.html").read_text()
    assert verify_bundle(out).ok


def test_the_canonical_spec_hash_ignores_layout_and_comments():
    text = MODEL_CAR.read_text()
    spaced = "# a comment\n\n" + text.replace("reaction time 0.10 s", "reaction time 100 ms")
    assert canonical_spec(parse_spec(spaced, "x.rv")) == canonical_spec(load_spec(MODEL_CAR))
    assert canonical_spec(parse_spec(text.replace("0.15 m", "0.16 m"), "x.rv")) != canonical_spec(load_spec(MODEL_CAR))


# traceability formats -------------------------------------------------------------------------


def test_lobster_traces_are_read_by_lobster_and_pass_its_tracing_policy(bundle, tmp_path):
    from lobster.common.errors import Message_Handler
    from lobster.common.io import lobster_read

    items: dict = {}
    handler = Message_Handler()
    lobster_read(handler, str(bundle / "requirements.lobster"), "requirements", items)
    lobster_read(handler, str(bundle / "trace.lobster"), "activities", items)
    assert {"req SR-1", "req SR-2", "req SR-3", "req SR-4"} <= set(items)
    assert items["req SR-1"].status.startswith("violated")
    activities = [i for i in items.values() if i.kind == "test"]
    assert {a.status for a in activities} == {"ok", "fail"}
    config = tmp_path / "lobster.conf"
    config.write_text(
        'requirements "Safety requirements" {\n  source: "requirements.lobster";\n}\n'
        'activity "Runtime monitoring" {\n  source: "trace.lobster";\n  trace to: "Safety requirements";\n}\n'
    )
    for name in ("requirements.lobster", "trace.lobster"):
        shutil.copyfile(bundle / name, tmp_path / name)
    tool = str(Path(sys.executable).parent / "lobster-report")
    report = subprocess.run(
        [tool, "--lobster-config", str(config), "--out", "report.lobster"], cwd=tmp_path, capture_output=True, text=True
    )
    assert report.returncode == 0, report.stdout + report.stderr
    data = json.loads((tmp_path / "report.lobster").read_text())
    assert data["schema"] == "lobster-report"
    tracing = {item["tag"]: item["tracing_status"] for level in data["levels"] for item in level["items"]}
    assert tracing["req SR-1"] == "OK"  # every requirement is traced by its monitoring activities


GSN_PREFIXES = ("Sn", "G", "S", "C", "A", "J")


def _gsn_kind(node_id: str) -> str:
    return next(p for p in GSN_PREFIXES if node_id.startswith(p))


def test_the_gsn_fragment_follows_gsn2x_structure(bundle):
    """gsn2x's documented rules: typed ids, text on every node, supportedBy from goals to goals, strategies
    and solutions and from strategies to goals, inContextOf to contexts, assumptions and justifications, one root, no cycles."""
    doc = yaml.safe_load((bundle / "safety-case.gsn.yaml").read_text())
    nodes = {k: v for k, v in doc.items() if k != "module"}
    assert doc["module"]["name"]
    supported = set()
    for node_id, node in nodes.items():
        kind = _gsn_kind(node_id)
        assert isinstance(node["text"], str) and node["text"]
        assert set(node) <= {"text", "supportedBy", "inContextOf", "url", "undeveloped", "level"}
        for target in node.get("supportedBy", []):
            allowed = ("G", "S", "Sn") if kind == "G" else ("G",)  # a strategy is supported by goals only
            assert kind in ("G", "S") and target in nodes and _gsn_kind(target) in allowed
            supported.add(target)
        for target in node.get("inContextOf", []):
            assert target in nodes and _gsn_kind(target) in ("C", "A", "J")
    roots = [n for n in nodes if _gsn_kind(n) == "G" and n not in supported]
    assert roots == ["G_top"]
    solutions = [n for n in nodes if _gsn_kind(n) == "Sn"]
    digest = _evidence(bundle)["artefacts"]["verdicts.jsonl"]
    assert solutions and any(digest in nodes[s]["text"] for s in solutions)


def test_a_progress_bar_only_on_a_terminal(monkeypatch):
    from rvmon.cli import commands as cli

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    assert cli._progress() == (None, None)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    bar, advance = cli._progress()
    with bar:
        advance(1000)
    assert bar.tasks[0].completed == 1000


def test_a_failing_evidence_run_leaves_nothing_behind_and_can_be_retried(tmp_path):
    from .conftest import SPECS
    from .helpers import rvmon_cli

    out = tmp_path / "mbundle"
    inputs = [str(SPECS / "scenarios" / "degrade_and_recover.jsonl"), str(SPECS / "recordings" / "moving_vehicle.mcap")]
    first = rvmon_cli("evidence", str(SPECS / "model_car_modes.rv"), *inputs, "-o", str(out))
    assert first.returncode == 2 and "recordings need a topic binding" in first.stderr, first.stderr
    assert not out.exists() and not [p for p in tmp_path.iterdir() if "partial" in p.name]
    bad_binding = tmp_path / "bad.yaml"
    bad_binding.write_text("reorder window: 50\n")
    second = rvmon_cli("evidence", str(SPECS / "model_car_modes.rv"), *inputs, "-o", str(out), "--binding", str(bad_binding))
    assert second.returncode == 2 and "bad.yaml:1:" in second.stderr, second.stderr
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["bad.yaml"]
    retry = rvmon_cli(
        "evidence", str(SPECS / "model_car_modes.rv"), *inputs, "-o", str(out), "--binding", str(SPECS / "model_car.binding.yaml")
    )
    assert retry.returncode == 4, retry.stderr  # written, but the spec's acceptance criteria are not met by 6 s of driving
    assert "acceptance, spec line 42: NOT MET" in retry.stderr
    assert (out / "evidence.json").is_file() and rvmon_cli("verify", str(out)).returncode == 0


def test_acceptance_criteria_are_judged_in_the_bundle_and_the_exit_status(bundle):
    """model_car_modes.rv's acceptance section, on 6 s of driving: said criterion by criterion, never met by default."""
    e = _evidence(bundle)
    statuses = {c["line"]: c["status"] for c in e["acceptance"]}
    assert statuses == {42: "not met", 43: "not met", 44: "not met", 45: "met"}
    assert any("acceptance criterion (spec line 42) not met" in r for r in e["safety_case"]["reasons"])
    gsn = yaml.safe_load((bundle / "safety-case.gsn.yaml").read_text())
    assert gsn["G_top"]["text"].startswith("NOT SUPPORTED by this evidence")
    assert "Acceptance criteria" in (bundle / "report.html").read_text()


@pytest.mark.parametrize(
    ("criterion", "status", "said"),
    [
        ("SR-1 may be inconsistent at most 100000 times per 1 h, at 95 % confidence", 0, "MET - SR-1"),
        ("SR-1 may be inconsistent at most once per 1000 h of driving, at 95 % confidence", 4, "2996 h would show it"),
    ],
)
def test_the_exit_status_of_evidence_says_whether_every_criterion_is_met(tmp_path, criterion, status, said):
    from .helpers import rvmon_cli

    spec = tmp_path / "spec.rv"
    spec.write_text(MODEL_CAR.read_text() + f"acceptance:\n  {criterion}\n")
    drive = SPECS / "scenarios" / "ts3_traffic_light_inside_roi.jsonl"  # 5 s, consistent
    result = rvmon_cli("evidence", str(spec), str(drive), "-o", str(tmp_path / "b"))
    assert result.returncode == status, result.stderr
    assert said in result.stderr


def test_a_spec_error_is_reported_at_the_path_as_given(tmp_path, monkeypatch):
    """As check and run report it: typo.rv:6:3, not the absolute path the bundle reads the spec by."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "typo.rv").write_text((SPECS / "model_car.rv").read_text().replace("wheelbase", "wheelbse", 1))
    result = rvmon_cli("evidence", "typo.rv", str(SPECS / "scenarios" / "ts1_pedestrian_outside_roi.jsonl"), "-o", "bundle")
    assert result.returncode == 2 and result.stderr.startswith("typo.rv:"), result.stderr
    assert not (tmp_path / "bundle").exists()
