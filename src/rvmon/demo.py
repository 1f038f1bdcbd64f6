"""The paper's evaluation (Table I): hypotheses H1 / H2 against test scenarios TS 1-3."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from rvmon.compile import compile
from rvmon.dsl import load_spec
from rvmon.io.jsonl import read_events
from rvmon.replay import Summary, replay
from rvmon.shipped import shipped_dir
from rvmon.verdict import Verdict

#: (label, file, description, expected H1, expected H2) as in the paper's Table I.
PAPER_SCENARIOS = (
    ("TS 1", "ts1_pedestrian_outside_roi.jsonl", "pedestrian dummy ahead, outside the ROI, seen by lidar only", True, False),
    ("TS 2", "ts2_pedestrian_inside_roi.jsonl", "pedestrian dummy ahead, inside the ROI, seen by lidar only", False, True),
    ("TS 3", "ts3_traffic_light_inside_roi.jsonl", "traffic light inside the ROI, seen by camera and lidar", True, False),
)


@dataclass(frozen=True)
class ScenarioResult:
    label: str
    description: str
    counts: Counter
    summary: Summary
    expected: tuple[bool, bool]

    @property
    def evaluated(self) -> int:
        return self.counts["consistent"] + self.counts["inconsistent"]

    @property
    def h1(self) -> bool:
        """H1: the monitor finds the lists consistent (every evaluated verdict is consistent)."""
        return self.evaluated > 0 and self.counts["inconsistent"] == 0

    @property
    def h2(self) -> bool:
        """H2: the monitor finds the lists inconsistent (every evaluated verdict is inconsistent)."""
        return self.evaluated > 0 and self.counts["consistent"] == 0

    @property
    def as_expected(self) -> bool:
        return (self.h1, self.h2) == self.expected


def run_scenario(spec_path: Path, log: Path, label: str, description: str, expected: tuple[bool, bool]) -> ScenarioResult:
    monitor = compile(load_spec(spec_path))
    summary = Summary()
    counts: Counter = Counter()
    for record in replay(monitor, read_events(log), summary):
        if isinstance(record, Verdict):
            counts[record.verdict.value] += 1
    return ScenarioResult(label, description, counts, summary, expected)


def paper_table(spec_path: Path | None = None, scenario_dir: Path | None = None) -> list[ScenarioResult]:
    base = shipped_dir()
    spec_path = spec_path or base / "model_car.rv"
    scenario_dir = scenario_dir or base / "scenarios"
    return [run_scenario(spec_path, scenario_dir / name, label, text, (h1, h2)) for label, name, text, h1, h2 in PAPER_SCENARIOS]


def render_table(results: list[ScenarioResult]) -> str:
    """Table I of the paper, with the verdict counts behind every cell."""
    labels = [r.label for r in results]
    width = 12
    lines = ["Table I - evaluation results of the function monitor (specs/model_car.rv)", ""]
    lines.append("Hypotheses".ljust(14) + "".join(label.ljust(width) for label in labels))
    for name, attr, idx in (("H1 consistent", "h1", 0), ("H2 inconsistent", "h2", 1)):
        cells = []
        for r in results:
            value = getattr(r, attr)
            mark = "" if value == r.expected[idx] else " (!)"
            cells.append(f"{value}{mark}".ljust(width))
        lines.append(name.split()[0].ljust(14) + "".join(cells) + f"  {name.split()[1]}")
    lines.append("")
    lines.append("Verdicts behind each cell (no_data is the start-up before both lists have arrived):")
    for r in results:
        c = r.counts
        lines.append(
            f"  {r.label}: {c['consistent']} consistent, {c['inconsistent']} inconsistent, {c['no_data']} no_data"
            f" over {r.summary.object_events} object lists - {r.description}"
        )
    ok = all(r.as_expected for r in results)
    lines.append("")
    lines.append("All cells match the paper's Table I." if ok else "Some cells differ from the paper's Table I (marked (!)).")
    return "\n".join(lines)
