"""``report.html`` of a calibration: per attribute a histogram and an ECDF of the differences with the current
limit and the proposal, the sensitivity of the red rate to each limit, and the detection curves of injected
faults. Self-contained (inline SVG), byte-identical for the same calibration."""

from __future__ import annotations

import html

import numpy as np

from rvmon.calibration.collect import ATTRIBUTES
from rvmon.evidence.report import _CHECK, _STYLE, _svg, _table
from rvmon.io.atomic import write_text_atomically


def _interval(interval: list | None) -> str:
    """A quantile's interval as the report shows it: an end the data do not bound is open."""
    if not interval:
        return "-"
    low, high = interval
    return f"{'(-inf' if low is None else f'[{low:g}'}, {'inf)' if high is None else f'{high:g}]'}"


def _e(value) -> str:
    return html.escape("" if value is None else str(value))


#: The points of a distribution's drawn ECDF, at most (a figure 3 inches wide shows no more).
ECDF_POINTS = 2000


def _distribution(values: np.ndarray, attribute: str, current: float | None, proposal: float | None) -> str:
    import matplotlib.pyplot as plt

    figure, (hist, ecdf) = plt.subplots(1, 2, figsize=(7, 2.2))
    if len(values):
        hist.hist(values, bins=60, color="#7f8fc8")
        ordered = np.sort(values)
        fraction = np.arange(1, len(ordered) + 1) / len(ordered)
        if len(ordered) > ECDF_POINTS:  # the curve at the figure's resolution, its upper tail (where limits lie) point by point
            keep = np.unique(np.concatenate([np.linspace(0, len(ordered) - 1, ECDF_POINTS).astype(np.int64),
                                             np.arange(max(0, len(ordered) - ECDF_POINTS // 4), len(ordered))]))  # fmt: skip
            ordered, fraction = ordered[keep], fraction[keep]
        ecdf.step(ordered, fraction, where="post", color="#333")
    for axis in (hist, ecdf):
        for value, colour, label in ((current, "#d62728", "spec"), (proposal, "#1faa4d", "proposal")):
            if value is not None:
                axis.axvline(value, color=colour, linestyle="--", linewidth=1, label=f"{label} {value:g} m")
        axis.set_xlabel(f"{attribute} difference (m)")
    hist.set_ylabel("pairs")
    ecdf.set_ylabel("fraction")
    ecdf.legend(fontsize=6)
    return _svg(figure)


def _curves(rows_by_attribute: dict, y: str, ylabel: str, title: str, x: str = "scale") -> str:
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(4.5, 2.4))
    for attribute, rows in rows_by_attribute.items():
        points = [(r[x], r[y]) for r in rows if r.get(y) is not None and r.get(x) is not None]
        if points:
            axis.plot(*zip(*points, strict=True), marker="o", markersize=3, label=attribute)
    axis.set_xlabel(x.replace("_", " "))
    axis.set_ylabel(ylabel)
    axis.set_title(title, fontsize=8)
    axis.legend(fontsize=6)
    return _svg(figure)


def write_report(path, result) -> None:
    record = result.record
    values = np.asarray([s[:4] for s in result.samples], dtype=np.float64).reshape(-1, 4)
    current = next(iter(record["current_limits"].values()), {})
    parts = [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>rvmon calibration</title><style>{_STYLE}</style></head><body>",
        f"<h1>Calibration {_e(record['id'])}</h1>",
        f"<p>Spec <code>{_e(record['spec']['path'])}</code>; {len(record['drives']['calibration'])} calibration drives, "
        f"{len(record['drives']['held_out'])} held out; {record['samples']} associated pairs inside the ROI (gate "
        f"{record['options']['gate']:g}x the spec's limits; {record['lonely_within_gate']} inside objects without a partner "
        f"within it). Proposal: the {record['options']['quantile']:g} quantile + {record['options']['margin'] * 100:g} %, "
        f"rounded up to {record['options']['resolution_m']:g} m.</p>",
        "<h2>Proposals</h2>",
    ]
    rows = []
    for attribute in ATTRIBUTES:
        stats = record["statistics"][attribute]
        overall = stats["overall"]
        spec_limit = current.get(attribute, {}).get("limit_m")
        interval = overall.get("q_interval_95")
        rows.append(
            [
                _e(attribute),
                str(overall.get("n", 0)),
                _e(overall.get(f"q{record['options']['quantile']:g}")),
                _e(_interval(interval)),
                _e(overall.get("max")),
                _e(spec_limit if spec_limit is not None else "not bounded"),
                _e(stats["proposal"] if stats["proposal"] is not None else stats.get("reason")),
                _e(", ".join(stats.get("classes_that_differ", [])) or "-"),
            ]
        )
    parts.append(
        _table(["attribute", "pairs", "quantile (m)", "its 95 % interval", "max", "spec (m)", "proposal (m)", "classes that differ"], rows)
    )
    rates = record["rates"]
    parts.append("<h2>Red episodes</h2>")
    if (worse := record.get("worsens_false_alarms")) is not None:
        from rvmon.calibration.run import worsening_text

        parts.append(f"<p class='warning'><strong>Warning:</strong> {_e(worsening_text(worse))}.</p>")
    parts.append(
        _table(
            ["drives", "limits", "red verdicts", "red episodes", "hours", "per hour", "per km"],
            [
                [
                    _e(name.split("_")[0] if "held" in name else "calibration"),
                    _e(name.split("_")[-1]),
                    str(r["red_verdicts"]),
                    str(r["red_episodes"]),
                    f"{r['hours']:.4f}",
                    _e(r["red_episodes_per_hour"]),
                    _e(r["red_episodes_per_km"]),
                ]
                for name, r in rates.items()
            ],
        )
    )
    parts.append("<h2>Distributions</h2>")
    for k, attribute in enumerate(ATTRIBUTES):
        figure = _distribution(values[:, k], attribute, current.get(attribute, {}).get("limit_m"), record["proposals"][attribute])
        parts.append(f"<figure class='distribution'>{figure}<figcaption>{_e(attribute)}</figcaption></figure>")
    parts.append("<h2>Sensitivity</h2>")
    curve = _curves(record["sensitivity"], "red_episodes_per_hour", "red episodes / h", "red rate as one limit varies (x proposal)")
    parts.append(f"<figure class='sensitivity'>{curve}</figure>")
    if "faults" in record:
        faults = record["faults"]
        parts.append(
            f"<h2>Injected faults (detected within {faults['latency_s']:g} s; {faults['outside_roi']} outside the ROI not counted)</h2>"
        )
        parts.append(
            _table(
                ["kind", "magnitude", "faults", "detected", "rate"],
                [[_e(r["kind"]), _e(r["magnitude"]), str(r["faults"]), str(r["detected"]), _e(r["rate"])] for r in faults["at_proposal"]],
            )
        )
        for attribute, points in faults["roc"].items():
            kinds = [key for key in (points[0] if points else {}) if key not in ("scale", "limit_m", "false_alarms_per_hour")]
            curves = {kind: [{"false_alarms_per_hour": p["false_alarms_per_hour"], "rate": p[kind]} for p in points] for kind in kinds}
            figure = _curves(curves, "rate", "detection rate", f"{attribute}: detection against false alarms", x="false_alarms_per_hour")
            parts.append(
                f"<figure class='roc'>{figure}<figcaption>{_e(attribute)} limit from 0.5x to 2x the proposal</figcaption></figure>"
            )
    parts.append(_CHECK.replace("figure.timeline svg", "figure.distribution svg").replace("figure.scene svg", "figure.sensitivity svg"))
    parts.append("</body></html>\n")
    write_text_atomically(path, "".join(parts))
