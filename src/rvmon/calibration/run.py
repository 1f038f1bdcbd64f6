"""``rvmon calibrate``: from nominal drives to proposed limits, their false-alarm rates and what they detect."""

from __future__ import annotations

import hashlib
import json
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

import msgspec
import numpy as np

from rvmon.calibration import rates as rates_module
from rvmon.calibration.collect import ATTRIBUTES, DriveData, collect
from rvmon.calibration.propose import Options, statistics
from rvmon.diagnostics import Diagnostic, SpecError
from rvmon.dsl import ir
from rvmon.io.config import read_json

SCALES = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0)


@dataclass
class Calibration:
    record: dict
    spec: ir.Spec
    nominal: list[DriveData] = field(default_factory=list)
    held_out: list[DriveData] = field(default_factory=list)
    samples: list[tuple] = field(default_factory=list)


def _collect_once(spec: ir.Spec, label: str, path: Path, binding: Path | None, gate: float, km: float | None = None, **kwargs):
    """(the drive's collected data, the SHA-256 of the very bytes collected): each drive read once, as
    evidence bundles read theirs (a drive that changes while read fails the calibration)."""
    from rvmon.evidence.run import input_items

    source = input_items(path, spec, binding)
    try:
        data = collect(spec, label, source.items, gate, km, **kwargs)
    except BaseException:
        source.close()
        raise
    return data, source.finish().sha256


def split(drives: list[Path], fraction: float, seed: int) -> tuple[list[Path], list[Path]]:
    """(calibration drives, held-out drives): a seeded split by drive; never a drive in both, and at least
    one drive on each side when a share is held out (ValueError when there are too few drives for that)."""
    drives = list(dict.fromkeys(drives))  # a drive named twice is one drive, never on both sides
    if fraction <= 0:
        return drives, []
    if len(drives) < 2:
        raise ValueError(
            f"--validate {fraction:.0%} holds out drives, but {len(drives)} drive was given: a held-out check needs at least two "
            "drives (one to calibrate on, one to validate); give more drives, or --validate 0% to calibrate without one"
        )
    order = sorted(drives)
    random.Random(seed).shuffle(order)
    held = max(1, min(len(order) - 1, round(fraction * len(order))))
    return sorted(order[held:]), sorted(order[:held])


def current_limits(spec: ir.Spec) -> np.ndarray:
    """(requirements, 4): each consistency requirement's binding limits (inf where unbounded)."""
    from rvmon.monitor.plan import compile_plan

    return np.asarray([list(r.rule.limits) for r in compile_plan(spec).requirements], dtype=np.float64)


def calibrate(
    spec: ir.Spec,
    spec_text: str,
    drives: list[Path],
    options: Options,
    validate: float = 0.0,
    seed: int = 0,
    faults: list[Path] = (),
    latency: float = 0.2,
    km: dict[str, float] | None = None,
    binding: Path | None = None,
) -> Calibration:
    chosen, held = split(drives, validate, seed)
    km = km or {}
    read = {p: _collect_once(spec, p.stem, p, binding, options.gate, km.get(p.stem)) for p in [*chosen, *held]}
    nominal = [read[p][0] for p in chosen]
    held_out = [read[p][0] for p in held]
    samples = [s for d in nominal for s in d.samples]
    stats = statistics(samples, options, spec.domain.max_speed if spec.domain is not None else None)
    current = current_limits(spec)
    proposals = {a: stats[a]["proposal"] for a in ATTRIBUTES}
    proposed = current.copy()
    for k, attribute in enumerate(ATTRIBUTES):
        if proposals[attribute] is not None:
            proposed[:, k] = proposals[attribute]
    gate_limits = current * options.gate
    record = {
        "kind": "rvmon calibration",
        "spec": {"path": str(spec.path), "sha256": hashlib.sha256(spec_text.encode()).hexdigest()},
        "options": {
            "quantile": options.quantile,
            "margin": options.margin,
            "resolution_m": options.resolution,
            "gate": options.gate,
            "validate": validate,
            "seed": seed,
            "latency_s": latency,
        },
        "drives": {
            "calibration": [{"drive": p.stem, "path": str(p), "sha256": read[p][1]} for p in chosen],
            "held_out": [{"drive": p.stem, "path": str(p), "sha256": read[p][1]} for p in held],
        },
        "samples": len(samples),
        "lonely_within_gate": sum(d.lonely for d in nominal),
        "current_limits": _limits_record(spec, current),
        "statistics": stats,
        "proposals": proposals,
        "rates": {
            "current": rates_module.rates(nominal, current).to_dict(),
            "proposed": rates_module.rates(nominal, proposed).to_dict(),
        },
        "sensitivity": _sensitivity(nominal, proposed, gate_limits),
    }
    if held_out:
        record["rates"]["held_out_current"] = rates_module.rates(held_out, current).to_dict()
        record["rates"]["held_out_proposed"] = rates_module.rates(held_out, proposed).to_dict()
    if (worse := worsening(record["rates"])) is not None:
        record["worsens_false_alarms"] = worse
    if faults:
        record["faults"] = _detection(spec, faults, options, proposed, nominal, latency, binding)
    record["id"] = "cal-" + hashlib.sha256(json.dumps(record, sort_keys=True, default=str).encode()).hexdigest()[:12]
    return Calibration(record, spec, nominal, held_out, samples)


#: A proposal whose red episodes per hour exceed the current limits' by more than this factor (on the held-out
#: drives where there are any, else on the calibration drives) is said to worsen the false alarms, and
#: ``--write-spec`` then needs ``--force`` (docs/calibration.md).
WORSENING_FACTOR = 2.0


def worsening(rates: dict) -> dict | None:
    """How the proposal worsens the false-alarm rate, or None where it does not by more than :data:`WORSENING_FACTOR`."""
    held = "held_out_current" in rates
    current, proposed = (rates["held_out_current"], rates["held_out_proposed"]) if held else (rates["current"], rates["proposed"])
    before, after = current["red_episodes_per_hour"], proposed["red_episodes_per_hour"]
    if before is None or after is None or after <= WORSENING_FACTOR * before or after == 0:
        return None
    return {
        "drives": "held out" if held else "calibration",
        "current_per_hour": before,
        "proposed_per_hour": after,
        "current_episodes": current["red_episodes"],
        "proposed_episodes": proposed["red_episodes"],
        "factor": None if before == 0 else round(after / before, 3),
        "limit_factor": WORSENING_FACTOR,
    }


def worsening_text(worse: dict) -> str:
    """One sentence for the console and the report."""
    times = "" if worse["factor"] is None else f" ({worse['factor']:g} times as many)"
    return (
        f"the proposal raises the false alarms on the {worse['drives']} drives from {worse['current_episodes']} red episodes "
        f"({worse['current_per_hour']:g}/h) at the current limits to {worse['proposed_episodes']} ({worse['proposed_per_hour']:g}/h)"
        f"{times}: more than the {worse['limit_factor']:g}x rvmon accepts without --force"
    )


class _Fault(msgspec.Struct, frozen=True):
    kind: str
    source: str
    object: str | None
    start: Annotated[float, msgspec.Meta(ge=-1e10, le=1e10)]
    end: Annotated[float, msgspec.Meta(ge=-1e10, le=1e10)]
    magnitude: float | None = None


class FaultLabels(msgspec.Struct, frozen=True):
    """A labels file as ``rvmon inject`` writes it: the nominal drive, its faulty copy, every fault."""

    drive: str
    faulty: str
    faults: list[_Fault]
    seed: int | None = None


def read_labels(path: Path) -> FaultLabels:
    """A fault labels file, or a SpecError that says what is wrong with it (never a traceback)."""
    data, text = read_json(path, "fault labels file")
    try:
        return msgspec.convert(data, FaultLabels)
    except msgspec.ValidationError as error:
        raise SpecError(str(path), text, [Diagnostic(f"not fault labels as rvmon inject writes them: {error}", 0, 0)]) from None


def _beside(labels: Path, name: str) -> Path:
    """A drive a labels file names: as written (absolute, or from here), else relative to the labels file."""
    path = Path(name)
    return path if path.is_absolute() or path.exists() else labels.parent / path


def _limits_record(spec: ir.Spec, limits: np.ndarray) -> dict:
    from rvmon.monitor.plan import compile_plan

    out = {}
    for row, requirement in zip(limits, compile_plan(spec).requirements, strict=True):
        out[requirement.id] = {
            a: {"limit_m": None if not np.isfinite(v) else float(v), "spec_line": line}
            for a, v, line in zip(ATTRIBUTES, row.tolist(), requirement.rule.limit_lines, strict=True)
        }
    return out


def _varied(proposed: np.ndarray, k: int):
    """(scale, limits) with attribute k's limit at SCALES x the proposal and the others at the proposal (finite ones only)."""
    for scale in SCALES:
        limits = proposed.copy()
        limits[:, k] = proposed[:, k] * scale
        if np.all(np.isfinite(limits[:, k])):
            yield scale, limits


def _sensitivity(nominal: list[DriveData], proposed: np.ndarray, gate_limits: np.ndarray) -> dict:
    """Per attribute: red episodes per hour as its limit runs over SCALES x the proposal (the others at the proposal)."""
    out = {}
    for k, attribute in enumerate(ATTRIBUTES):
        rows = []
        for scale, limits in _varied(proposed, k):
            result = rates_module.rates(nominal, limits)
            beyond = bool(np.any(limits[:, k] > gate_limits[:, k] + 1e-12))
            rows.append({"scale": scale, "limit_m": round(float(limits[0, k]), 6), "beyond_gate": beyond} | result.to_dict())
        out[attribute] = rows
    return out


def _detection(
    spec: ir.Spec, label_files: list[Path], options: Options, proposed: np.ndarray, nominal, latency: float, binding: Path | None = None
) -> dict:
    """Per fault kind and magnitude: detected (red or black within ``latency`` of its start) among the faults whose
    object was inside the ROI, at the proposal and along each attribute's sensitivity scales (the ROC points)."""
    cases = []  # (kind, magnitude, faulty DriveData, start_ns, end_ns)
    outside = 0
    for path in label_files:
        labels = read_labels(path)
        drive, faulty_drive = _beside(path, labels.drive), _beside(path, labels.faulty)
        nominal_run, _ = _collect_once(spec, "nominal", drive, binding, options.gate, track_inside=True)
        faulty, _ = _collect_once(spec, "faulty", faulty_drive, binding, options.gate)
        t = np.asarray(nominal_run.t_ns)
        for fault in labels.faults:
            start, end = round(fault.start * 1e9), round(fault.start * 1e9 + latency * 1e9)
            window = np.flatnonzero((t >= start) & (t < round(fault.end * 1e9)))
            inside = any(
                (fault.source, fault.object) in nominal_run.inside[i] if fault.object else bool(nominal_run.inside[i]) for i in window
            )
            if not inside:
                outside += 1
                continue
            cases.append((fault.kind, fault.magnitude, faulty, start, end))

    def detected_at(limits) -> dict[tuple, list[bool]]:
        out: dict[tuple, list[bool]] = {}
        masks = {}
        for kind, magnitude, faulty, start, end in cases:
            if id(faulty) not in masks:
                masks[id(faulty)] = (rates_module.red_mask(faulty, limits), np.asarray(faulty.evaluable), np.asarray(faulty.t_ns))
            red, evaluable, t = masks[id(faulty)]
            hit = (t >= start) & (t <= end)
            out.setdefault((kind, magnitude), []).append(bool(np.any(red[hit] | ~evaluable[hit])))
        return out

    at_proposal = detected_at(proposed)
    record = {
        "latency_s": latency,
        "outside_roi": outside,
        "at_proposal": [
            {"kind": k, "magnitude": m, "faults": len(v), "detected": sum(v), "rate": round(sum(v) / len(v), 6)}
            for (k, m), v in sorted(at_proposal.items(), key=lambda item: (item[0][0], item[0][1] or 0))
        ],
        "roc": {},
    }
    for k, attribute in enumerate(ATTRIBUTES):
        points = []
        for scale, limits in _varied(proposed, k):
            found = detected_at(limits)
            false_alarms = rates_module.rates(nominal, limits).per_hour
            points.append(
                {"scale": scale, "limit_m": round(float(limits[0, k]), 6), "false_alarms_per_hour": false_alarms}
                | {
                    f"{kind}={m:g}" if m else kind: round(sum(v) / len(v), 6)
                    for (kind, m), v in sorted(found.items(), key=lambda i: (i[0][0], i[0][1] or 0))
                }
            )
        record["roc"][attribute] = points
    return record
