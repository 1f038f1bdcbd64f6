"""``rvmon calibrate`` and ``rvmon inject``: the command-line edge of rvmon.calibration."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rvmon.io.atomic import write_text_atomically

EXIT_OK, EXIT_FAILED, EXIT_SPEC = 0, 1, 2


def _fraction(text: str) -> float:
    value = float(text[:-1]) / 100 if text.endswith("%") else float(text)
    if not 0 <= value < 1:
        raise ValueError(f"{text}: a fraction in [0, 1) or a percentage below 100 %")
    return value


def add_commands(command, spec_argument) -> None:
    calibrate = command("calibrate", "propose thresholds from nominal drives: statistics, limits, false-alarm and detection rates")
    spec_argument(calibrate)
    calibrate.add_argument(
        "drives",
        nargs="+",
        type=Path,
        help="nominal drives: JSON Lines, recordings (with the spec's binding), or a fleet.yaml manifest (gives km)",
    )
    calibrate.add_argument("-b", "--binding", type=Path, help="topic binding for recordings (default: <spec>.binding.yaml)")
    calibrate.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="writes calibration.json and report.html here")
    calibrate.add_argument("--quantile", type=float, default=0.999, help="the quantile a limit covers (default 0.999)")
    calibrate.add_argument("--margin", default="10%", help="added to the quantile (default 10%%)")
    calibrate.add_argument("--resolution", type=float, default=0.01, metavar="M", help="limits are rounded up to this (m, default 0.01)")
    calibrate.add_argument("--gate", type=float, default=3.0, help="association gate: this many times the spec's limits (default 3)")
    calibrate.add_argument("--validate", default="0%", help="hold out this share of the drives (by drive, seeded), e.g. 30%%")
    calibrate.add_argument("--seed", type=int, default=0, help="the seed of the held-out split")
    calibrate.add_argument("--faults", nargs="+", type=Path, default=[], metavar="LABELS", help="fault labels written by rvmon inject")
    calibrate.add_argument("--latency", type=float, default=0.2, metavar="S", help="a fault counts as detected within this (default 0.2 s)")
    calibrate.add_argument("--write-spec", type=Path, metavar="NEW.rv", help="write the spec with the proposed limits")
    calibrate.add_argument(
        "--force", action="store_true", help="with --write-spec: write it even where the proposal worsens the false alarms (more than 2x)"
    )

    inject = command("inject", "write a copy of a drive with labelled perception faults")
    inject.add_argument("drive", type=Path, help="a JSON Lines drive, or a recording (.mcap, .db3, rosbag2 directory) with --spec")
    inject.add_argument("--spec", type=Path, help="for a recording: the spec whose binding says which topics are object lists")
    inject.add_argument("-b", "--binding", type=Path, help="for a recording: the topic binding (default: <spec>.binding.yaml)")
    inject.add_argument(
        "--fault",
        action="append",
        required=True,
        metavar="KIND[=MAGNITUDE]",
        help="dropped, shift, size, misclassified, ghost, delayed, frozen",
    )
    inject.add_argument("-o", "--output", type=Path, required=True, metavar="FAULTY", help="the faulty drive, in the input's format")
    inject.add_argument("--labels", type=Path, help="where the labels go (default: FAULTY with .faults.json)")
    inject.add_argument("--count", type=int, default=5, help="windows per fault kind (default 5)")
    inject.add_argument("--duration", type=float, default=0.5, metavar="S", help="each window's length (default 0.5 s)")
    inject.add_argument("--seed", type=int, default=0, help="the seed of the fault times, sources and objects (default 0)")


def run_inject(args) -> int:
    from rvmon.calibration.inject import inject_file, parse_fault, write_labels
    from rvmon.cli.outputs import overwritten_input, refusal
    from rvmon.io.ros import is_recording

    stem = args.output.name.removesuffix(".jsonl").removesuffix(".mcap")
    labels_path = args.labels or args.output.with_name(stem + ".faults.json")
    for output in (args.output, labels_path):
        if (clash := overwritten_input(output, args.drive)) is not None:
            print(refusal(output, clash), file=sys.stderr)
            return EXIT_FAILED
    try:
        faults = [parse_fault(text) for text in args.fault]
        if args.count < 1 or not args.duration > 0:
            raise ValueError("--count must be at least 1 and --duration positive")
        if is_recording(args.drive):
            labels = _inject_recording(args, faults)
        else:
            labels = inject_file(args.drive, args.output, faults, args.count, args.duration, args.seed)
    except ValueError as error:
        print(f"rvmon: {error}", file=sys.stderr)
        return EXIT_SPEC
    write_labels(labels_path, args.drive, args.output, labels, args.seed)
    print(f"{len(labels)} faults injected; written: {args.output}, {labels_path}", file=sys.stderr)
    return EXIT_OK


def _drives(inputs: list[Path]) -> tuple[list[Path], dict[str, float]]:
    """Drive paths, and the km of those a manifest gives (by drive stem, as calibration names drives)."""
    from rvmon.fleet.manifest import MANIFEST_SUFFIXES, load_manifest

    drives, km = [], {}
    for item in inputs:
        if item.suffix in MANIFEST_SUFFIXES and item.is_file():
            for drive in load_manifest(item):
                drives.append(drive.path)
                if drive.km is not None:
                    km[drive.path.stem] = drive.km
        else:
            drives.append(item)
    return drives, km


def _inject_recording(args, faults):
    from rvmon.calibration.inject_recording import inject_recording
    from rvmon.dsl import load_spec
    from rvmon.io.ros.binding import default_binding_path

    if args.spec is None:
        raise ValueError("a recording needs --spec (its binding says which topics are object lists)")
    if args.output.suffix != ".mcap":
        raise ValueError("the faulty recording is written as a bare .mcap file: -o FAULTY.mcap")
    binding = args.binding or default_binding_path(args.spec)
    return inject_recording(args.drive, args.output, load_spec(args.spec), binding, faults, args.count, args.duration, args.seed)


def run_calibrate(args) -> int:
    from rvmon.calibration.propose import Options
    from rvmon.calibration.report import write_report
    from rvmon.calibration.run import calibrate, split, worsening_text
    from rvmon.calibration.spec_edit import write_spec
    from rvmon.dsl import load_spec

    try:
        margin, validate = _fraction(args.margin), _fraction(args.validate)
        if not 0.5 <= args.quantile < 1 or not args.gate >= 1 or not args.resolution > 0:
            raise ValueError("--quantile must lie in [0.5, 1), --gate be at least 1 and --resolution positive")
    except ValueError as error:
        print(f"rvmon: {error}", file=sys.stderr)
        return EXIT_SPEC
    spec = load_spec(args.spec)
    drives, km = _drives(args.drives)
    missing = [str(p) for p in [*drives, *args.faults] if not p.exists()]
    if missing:
        print(f"rvmon: cannot read: {', '.join(missing)}", file=sys.stderr)
        return EXIT_FAILED
    try:
        split(drives, validate, args.seed)
    except ValueError as error:
        print(f"rvmon: {error}", file=sys.stderr)
        return EXIT_SPEC
    spec_text = args.spec.read_text(encoding="utf-8")
    options = Options(args.quantile, margin, args.resolution, args.gate)
    result = calibrate(spec, spec_text, drives, options, validate, args.seed, args.faults, args.latency, km, args.binding)
    out = args.output
    out.mkdir(parents=True, exist_ok=True)
    write_report(out / "report.html", result)  # the record last: a calibration.json is there only with its report
    write_text_atomically(out / "calibration.json", json.dumps(result.record, indent=1, sort_keys=True) + "\n")
    record = result.record
    for attribute, proposal in record["proposals"].items():
        stats = record["statistics"][attribute]
        text = f"{proposal:g} m" if proposal is not None else stats.get("reason", "no proposal")
        print(f"  {attribute}: {text} ({stats['overall'].get('n', 0)} pairs)", file=sys.stderr)
    proposed = record["rates"]["proposed"]
    episodes = f"{proposed['red_episodes']} red episodes in {proposed['hours']:.3f} h"
    print(f"{record['id']}: at the proposal {episodes}; written: {out}/calibration.json, report.html", file=sys.stderr)
    worse = record.get("worsens_false_alarms")
    if worse is not None:
        print(f"rvmon: warning: {worsening_text(worse)}", file=sys.stderr)
    if args.write_spec is not None and worse is not None and not args.force:
        said = f"rvmon: {args.write_spec} not written: the proposal worsens the false alarms (see above); --force writes it"
        print(said, file=sys.stderr)
        return EXIT_FAILED
    if args.write_spec is not None:
        text = write_spec(spec_text, spec, record["proposals"], record["id"], options.quantile, options.margin)
        write_text_atomically(args.write_spec, text)
        load_spec(args.write_spec)  # the written spec checks
        print(f"written: {args.write_spec}", file=sys.stderr)
    return EXIT_OK
