"""Evidence bundles: a directory an assessor can archive, and its reproduction check.

``write_bundle`` runs the monitor over the inputs once and writes

    evidence.json          tool and environment, hashes, options, per-requirement results, health
    verdicts.jsonl         every record, hash-chained (rvmon.evidence.chain)
    report.html            one self-contained page: timelines, pictures, traceability, hashes
    requirements.lobster   LOBSTER requirements trace (the spec's requirements, with status)
    trace.lobster          LOBSTER activity trace (each monitored run, linked to its requirements)
    safety-case.gsn.yaml   a GSN fragment (gsn2x YAML) whose solutions cite the files by hash
    spec/                  the spec (and binding, campaign) as read
    SHA256SUMS             every file above

Everything is deterministic: the same spec, inputs, options and tool give the
same bytes. ``verify_bundle`` uses that: it checks every hash, then rebuilds
the bundle from the recorded spec and inputs and compares file by file, byte
for byte, reporting the first difference.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import platform
import shutil
import stat
import sys
import tempfile
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import IO

import orjson

from rvmon import __version__, kernel
from rvmon.dsl import SpecError, ir, load_spec
from rvmon.evidence import statistics
from rvmon.evidence.campaign import CampaignResult, load_campaign, result_json, run_campaign
from rvmon.evidence.chain import ChainWriter, genesis, verify_chain
from rvmon.evidence.indicators import Indicators, hold_of
from rvmon.evidence.judge import judge, monitored_hours
from rvmon.evidence.run import InputRun, run_input
from rvmon.evidence.sampling import Sampler
from rvmon.io.atomic import process_alive
from rvmon.io.once import InputChanged, check_readable, seal_recording
from rvmon.io.ros import is_recording
from rvmon.io.ros.binding import default_binding_path

DEPENDENCIES = ("pydantic", "lark", "numpy", "shapely", "scipy", "orjson", "msgspec", "pyyaml", "matplotlib", "rosbags", "mcap")
FORMAT = "rvmon-evidence/1"
ARTEFACTS = ("verdicts.jsonl", "report.html", "requirements.lobster", "trace.lobster", "safety-case.gsn.yaml")


def environment() -> dict:
    versions = {}
    for name in DEPENDENCIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "tool": "rvmon",
        "version": __version__,
        "python": platform.python_version(),
        "implementation": sys.implementation.name,
        "kernels": kernel.implementation(),
        "platform": f"{platform.system()} {platform.machine()}",
        "dependencies": versions,
    }


def sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def sha256_input(path: Path) -> tuple[str, int]:
    """(SHA-256, size) of an input file or recording; a rosbag2 directory hashes its files' names and
    contents in order. Only regular files are hashed (InputChanged otherwise): a FIFO read here would
    be gone for the run."""
    seal = seal_recording(path)
    return seal.sha256, seal.size


def canonical_spec(spec: ir.Spec) -> str:
    """SHA-256 of the spec's meaning: the checked IR as sorted JSON without its path and line numbers,
    so that comments, layout and the file's location do not change it."""

    def strip(node):
        if isinstance(node, dict):
            return {k: strip(v) for k, v in sorted(node.items()) if k != "path" and k != "line" and not k.endswith("_line")}
        if isinstance(node, list | tuple):
            return [strip(v) for v in node]
        return node

    text = json.dumps(strip(ir.dump(spec)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class InputEvidence:
    label: str
    path: Path
    sha256: str
    size: int
    run: InputRun | None = None
    indicators: Indicators = field(default_factory=Indicators)
    sampler: Sampler | None = None


@dataclass
class BundleOptions:
    spec: Path
    inputs: list[tuple[str, Path]]  # (label, path)
    binding: Path | None = None
    campaign: Path | None = None
    calibration: Path | None = None  # the calibration (directory or calibration.json) the spec's limits came from
    # rvmon verify: the campaign as recorded ({"path": its recorded path, "spec_path": its spec's}), re-run from the
    # bundle's copy with the bundle's spec, binding and inputs, opening none of the files the campaign names
    recorded_campaign: dict | None = None


class _Recorder:
    """The observers of one input: the spooled log, the indicators and the sampler."""

    def __init__(self, spool: IO[bytes], index: int, evidence: InputEvidence):
        self.spool, self.index, self.evidence = spool, index, evidence

    def observers(self):
        write, prefix = self.spool.write, b"%d " % self.index

        def log(record, monitor) -> None:
            write(prefix + orjson.dumps(record.to_dict()) + b"\n")

        return [log, self.evidence.indicators, self.evidence.sampler]


def _chain_spool(spool: IO[bytes], out: IO[bytes], first_prev: str) -> ChainWriter:
    """The verdict log, chained once every input's digest (and so the genesis) is known."""
    spool.seek(0)
    chain = ChainWriter(out, first_prev)
    for line in spool:
        index, _, record = line.rstrip(b"\n").partition(b" ")
        chain.write_encoded(record, int(index))
    return chain


class BundleInputError(ValueError):
    """An input of a bundle that cannot be used; found before anything is written."""


def with_default_binding(options: BundleOptions) -> BundleOptions:
    """The options with the binding ``rvmon run`` would use for recordings (beside the spec)."""
    if options.binding is None and any(is_recording(path) for _, path in options.inputs):
        default = default_binding_path(options.spec)
        if default.is_file():
            return replace(options, binding=default)
    return options


def validate(options: BundleOptions) -> None:
    """Everything a bundle reads, checked before anything is written: the spec, the binding, and
    that every recording opens and binds (a located error, RecordingDamaged or BundleInputError). The ROS
    readers are imported only for recordings: JSON Lines evidence needs no ``ros`` extra."""
    spec = load_spec(options.spec)
    for _, path in options.inputs:
        if not path.exists():
            raise BundleInputError(f"cannot read the input {path}: no such file")
        if not is_recording(path):
            try:
                check_readable(path)
            except InputChanged as error:
                raise BundleInputError(str(error)) from None
    recordings = [path for _, path in options.inputs if is_recording(path)]
    if not recordings:
        return
    if options.binding is None:
        raise BundleInputError(
            f"recordings need a topic binding: none given with --binding, and {default_binding_path(options.spec)} does not exist"
        )
    from rvmon.io.ros.binding import load_binding
    from rvmon.io.ros.drive import open_drive

    binding = load_binding(options.binding)
    for path in recordings:
        open_drive(path, spec, binding)


def write_bundle_atomically(
    options: BundleOptions, out: Path, env: dict | None = None, progress=None
) -> tuple[dict, CampaignResult | None]:
    """:func:`write_bundle` into a new directory, all or nothing: the inputs are validated first, the
    bundle is written beside ``out`` and moved there when complete; a failure leaves nothing behind."""
    import shutil
    import tempfile

    options = with_default_binding(options)
    validate(options)
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_abandoned(out)
    partial = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-{os.getpid()}-", dir=out.parent))
    try:
        result = write_bundle(options, partial, env, progress)
        if out.exists():
            out.rmdir()  # empty: the caller refuses a non-empty one
        partial.rename(out)
    except OSError as error:  # a full disk: name the bundle (the file was a temporary one), say nothing is there
        shutil.rmtree(partial, ignore_errors=True)
        if error.errno is not None and (not error.filename or str(error.filename).startswith(str(partial))):
            error.filename = f"{out} (nothing was written)"
        raise
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return result


def _remove_abandoned(out: Path) -> None:
    """Partial bundles of ``out`` that a killed process (SIGKILL: nothing of it could clean up) left behind."""
    for partial in out.parent.glob(f".{glob.escape(out.name)}.partial-*-*"):
        pid = partial.name.removeprefix(f".{out.name}.partial-").split("-", 1)[0]
        if pid.isdigit() and not process_alive(int(pid)):
            shutil.rmtree(partial, ignore_errors=True)


def write_bundle(options: BundleOptions, out: Path, env: dict | None = None, progress=None) -> tuple[dict, CampaignResult | None]:
    """Run and write the bundle into ``out`` (created); returns the evidence.json content
    and, for a campaign, its result."""
    from rvmon.evidence.report import write_report
    from rvmon.evidence.traceability import gsn_fragment, lobster_activities, lobster_requirements, top_goal

    env = env or environment()
    out.mkdir(parents=True, exist_ok=True)
    options = with_default_binding(options)  # as rvmon run finds it
    spec = load_spec(options.spec)
    spec_raw = sha256_file(options.spec)
    spec_canonical = canonical_spec(spec)
    hold = hold_of(spec)
    inputs = [InputEvidence(label, path, "", 0, indicators=Indicators(hold), sampler=Sampler(label)) for label, path in options.inputs]
    campaign_result: CampaignResult | None = None
    with tempfile.TemporaryFile(dir=out) as spool:
        recorders = {e.label: _Recorder(spool, k, e) for k, e in enumerate(inputs)}
        if options.campaign is not None:
            campaign = _campaign_of(options, spec)
            campaign_result = run_campaign(campaign, lambda label, path: recorders[label].observers(), progress)
            for e in inputs:
                e.run = campaign_result.runs[e.label]
        else:
            for e in inputs:
                e.run = run_input(spec, e.path, recorders[e.label].observers(), options.binding, progress, keep_view=False)
        for e in inputs:
            assert e.run is not None
            e.sha256, e.size = e.run.digest.sha256, e.run.digest.size
            e.indicators.finish(e.run.end)
        first_prev = genesis(spec_canonical, [e.sha256 for e in inputs])
        with open(out / "verdicts.jsonl", "wb") as log:
            chain = _chain_spool(spool, log, first_prev)
    copies = _copy_sources(options, out)
    evidence = _evidence_json(env, options, spec, spec_raw, spec_canonical, inputs, chain, first_prev, campaign_result, copies, out)
    if options.calibration is not None:
        from rvmon.evidence.calibration_link import include

        evidence["calibration"] = include(options.calibration, spec, options.spec.read_text(encoding="utf-8"), out)
    evidence["safety_case"] = top_goal(spec, evidence)
    write_report(out / "report.html", evidence, spec, inputs, campaign_result)
    (out / "requirements.lobster").write_text(_dump(lobster_requirements(spec, evidence)), encoding="utf-8")
    (out / "trace.lobster").write_text(_dump(lobster_activities(spec, evidence)), encoding="utf-8")
    artefacts = {name: sha256_file(out / name) for name in ("verdicts.jsonl", "report.html", "requirements.lobster", "trace.lobster")}
    (out / "safety-case.gsn.yaml").write_text(gsn_fragment(spec, evidence, artefacts), encoding="utf-8")
    artefacts["safety-case.gsn.yaml"] = sha256_file(out / "safety-case.gsn.yaml")
    evidence["artefacts"] = artefacts
    (out / "evidence.json").write_text(_dump(evidence), encoding="utf-8")
    _write_sums(out)
    return evidence, campaign_result


def _campaign_of(options: BundleOptions, spec: ir.Spec):
    """The campaign to run: as its file says, or (verify) as the bundle recorded it."""
    if options.recorded_campaign is None:
        return load_campaign(options.campaign)
    import msgspec

    from rvmon.evidence.campaign import Recorded, parse_campaign

    record = options.recorded_campaign
    as_read = msgspec.structs.replace(spec, path=record["spec_path"])
    text = Path(options.campaign).read_text(encoding="utf-8")
    return parse_campaign(text, Path(record["path"]), Recorded(as_read, dict(options.inputs), options.binding))


def _dump(data) -> str:
    return json.dumps(data, indent=2, ensure_ascii=False) + "\n"


def _copy_sources(options: BundleOptions, out: Path) -> dict[str, str]:
    """The spec (and binding, campaign and the spec the campaign names) as read, under spec/."""
    target = out / "spec"
    target.mkdir(exist_ok=True)
    copies = {"spec": f"spec/{options.spec.name}"}
    shutil.copyfile(options.spec, out / copies["spec"])
    for key, path in (("binding", options.binding), ("campaign", options.campaign)):
        if path is not None:
            copies[key] = f"spec/{path.name}"
            shutil.copyfile(path, out / copies[key])
    return copies


def _rates(episodes: int, hours: float, km: float) -> dict:
    """Episodes per hour and per km, each with its exact 95 % Poisson interval; ``low_exposure`` where the
    drives are shorter than :data:`~rvmon.evidence.statistics.MIN_HOURS` (the rate is then no estimate of a fleet's)."""
    per_hour, per_km = statistics.rate(episodes, hours), statistics.rate(episodes, km)
    return {
        "violations_per_hour": per_hour["rate"],
        "violations_per_km": per_km["rate"],
        "per_hour_interval": per_hour["interval"],
        "per_km_interval": per_km["interval"],
        "confidence": statistics.CONFIDENCE,
        "low_exposure": hours < statistics.MIN_HOURS,
    }


def _evidence_json(env, options, spec, spec_raw, spec_canonical, inputs, chain, first_prev, campaign_result, copies, out) -> dict:
    hours = sum(((e.run.end or 0) - (e.run.start or 0)) for e in inputs) / 3600
    km = sum(e.run.metres for e in inputs) / 1000
    requirement_ids = [r.id for r in spec.requirements] + [t.id for t in spec.temporal]
    requirements = {}
    for rid in requirement_ids:
        counts, seconds, episodes, black, late = {}, {}, [], 0, 0
        for e in inputs:
            stats = e.indicators.requirements.get(rid)
            if stats is None:
                continue
            black, late = black + stats.black_episodes, late + stats.late_black
            for k, v in stats.counts.items():
                counts[k] = counts.get(k, 0) + v
            for k, v in stats.seconds.items():
                seconds[k] = seconds.get(k, 0.0) + v
            if stats.unmonitored > 0:  # time no verdict covered: said, never given to a verdict
                seconds["unmonitored"] = seconds.get("unmonitored", 0.0) + stats.unmonitored
            episodes += [episode.to_dict(e.label) for episode in stats.episodes]
        total = sum(seconds.values())
        requirements[rid] = {
            "kind": "consistency" if any(r.id == rid for r in spec.requirements) else "temporal",
            "evaluations": sum(counts.values()),
            "counts": dict(sorted(counts.items())),
            "time_fractions": {k: round(v / total, 6) for k, v in sorted(seconds.items())} if total > 0 else {},
            "episodes": len(episodes),
            "episode_seconds": round(sum(ep["duration"] for ep in episodes), 6),
            "violation_episodes": episodes,
            "black_episodes": black,
            "late_no_data": late,
            "rates": _rates(len(episodes), hours, km),
        }
    health = {
        "lines_rejected": sum(e.indicators.rejected for e in inputs),
        "rejection_reasons": _merge([e.indicators.rejections for e in inputs]),
        "reorder_rejections": sum(e.indicators.reorder_rejections for e in inputs),
        "stale_inputs": _merge([e.indicators.stale for e in inputs]),
        "missing_inputs": _merge([e.indicators.missing for e in inputs]),
        "unread_messages": sum(e.run.unread for e in inputs),
    }
    evidence = {
        "format": FORMAT,
        "environment": env,
        "spec": {
            "name": spec.name,
            "version": spec.version,
            "file": copies["spec"],
            "sha256": spec_raw,
            "canonical_sha256": spec_canonical,
        },
        "sources": {k: {"file": v, "sha256": sha256_file(out / v)} for k, v in copies.items()},
        "inputs": [
            {
                "label": e.label,
                "path": str(e.path),
                "sha256": e.sha256,
                "size": e.size,
                "summary": e.run.summary.to_dict(),
                "start": e.run.start,
                "end": e.run.end,
                "hours": round(((e.run.end or 0) - (e.run.start or 0)) / 3600, 9),
                "km": round(e.run.metres / 1000, 9),
            }
            for e in inputs
        ],
        "options": {
            "binding": copies.get("binding"),
            "campaign": copies.get("campaign"),
            "campaign_path": _campaign_path(options),
            "inputs": [{"label": label, "path": str(path)} for label, path in options.inputs],
        },
        "operation": {
            "hours": round(hours, 9),
            "km": round(km, 9),
            "monitored_hours": round(monitored_hours(spec, [e.indicators for e in inputs]), 9),
        },
        "requirements": requirements,
        "modes": [dict(change, input=e.label) for e in inputs for change in e.indicators.mode_changes],
        "health": health,
        "verdict_log": {"file": "verdicts.jsonl", "records": chain.count, "genesis": first_prev, "head": chain.head},
    }
    if campaign_result is not None:
        evidence["campaign"] = result_json(campaign_result)
    if spec.acceptance:
        evidence["acceptance"] = judge(spec, [(e.label, e.run, e.indicators) for e in inputs])
    return evidence


def _campaign_path(options: BundleOptions) -> str | None:
    if options.recorded_campaign is not None:
        return options.recorded_campaign["path"]
    return str(options.campaign) if options.campaign is not None else None


def _merge(counters) -> dict:
    total: dict = {}
    for counter in counters:
        for k, v in counter.items():
            total[k] = total.get(k, 0) + v
    return dict(sorted(total.items()))


def _write_sums(out: Path) -> None:
    files = sorted(p for p in out.rglob("*") if p.is_file() and p.name != "SHA256SUMS")
    lines = [f"{sha256_file(p)}  {p.relative_to(out).as_posix()}\n" for p in files]
    (out / "SHA256SUMS").write_text("".join(lines), encoding="utf-8")


# verification ---------------------------------------------------------------------------------


@dataclass
class Verification:
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    incomplete: list[str] = field(default_factory=list)  # reproduced, but the evidence it holds is not whole

    @property
    def ok(self) -> bool:
        return not self.problems


def _first_difference(expected: Path, actual: Path) -> str:
    a, b = expected.read_bytes().splitlines(), actual.read_bytes().splitlines()
    for number, (x, y) in enumerate(zip(a, b, strict=False), start=1):
        if x != y:
            column = next((k for k, (p, q) in enumerate(zip(x, y, strict=False)) if p != q), min(len(x), len(y)))
            window = slice(max(0, column - 30), column + 50)
            return f"line {number}, byte {column + 1}: recorded {x[window]!r}, re-run gives {y[window]!r}"
    return f"the recorded file has {len(a)} lines, the re-run {len(b)}"


#: evidence.json is read whole; no bundle rvmon writes comes near this (a verify must not be made to exhaust memory).
MAX_EVIDENCE_BYTES = 256 * 1024 * 1024


def verify_bundle(directory: Path, progress=None) -> Verification:
    """Check the bundle's structure (plain names inside it, no links, only the files the format lists),
    then every hash and the verdict chain, then re-run and compare every file byte for byte.
    Nothing outside the bundle is opened but the recorded inputs, and those only to be hashed and,
    if they match, re-run; no file's content is echoed into a message."""
    result = Verification()
    evidence = _read_evidence(directory, result)
    if evidence is None:
        return result
    try:
        if not _check_structure(directory, evidence, result):
            return result
        return _verify(directory, evidence, result, progress)
    except (KeyError, TypeError, AttributeError, ValueError) as error:  # an edited record: never verified, never a traceback
        problem = f"a field is missing or mistyped: {type(error).__name__}"
        result.problems.append(f"evidence.json: not an evidence record rvmon writes ({problem})")
        return result


def _read_evidence(directory: Path, result: Verification) -> dict | None:
    path = directory / "evidence.json"
    if directory.is_symlink() or path.is_symlink() or not path.is_file():
        result.problems.append("evidence.json: not a regular file inside the bundle")
        return None
    if path.stat().st_size > MAX_EVIDENCE_BYTES:
        result.problems.append(f"evidence.json: larger than {MAX_EVIDENCE_BYTES} bytes; not an evidence record rvmon writes")
        return None
    try:
        evidence = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # not UTF-8, not JSON
        result.problems.append("evidence.json: cannot be read (not UTF-8 JSON)")
        return None
    except RecursionError:
        result.problems.append("evidence.json: cannot be read (nested too deeply: not an evidence record rvmon writes)")
        return None
    if not isinstance(evidence, dict):
        result.problems.append("evidence.json: not an evidence record rvmon writes (not a JSON object)")
        return None
    if evidence.get("format") != FORMAT:
        result.problems.append(f"evidence.json: not an evidence record rvmon writes (its format is not {FORMAT})")
        return None
    return evidence


def plain_name(name: object) -> bool:
    """A relative path of plain components (no ``..``, ``.``, empty part, absolute path, backslash or NUL)."""
    if not isinstance(name, str) or not name or "\\" in name or "\0" in name or name.startswith("/"):
        return False
    return all(part not in ("", ".", "..") for part in name.split("/"))


def _named_files(evidence: dict) -> dict[str, str]:
    """Every file name evidence.json gives, with where it gives it."""
    names = {"evidence.json": "the record itself", "SHA256SUMS": "the format"}
    for name in evidence.get("artefacts", {}):
        names[name] = "artefacts"
    for key, entry in evidence.get("sources", {}).items():
        names[entry["file"]] = f"sources.{key}"
    options = evidence.get("options", {})
    for key in ("binding", "campaign"):
        if options.get(key) is not None:
            names[options[key]] = f"options.{key}"
    if "calibration" in evidence:
        for key in ("file", "report"):
            if evidence["calibration"].get(key) is not None:
                names[evidence["calibration"][key]] = f"calibration.{key}"
    return names


def _check_structure(directory: Path, evidence: dict, result: Verification) -> bool:
    """Every name a plain relative path to a regular file inside the bundle, no links, only listed files."""
    named = _named_files(evidence)
    for name, where in named.items():
        if not plain_name(name):
            result.problems.append(f"evidence.json: {where} names {name!r}, not a plain relative path inside the bundle")
    for key, entry in evidence.get("sources", {}).items():
        if not entry["file"].startswith("spec/"):
            result.problems.append(f"evidence.json: sources.{key} is not under spec/")
    if evidence.get("options", {}).get("binding") not in (None, evidence.get("sources", {}).get("binding", {}).get("file")):
        result.problems.append("evidence.json: options.binding is not the binding listed in sources")
    present = regular_files(directory, result)
    for name in sorted(present - set(named)):
        result.problems.append(f"{name}: not a file an evidence bundle holds (added?)")
    return not result.problems


def regular_files(directory: Path, result: Verification) -> set[str]:
    """The regular files under ``directory`` (relative names); a symbolic or hard link or a special file anywhere
    is a problem (it could be, or become, a file outside)."""
    names = set()
    for root, dirs, files in os.walk(directory, followlinks=False):
        for entry in [*dirs, *files]:
            path = Path(root) / entry
            name = path.relative_to(directory).as_posix()
            mode = path.lstat().st_mode
            if stat.S_ISLNK(mode):
                result.problems.append(f"{name}: a symbolic link; only regular files are verified")
            elif stat.S_ISREG(mode) and path.lstat().st_nlink > 1:  # a hard link may be a file outside the bundle
                result.problems.append(f"{name}: a file with other names (hard links); only files of their own are verified")
            elif stat.S_ISREG(mode):
                names.add(name)
            elif not stat.S_ISDIR(mode):
                result.problems.append(f"{name}: not a regular file; only regular files are verified")
    return names


def _verify(directory: Path, evidence: dict, result: Verification, progress) -> Verification:
    _check_sums(directory, result)
    for name, digest in evidence.get("artefacts", {}).items():
        path = directory / name
        if not path.is_file():
            result.problems.append(f"{name}: missing")
        elif sha256_file(path) != digest:
            result.problems.append(f"{name}: its SHA-256 differs from the one in evidence.json")
    for key, entry in evidence.get("sources", {}).items():
        path = directory / entry["file"]
        if not path.is_file() or sha256_file(path) != entry["sha256"]:
            result.problems.append(f"{entry['file']}: the {key} differs from the one the evidence was made with")
    if "calibration" in evidence:
        from rvmon.evidence.calibration_link import verify as verify_calibration

        verify_calibration(directory, evidence["calibration"], result.problems)
    log = evidence.get("verdict_log", {})
    if not (directory / "verdicts.jsonl").is_file():
        result.problems.append("verdicts.jsonl: missing")
        return result
    chain = verify_chain(directory / "verdicts.jsonl", log.get("genesis", ""))
    if not chain.ok:
        result.problems.append(f"verdicts.jsonl: the hash chain breaks at {chain.problem}")
    elif chain.head != log.get("head") or chain.records != log.get("records"):
        result.problems.append(
            "verdicts.jsonl: the chain is intact but ends elsewhere than evidence.json says (records removed at the end?)"
        )
    inputs = []
    for entry in evidence.get("inputs", []):
        path = Path(entry["path"])
        if not path.exists():
            result.problems.append(f"input {entry['label']}: {path} is not there to re-run")
            continue
        if path.is_dir() and not is_recording(path):
            result.problems.append(f"input {entry['label']}: {path} is a directory but not a recording; not read")
            continue
        try:
            digest, size = sha256_input(path)
        except OSError as error:
            result.problems.append(f"input {entry['label']}: cannot be read again to re-run ({error.strerror or error})")
            continue
        if digest != entry["sha256"] or size != entry["size"]:
            result.problems.append(f"input {entry['label']}: {path} differs from the recorded input (SHA-256 or size)")
        inputs.append((entry["label"], path))
    if result.problems:
        return result
    current = environment()
    if current != evidence["environment"]:
        result.notes.append("this environment differs from the recorded one; the re-run uses the recorded environment's description")
    options = evidence["options"]
    spec_copy = directory / evidence["sources"]["spec"]["file"]
    with tempfile.TemporaryDirectory() as tmp:
        rerun = Path(tmp) / "bundle"
        spec_dir = Path(tmp) / "spec"
        spec_dir.mkdir()
        # re-run from copies with the original names, so that the rebuilt copies match
        spec_path = spec_dir / spec_copy.name
        shutil.copyfile(spec_copy, spec_path)
        binding = campaign = None
        if options.get("binding"):  # checked above: the binding listed in sources, inside the bundle
            binding = spec_dir / Path(options["binding"]).name
            shutil.copyfile(directory / options["binding"], binding)
        recorded = None
        if options.get("campaign"):  # re-run from the bundle's copy: none of the files the campaign names is opened
            campaign = spec_dir / Path(options["campaign"]).name
            shutil.copyfile(directory / options["campaign"], campaign)
            recorded = {"path": str(options["campaign_path"]), "spec_path": str(evidence["campaign"]["spec"])}
        calibration = directory / evidence["calibration"]["file"] if "calibration" in evidence else None
        try:
            write_bundle(
                BundleOptions(spec_path, inputs, binding, campaign, calibration, recorded),
                rerun,
                env=evidence["environment"],
                progress=progress,
            )
        except SpecError:  # a campaign copy that is not one rvmon reads: said, its text never echoed
            result.problems.append("campaign: the recorded campaign cannot be re-run (not a campaign rvmon reads as recorded)")
            return result
        for path in sorted(p for p in directory.rglob("*") if p.is_file()):
            name = path.relative_to(directory).as_posix()
            twin = rerun / name
            if not twin.is_file():
                result.problems.append(f"{name}: not produced by the re-run")
            elif twin.read_bytes() != path.read_bytes():
                result.problems.append(f"{name}: differs from the re-run at {_first_difference(path, twin)}")
        for path in sorted(p for p in rerun.rglob("*") if p.is_file()):
            if not (directory / path.relative_to(rerun)).is_file():
                result.problems.append(f"{path.relative_to(rerun).as_posix()}: produced by the re-run but missing from the bundle")
    result.incomplete = incompleteness(evidence)
    return result


def incompleteness(evidence: dict) -> list[str]:
    """What the evidence records as input it did not evaluate: rejected lines and out-of-order messages."""
    health = evidence.get("health", {})
    found = []
    if health.get("lines_rejected"):
        reasons = ", ".join(f"{count} {reason}" for reason, count in health.get("rejection_reasons", {}).items())
        found.append(f"{health['lines_rejected']} input lines were rejected ({reasons})")
    if health.get("reorder_rejections"):
        found.append(f"{health['reorder_rejections']} messages arrived too late to be evaluated")
    return found


def _check_sums(directory: Path, result: Verification) -> None:
    """SHA256SUMS names each file of the bundle once, by a plain name, with its hash."""
    sums = directory / "SHA256SUMS"
    if not sums.is_file():
        result.problems.append("SHA256SUMS: missing")
        return
    present = regular_files(directory, Verification())
    listed = set()
    for number, line in enumerate(sums.read_text(encoding="utf-8", errors="replace").splitlines(), start=1):
        digest, _, name = line.partition("  ")
        if not plain_name(name) or name not in present:
            result.problems.append(f"SHA256SUMS line {number}: does not name a file of the bundle")
        elif name in listed:
            result.problems.append(f"SHA256SUMS line {number}: {name} listed twice")
        elif sha256_file(directory / name) != digest:
            result.problems.append(f"{name}: its SHA-256 differs from SHA256SUMS")
        listed.add(name)
    for name in sorted(present - listed - {"SHA256SUMS"}):
        result.problems.append(f"{name}: not listed in SHA256SUMS (added?)")
