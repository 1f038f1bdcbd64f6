"""``rvmon fleet`` and ``rvmon verify`` of a fleet directory: the command-line edge of rvmon.fleet."""

from __future__ import annotations

import random
import sys
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_SPEC, EXIT_REJECTED, EXIT_NOT_ACCEPTED = 0, 1, 2, 3, 4


def add_fleet_command(command, spec_argument, binding_argument) -> None:
    fleet = command("fleet", "evaluate a spec over many recorded drives on Dask: per-drive verdicts, Parquet tables, evidence")
    spec_argument(fleet)
    fleet.add_argument(
        "inputs", nargs="+", type=Path, help="drive files (.jsonl, .mcap, .db3), directories of them, or a fleet.yaml manifest"
    )
    fleet.add_argument(
        "-o", "--output", type=Path, required=True, metavar="DIR", help="the results directory (re-used: only what is missing is computed)"
    )
    binding_argument(fleet)
    fleet.add_argument(
        "--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a local cluster)"
    )
    fleet.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster (default: one per core)")
    fleet.add_argument(
        "--chunk", type=float, default=600.0, metavar="SECONDS", help="split JSON Lines drives longer than this into chunks (0: never)"
    )
    fleet.add_argument("--trace", choices=("lean", "full"), default="lean", help="as for rvmon run")
    fleet.add_argument("-q", "--quiet", action="store_true", help="no progress display")


def run_fleet_command(args) -> int:
    import rvmon
    from rvmon.dsl import load_spec
    from rvmon.fleet.report import write_report
    from rvmon.fleet.runner import FleetBusy, FleetOptions, run_fleet

    if args.workers is not None and args.workers < 1:
        print("rvmon: --workers must be at least 1", file=sys.stderr)
        return EXIT_SPEC
    if not 0 <= args.chunk < float("inf"):
        print("rvmon: --chunk must be a number of seconds, 0 or more", file=sys.stderr)
        return EXIT_SPEC
    load_spec(args.spec)  # a located error before any cluster starts
    spec_text = args.spec.read_text(encoding="utf-8")
    binding = _binding(args)
    drives = _drives(args.inputs, args.output)
    if not drives:
        print("rvmon: no drives found in the inputs", file=sys.stderr)
        return EXIT_FAILED
    options = FleetOptions(args.output, args.chunk or None, args.trace, args.scheduler, args.workers)
    try:
        with _Progress(not args.quiet and sys.stderr.isatty(), announce=not args.quiet) as progress:
            # absolute, as the drives' paths are: rvmon verify --rerun finds them from any directory
            result = run_fleet(args.spec.resolve(), spec_text, binding, drives, options, progress.update, rvmon.__version__)
    except FleetBusy as busy:
        print(f"rvmon: {busy}", file=sys.stderr)
        return EXIT_FAILED
    write_report(args.output, result)
    return _summary(args.output, result)


def _binding(args) -> tuple[str, str] | None:
    """(text, path) of the topic binding: --binding, or the one beside the spec when it is there."""
    from rvmon.io.ros.binding import default_binding_path, load_binding

    binding_path = args.binding or default_binding_path(args.spec)
    if args.binding is None and not binding_path.is_file():
        return None
    load_binding(binding_path)  # a --binding that cannot be read is a located error
    return binding_path.read_text(encoding="utf-8"), str(binding_path.resolve())


def _drives(inputs: list[Path], output: Path) -> list:
    """The drives of the inputs; what lies inside the results directory is passed over, and said."""
    from rvmon.fleet.manifest import discover

    skipped: list[Path] = []
    drives = discover(inputs, output, skipped)
    for path in skipped:
        print(f"note: {path} is inside the results directory {output}: not read as drives", file=sys.stderr)
    return drives


def _summary(output: Path, result) -> int:
    """The console summary: processing and outcome apart, the drives with rejections or failures and why;
    the exit status (3 when a drive was not complete)."""
    from rvmon.fleet.report import tally

    hours = sum(r["hours"] for r in result.rows)
    print(
        f"{len(result.rows)} drives ({hours:.2f} h), {result.units} units ({result.cached} from the cache), {result.seconds:.1f} s; "
        f"processing: {tally(result.rows, 'processing')}; outcome: {tally(result.rows, 'outcome')}; "
        f"written: {output}/drives/, fleet.parquet/, evidence.json, report.html",
        file=sys.stderr,
    )
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    if result.reruns:
        print(f"note: {result.reruns} chunks were re-run (their warm-up did not rebuild the state; see docs/fleet.md)", file=sys.stderr)
    incomplete = [r for r in result.rows if r["processing"] != "complete"]
    for row in incomplete:
        print(f"rvmon: drive {row['drive']}: {_why(row)}", file=sys.stderr)
    from rvmon.evidence.judge import describe

    criteria = result.evidence.get("acceptance", [])
    for line in describe(criteria):
        print(line, file=sys.stderr)
    if any(c["status"] != "met" for c in criteria):
        print("exit status 4: an acceptance criterion of the spec is not met (the lines above)", file=sys.stderr)
        return EXIT_NOT_ACCEPTED
    if not incomplete:
        return EXIT_OK
    failed = sum(1 for r in incomplete if r["status"] == "failed")
    why = [
        f"{len(incomplete) - failed} drives with rejected input" * (len(incomplete) > failed),
        f"{failed} drives not evaluated" * bool(failed),
    ]
    print(f"exit status 3: {', '.join(w for w in why if w)} (the lines above; report.html)", file=sys.stderr)
    return EXIT_REJECTED


def _why(row: dict) -> str:
    from rvmon.fleet.report import rejection_reasons

    if row["status"] == "failed":
        return f"{row['processing']}: {row['reason']}"
    return f"{row['rejected']} of {row['lines']} lines rejected: {rejection_reasons(row)}"


class _Progress:
    """Drives and units done, lists per second, time left (rich), and the Dask dashboard; quiet when not a terminal."""

    def __init__(self, enabled: bool, announce: bool = False):
        self.enabled = enabled
        self.announce = announce  # say where the dashboard is even without a progress display
        self._progress = None
        self._tasks: dict[str, int] = {}
        self._lists = 0

    def __enter__(self):
        if self.enabled:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self._progress = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[rate]}"),
                TimeRemainingColumn(),
            )
            self._progress.__enter__()
        return self

    def __exit__(self, *exc):
        if self._progress is not None:
            self._progress.__exit__(*exc)

    def update(self, stage: str, done: int, total: int, extra: dict) -> None:
        if stage == "dashboard":
            if self.enabled or self.announce:
                print(f"Dask dashboard: {extra['link']}", file=sys.stderr, flush=True)
            return
        if self._progress is None:
            return
        if stage not in self._tasks:
            self._tasks[stage] = self._progress.add_task(stage, total=total, rate="")
        rate = ""
        if stage == "units":
            task = self._progress.tasks[self._tasks[stage]]
            elapsed = task.elapsed or 0.0
            rate = f"{extra.get('lists', 0) / elapsed:,.0f} lists/s" if elapsed > 0 else ""
        self._progress.update(self._tasks[stage], completed=done, total=total, rate=rate)


def verify_fleet(directory: Path, rerun: int, seed: int) -> int:
    """Hashes, cache entries and the Merkle root; with ``rerun``, that many drives (a seeded sample) re-run
    byte for byte. A fleet that records a drive it did not evaluate is never verified."""
    from rvmon.fleet.evidence import check

    try:
        evidence, result = check(directory)
        if rerun and not result.problems:
            _rerun_sample(directory, evidence, rerun, seed, result)
    except (ValueError, RecursionError, KeyError, TypeError, AttributeError) as error:  # an edited record: never a traceback
        print(f"{directory}: NOT verified", file=sys.stderr)
        print(f"  evidence.json: not a fleet evidence record rvmon writes ({type(error).__name__}: {error})", file=sys.stderr)
        return EXIT_FAILED
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    drives = evidence["drives"]
    rejected = [entry for entry in drives if entry.get("rejected")]
    if result.ok and rejected:
        print(f"{directory}: every hash and the Merkle root match, but NOT verified as complete evidence: input was rejected in")
        for entry in rejected:
            print(f"  drive {entry['id']}: {entry['rejected']} lines or messages rejected (not evaluated)")
        return EXIT_REJECTED
    if result.ok:
        print(
            f"{directory}: verified - {len(drives)} drives, every hash and the Merkle root match"
            + (f", {rerun} re-run byte for byte" if rerun else "")
        )
        return EXIT_OK
    bad = {entry["id"] for entry in drives if any(p.startswith(f"drive {entry['id']}:") for p in result.problems)}
    print(f"{directory}: NOT verified - {len(drives) - len(bad)} of {len(drives)} drives check out by hash; not verified:", file=sys.stderr)
    for problem in result.problems:
        print(f"  {problem}", file=sys.stderr)
    return EXIT_FAILED


def _rerun_sample(directory: Path, evidence: dict, count: int, seed: int, result) -> None:
    import hashlib
    import tempfile

    from rvmon.fleet.manifest import file_name, is_plain_id
    from rvmon.fleet.work import RunContext, index_drive, plan_units, run_unit

    candidates = [d for d in evidence["drives"] if not d.get("failed") and is_plain_id(d["id"])]
    sample = random.Random(seed).sample(candidates, min(count, len(candidates)))
    spec_path = Path(evidence["spec"]["path"])
    spec_text = spec_path.read_text(encoding="utf-8") if spec_path.is_file() else None
    if spec_text is None or hashlib.sha256(spec_text.encode()).hexdigest() != evidence["spec"]["sha256"]:
        result.problems.append(f"the spec {spec_path} is missing or differs from the one the results were made with: cannot re-run")
        return
    binding_text, binding_path = _binding_of(spec_path, evidence)
    options = evidence["options"]
    context = RunContext(spec_text, str(spec_path), binding_text, binding_path, options["trace"], evidence["rvmon"])
    for entry in sample:
        with tempfile.TemporaryDirectory() as tmp:
            info = index_drive(entry["id"], entry["path"], None)  # one unit, streaming: an independent path to the same bytes
            if info.kind == "missing":
                result.problems.append(f"drive {entry['id']}: cannot re-run: {info.problem}")
                continue
            (unit,) = plan_units(info, options["warmup_ns"])
            meta = run_unit(unit, context, tmp)
            if "failed" in meta:
                result.problems.append(f"drive {entry['id']}: the re-run failed: {meta['failed']}")
                continue
            produced = (Path(tmp) / meta["part"]).read_bytes()
        name = file_name(entry["id"])
        if not (directory / "drives" / name / "verdicts.jsonl").is_file():
            continue  # a problem already
        recorded = (directory / "drives" / name / "verdicts.jsonl").read_bytes()
        if produced != recorded:
            result.problems.append(f"drive {entry['id']}: a re-run gives different verdicts than drives/{name}/verdicts.jsonl")
        else:
            result.notes.append(f"drive {entry['id']}: re-run, byte-identical")


def _binding_of(spec_path: Path, evidence: dict) -> tuple[str | None, str | None]:
    """The binding the results were made with, when it is still there unchanged."""
    import hashlib

    recorded = evidence.get("binding")
    if recorded is None or recorded.get("path") is None:
        return None, None
    path = Path(recorded["path"])
    if path.is_file():
        text = path.read_text(encoding="utf-8")
        if hashlib.sha256(text.encode()).hexdigest() == recorded["sha256"]:
            return text, str(path)
    return None, None
