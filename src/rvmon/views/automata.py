"""The compiled monitor's automata as documentation and evidence: DOT and JSON."""

from __future__ import annotations

import json

from rvmon.dsl import ir
from rvmon.monitor.engine import Monitor


def automata_json(monitor: Monitor) -> str:
    """Every temporal requirement's operator network, and the Mode Control machine."""
    data = {
        "spec": monitor.spec.name,
        "version": monitor.spec.version,
        "requirements": [{"id": t.requirement.id, "spec_line": t.requirement.line, **t.monitor.describe()} for t in monitor.temporal],
        "mode_control": None if monitor.spec.modes is None else ir.dump(monitor.spec.modes),
    }
    return json.dumps(data, indent=2) + "\n"


def automata_dot(monitor: Monitor) -> str:
    """One DOT graph: a cluster per temporal requirement and one for Mode Control."""
    lines = [f'digraph "{_q(monitor.spec.name)}" {{', "  rankdir=BT;", '  node [shape=box, fontname="Helvetica"];']
    for k, temporal in enumerate(monitor.temporal):
        lines.append(f"  subgraph cluster_{k} {{")
        lines.append(f'    label="{_q(temporal.requirement.id)} (spec line {temporal.requirement.line})";')
        lines.extend(temporal.monitor.dot_body(prefix=f"r{k}n", indent="    "))
        lines.append("  }")
    modes = monitor.spec.modes
    if modes is not None:
        lines.append("  subgraph cluster_modes {")
        lines.append('    label="mode control"; rankdir=LR;')
        for mode in modes.modes:
            shape = "doublecircle" if mode == modes.initial else "circle"
            lines.append(f'    "m:{_q(mode)}" [label="{_q(mode)}", shape={shape}];')
        for tr in modes.transitions:
            sources = [tr.source] if tr.source else list(modes.modes)
            held = f" for {tr.held_for:g} s" if tr.held_for else ""
            for source in sources:
                if source == tr.target:
                    continue
                label = f"{tr.requirement} {tr.status}{held}"
                lines.append(f'    "m:{_q(source)}" -> "m:{_q(tr.target)}" [label="{_q(label)}"];')
        lines.append("  }")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _q(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')
