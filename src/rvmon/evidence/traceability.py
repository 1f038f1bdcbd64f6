"""Traceability exports: LOBSTER traces and a GSN safety-case fragment.

* ``requirements.lobster`` (schema ``lobster-req-trace`` version 4): each spec
  requirement, at its spec line, with its status from the evidence.
* ``trace.lobster`` (schema ``lobster-act-trace`` version 3): each monitored
  run (input x requirement) as an activity of kind ``test``, referring to the
  requirement it checks, with status ``ok`` (no violation), ``fail`` (at least
  one violation episode) or ``not run`` (no evaluation).
* ``safety-case.gsn.yaml``: a GSN fragment in the gsn2x YAML format: a goal per
  requirement under a strategy, with solutions that cite the evidence files by
  SHA-256.

LOBSTER's own reader (``bmw-lobster-core``) and a tracing policy accept both
traces (tested); the GSN file follows gsn2x's documented structure (tested).
"""

from __future__ import annotations

import yaml

from rvmon import __version__
from rvmon.dsl import ir


def _requirements(spec: ir.Spec):
    for r in spec.requirements:
        yield r.id, r.title, r.mitigates, r.line
    for t in spec.temporal:
        yield t.id, t.title, t.mitigates, t.line


def _status(entry: dict) -> str:
    if not entry["evaluations"]:
        return "not evaluated"
    if entry["episodes"]:
        return f"violated ({entry['episodes']} episode{'' if entry['episodes'] == 1 else 's'})"
    if set(entry["counts"]) <= {"no_data"}:
        return "no evidence (no_data only)"
    if entry.get("late_no_data"):  # black after the first evaluation: a gap in the evidence, not the start-up
        return f"partly without evidence ({entry['late_no_data']} no_data verdicts after the first evaluation)"
    return "holds"


def _location(file: str, line: int | None) -> dict:
    return {"kind": "file", "file": file, "line": line, "column": None}


def _item(tag: str, location: dict, name: str) -> dict:
    return {"tag": tag, "location": location, "name": name, "messages": [], "just_up": [], "just_down": [], "just_global": []}


def lobster_requirements(spec: ir.Spec, evidence: dict) -> dict:
    data = []
    spec_file = evidence["spec"]["file"]
    for rid, title, mitigates, line in _requirements(spec):
        hazards = ", ".join(f"{h} (ASIL {spec.hazard(h).asil})" for h in mitigates)
        item = _item(f"req {rid}", _location(spec_file, line), rid)
        item.update(
            framework="rvmon",
            kind="requirement",
            text=f"{title}" + (f"; mitigates {hazards}" if hazards else ""),
            status=_status(evidence["requirements"][rid]),
        )
        data.append(item)
    return {"data": data, "generator": f"rvmon {__version__}", "schema": "lobster-req-trace", "version": 4}


def lobster_activities(spec: ir.Spec, evidence: dict) -> dict:
    data = []
    for entry in evidence["inputs"]:
        for rid, _, _, _ in _requirements(spec):
            episodes = [e for e in evidence["requirements"][rid]["violation_episodes"] if e["input"] == entry["label"]]
            evaluated = entry["summary"]["verdicts"]["total"] > 0
            item = _item(f"rvmon {entry['label']}:{rid}", _location("verdicts.jsonl", None), f"{rid} monitored on {entry['label']}")
            item.update(
                refs=[f"req {rid}"],
                framework="rvmon",
                kind="test",
                status="not run" if not evaluated else ("fail" if episodes else "ok"),
            )
            data.append(item)
    return {"data": data, "generator": f"rvmon {__version__}", "schema": "lobster-act-trace", "version": 3}


def _node_id(prefix: str, name: str) -> str:
    return prefix + "_" + "".join(ch if ch.isalnum() else "_" for ch in name)


def top_goal(spec: ir.Spec, evidence: dict) -> dict:
    """Whether the evidence supports the top claim, and if not, why: every requirement must hold (evaluated,
    not only no_data, no violation episode), no input may have been rejected, and every acceptance criterion
    the bundle reports must be met. Never asserted without that."""
    reasons = []
    for rid, _, _, _ in _requirements(spec):
        status = _status(evidence["requirements"][rid])
        if status != "holds":
            reasons.append(f"{rid} {status}")
    rejected = evidence.get("health", {}).get("lines_rejected", 0)
    if rejected:
        reasons.append(f"{rejected} input line{'' if rejected == 1 else 's'} rejected (not evaluated)")
    for criterion in evidence.get("acceptance", []):
        if criterion["status"] != "met":
            reasons.append(f"acceptance criterion (spec line {criterion['line']}) {criterion['status']}")
    return {"top_goal": "not supported" if reasons else "supported", "reasons": reasons}


def _claim(spec: ir.Spec) -> str:
    return f'The redundant perception of "{spec.name}" agrees inside the ROI as its safety requirements demand on the recorded drives'


def gsn_fragment(spec: ir.Spec, evidence: dict, artefacts: dict[str, str]) -> str:
    """The GSN fragment as gsn2x YAML text, derived from the results: a goal whose evidence shows a violation,
    or that has no evidence, says it is not supported (and no evidence is ``undeveloped``); the top goal is
    supported only when every goal below it is (:func:`top_goal`)."""
    doc: dict = {
        "module": {"name": "rvmon_evidence", "brief": f'Runtime-monitoring evidence for spec "{spec.name}" {spec.version}'},
    }
    goals: list[str] = []
    inputs = ", ".join(f"{e['label']} (SHA-256 {e['sha256'][:16]}...)" for e in evidence["inputs"])
    top = evidence.get("safety_case") or top_goal(spec, evidence)
    claim = _claim(spec)
    doc["G_top"] = {
        "text": claim if top["top_goal"] == "supported" else f"NOT SUPPORTED by this evidence: {claim} ({'; '.join(top['reasons'])})",
        "supportedBy": ["S_requirements"],
        "inContextOf": ["C_spec", "C_inputs"],
    }
    doc["C_spec"] = {
        "text": f"Spec {spec.name} {spec.version}, SHA-256 {evidence['spec']['sha256']} (canonical {evidence['spec']['canonical_sha256']})"
    }
    doc["C_inputs"] = {"text": f"Inputs: {inputs}; {evidence['operation']['hours']:.4f} h, {evidence['operation']['km']:.4f} km"}
    doc["S_requirements"] = {
        "text": "Argument over each safety requirement, checked by the rvmon function monitor on every object list",
        "supportedBy": goals,
    }
    for rid, title, mitigates, _ in _requirements(spec):
        goals.append(_requirement_goal(doc, spec, rid, title, mitigates, evidence["requirements"][rid], artefacts))
    header = "# GSN fragment (gsn2x YAML) written by rvmon; render with: gsn2x safety-case.gsn.yaml\n"
    return header + yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, width=1000)


def _requirement_goal(doc: dict, spec: ir.Spec, rid: str, title: str, mitigates, entry: dict, artefacts: dict[str, str]) -> str:
    """One requirement's goal and its solutions (the verdict log, the report); the goal's node id."""
    goal = _node_id("G", rid)
    hazards = ", ".join(f"{h} (ASIL {spec.hazard(h).asil})" for h in mitigates) or "no hazard named"
    status = _status(entry)
    text = f'{rid} "{title}" (mitigates {hazards})'
    if status == "holds":
        doc[goal] = {"text": f"{text} holds on the recorded drives: no violation episode in {entry['evaluations']} evaluations"}
    else:
        doc[goal] = {"text": f"NOT SUPPORTED: {text}: {status}"}
    if status in ("not evaluated", "no evidence (no_data only)"):
        doc[goal]["undeveloped"] = True
        return goal
    log, report = _node_id("Sn", rid + "_log"), _node_id("Sn", rid + "_report")
    counts = ", ".join(f"{v} {k}" for k, v in entry["counts"].items()) or "no verdicts"
    doc[goal]["supportedBy"] = [log, report]
    doc[log] = {
        "text": f"Verdict log verdicts.jsonl, SHA-256 {artefacts['verdicts.jsonl']}: {counts}; {entry['episodes']} violation episodes",
        "url": "verdicts.jsonl",
    }
    doc[report] = {"text": f"Evidence report report.html, SHA-256 {artefacts['report.html']}", "url": "report.html"}
    return goal
