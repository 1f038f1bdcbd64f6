"""``report.html``: one self-contained page an assessor would rather look at than read.

Plots are drawn with matplotlib into inline SVG (text kept as text, a fixed
hash salt and no date, so the page is byte-identical across runs); there is
no network access, no CDN and no external file. A few lines of inline script
check on load that every figure was laid out with a non-empty box and record
the result in ``<body data-rendered="...">`` (what the browser test reads).
"""

from __future__ import annotations

import html
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import Polygon, Rectangle

from rvmon.dsl import ir
from rvmon.views.scene import IGNORED, MATCHED, OUTSIDE, UNEVALUATED, UNMATCHED, Scene

COLOURS = {
    "consistent": "#1faa4d",
    "satisfied": "#1faa4d",
    "inconsistent": "#d62728",
    "violated": "#d62728",
    "no_data": "#111111",
    MATCHED: "#1faa4d",
    UNMATCHED: "#d62728",
    IGNORED: "#7f8fc8",
    OUTSIDE: "#9a9a9a",
    UNEVALUATED: "#555555",
}
#: When a strip has more runs than this, it is drawn in bins showing the worst verdict of each.
MAX_RUNS = 3000
_SEVERITY = {"inconsistent": 3, "violated": 3, "no_data": 2, "consistent": 1, "satisfied": 1}

plt.rcParams.update({"svg.hashsalt": "rvmon", "svg.fonttype": "none", "font.size": 8, "font.family": "DejaVu Sans"})


def _svg(figure) -> str:
    buffer = io.StringIO()
    figure.savefig(buffer, format="svg", metadata={"Date": None, "Creator": "rvmon"}, bbox_inches="tight")
    plt.close(figure)
    text = buffer.getvalue()
    return text[text.index("<svg") :]


def _bins(starts: list[float], values: list[str], end: float, bins: int) -> tuple[list[float], list[str]]:
    """Fewer runs for display: the worst verdict in each of ``bins`` equal intervals (red is never hidden)."""
    t0 = starts[0]
    width = (end - t0) / bins or 1.0
    worst: dict[int, str] = {}
    for k, (start, value) in enumerate(zip(starts, values, strict=True)):
        stop = starts[k + 1] if k + 1 < len(starts) else end
        for b in range(int((start - t0) / width), min(bins - 1, int((stop - t0) / width)) + 1):
            if _SEVERITY.get(value, 0) > _SEVERITY.get(worst.get(b, ""), 0):
                worst[b] = value
    out_s, out_v = [], []
    for b in sorted(worst):
        if not out_v or out_v[-1] != worst[b]:
            out_s.append(t0 + b * width)
            out_v.append(worst[b])
    return out_s, out_v


def timeline_svg(
    label: str, strips: list[tuple[str, list[float], list[str]]], end: float, modes: tuple[list[float], list[str]] | None
) -> str:
    """One input: a green / red / black strip per requirement, and a mode strip."""
    rows = len(strips) + (1 if modes else 0)
    figure, axis = plt.subplots(figsize=(9.5, 0.45 * rows + 0.6))
    names = []
    for row, (name, starts, values) in enumerate(strips):
        if len(starts) > MAX_RUNS:
            starts, values = _bins(starts, values, end, MAX_RUNS // 2)
        segments: dict[str, list[tuple[float, float]]] = {}
        for k, (start, value) in enumerate(zip(starts, values, strict=True)):
            stop = starts[k + 1] if k + 1 < len(starts) else end
            segments.setdefault(value, []).append((start, max(stop - start, 1e-9)))
        for value, spans in segments.items():
            axis.broken_barh(spans, (row - 0.4, 0.8), facecolors=COLOURS.get(value, "#cccccc"), linewidth=0)
        names.append(name)
    if modes:
        starts, values = modes
        palette = ["#9ecae1", "#fdae6b", "#fb6a4a", "#bcbddc", "#c7e9c0"]
        colour = {mode: palette[k % len(palette)] for k, mode in enumerate(dict.fromkeys(values))}
        row = len(strips)
        for k, (start, value) in enumerate(zip(starts, values, strict=True)):
            stop = starts[k + 1] if k + 1 < len(starts) else end
            axis.broken_barh([(start, max(stop - start, 1e-9))], (row - 0.4, 0.8), facecolors=colour[value], linewidth=0)
            if stop - start > (end - starts[0]) / 12:
                axis.text(start + (stop - start) / 2, row, value, ha="center", va="center", fontsize=7)
        names.append("mode")
    axis.set_yticks(range(len(names)), names)
    axis.set_ylim(-0.6, len(names) - 0.4)
    axis.invert_yaxis()
    axis.set_xlabel("time (s)")
    axis.set_title(f"{label}: verdicts over time (green consistent / satisfied, red inconsistent / violated, black no data)", fontsize=8)
    axis.spines[["top", "right"]].set_visible(False)
    return _svg(figure)


def scene_svg(scene: Scene, caption: str) -> str:
    """The bird's-eye view behind one verdict: ROI zones, the vehicle, both lists by match status."""
    figure, axis = plt.subplots(figsize=(3.3, 3.3))
    for rings, colour, name in ((scene.focus, "#f6d743", "focus zone"), (scene.clear, "#f28e2b", "clear zone")):
        for k, ring in enumerate(rings):
            axis.add_patch(Polygon(ring, closed=True, facecolor=colour, alpha=0.35, edgecolor=colour, label=name if k == 0 else None))
    rear, front, width = scene.vehicle
    axis.add_patch(Rectangle((rear, -width / 2), front - rear, width, facecolor="#3b75c4", alpha=0.7, label="vehicle"))
    markers = ["o", "s", "^", "D"]
    for k, source in enumerate(scene.sources):
        own = [o for o in scene.objects if o.source == source]
        if own:
            axis.scatter(
                [o.x for o in own],
                [o.y for o in own],
                s=[max(12.0, 120 * o.width) for o in own],
                c=[COLOURS[o.status] for o in own],
                marker=markers[k % len(markers)],
                edgecolors="black",
                linewidths=0.4,
                label=source,
                zorder=3,
            )
    xs = [p[0] for ring in scene.focus + scene.clear for p in ring] + [o.x for o in scene.objects] + [rear, front]
    ys = [p[1] for ring in scene.focus + scene.clear for p in ring] + [o.y for o in scene.objects] + [-width, width]
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1.0) / 2 + 0.2
    cx, cy = (max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2
    axis.set_xlim(cx - span, cx + span)
    axis.set_ylim(cy - span, cy + span)
    axis.set_aspect("equal")
    axis.set_xlabel("x (m, forward)")
    axis.set_ylabel("y (m, left)")
    axis.legend(loc="upper left", fontsize=6, framealpha=0.6)
    axis.set_title(caption, fontsize=7, color=COLOURS.get(scene.verdict, "black"))
    return _svg(figure)


def _table(head: list[str], rows: list[list[str]]) -> str:
    cells = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><thead><tr>{cells}</tr></thead><tbody>{body}</tbody></table>"


def _rate_text(value: float | None, interval: list[float] | None, unit: str) -> str:
    """A rate with its exact 95 % interval, e.g. ``722.8 /h [87.5, 2611] 95 %``."""
    if value is None:
        return f"n/a /{unit}"
    if interval is None:
        return f"{value:.4g} /{unit}"
    return f"{value:.4g} /{unit} [{interval[0]:.4g}, {interval[1]:.4g}] 95 %"


def _e(value) -> str:
    return html.escape(str(value))


def _roi_svg(spec: ir.Spec) -> str:
    from rvmon.views.roi_picture import default_speeds, roi_figure

    figure, _ = roi_figure(spec, [(v, 0.0) for v in default_speeds(spec)])
    return _svg(figure)


def _calibration(entry: dict) -> str:
    report = f" (<a href='{_e(entry['report'])}'>its report</a>)" if entry.get("report") else ""
    rows = [
        [
            str(line["line"]),
            _e(line["attribute"]),
            f"{line['limit_m']:g}",
            _e(line["proposal_m"]),
            _e(line["cites"]),
            "<span class='pass'>yes</span>" if line["agrees"] else "<span class='fail'>no</span>",
        ]
        for line in entry["lines"]
    ]
    table = (
        _table(["spec line", "attribute", "limit (m)", "proposal (m)", "cites", "agrees"], rows)
        if rows
        else "<p>No spec line cites it.</p>"
    )
    return (
        f"<h2>Calibration</h2><p>The limits come from calibration <code>{_e(entry['id'])}</code>, "
        f"<a href='{_e(entry['file'])}'>{_e(entry['file'])}</a>{report}, SHA-256 <code>{_e(entry['sha256'])}</code>.</p>{table}"
    )


def _traceability(spec: ir.Spec, evidence: dict) -> str:
    rows = []
    for req in spec.requirements:
        entry = evidence["requirements"][req.id]
        for hid in req.mitigates:
            hazard = spec.hazard(hid)
            thresholds = [f"class equal (line {hazard.class_equal_line})"] if hazard.class_equal_line else []
            thresholds += [f"{t.attribute} &le; {t.limit:g} m (line {t.line})" for t in hazard.thresholds]
            if hazard.confidence_floor is not None:
                thresholds.append(f"ignore confidence &lt; {hazard.confidence_floor:g} (line {hazard.confidence_floor_line})")
            counts = ", ".join(f"{v} {k}" for k, v in entry["counts"].items())
            rows.append(
                [
                    f"{_e(hid)} {_e(hazard.title)} (ASIL {hazard.asil}, line {hazard.line})",
                    "<br>".join(thresholds),
                    f"{_e(req.id)} {_e(req.title)} (line {req.line})",
                    f"{' and '.join(req.sources)} match one-to-one inside the ROI",
                    f"{counts}; {entry['episodes']} violation episodes",
                ]
            )
    for t in spec.temporal:
        entry = evidence["requirements"][t.id]
        hazards = ", ".join(f"{h} (ASIL {spec.hazard(h).asil})" for h in t.mitigates) or "-"
        counts = ", ".join(f"{v} {k}" for k, v in entry["counts"].items())
        rows.append(
            [
                _e(hazards),
                "-",
                f"{_e(t.id)} {_e(t.title)} (line {t.line})",
                f"<code>{_e(t.formula)}</code>",
                f"{counts}; {entry['episodes']} violation episodes",
            ]
        )
    return _table(["Hazard (ASIL)", "Thresholds", "Requirement", "Monitor clause", "Results"], rows)


_STYLE = """
body{font-family:system-ui,-apple-system,'DejaVu Sans',sans-serif;margin:2em auto;max-width:72em;color:#222;padding:0 1em}
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:2em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.5em 0;font-size:.85em}
td,th{border:1px solid #ccc;padding:.25em .5em;vertical-align:top;text-align:left}
th{background:#f3f3f3}code{font-size:.9em}.pass{color:#1faa4d;font-weight:bold}.fail{color:#d62728;font-weight:bold}
figure{display:inline-block;margin:.5em;vertical-align:top}figure svg{max-width:100%;height:auto}figcaption{font-size:.8em;color:#555}
.flag{display:inline-block;width:.8em;height:.8em;border-radius:50%;vertical-align:middle;margin-right:.3em}
"""

_CHECK = """
<script>
window.addEventListener('load', function () {
  var figures = document.querySelectorAll('figure svg'), drawn = 0;
  figures.forEach(function (svg) {
    var box = svg.getBoundingClientRect();
    if (box.width > 0 && box.height > 0 && svg.querySelector('path,rect,use')) drawn++;
  });
  var kinds = {
    timeline: document.querySelectorAll('figure.timeline svg').length,
    scene: document.querySelectorAll('figure.scene svg').length
  };
  document.body.setAttribute('data-rendered', drawn + '/' + figures.length + ' timeline:' + kinds.timeline + ' scene:' + kinds.scene);
});
</script>
"""


def write_report(path: Path, evidence: dict, spec: ir.Spec, inputs, campaign_result=None) -> None:
    parts = [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>rvmon evidence: "
        f"{_e(spec.name)}</title><style>{_STYLE}</style></head><body>"
    ]
    env = evidence["environment"]
    parts.append(f"<h1>Evidence report: {_e(spec.name)} {_e(spec.version)}</h1>")
    parts.append(
        f"<p>Monitor <b>rvmon {_e(env['version'])}</b> (Python {_e(env['python'])}, {_e(env.get('platform', ''))}, "
        f"monitor kernels: {_e(env.get('kernels', ''))}); spec <code>{_e(evidence['spec']['file'])}</code>; "
        f"{len(inputs)} input(s), {evidence['operation']['hours'] * 3600:.3f} s of operation, "
        f"{evidence['operation']['km'] * 1000:.1f} m driven; "
        f"{evidence['verdict_log']['records']} records in <code>verdicts.jsonl</code>.</p>"
    )
    rows = []
    for rid, entry in evidence["requirements"].items():
        fractions = ", ".join(
            f"<span class='flag' style='background:{COLOURS.get(k, '#ccc')}'></span>{k} {100 * v:.1f} %"
            for k, v in entry["time_fractions"].items()
        )
        counts = ", ".join(f"{v} {k}" for k, v in entry["counts"].items())
        rates = entry["rates"]
        per_h = _rate_text(rates["violations_per_hour"], rates.get("per_hour_interval"), "h")
        per_km = _rate_text(rates["violations_per_km"], rates.get("per_km_interval"), "km")
        if rates.get("low_exposure"):
            per_h += f" (from {evidence['operation']['hours'] * 3600:.0f} s of driving: too little exposure for a rate)"
        status = "fail" if entry["episodes"] else "pass"
        rows.append(
            [
                f"<b>{_e(rid)}</b>",
                str(entry["evaluations"]),
                counts,
                fractions,
                f"<span class='{status}'>{entry['episodes']}</span>",
                f"{per_h}; {per_km}",
            ]
        )
    parts.append(_safety_case(evidence))
    parts.append("<h2>Results per requirement</h2>")
    parts.append(
        _table(
            ["Requirement", "Evaluations", "Verdicts", "Share of time", "Violation episodes", "Violations (safety performance indicators)"],
            rows,
        )
    )
    if campaign_result is not None:
        parts.append("<h2>Campaign</h2>")
        labels = list(campaign_result.campaign.scenarios)
        crow = []
        for name, (hypothesis, _) in campaign_result.campaign.hypotheses.items():
            cells = []
            for label in labels:
                cell = campaign_result.cell(name, label)
                cls = "pass" if cell.passed else "fail"
                cells.append(
                    f"<span class='{cls}' title='{_e(cell.outcome.witness)}'>{cell.outcome.holds}</span>"
                    + ("" if cell.passed else f" (expected {cell.expected})")
                )
            crow.append([_e(name), f"<code>{_e(hypothesis.text)}</code>", *cells])
        parts.append(
            f"<p>{_e(campaign_result.campaign.name)}: "
            + (
                "<span class='pass'>every cell as expected</span>"
                if campaign_result.passed
                else "<span class='fail'>some cells not as expected</span>"
            )
            + "</p>"
        )
        parts.append(_table(["Hypothesis", "Claim", *labels], crow))
    parts.append("<h2>Verdict timelines</h2>")
    for e in inputs:
        strips = [
            (rid, e.sampler.runs[rid].starts, e.sampler.runs[rid].values) for rid in evidence["requirements"] if rid in e.sampler.runs
        ]
        end = e.run.end if e.run.end is not None else 0.0
        modes = None
        if spec.modes is not None:
            starts, values = list(e.sampler.modes.starts), list(e.sampler.modes.values)
            first = e.run.start or 0.0
            if not values:
                starts, values = [first], [spec.modes.initial]
            elif starts[0] > first:
                starts, values = [first, *starts[1:]], values
            modes = (starts, values)
        if strips:
            parts.append(
                f"<figure class='timeline'>{timeline_svg(e.label, strips, end, modes)}<figcaption>{_e(e.label)}: "
                f"<code>{_e(e.path.name)}</code></figcaption></figure>"
            )
    parts.append(
        "<h2>Bird's-eye views</h2><p>At the start of each violation episode (the first few) and at instants spread over each input: "
        "clear and focus zone, the vehicle, and each list's objects coloured by match status (green matched, red unmatched, "
        "blue-grey below the confidence floor, grey outside the ROI).</p>"
    )
    for e in inputs:
        for scene in e.sampler.episode_scenes:
            caption = f"{e.label} t = {scene.t:g} s: {scene.requirement} {scene.verdict} (episode start)"
            parts.append(f"<figure class='scene'>{scene_svg(scene, caption)}</figure>")
        for scene in e.sampler.samples():
            parts.append(
                f"<figure class='scene'>{scene_svg(scene, f'{e.label} t = {scene.t:g} s: {scene.requirement} {scene.verdict}')}</figure>"
            )
    parts.append("<h2>Violation episodes</h2>")
    erows = []
    for rid, entry in evidence["requirements"].items():
        for ep in entry["violation_episodes"][:50]:
            first = ep["first_witness"]
            what = first.get("text") or "; ".join(
                f"{o['source']} {o['id']} ({o['class']}, {o['zone']} zone): {o['reason']}"
                + "".join(
                    f", {v['attribute']} off by {v['excess']:g} over {v['limit']:g} (line {v['spec_line']})"
                    for v in o["violations"]
                    if "excess" in v
                )
                for o in first.get("objects", [])
            )
            erows.append(
                [_e(rid), _e(ep["input"]), f"{ep['start']:g}", f"{ep['end']:g}", f"{ep['duration']:.3f}", str(ep["verdicts"]), _e(what)]
            )
    parts.append(
        _table(["Requirement", "Input", "Start (s)", "End (s)", "Duration (s)", "Verdicts", "First witness"], erows)
        if erows
        else "<p>No violation episode.</p>"
    )
    longer = [rid for rid, entry in evidence["requirements"].items() if len(entry["violation_episodes"]) > 50]
    if longer:
        parts.append(f"<p>The first 50 episodes of {', '.join(longer)}; <code>evidence.json</code> lists them all.</p>")
    parts.append("<h2>The region of interest</h2>")
    parts.append(
        f"<figure class='roi'>{_roi_svg(spec)}<figcaption>the zones at a few speeds (as rvmon roi draws them)</figcaption></figure>"
    )
    parts.append("<h2>Traceability</h2>")
    parts.append(_traceability(spec, evidence))
    if "calibration" in evidence:
        parts.append(_calibration(evidence["calibration"]))
    h = evidence["health"]
    parts.append("<h2>Monitor health</h2>")
    parts.append(
        _table(
            ["Rejected inputs", "Reorder-window rejections", "Stale inputs (no_data verdicts naming them)", "Unread messages"],
            [
                [
                    str(h["lines_rejected"]),
                    str(h["reorder_rejections"]),
                    _e(", ".join(f"{k}: {v}" for k, v in h["stale_inputs"].items()) or "none"),
                    str(h["unread_messages"]),
                ]
            ],
        )
    )
    if h["rejection_reasons"]:
        parts.append(_table(["Rejection reason", "Count"], [[_e(k), str(v)] for k, v in h["rejection_reasons"].items()]))
    parts.append("<h2>Hashes</h2>")
    hrows = [
        ["spec (as written)", f"<code>{evidence['spec']['sha256']}</code>"],
        ["spec (canonical)", f"<code>{evidence['spec']['canonical_sha256']}</code>"],
    ]
    hrows += [
        [f"input {_e(i['label'])}: <code>{_e(i['path'])}</code> ({i['size']} bytes)", f"<code>{i['sha256']}</code>"]
        for i in evidence["inputs"]
    ]
    hrows += [
        ["verdict chain genesis", f"<code>{evidence['verdict_log']['genesis']}</code>"],
        ["verdict chain head", f"<code>{evidence['verdict_log']['head']}</code>"],
    ]
    parts.append(_table(["What", "SHA-256"], hrows))
    parts.append("<p>Check this bundle with <code>rvmon verify DIR</code>: it recomputes every hash and re-runs the monitor.</p>")
    parts.append(_sources(spec))
    parts.append(_CHECK + "</body></html>\n")
    path.write_text("\n".join(parts), encoding="utf-8")


def _safety_case(evidence: dict) -> str:
    """The top goal as the results support it, never more; the acceptance criteria, each judged."""
    case = evidence.get("safety_case", {"top_goal": "not supported", "reasons": ["no safety-case summary"]})
    if case["top_goal"] == "supported":
        text = "<h2>Safety case</h2><p class='pass'>The top goal is supported by this evidence.</p>"
    else:
        reasons = "".join(f"<li>{_e(reason)}</li>" for reason in case["reasons"])
        text = f"<h2>Safety case</h2><p class='fail'>The top goal is NOT supported by this evidence:</p><ul>{reasons}</ul>"
    return text + _acceptance(evidence.get("acceptance", []))


def _acceptance(criteria: list[dict]) -> str:
    if not criteria:
        return ""
    rows = []
    for c in criteria:
        cls = "pass" if c["status"] == "met" else "fail"
        needed = f"; needs {c['needed']:.4g} {c['exposure_unit']} in all" if c.get("needed") is not None else ""
        rows.append([str(c["line"]), _e(c["text"]), f"<span class='{cls}'>{_e(c['status'])}</span>", _e(c["reason"] + needed)])
    return "<h3>Acceptance criteria</h3>" + _table(["Spec line", "Criterion", "Result", "Why"], rows)


def _sources(spec: ir.Spec) -> str:
    """The spec's text as evaluated (the bundle's spec/ holds the same bytes)."""
    text = Path(spec.path).read_text(encoding="utf-8") if spec.path and Path(spec.path).is_file() else ""
    return f"<h2>The spec as evaluated</h2><pre>{_e(text)}</pre>"
