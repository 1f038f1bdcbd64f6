"""The known-answer suite: it passes on this build, and it notices a build that answers differently."""

from __future__ import annotations

import dataclasses
import json

from rvmon.evidence import selftest
from rvmon.monitor import plan

from .helpers import rvmon_cli


def test_selftest_passes_and_writes_a_qualification_report(tmp_path):
    result = rvmon_cli("selftest", "-o", str(tmp_path))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "known answers reproduced" in result.stdout and "NOT QUALIFIED" not in result.stdout
    data = json.loads((tmp_path / "qualification.json").read_text())
    assert data["passed"] and data["purpose"].startswith("ISO 26262-8 clause 11")
    groups = {c["group"] for c in data["cases"]}
    assert groups == {"paper scenarios", "semantics", "temporal semantics", "bad input", "fault injection", "ROS 2 bad input"}
    assert data["false_greens"] == 0 and "false greens under 12 injected faults: 0" in result.stdout
    assert "False greens under 12 injected faults" in (tmp_path / "qualification.md").read_text()
    assert sum(c["group"] == "bad input" for c in data["cases"]) == len(selftest.BAD_INPUT) >= 15
    assert len(data["build"]["sources_sha256"]) == 64
    assert "| semantics | one-to-one |" in (tmp_path / "qualification.md").read_text()


def test_a_build_that_answers_differently_is_not_qualified(monkeypatch):
    """A monitor whose position threshold were ignored would fail the suite."""
    original = plan.combine_thresholds

    def lax(hazards):
        rule = original(hazards)
        return dataclasses.replace(rule, limits=tuple(float("inf") for _ in rule.limits))  # its derived limits too

    monkeypatch.setattr(plan, "combine_thresholds", lax)
    results, identity = selftest.run_selftest()
    failed = {r.name for r in results if not r.passed}
    assert "position threshold" in failed
    assert "NOT QUALIFIED" in selftest.render(results, identity)
