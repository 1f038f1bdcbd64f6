"""``rvmon run --explain``: one plain line per record, saying why, from the record's own trace."""

from __future__ import annotations

import rvmon
from rvmon.views.explain import explain

from .conftest import SPECS, ego, obj, objects
from .helpers import rvmon_cli


def test_a_red_verdict_names_the_lonely_object_its_nearest_candidate_and_each_violated_limit(monitor):
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.01, obj("c3", 1.0, 0.0)))
    (v,) = monitor.feed(objects("lidar", 0.02, obj("l1", 1.3, 0.2, cls="bicycle")))
    line = explain(v)
    assert line.startswith("red 0.0200 s SR-1: camera c3 (pedestrian, focus zone) has no lidar partner; nearest l1 is 0.361 m away (")
    assert "class bicycle vs pedestrian, spec line 18" in line and "position 0.361 m > 0.25 m, spec line 20" in line


def test_black_green_mode_and_rejection_lines(monitor):
    (black,) = monitor.feed(objects("camera", 0.0))
    assert explain(black) == "black 0.0000 s SR-1: no data: lidar missing, ego missing"
    monitor.feed(ego(0.01))
    (empty,) = monitor.feed(objects("lidar", 0.02, obj("l1", 2.5, 0.0)))
    assert explain(empty) == "green 0.0200 s SR-1: consistent: no object inside the ROI"
    monitor.feed(objects("camera", 0.03, obj("c1", 1.2, 0.0)))
    (green,) = monitor.feed(objects("lidar", 0.04, obj("l1", 1.21, 0.0)))
    assert explain(green) == "green 0.0400 s SR-1: consistent: every object inside the ROI is matched (1 pair)"
    monitor.feed(objects("lidar", 0.3))
    (stale,) = monitor.feed(objects("camera", 0.31))
    assert explain(stale) == "black 0.3100 s SR-1: no data: ego stale (300.0 ms old, stale after 200 ms, spec line 13)"
    assert explain(rvmon.Rejection(7, "invalid JSON: x")) == "rejected line 7: invalid JSON: x"


def test_the_command_line_groups_identical_verdicts_into_episodes():
    result = rvmon_cli("run", str(SPECS / "model_car_modes.rv"), str(SPECS / "scenarios" / "degrade_and_recover.jsonl"), "--explain")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "black 0.0040 s SR-1: no data: camera missing"
    assert lines[1] == (
        "black 0.0040 s SR-2: no_data: the formula holds only for want of evidence: it reads the verdict of SR-1, which has no data"
    )
    assert "green 0.0120-2.0027 s SR-1: 80 consistent verdicts; the first: every object inside the ROI is matched (1 pair)" in lines
    assert any(line.startswith("red 2.0123-2.6018 s SR-1: 24 inconsistent verdicts; the first: lidar l1") for line in lines)
    assert sum(line.startswith("mode ") for line in lines) == 2
    every = rvmon_cli("run", str(SPECS / "model_car_modes.rv"), str(SPECS / "scenarios" / "degrade_and_recover.jsonl"), "--explain", "all")
    verdicts = [line for line in every.stdout.splitlines() if not line.startswith(("mode ", "rejected "))]
    episodes = [line for line in lines if not line.startswith("mode ")]
    counted = sum(int(line.split(": ", 1)[1].split()[0]) if " verdicts; the first: " in line else 1 for line in episodes)
    assert counted == len(verdicts)  # every verdict in exactly one episode


def test_the_command_line_explains_every_record():
    result = rvmon_cli(
        "run", str(SPECS / "model_car_modes.rv"), str(SPECS / "scenarios" / "degrade_and_recover.jsonl"), "--explain", "all"
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "black 0.0040 s SR-1: no data: camera missing"
    assert "mode 2.2125 s: nominal -> degraded because SR-2 is violated (inconsistent continuously from 2.0123 s" in result.stdout
    assert any(line.startswith("red 2.2125 s SR-2: violated: inconsistent continuously") for line in lines)


def test_a_number_beside_its_limit_has_the_digits_the_comparison_needs():
    from rvmon.views.explain import _beside

    assert _beside(0.49951, 0.5, below=True, digits=2) == "0.4995 < 0.5"  # not 0.50 < 0.5
    assert _beside(0.42, 0.5, below=True, digits=2) == "0.42 < 0.5"
    assert _beside(0.2504, 0.25, below=False, digits=3, unit=" m") == "0.2504 m > 0.25 m"
    assert _beside(0.31, 0.25, below=False, digits=3, unit=" m") == "0.310 m > 0.25 m"
    assert _beside(0.25, 0.25, below=False, digits=3, unit=" m") == "0.250000 m, just above 0.25 m"  # beyond the trace's digits


def test_explain_never_prints_a_comparison_that_reads_false(tmp_path):
    """A difference of 0.1004 m over a 0.10 m width limit reads 0.1004 m > 0.1 m, not 0.100 m > 0.1 m."""
    monitor = rvmon.compile(rvmon.load_spec(SPECS / "model_car.rv"))
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.01, obj("c1", 1.2, 0.05, width=0.3)))
    (verdict,) = monitor.feed(objects("lidar", 0.02, obj("l1", 1.2, 0.05, width=0.4004)))
    assert "width 0.1004 m > 0.1 m" in explain(verdict), explain(verdict)
