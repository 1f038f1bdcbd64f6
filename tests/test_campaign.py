"""Test campaigns: the hypothesis language, the campaign file, the result matrix and the command line."""

from __future__ import annotations

import json
from collections import Counter

import pytest

from rvmon.dsl import SpecError
from rvmon.evidence.campaign import load_campaign, parse_campaign, render_markdown, run_campaign
from rvmon.evidence.hypotheses import HypothesisError, RunView, evaluate, parse_hypothesis

from .conftest import SPECS
from .helpers import rvmon_cli

PAPER = SPECS / "campaigns" / "paper.yaml"


def test_the_paper_campaign_reproduces_table_i():
    result = run_campaign(load_campaign(PAPER))
    matrix = {(c.hypothesis, c.scenario): c.outcome.holds for c in result.cells}
    assert matrix == {
        ("H1", "TS 1"): True, ("H1", "TS 2"): False, ("H1", "TS 3"): True,
        ("H2", "TS 1"): False, ("H2", "TS 2"): True, ("H2", "TS 3"): False,
    }  # fmt: skip
    assert result.passed
    assert result.cell("H1", "TS 2").outcome.counts == Counter(inconsistent=196)


def _view(verdicts, modes=(), last=None):
    return RunView(list(verdicts), list(modes), last or {}, {"SR-1": "consistency", "SR-2": "temporal"})


@pytest.mark.parametrize(
    ("claim", "holds"),
    [
        ("consistent throughout", False),  # the no_data at 0.0 s breaks it: throughout is strict
        ("consistent throughout after 100 ms", False),  # the inconsistent at 0.5 s
        ("consistent throughout before 500 ms after 100 ms", True),
        ("inconsistent at least once after 0.4 s", True),
        ("inconsistent at least once after 0.6 s", False),
        ("never inconsistent before 0.5 s", True),
        ("never no_data after 0.05 s before 1.2 s", True),
        ("never no_data after 0.05 s", False),
        ("no_data within 300 ms after the lidar stops", True),
        ("no_data within 100 ms after the lidar stops", False),
        ("mode degraded within 200 ms of the first violation", True),
        ("mode degraded within 50 ms of the first violation", False),
    ],
)
def test_claims(claim, holds):
    view = _view(
        [
            (0.0, "SR-1", "no_data"),
            (0.2, "SR-1", "consistent"),
            (0.5, "SR-1", "inconsistent"),
            (0.9, "SR-1", "consistent"),
            (1.3, "SR-1", "no_data"),
        ],
        modes=[(0.6, "degraded")],
        last={"lidar": 1.05},
    )
    assert evaluate(parse_hypothesis(claim), view).holds is holds, claim


def test_scope_by_requirement_and_verdict_kind():
    view = _view([(0.1, "SR-1", "consistent"), (0.1, "SR-2", "violated"), (0.2, "SR-1", "consistent")])
    assert evaluate(parse_hypothesis("consistent throughout"), view).holds  # SR-2 is temporal: not in scope
    assert not evaluate(parse_hypothesis("never violated"), view).holds
    assert evaluate(parse_hypothesis("never violated"), view, requirement="SR-1").holds
    assert evaluate(parse_hypothesis("mode x within 1 s of the first violation"), view).witness.startswith("no change to mode x")


def test_a_claim_that_does_not_parse_says_where_and_what_fits():
    with pytest.raises(HypothesisError) as caught:
        parse_hypothesis("no_data within 300 after the lidar stops")
    assert caught.value.column == 20 and "a unit (ms, s)" in caught.value.expected


def test_campaign_errors_are_located():
    text = PAPER.read_text().replace("claim: consistent throughout after 100 ms", "claim: consistent thruout after 100 ms")
    with pytest.raises(SpecError) as caught:
        parse_campaign(text, PAPER)
    rendered = caught.value.render()
    assert "paper.yaml:18:23: error: hypotheses.H1.claim: this claim does not parse" in rendered
    assert "expected: at, throughout, within" in rendered

    text = PAPER.read_text().replace("expect: {TS 1: true, TS 2: false, TS 3: true}", "expect: {TS 1: true, TS 4: false}")
    text = text.replace("requirement: SR-1\n    expect: {TS 1: false", "requirement: SR-9\n    expect: {TS 1: false")
    text = text.replace("../scenarios/ts3_traffic_light_inside_roi.jsonl", "../scenarios/ts3_missing.jsonl")
    with pytest.raises(SpecError) as caught:
        parse_campaign(text, PAPER)
    rendered = caught.value.render()
    assert "hypotheses.H1.expect: no scenario 'TS 4'" in rendered
    assert "scenarios.TS 3.input: no such file" in rendered
    with pytest.raises(SpecError, match="colour"):
        parse_campaign(PAPER.read_text().replace("campaign: The paper", "colour: red\ncampaign: The paper"), PAPER)


def test_an_unknown_requirement_is_named(tmp_path):
    text = PAPER.read_text().replace("requirement: SR-1\n    expect: {TS 1: false", "requirement: SR-9\n    expect: {TS 1: false")
    with pytest.raises(SpecError) as caught:
        parse_campaign(text, PAPER)
    assert "hypotheses.H2.requirement: the spec has no requirement 'SR-9'" in caught.value.render()


def test_yaml_in_a_campaign_is_data(tmp_path):
    with pytest.raises(SpecError, match="not plain data"):
        parse_campaign("campaign: !!python/object/apply:os.system ['echo no']\n", tmp_path / "c.yaml")


def test_campaign_command_writes_markdown_and_json_and_exits_by_the_expectations(tmp_path):
    result = rvmon_cli("campaign", str(PAPER), "-o", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    assert "H1            True        False       True" in result.stdout and "Every cell is as expected." in result.stdout
    data = json.loads((tmp_path / "out" / "campaign.json").read_text())
    assert data["passed"] and len(data["cells"]) == 6 and data["runs"]["TS 2"]["verdicts"]["inconsistent"] == 199
    assert "| H1 | consistent throughout after 100 ms | True | False | True |" in (tmp_path / "out" / "campaign.md").read_text()
    # a hypothesis that does not hold where it is expected to: exit 1
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text(
        PAPER.read_text().replace("expect: {TS 1: true, TS 2: false, TS 3: true}", "expect: {TS 1: true, TS 2: true, TS 3: true}")
    )
    for line in ("spec: ../model_car.rv", "../scenarios/"):
        wrong.write_text(wrong.read_text().replace(line, line.replace("..", str(SPECS))))
    failed = rvmon_cli("campaign", str(wrong), "-o", str(tmp_path / "w"))
    assert failed.returncode == 1 and "H1 on TS 2: False" in failed.stdout and "(!) expected True" in failed.stdout


def test_lidar_stop_and_mode_hypotheses_on_real_runs(tmp_path):
    """'no_data within D after the lidar stops' and 'mode ... of the first violation' on shipped logs."""
    lines = (SPECS / "scenarios" / "ts3_traffic_light_inside_roi.jsonl").read_text().splitlines()
    cut = [line for line in lines if not ('"lidar"' in line and float(line.split('"t":')[1].split(",")[0]) > 3.0)]
    drive = tmp_path / "lidar_stops.jsonl"
    drive.write_text("\n".join(cut) + "\n")
    campaign = tmp_path / "c.yaml"
    campaign.write_text(
        f"campaign: stops and modes\nspec: {SPECS / 'model_car_modes.rv'}\n"
        f"scenarios:\n  stop: {{input: {drive}}}\n  degrade: {{input: {SPECS / 'scenarios' / 'degrade_and_recover.jsonl'}}}\n"
        "hypotheses:\n"
        "  H3: {claim: no_data within 300 ms after the lidar stops, requirement: SR-1, expect: {degrade: false}}\n"
        "  H4: {claim: mode degraded within 250 ms of the first violation, requirement: SR-2, expect: {stop: false}}\n"
    )
    result = run_campaign(load_campaign(campaign))
    assert result.passed, [(c.hypothesis, c.scenario, c.outcome.witness) for c in result.cells]
    assert "after the lidar's last list" in result.cell("H3", "stop").outcome.witness
    assert "mode degraded at 2.2125 s" in result.cell("H4", "degrade").outcome.witness
    assert "| H3 |" in render_markdown(result)


def test_demo_runs_the_paper_campaign():
    result = rvmon_cli("demo")
    assert result.returncode == 0 and "campaign paper.yaml" in result.stdout


def test_a_window_key_narrows_the_claim():
    text = PAPER.read_text().replace(
        "claim: consistent throughout after 100 ms\n    requirement: SR-1",
        "claim: consistent throughout\n    window: {from: 100 ms, to: 4 s}\n    requirement: SR-1",
    )
    result = run_campaign(parse_campaign(text, PAPER))
    h1, _ = result.campaign.hypotheses["H1"]
    assert (h1.after, h1.before) == (0.1, 4.0) and result.passed
    assert result.cell("H1", "TS 1").outcome.counts["consistent"] < 196  # only until 4 s
    with pytest.raises(SpecError, match=r"hypotheses\.H1\.window\.from: a time needs its unit"):
        parse_campaign(text.replace("from: 100 ms", "from: 100"), PAPER)


def test_a_campaign_that_is_not_text_is_a_clear_error(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_bytes(b"campaign: \xff\xfe\n")
    result = rvmon_cli("campaign", str(path))
    assert result.returncode == 2 and "the campaign is not valid UTF-8 text" in result.stderr and "Traceback" not in result.stderr


def test_a_campaign_judges_the_specs_acceptance_criteria_and_gates_on_them(tmp_path):
    from .helpers import rvmon_cli

    spec = tmp_path / "spec.rv"
    spec.write_text(
        (SPECS / "model_car.rv").read_text()
        + "acceptance:\n  SR-1 may be inconsistent at most once per 1000 h of driving, at 95 % confidence\n"
    )
    text = (SPECS / "campaigns" / "paper.yaml").read_text().replace("spec: ../model_car.rv", f"spec: {spec}")
    campaign = tmp_path / "c.yaml"
    campaign.write_text(text.replace("../scenarios/", f"{SPECS / 'scenarios'}/"))
    result = rvmon_cli("campaign", str(campaign), "-o", str(tmp_path / "out"))
    assert result.returncode == 4, result.stdout + result.stderr  # every cell as expected, the criterion not met (TS 2)
    assert "Every cell is as expected." in result.stdout and "acceptance, spec line 32: NOT MET" in result.stdout
    record = json.loads((tmp_path / "out" / "campaign.json").read_text())
    assert [c["status"] for c in record["acceptance"]] == ["not met"]
