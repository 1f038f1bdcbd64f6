"""``rvmon fleet`` and ``rvmon verify`` of a fleet directory: the command-line edge of rvmon.fleet."""

from __future__ import annotations

import random
import sys
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_SPEC, EXIT_REJECTED = 0, 1, 2, 3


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
    fleet.add_argument("--engine", choices=("batch", "stream"), default="batch", help="the engine inside each unit (identical output)")
    fleet.add_argument("--trace", choices=("lean", "full"), default="lean", help="as for rvmon run")
    fleet.add_argument("-q", "--quiet", action="store_true", help="no progress display")


def run_fleet_command(args) -> int:
    import rvmon
    from rvmon.dsl import load_spec
    from rvmon.fleet.manifest import discover
    from rvmon.fleet.report import write_report
    from rvmon.fleet.runner import FleetOptions, run_fleet
    from rvmon.io.ros.binding import default_binding_path

    if args.workers is not None and args.workers < 1:
        print("rvmon: --workers must be at least 1", file=sys.stderr)
        return EXIT_SPEC
    if not 0 <= args.chunk < float("inf"):
        print("rvmon: --chunk must be a number of seconds, 0 or more", file=sys.stderr)
        return EXIT_SPEC
    load_spec(args.spec)  # a located error before any cluster starts
    spec_text = args.spec.read_text(encoding="utf-8")
    binding_path = args.binding or default_binding_path(args.spec)
    binding = None
    if args.binding is not None or binding_path.is_file():  # a --binding that cannot be read is a located error
        from rvmon.io.ros.binding import load_binding

        load_binding(binding_path)
        binding = (binding_path.read_text(encoding="utf-8"), str(binding_path))
    drives = discover(args.inputs)
    if not drives:
        print("rvmon: no drives found in the inputs", file=sys.stderr)
        return EXIT_FAILED
    options = FleetOptions(args.output, args.chunk or None, args.engine, args.trace, args.scheduler, args.workers)
    with _Progress(not args.quiet and sys.stderr.isatty(), announce=not args.quiet) as progress:
        result = run_fleet(args.spec, spec_text, binding, drives, options, progress.update, rvmon.__version__)
    write_report(args.output, result)
    hours = sum(r["hours"] for r in result.rows)
    print(
        f"{len(result.rows)} drives ({hours:.2f} h), {result.units} units ({result.cached} from the cache), "
        f"{len(result.failed)} failed, {result.seconds:.1f} s; written: {args.output}/drives/, fleet.parquet/, evidence.json, report.html",
        file=sys.stderr,
    )
    if result.reruns:
        print(f"note: {result.reruns} chunks were re-run (their warm-up did not rebuild the state; see docs/fleet.md)", file=sys.stderr)
    for row in result.failed:
        print(f"rvmon: drive {row['drive']} failed: {row['reason']}", file=sys.stderr)
    rejected = any(r["status"] != "ok" for r in result.rows)
    return EXIT_REJECTED if rejected else EXIT_OK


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
    """Hashes and the Merkle root; with ``rerun``, that many drives (a seeded sample) re-run byte for byte."""
    from rvmon.fleet.evidence import check

    try:
        evidence, result = check(directory)
        if rerun:
            _rerun_sample(directory, evidence, rerun, seed, result)
    except (ValueError, RecursionError, KeyError, TypeError, AttributeError) as error:  # an edited record: never a traceback
        print(f"{directory}: NOT verified", file=sys.stderr)
        print(f"  evidence.json: not a fleet evidence record rvmon writes ({type(error).__name__}: {error})", file=sys.stderr)
        return EXIT_FAILED
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    if result.ok:
        print(
            f"{directory}: verified - {len(evidence['drives'])} drives, every hash and the Merkle root match"
            + (f", {rerun} re-run byte for byte" if rerun else "")
        )
        return EXIT_OK
    print(f"{directory}: NOT verified", file=sys.stderr)
    for problem in result.problems:
        print(f"  {problem}", file=sys.stderr)
    return EXIT_FAILED


def _rerun_sample(directory: Path, evidence: dict, count: int, seed: int, result) -> None:
    import hashlib
    import tempfile

    from rvmon.fleet.units import RunContext, index_drive, plan_units, run_unit

    candidates = [d for d in evidence["drives"] if not d.get("failed")]
    sample = random.Random(seed).sample(candidates, min(count, len(candidates)))
    spec_path = Path(evidence["spec"]["path"])
    spec_text = spec_path.read_text(encoding="utf-8") if spec_path.is_file() else None
    if spec_text is None or hashlib.sha256(spec_text.encode()).hexdigest() != evidence["spec"]["sha256"]:
        result.problems.append(f"the spec {spec_path} is missing or differs from the one the results were made with: cannot re-run")
        return
    binding_text, binding_path = _binding_of(spec_path, evidence)
    options = evidence["options"]
    context = RunContext(spec_text, str(spec_path), binding_text, binding_path, "stream", options["trace"], evidence["rvmon"])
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
        recorded = (directory / "drives" / entry["id"] / "verdicts.jsonl").read_bytes()
        if produced != recorded:
            result.problems.append(f"drive {entry['id']}: a re-run gives different verdicts than drives/{entry['id']}/verdicts.jsonl")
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
