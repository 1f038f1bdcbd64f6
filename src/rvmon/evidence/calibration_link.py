"""The calibration a spec's limits came from, inside an evidence bundle.

``rvmon evidence --calibration DIR`` copies ``calibration.json`` (and its
``report.html``) into ``calibration/`` of the bundle and records in
evidence.json its id and SHA-256, the spec lines that cite it (the comments
``--write-spec`` writes) and whether each cited line's limit is the
calibration's proposal. ``rvmon verify`` checks the copy: its hash, that its
id is the hash of its content (an edited calibration changes its id), and
that the cited lines still carry the proposals.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path

from rvmon.diagnostics import Diagnostic, SpecError
from rvmon.dsl import ir
from rvmon.io.config import read_json

_CITE = re.compile(r"#\s*(cal-[0-9a-f]{12})\b")


def record_id(record: dict) -> str:
    """The id a calibration record must carry: ``cal-`` and 12 hex digits of the SHA-256 of the rest."""
    rest = {k: v for k, v in record.items() if k != "id"}
    return "cal-" + hashlib.sha256(json.dumps(rest, sort_keys=True, default=str).encode()).hexdigest()[:12]


def _file(path: Path) -> Path:
    return path / "calibration.json" if path.is_dir() else path


def cited(spec_text: str) -> dict[int, str]:
    """Spec line number -> the calibration id its comment cites."""
    return {n: m.group(1) for n, line in enumerate(spec_text.splitlines(), start=1) if (m := _CITE.search(line))}


def include(calibration: Path, spec: ir.Spec, spec_text: str, out: Path) -> dict:
    """Copy the calibration into the bundle and describe how the spec uses it (for evidence.json)."""
    source = _file(calibration)
    record = read_record(source)
    target = out / "calibration"
    target.mkdir(exist_ok=True)
    shutil.copyfile(source, target / "calibration.json")
    report = source.parent / "report.html"
    if report.is_file():
        shutil.copyfile(report, target / "report.html")
    return {
        "id": record.get("id"),
        "file": "calibration/calibration.json",
        "report": "calibration/report.html" if report.is_file() else None,
        "sha256": hashlib.sha256((target / "calibration.json").read_bytes()).hexdigest(),
        "lines": check_lines(record, spec, spec_text),
    }


def read_record(source: Path) -> dict:
    """A calibration record as ``rvmon calibrate`` writes it, or a SpecError that says what is wrong with it."""
    record, text = read_json(source, "calibration record")
    proposals = record.get("proposals", {}) if isinstance(record, dict) else None
    numbers = isinstance(proposals, dict) and all(
        v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in proposals.values()
    )
    if numbers and isinstance(record.get("id"), str | None):
        return record
    problem = "not a calibration record as rvmon calibrate writes it (an object with an id and proposals in metres)"
    raise SpecError(str(source), text, [Diagnostic(problem, 0, 0)])


def check_lines(record: dict, spec: ir.Spec, spec_text: str) -> list[dict]:
    """Each threshold line citing a calibration: whether it is this one and carries its proposal."""
    citations = cited(spec_text)
    out = []
    for hazard in spec.hazards:
        for threshold in hazard.thresholds:
            cites = citations.get(threshold.line)
            if cites is None:
                continue
            proposal = record.get("proposals", {}).get(threshold.attribute)
            out.append(
                {
                    "line": threshold.line,
                    "attribute": threshold.attribute,
                    "cites": cites,
                    "limit_m": threshold.limit,
                    "proposal_m": proposal,
                    "agrees": cites == record.get("id") and proposal is not None and abs(threshold.limit - proposal) < 1e-9,
                }
            )
    return out


def verify(directory: Path, entry: dict, problems: list[str]) -> None:
    """Check a bundle's calibration copy against evidence.json's entry."""
    path = directory / entry["file"]
    if not path.is_file():
        problems.append(f"{entry['file']}: missing")
        return
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != entry["sha256"]:
        problems.append(f"{entry['file']}: its SHA-256 differs from the one in evidence.json")
    record = json.loads(data)
    if record.get("id") != record_id(record):
        problems.append(f"{entry['file']}: its content does not match its id {record.get('id')} (edited after the calibration)")
    for line in entry.get("lines", []):
        if not line["agrees"]:
            problems.append(
                f"spec line {line['line']}: cites {line['cites']} but its {line['attribute']} limit {line['limit_m']:g} m "
                f"is not that calibration's proposal ({line['proposal_m']})"
            )
