"""The paper's evaluation (Table I), as the shipped campaign ``specs/campaigns/paper.yaml``: evidence that
the monitor reproduces the paper (``rvmon demo`` prints it, ``rvmon selftest`` checks it)."""

from __future__ import annotations

from pathlib import Path

from rvmon.evidence.campaign import CampaignResult, load_campaign, matrix_lines, run_campaign
from rvmon.shipped_specs import shipped_dir


def paper_campaign_path() -> Path:
    return shipped_dir() / "campaigns" / "paper.yaml"


def paper_table(path: Path | None = None) -> CampaignResult:
    """Run the paper's campaign: H1 / H2 against the test scenarios TS 1-3."""
    return run_campaign(load_campaign(path or paper_campaign_path()))


def render_table(result: CampaignResult) -> str:
    """Table I of the paper, with the verdict counts behind every cell."""
    campaign = result.campaign
    words = {"H1": "consistent", "H2": "inconsistent"}  # the paper's names of the hypotheses
    lines = [f"Table I - evaluation results of the function monitor ({Path(campaign.spec.path).name}, campaign {campaign.path.name})", ""]
    lines += matrix_lines(result, lambda name, hypothesis: words.get(name, hypothesis.text))
    lines.append("")
    lines.append("Hypotheses: " + "; ".join(f"{name}: {h.text}" for name, (h, _) in campaign.hypotheses.items()))
    lines.append("Verdicts behind each cell (no_data is the start-up before both lists have arrived):")
    for label, run in result.runs.items():
        v = run.summary.to_dict()["verdicts"]
        description = campaign.scenarios[label].description
        lines.append(
            f"  {label}: {v['consistent']} consistent, {v['inconsistent']} inconsistent, {v['no_data']} no_data"
            f" over {run.summary.object_events} object lists - {description}"
        )
    lines.append("")
    lines.append("All cells match the paper's Table I." if result.passed else "Some cells differ from the paper's Table I (marked (!)).")
    return "\n".join(lines)
