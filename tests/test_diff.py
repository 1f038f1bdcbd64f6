"""rvmon diff: changes in meaning with their values and lines, and the results they invalidate."""

from __future__ import annotations

import re

import rvmon
from rvmon.dsl.diff import affected, diff
from rvmon.dsl.fmt import format_spec

from .conftest import SPECS
from .helpers import rvmon_cli

MODES_TEXT = (SPECS / "model_car_modes.rv").read_text()
MODES = rvmon.parse_spec(MODES_TEXT, "old.rv")


def changed(text: str):
    new = rvmon.parse_spec(text, "new.rv")
    changes = diff(MODES, new)
    return [c.render() for c in changes], affected(MODES, new, changes)


def test_a_reformatted_spec_has_the_same_meaning():
    assert diff(MODES, rvmon.parse_spec(format_spec(MODES_TEXT), "f.rv")) == []


def test_a_threshold_change_names_the_hazard_the_values_and_the_line():
    lines, hit = changed(MODES_TEXT.replace("position may differ by at most 0.25 m", "position may differ by at most 25 cm  # same"))
    assert lines == []
    lines, hit = changed(MODES_TEXT.replace("0.25 m", "0.20 m"))
    assert lines == ["hazard H-01, threshold position: limit 0.25 m -> 0.2 m (line 20)"]
    assert hit == {"SR-1", "SR-2", "SR-4", "mode control"}  # SR-2 and SR-4 read SR-1's verdicts, Mode Control reads them all


def test_a_source_change_affects_what_reads_that_source():
    lines, hit = changed(MODES_TEXT.replace("stale after 250 ms", "stale after 200 ms"))
    assert lines == ["source lidar: stale after 250 ms -> 200 ms (line 12)"]
    assert {"SR-1", "SR-3"} <= hit


def test_added_and_removed_requirements_and_formulas():
    lines, _ = changed(MODES_TEXT.replace("for at most 200 ms", "for at most 300 ms"))
    assert "requirement SR-2: duration 0.2 s -> 0.3 s (line 27)" in lines
    assert any("formula" in line and "300 ms" in line for line in lines)
    text = MODES_TEXT + 'requirement SR-9 "More" mitigates H-01:\n  the camera must never be silent for more than 1 s\n'
    lines, hit = changed(text)
    assert lines == [f"requirement SR-9: added (line {len(MODES_TEXT.splitlines()) + 1})"] and "SR-9" in hit


def test_the_command_lists_the_results_to_re_run(tmp_path):
    bundle = tmp_path / "bundle"
    drive = SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"
    assert rvmon_cli("evidence", str(SPECS / "model_car.rv"), str(drive), "-o", str(bundle)).returncode in (0, 3)
    new = tmp_path / "new.rv"
    new.write_text((SPECS / "model_car.rv").read_text().replace("0.25 m", "0.01 m"))
    result = rvmon_cli("diff", str(SPECS / "model_car.rv"), str(new), "--evidence", str(bundle), "--rerun")
    assert result.returncode == 1, result.stderr
    assert "must be re-run: input ts2_pedestrian_inside_roi.jsonl: SR-1" in result.stdout
    assert "ts2_pedestrian_inside_roi.jsonl SR-1:" in result.stdout
    same = rvmon_cli("diff", str(SPECS / "model_car.rv"), str(SPECS / "model_car.rv"), "--evidence", str(bundle))
    assert same.returncode == 0 and "every result still holds" in same.stdout


def test_rerun_re_runs_every_input_kind_the_bundle_holds(tmp_path):
    """An MCAP input is re-run as a recording (with the bundle's binding), not read as JSON Lines and dropped."""
    bundle = tmp_path / "bundle"
    mcap = SPECS / "recordings" / "ts2_pedestrian_inside_roi.mcap"
    assert rvmon_cli("evidence", str(SPECS / "model_car.rv"), str(mcap), "-o", str(bundle)).returncode == 0
    new = tmp_path / "new.rv"
    new.write_text((SPECS / "model_car.rv").read_text().replace("0.25 m", "0.01 m"))
    result = rvmon_cli("diff", str(SPECS / "model_car.rv"), str(new), "--evidence", str(bundle), "--rerun")
    assert "ts2_pedestrian_inside_roi.mcap SR-1: 199 inconsistent, 1 no_data ->" in result.stdout, result.stdout + result.stderr


def test_a_record_that_is_not_one_rvmon_writes_is_said_so(tmp_path):
    new = tmp_path / "new.rv"
    new.write_text((SPECS / "model_car.rv").read_text().replace("0.15 m", "0.20 m", 1))
    bundle = tmp_path / "bundle"
    bundle.mkdir()
    for record, message in (
        ("[]", "evidence.json: error: not a record rvmon writes"),
        ("[1", "evidence.json:1:3: error: the record is not valid JSON: Expecting ',' delimiter"),
        ('{"inputs": 5, "requirements": {"SR-1": 1}}', "not a bundle or campaign record rvmon writes"),
    ):
        (bundle / "evidence.json").write_text(record)
        result = rvmon_cli("diff", str(SPECS / "model_car.rv"), str(new), "--evidence", str(bundle))
        assert result.returncode not in (0, 3) and message in result.stderr and "Traceback" not in result.stderr, result.stderr


def test_the_rerun_summary_reads_as_counts_and_an_instant():
    from rvmon.cli.authoring import _counts, _first_change

    before = [(1_000_000_000, "consistent"), (2_000_000_000, "inconsistent")]
    assert _counts(before) == "1 consistent, 1 inconsistent" and _counts([]) == "no verdicts"
    assert _first_change(before, before) == "no verdict changes"
    assert _first_change(before, [(1_000_000_000, "consistent"), (2_000_000_000, "consistent")]) == "first change at t = 2.0000 s"
    assert _first_change(before, before[:1]) == "first change at t = 2.0000 s"  # a verdict that is gone
    assert _first_change([], before) == "first change at t = 1.0000 s"


def test_a_bundle_made_with_another_spec_is_refused(tmp_path):
    """--evidence needs a bundle made with OLD: another spec's results say nothing about the change."""
    bundle = tmp_path / "bundle"
    drive = SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"
    assert rvmon_cli("evidence", str(SPECS / "model_car_modes.rv"), str(drive), "-o", str(bundle)).returncode in (0, 3, 4)
    new = tmp_path / "new.rv"
    new.write_text((SPECS / "model_car.rv").read_text().replace("0.25 m", "0.01 m"))
    result = rvmon_cli("diff", str(SPECS / "model_car.rv"), str(new), "--evidence", str(bundle))
    assert result.returncode == 2 and "was made with another spec" in result.stderr, result.stderr
    assert "every result still holds" not in result.stdout and "must be re-run" not in result.stdout
    relaid = tmp_path / "relaid.rv"  # the same meaning in another layout is the same spec
    relaid.write_text("# a comment\n" + (SPECS / "model_car_modes.rv").read_text())
    same = rvmon_cli("diff", str(relaid), str(SPECS / "model_car_modes.rv"), "--evidence", str(bundle))
    assert same.returncode == 0 and "every result still holds" in same.stdout, same.stderr


def _renamed(text: str, old: str, new: str) -> str:
    return re.sub(rf"(?<![A-Za-z0-9_.-]){re.escape(old)}(?![A-Za-z0-9_]|[-.][A-Za-z0-9])", new, text)


def test_a_rename_everywhere_is_one_change_that_affects_nothing_else():
    """Issue 34: SR-2 -> SR-20 in every mention was 'removed', 'added' and a transition change."""
    lines, hit = changed(_renamed(MODES_TEXT, "SR-2", "SR-20"))
    assert lines == ["requirement SR-2: renamed to SR-20 (line 27 -> 27)"] and hit == {"SR-20"}
    lines, hit = changed(_renamed(MODES_TEXT, "SR-1", "SR-10"))  # read by SR-2, SR-4, Mode Control and the acceptance criteria
    assert lines == ["requirement SR-1: renamed to SR-10 (line 24 -> 24)"] and hit == {"SR-10"}
    lines, hit = changed(_renamed(MODES_TEXT, "H-01", "H-1"))
    assert lines == ["hazard H-01: renamed to H-1 (line 17 -> 17)"] and hit == set()


def test_a_rename_with_another_change_says_both_and_a_rename_in_part_is_no_rename():
    lines, _ = changed(_renamed(MODES_TEXT, "SR-2", "SR-20").replace("for at most 200 ms", "for at most 300 ms"))
    assert "requirement SR-2: renamed to SR-20 (line 27 -> 27)" not in lines  # not the same requirement: removed and added
    assert "requirement SR-2: removed (was line 27)" in lines and "requirement SR-20: added (line 27)" in lines
    lines, _ = changed(_renamed(MODES_TEXT, "SR-2", "SR-20").replace("stale after 250 ms", "stale after 200 ms"))
    assert lines[0] == "requirement SR-2: renamed to SR-20 (line 27 -> 27)"
    assert "source lidar: stale after 250 ms -> 200 ms (line 12)" in lines


def test_a_rename_touches_only_mentions_and_needs_every_mention_moved():
    """From a review: a vehicle named 'rig of H-01' made a hazard rename change the vehicle and affect everything;
    and an id replaced by an identical new one whose transition now reads another requirement was called a rename."""
    text = MODES_TEXT.replace('vehicle "1:8 model car"', 'vehicle "rig of H-01"')
    old = rvmon.parse_spec(text, "old.rv")
    new = rvmon.parse_spec(_renamed(text, "H-01", "H-1").replace('vehicle "rig of H-1"', 'vehicle "rig of H-01"'), "new.rv")
    changes = diff(old, new)
    assert [c.render() for c in changes] == ["hazard H-01: renamed to H-1 (line 17 -> 17)"] and affected(old, new, changes) == set()
    moved = MODES_TEXT.replace('requirement SR-2 "', 'requirement SR-5 "').replace("when SR-2 is violated", "when SR-4 is violated")
    lines, _ = changed(moved.replace("SR-2 may be violated", "SR-5 may be violated"))
    assert not any("renamed" in line for line in lines) and "requirement SR-2: removed (was line 27)" in lines
