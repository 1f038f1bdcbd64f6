"""Test campaigns: a spec, scenarios and hypotheses about each, evaluated into a result matrix.

A campaign file is YAML (safely loaded, validated, errors located at the line
and column they are about; paths relative to the campaign file):

    campaign: The paper's evaluation (Table I)
    spec: ../model_car.rv
    binding: ../model_car.binding.yaml        # optional, for recordings
    scenarios:
      TS 1:
        input: ../scenarios/ts1_pedestrian_outside_roi.jsonl
        description: pedestrian dummy outside the ROI, seen by the lidar only
    hypotheses:
      H1:
        claim: consistent throughout after 100 ms
        requirement: SR-1                    # optional: one requirement only
        window: {from: 100 ms, to: 5 s}      # optional: verdict times [from, to), as 'after' / 'before' in the claim
        expect: {TS 2: false}                # the expected result per scenario (default: true)

A cell *passes* when the hypothesis' result equals its expectation: the
paper's Table I has False cells that are the right answer (H1 does not hold
on TS 2), so a campaign reproduces it when every cell is as expected, and
``rvmon campaign`` exits non-zero when any is not.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from rvmon.diagnostics import Diagnostic, SpecError
from rvmon.dsl import ir, load_spec
from rvmon.evidence.hypotheses import Hypothesis, HypothesisError, Outcome, evaluate, parse_hypothesis
from rvmon.evidence.indicators import Indicators, hold_of
from rvmon.evidence.judge import describe, judge
from rvmon.evidence.run import InputRun, Observer, run_input
from rvmon.io.atomic import write_text_atomically
from rvmon.io.config import Duration, Marks, load_located, read_config, validation_diagnostics


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ScenarioEntry(_Model):
    input: str = Field(min_length=1)
    description: str = ""


class Window(_Model):
    """``window: {from: 1 s, to: 3 s}``: the verdict times a hypothesis looks at, [from, to)."""

    from_: Duration | None = Field(None, alias="from")
    to: Duration | None = None


class HypothesisEntry(_Model):
    claim: str = Field(min_length=1)
    requirement: str | None = None
    window: Window | None = None
    expect: dict[str, bool] = Field(default_factory=dict)
    description: str = ""


class CampaignFile(_Model):
    campaign: str = Field(min_length=1)
    spec: str = Field(min_length=1)
    binding: str | None = None
    scenarios: dict[str, ScenarioEntry] = Field(min_length=1)
    hypotheses: dict[str, HypothesisEntry] = Field(min_length=1)


@dataclass(frozen=True)
class Campaign:
    path: Path
    name: str
    spec: ir.Spec
    binding: Path | None
    scenarios: dict[str, ScenarioEntry]
    inputs: dict[str, Path]
    hypotheses: dict[str, tuple[Hypothesis, HypothesisEntry]]


@dataclass(frozen=True)
class Cell:
    hypothesis: str
    scenario: str
    outcome: Outcome
    expected: bool

    @property
    def passed(self) -> bool:
        return self.outcome.holds == self.expected


@dataclass
class CampaignResult:
    campaign: Campaign
    runs: dict[str, InputRun]
    cells: list[Cell] = field(default_factory=list)
    acceptance: list[dict] = field(default_factory=list)  # the spec's criteria judged on every scenario (rvmon.evidence.judge)

    @property
    def passed(self) -> bool:
        return all(cell.passed for cell in self.cells)

    @property
    def accepted(self) -> bool:
        """Every acceptance criterion of the spec is met (true where it states none)."""
        return all(criterion["status"] == "met" for criterion in self.acceptance)

    def cell(self, hypothesis: str, scenario: str) -> Cell:
        return next(c for c in self.cells if c.hypothesis == hypothesis and c.scenario == scenario)


def _claim_error(text: str, marks: Marks, name: str, error: HypothesisError) -> Diagnostic:
    line, column = marks.get(("hypotheses", name, "claim"), (0, 0))
    source_line = text.splitlines()[line - 1] if 0 < line <= len(text.splitlines()) else ""
    quote = source_line[column - 1 : column] if column else ""
    offset = 1 if quote in ("'", '"') else 0  # a quoted scalar: the claim starts after the quote
    return Diagnostic(f"hypotheses.{name}.claim: {error}", line, column + offset + error.column - 1, expected=error.expected)


def parse_campaign(text: str, path: str | Path, recorded: Recorded | None = None) -> Campaign:
    """Validate a campaign; raise :class:`SpecError` with located messages (spec errors included).
    ``recorded``: the spec, inputs and binding a bundle recorded, used instead of the files the campaign
    names (``rvmon verify`` re-runs a campaign without opening them)."""
    path = Path(path)
    data, marks = load_located(text, str(path))
    if not isinstance(data, dict):
        raise SpecError(
            str(path), text, [Diagnostic("a campaign is a YAML mapping with 'campaign', 'spec', 'scenarios' and 'hypotheses'", 1, 1)]
        )
    try:
        entry = CampaignFile.model_validate(data)
    except ValidationError as error:
        raise SpecError(str(path), text, list(validation_diagnostics(error, marks))) from None
    base = path.parent
    problems: list[Diagnostic] = []
    hypotheses: dict[str, tuple[Hypothesis, HypothesisEntry]] = {}
    for name, h in entry.hypotheses.items():
        try:
            hypothesis = parse_hypothesis(h.claim)
            if h.window is not None:  # the window key narrows what the claim's own 'after' / 'before' say
                after = (
                    max(x for x in (hypothesis.after, h.window.from_) if x is not None) if h.window.from_ is not None else hypothesis.after
                )
                before = min(x for x in (hypothesis.before, h.window.to) if x is not None) if h.window.to is not None else hypothesis.before
                hypothesis = replace(hypothesis, after=after, before=before)
            hypotheses[name] = (hypothesis, h)
        except HypothesisError as error:
            problems.append(_claim_error(text, marks, name, error))
        for scenario in h.expect:
            if scenario not in entry.scenarios:
                line, column = marks.get(("hypotheses", name, "expect", scenario, "<key>"), (0, 0))
                problems.append(
                    Diagnostic(f"hypotheses.{name}.expect: no scenario '{scenario}'", line, column, expected=", ".join(entry.scenarios))
                )
    if recorded is not None:
        return _as_recorded(entry, path, text, hypotheses, problems, recorded)
    inputs = {}
    for name, scenario in entry.scenarios.items():
        target = (base / scenario.input).resolve()
        if not target.exists():
            line, column = marks.get(("scenarios", name, "input"), (0, 0))
            problems.append(Diagnostic(f"scenarios.{name}.input: no such file: {target}", line, column))
        inputs[name] = target
    spec_path = (base / entry.spec).resolve()
    if not spec_path.is_file():
        line, column = marks.get(("spec",), (0, 0))
        problems.append(Diagnostic(f"spec: no such file: {spec_path}", line, column))
    if problems:
        raise SpecError(str(path), text, problems)
    spec = load_spec(spec_path)
    known = {r.id for r in spec.requirements} | {t.id for t in spec.temporal}
    for name, (_, h) in hypotheses.items():
        if h.requirement is not None and h.requirement not in known:
            line, column = marks.get(("hypotheses", name, "requirement"), (0, 0))
            problems.append(
                Diagnostic(
                    f"hypotheses.{name}.requirement: the spec has no requirement '{h.requirement}'",
                    line,
                    column,
                    expected=", ".join(sorted(known)),
                )
            )
    if problems:
        raise SpecError(str(path), text, problems)
    binding = (base / entry.binding).resolve() if entry.binding else None
    return Campaign(path, entry.campaign, spec, binding, dict(entry.scenarios), inputs, hypotheses)


@dataclass(frozen=True)
class Recorded:
    """What a bundle recorded of a campaign's run: its spec (with the path it was read from), inputs and binding."""

    spec: ir.Spec
    inputs: dict[str, Path]
    binding: Path | None


def _as_recorded(entry, path: Path, text: str, hypotheses, problems: list, recorded: Recorded) -> Campaign:
    if set(recorded.inputs) != set(entry.scenarios):
        problems.append(Diagnostic("the scenarios are not the inputs the bundle records", 1, 1))
    if problems:
        raise SpecError(str(path), text, problems)
    inputs = {name: recorded.inputs[name] for name in entry.scenarios}
    return Campaign(path, entry.campaign, recorded.spec, recorded.binding, dict(entry.scenarios), inputs, hypotheses)


def load_campaign(path: str | Path) -> Campaign:
    return parse_campaign(read_config(path, "campaign"), path)


def run_campaign(campaign: Campaign, observers_for=None, progress=None) -> CampaignResult:
    """Run every scenario once, then evaluate every hypothesis on it.

    ``observers_for(label, path)`` may give extra observers per scenario (the evidence bundle's).
    """
    runs: dict[str, InputRun] = {}
    indicators: dict[str, Indicators] = {}
    for label, path in campaign.inputs.items():
        observers: list[Observer] = list(observers_for(label, path)) if observers_for else []
        if campaign.spec.acceptance:
            observers.append(indicators.setdefault(label, Indicators(hold_of(campaign.spec))))
        runs[label] = run_input(campaign.spec, path, observers, campaign.binding, progress)
        if label in indicators:
            indicators[label].finish(runs[label].end)
    judged = judge(campaign.spec, [(label, runs[label], indicators[label]) for label in indicators])
    result = CampaignResult(campaign, runs, acceptance=judged)
    for name, (hypothesis, entry) in campaign.hypotheses.items():
        for label, run in runs.items():
            outcome = evaluate(hypothesis, run.view, entry.requirement)
            result.cells.append(Cell(name, label, outcome, entry.expect.get(label, True)))
    return result


def _counts_text(counts: Counter) -> str:
    order = ("consistent", "inconsistent", "no_data", "satisfied", "violated")
    return ", ".join(f"{counts[k]} {k}" for k in order if counts.get(k))


def matrix_lines(result: CampaignResult, label_of=None) -> list[str]:
    """Hypotheses x scenarios, True/False as in the paper's Table I; ``(!)`` marks a cell not as expected.
    ``label_of(name, hypothesis)`` gives the text after each row (default: the claim)."""
    c = result.campaign
    labels = list(c.scenarios)
    width = max(12, *(len(label) + 2 for label in labels))
    lines = ["Hypotheses".ljust(14) + "".join(label.ljust(width) for label in labels)]
    for name, (hypothesis, _) in c.hypotheses.items():
        cells = []
        for label in labels:
            cell = result.cell(name, label)
            cells.append((f"{cell.outcome.holds}" + ("" if cell.passed else " (!)")).ljust(width))
        tail = label_of(name, hypothesis) if label_of else hypothesis.text
        lines.append(name.ljust(14) + "".join(cells) + f"  {tail}")
    return lines


def render_text(result: CampaignResult) -> str:
    """The matrix as the paper prints Table I, with the verdict counts behind each cell."""
    c = result.campaign
    lines = [f"{c.name} ({c.path.name}, spec {c.spec.path})", "", *matrix_lines(result), ""]
    lines.append("Behind each cell:")
    for cell in result.cells:
        mark = "" if cell.passed else f"  (!) expected {cell.expected}"
        counts = _counts_text(cell.outcome.counts)
        lines.append(f"  {cell.hypothesis} on {cell.scenario}: {cell.outcome.holds} - {cell.outcome.witness}; {counts}{mark}")
    lines.append("")
    lines.append("Every cell is as expected." if result.passed else "Some cells are not as expected (marked (!)).")
    lines += describe(result.acceptance)
    return "\n".join(lines)


def render_markdown(result: CampaignResult) -> str:
    c = result.campaign
    labels = list(c.scenarios)
    out = [f"# {c.name}", "", f"Spec: `{c.spec.path}`", "", "| Hypothesis | Claim | " + " | ".join(labels) + " |"]
    out.append("|---|---|" + "---|" * len(labels))
    for name, (hypothesis, _) in c.hypotheses.items():
        cells = []
        for label in labels:
            cell = result.cell(name, label)
            cells.append(f"{cell.outcome.holds}" + ("" if cell.passed else f" (expected {cell.expected})"))
        out.append(f"| {name} | {hypothesis.text} | " + " | ".join(cells) + " |")
    out += ["", "| Scenario | Input | Description |", "|---|---|---|"]
    for label, scenario in c.scenarios.items():
        out.append(f"| {label} | `{scenario.input}` | {scenario.description} |")
    out += ["", "## Behind each cell", ""]
    for cell in result.cells:
        head = f"* **{cell.hypothesis} on {cell.scenario}**: {cell.outcome.holds} (expected {cell.expected})"
        out.append(f"{head} - {cell.outcome.witness}; {_counts_text(cell.outcome.counts)}")
    out += ["", "Every cell is as expected." if result.passed else "**Some cells are not as expected.**", ""]
    if result.acceptance:
        out += ["## Acceptance criteria", "", "| Spec line | Criterion | Result | Why |", "|---|---|---|---|"]
        out += [f"| {c['line']} | {c['text']} | {c['status']} | {c['reason']} |" for c in result.acceptance]
        out.append("")
    return "\n".join(out)


def result_json(result: CampaignResult) -> dict:
    c = result.campaign
    return {
        "campaign": c.name,
        "file": str(c.path),
        "spec": str(c.spec.path),
        "passed": result.passed,
        "scenarios": {label: {"input": s.input, "description": s.description} for label, s in c.scenarios.items()},
        "hypotheses": {name: {"claim": h.text, "requirement": entry.requirement} for name, (h, entry) in c.hypotheses.items()},
        "cells": [
            {
                "hypothesis": cell.hypothesis,
                "scenario": cell.scenario,
                "holds": cell.outcome.holds,
                "expected": cell.expected,
                "passed": cell.passed,
                "witness": cell.outcome.witness,
                "counts": dict(sorted(cell.outcome.counts.items())),
            }
            for cell in result.cells
        ],
        "runs": {label: run.summary.to_dict() for label, run in result.runs.items()},
        **({"acceptance": result.acceptance} if result.acceptance else {}),
    }


def write_results(result: CampaignResult, directory: Path) -> tuple[Path, Path]:
    directory.mkdir(parents=True, exist_ok=True)
    md, js = directory / "campaign.md", directory / "campaign.json"
    write_text_atomically(md, render_markdown(result))
    write_text_atomically(js, json.dumps(result_json(result), indent=2) + "\n")
    return md, js
