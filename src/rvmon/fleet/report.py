"""``report.html`` of a fleet run: safety-performance indicators over the fleet, for an assessor.

Per requirement, red and black episodes (runs of one non-green verdict,
rvmon.fleet.results) per hour and per km with exact 95 % Poisson (Garwood)
intervals; the same per vehicle, weather and software version; the worst
episodes with links to their drive's verdicts; failed drives with the reason;
a plot of the red rate per drive. Self-contained (inline SVG, no network) and
byte-identical for the same results, like the evidence bundle's report.
"""

from __future__ import annotations

import html
from collections import defaultdict
from pathlib import Path

from rvmon.evidence.report import _CHECK, _STYLE, _svg, _table
from rvmon.evidence.statistics import CONFIDENCE, poisson_interval
from rvmon.fleet.cache import write_atomic
from rvmon.fleet.manifest import file_name

WORST = 15


def _e(value) -> str:
    return html.escape("" if value is None else str(value))


def _rate(count: int, exposure: float) -> str:
    interval = poisson_interval(count, exposure)
    if interval is None:
        return "-"
    return f"{count / exposure:.3g} [{interval[0]:.3g}, {interval[1]:.3g}]"


def spi_rows(rows: list[dict], episodes: list[dict], group: str | None = None) -> list[list[str]]:
    """Per requirement (and group value): red and black episodes per hour and per km with their intervals."""
    ok = [r for r in rows if r["status"] != "failed"]
    exposure: dict = defaultdict(lambda: [0.0, 0.0, 0])
    for r in ok:
        key = r.get(group) if group else None
        exposure[key][0] += r["hours"]
        exposure[key][1] += r["km"] or 0.0
        exposure[key][2] += 1
    drive_group = {r["drive"]: (r.get(group) if group else None) for r in ok}
    counts: dict = defaultdict(lambda: {"red": 0, "black": 0})
    requirements = sorted({e["requirement"] for e in episodes if e["requirement"]})
    for e in episodes:
        if e["kind"] in ("red", "black") and e["drive"] in drive_group:
            counts[(drive_group[e["drive"]], e["requirement"])][e["kind"]] += 1
    out = []
    for key in sorted(exposure, key=lambda k: "" if k is None else str(k)):
        hours, km, drives = exposure[key]
        for requirement in requirements:
            c = counts[(key, requirement)]
            cells = [_e(key)] if group else []
            cells += [_e(requirement), str(drives), f"{hours:.3f}", f"{km:.1f}" if km else "-"]
            cells += [str(c["red"]), _rate(c["red"], hours), _rate(c["red"], km), str(c["black"]), _rate(c["black"], hours)]
            out.append(cells)
    return out


def _rate_plot(rows: list[dict], episodes: list[dict]) -> str:
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] != "failed" and r["hours"] > 0]
    red = defaultdict(int)
    for e in episodes:
        if e["kind"] == "red":
            red[e["drive"]] += 1
    figure, axis = plt.subplots(figsize=(7, 2.2))
    names = [r["drive"] for r in ok]
    axis.bar(range(len(ok)), [red[r["drive"]] / r["hours"] for r in ok], color="#d62728")
    axis.set_ylabel("red episodes / h")
    axis.set_xticks(range(len(ok)), names if len(names) <= 40 else [""] * len(names), rotation=90, fontsize=6)
    axis.set_title("red episodes per hour, per drive", fontsize=8)
    return _svg(figure)


def _acceptance(criteria: list[dict]) -> str:
    """The spec's acceptance criteria as judged on the fleet (empty where it states none)."""
    if not criteria:
        return ""
    rows = []
    for c in criteria:
        needed = f"; needs {c['needed']:.4g} {c['exposure_unit']} in all" if c.get("needed") is not None else ""
        cls = "pass" if c["status"] == "met" else "fail"
        rows.append([str(c["line"]), _e(c["text"]), f"<span class='{cls}'>{_e(c['status'])}</span>", _e(c["reason"] + needed)])
    return "<h2>Acceptance criteria</h2>" + _table(["spec line", "criterion", "result", "why"], rows)


def write_report(out: Path, result) -> None:
    rows, episodes = result.rows, result.episodes
    evidence = result.evidence
    hours = sum(r["hours"] for r in rows)
    km = sum(r["km"] or 0.0 for r in rows if r["status"] != "failed")
    parts = [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>rvmon fleet report</title><style>{_STYLE}</style></head><body>",
        "<h1>Fleet report</h1>",
        f"<p>Spec <code>{_e(evidence['spec']['path'])}</code> (SHA-256 <code>{evidence['spec']['sha256'][:16]}...</code>), "
        f"rvmon {_e(evidence['rvmon'])}. {len(rows)} drives, {hours:.3f} h"
        + (f", {km:.1f} km" if km else "")
        + f"; Merkle root <code>{evidence['merkle_root']}</code> (<code>rvmon verify</code> checks it).</p>",
        f"<p><b>Processing:</b> {_e(tally(rows, 'processing'))}. <b>Outcome:</b> {_e(tally(rows, 'outcome'))}.</p>",
        _acceptance(evidence.get("acceptance", [])),
        "<h2>Safety-performance indicators</h2>",
        "<p>An episode is a maximal run of one non-green verdict of a requirement (red: inconsistent or violated; black: "
        f"no_data). Rates per hour and per km of monitored driving, with exact {CONFIDENCE:.0%} Poisson intervals.</p>",
    ]
    head = ["requirement", "drives", "hours", "km", "red", "red / h [95 %]", "red / km [95 %]", "black", "black / h [95 %]"]
    parts.append(_table(head, spi_rows(rows, episodes)))
    for group in ("vehicle", "weather", "software"):
        if any(r.get(group) for r in rows):
            parts.append(f"<h3>By {group}</h3>")
            parts.append(_table([group, *head], spi_rows(rows, episodes, group)))
    parts.append("<h2>Red episodes per drive</h2>")
    parts.append(f"<figure class='rates'>{_rate_plot(rows, episodes)}</figure>")
    worst = sorted((e for e in episodes if e["kind"] in ("red", "black")), key=lambda e: (-e["duration"], e["drive"], e["start"]))
    parts.append(f"<h2>Longest episodes (up to {WORST})</h2>")
    parts.append(
        _table(
            ["drive", "requirement", "kind", "start s", "end s", "duration s", "zone", "classes"],
            [
                [
                    f"<a href='drives/{_e(file_name(e['drive']))}/verdicts.jsonl'>{_e(e['drive'])}</a>",
                    _e(e["requirement"]),
                    _e(e["kind"]),
                    f"{e['start']:.3f}",
                    f"{e['end']:.3f}",
                    f"{e['duration']:.3f}",
                    _e(e["zone"] or "-"),
                    _e(", ".join(e["classes"]) or "-"),
                ]
                for e in worst[:WORST]
            ],
        )
    )
    parts += _drives_section(rows, episodes)
    parts.append(_CHECK.replace("figure.timeline svg", "figure.rates svg").replace("figure.scene svg", "figure.none svg"))
    parts.append("</body></html>\n")
    write_atomic(out / "report.html", "".join(parts).encode())


#: Processing status and safety outcome in two palettes, so that neither reads as the other.
_STATUS_STYLE = """
.proc{border:1px solid;border-radius:3px;padding:0 .3em;white-space:nowrap}
.proc-complete{color:#1f4e8c}.proc-rejections{color:#a05a00;background:#fff3df}.proc-unreadable,.proc-failed{color:#6a1b9a;background:#f3e5f5}
.out{border-radius:3px;padding:0 .3em;color:#fff;font-weight:bold;white-space:nowrap}
.out-green{background:#1faa4d}.out-red{background:#d62728}.out-black{background:#222}
.out-none{background:#888}
"""
_PROCESSING_CLASS = {"complete": "complete", "complete with rejections": "rejections", "unreadable": "unreadable", "failed": "failed"}
_OUTCOME_CLASS = {"green": "green", "red": "red", "black": "black"}


def _drives_section(rows: list[dict], episodes: list[dict]) -> list[str]:
    """Every drive: its processing status (with the rejections by reason) apart from its safety outcome."""
    counts: dict = defaultdict(lambda: {"red": 0, "black": 0})
    for e in episodes:
        if e["kind"] in ("red", "black"):
            counts[e["drive"]][e["kind"]] += 1
    head = ["drive", "processing", "outcome", "vehicle", "date", "km", "weather", "software", "hours", "lines", "rejected",
            "verdicts", "red verdicts", "red episodes", "black episodes", "why (rejections by reason, or the failure)"]  # fmt: skip
    body = [_drive_cells(r, counts[r["drive"]]) for r in rows]
    intro = (
        "<p><b>Processing</b> says whether every line or message of a drive was evaluated (complete), some were rejected "
        "(complete with rejections), or the drive could not be read or evaluated. <b>Outcome</b> is the safety result of what "
        "was evaluated: red (an inconsistent or violated verdict), black (no data, no red), green (every verdict green).</p>"
    )
    return [f"<style>{_STATUS_STYLE}</style>", "<h2>Drives</h2>", intro, _table(head, body)]


def _drive_cells(r: dict, episodes: dict) -> list[str]:
    link = f"<a href='drives/{_e(file_name(r['drive']))}/summary.json'>{_e(r['drive'])}</a>"
    processing, outcome = r["processing"], r["outcome"]
    return [
        link if r["status"] != "failed" else _e(r["drive"]),
        f"<span class='proc proc-{_PROCESSING_CLASS[processing]}'>{_e(processing)}</span>",
        f"<span class='out out-{_OUTCOME_CLASS.get(outcome, 'none')}'>{_e(outcome)}</span>",
        *(_e(r[key]) for key in ("vehicle", "date", "km", "weather", "software")),
        f"{r['hours']:.3f}",
        str(r["lines"]),
        str(r["rejected"]),
        str(r["verdicts"]),
        str(r["inconsistent"] + r["violated"]),
        str(episodes["red"]),
        str(episodes["black"]),
        _e(r["reason"] or rejection_reasons(r)),
    ]


def tally(rows: list[dict], column: str) -> str:
    """``2 complete, 1 unreadable``: the drives per value of ``column``, in a fixed order."""
    order = {"processing": list(_PROCESSING_CLASS), "outcome": ["red", "black", "green", "no verdicts", "not evaluated"]}[column]
    counts = {value: sum(1 for r in rows if r[column] == value) for value in order}
    return ", ".join(f"{n} {value}" for value, n in counts.items() if n) or "no drives"


def rejection_reasons(row: dict, most: int = 3) -> str:
    """The rejections of a drive by reason, the commonest first: ``584 x the camera list is ...``."""
    reasons = list((row.get("rejections") or {}).items())
    text = "; ".join(f"{count} x {reason}" for reason, count in reasons[:most])
    rest = sum(count for _, count in reasons[most:])
    return text + (f"; {rest} with {len(reasons) - most} other reasons" if rest else "")
