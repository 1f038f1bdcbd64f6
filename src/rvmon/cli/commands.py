"""The ``rvmon`` command line: a thin layer over the library.

Exit status: 0 success; 1 an input could not be read; 2 a bad spec or bad
usage; 3 input lines were rejected; 70 an internal error (reported without a
traceback); 130 / 143 Ctrl-C / SIGTERM; 141 a closed standard output
(:mod:`rvmon.cli.streams`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from rvmon.dsl import SpecError, load_spec
from rvmon.dsl.loader import load_spec_with_warnings
from rvmon.io.ros import RecordingDamaged, is_recording

EXIT_OK, EXIT_IO, EXIT_SPEC, EXIT_REJECTED, EXIT_FAIL_ON, EXIT_INTERNAL = 0, 1, 2, 3, 4, 70


class UsageError(Exception):
    """Bad usage the user can fix; exit status 2."""


_EPILOG = """\
exit status:
  0  success
  1  an input could not be read (or: campaign, selftest: a result differs from its expectation; fmt --check, diff: a change;
     verify: not verified; calibrate --write-spec: not written, the proposal worsens the false alarms (--force))
  2  a bad spec, binding or campaign, or bad usage
  3  some input lines or messages were rejected (each reported, and kept in the output); fleet: a drive could not be read;
     verify: reproduced, but not complete evidence; selftest: partial (some cases could not run here)
  4  run --fail-on: a verdict of a kind it names occurred; evidence, campaign, fleet: an acceptance criterion is not met
  70 an internal error (reported without a traceback)
  130, 143  interrupted by Ctrl-C or SIGTERM (outputs not finished are not written)
  141  the reader of standard output went away (| head) before everything was written

examples:
  rvmon check specs/model_car.rv
  rvmon run specs/model_car.rv specs/scenarios/ts2_pedestrian_inside_roi.jsonl -o verdicts.jsonl
"""


class _Help(argparse.HelpFormatter):
    """Help texts with their defaults, where an option has one worth saying."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "(default" in text or not action.option_strings or action.default in (None, False, [], argparse.SUPPRESS):
            return text
        return text + " (default: %(default)s)"


class _Version(argparse.Action):
    """``--version``: the version is read from the package metadata only when asked for."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        import rvmon
        from rvmon.kernel import implementation

        print(f"rvmon {rvmon.__version__} (monitor kernels: {implementation()})")
        parser.exit()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rvmon",
        description="Runtime verification of redundant AI perception: a function monitor compiled from a safety spec.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action=_Version, help="show the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=text, description=text[0].upper() + text[1:] + ".", formatter_class=_Help)

    def spec_argument(p: argparse.ArgumentParser) -> None:
        p.add_argument("spec", type=Path, help="the spec file (.rv)")

    def binding_argument(p: argparse.ArgumentParser) -> None:
        p.add_argument("-b", "--binding", type=Path, help="topic binding (default: <spec>.binding.yaml beside the spec)")

    check = command("check", "check a spec and show what it compiles to")
    spec_argument(check)
    check.add_argument("--strict", action="store_true", help="treat warnings as errors (exit 2)")
    check.add_argument("--plot", type=Path, metavar="FILE", help="also draw the zones at a few speeds (.svg or .png; see rvmon roi)")

    run = command("run", "run a spec's monitor over a recorded drive")
    spec_argument(run)
    run.add_argument("events", help="JSON Lines events (- for standard input), a rosbag2 directory, or an .mcap / .db3 file")
    run.add_argument(
        "-o",
        "--output",
        help="write verdict records here: JSON Lines, or an MCAP file for Foxglove if it ends in .mcap (default: standard output)",
    )
    binding_argument(run)
    run.add_argument("-q", "--quiet", action="store_true", help="do not report each rejected line on stderr")
    run.add_argument(
        "--explain",
        nargs="?",
        const="episodes",
        choices=("episodes", "all"),
        help="write plain text saying why instead of JSON Lines: one line per episode (a run of identical verdicts: start, "
        "end, count, the first reason), or with 'all' one line per record",
    )
    run.add_argument(
        "--fail-on",
        action="append",
        default=[],
        metavar="KIND",
        type=_fail_kinds,
        help="exit 4 if any verdict of these kinds occurs: red, black, rejected (comma-separated or repeated); "
        "rejected lines alone exit 3 as always",
    )
    run.add_argument(
        "-j",
        "--jobs",
        type=_positive_int,
        metavar="N",
        help="split a JSON Lines drive into N pieces evaluated by parallel processes, with the same output "
        "(default for a file: every core, at most one per MiB of input; for standard input 1)",
    )
    run.add_argument(
        "--trace",
        choices=("lean", "full"),
        default="lean",
        help="lean (default): a consistent verdict lists its pairs and the largest difference per attribute; "
        "full: every pair's differences too (red and no-data verdicts always have them)",
    )

    compile_ = command("compile", "write the monitor automata of a spec's temporal requirements")
    spec_argument(compile_)
    form = compile_.add_mutually_exclusive_group()
    form.add_argument("--dot", action="store_true", help="Graphviz DOT (the default, unless -o ends in .json)")
    form.add_argument("--json", action="store_true", help="a machine-readable description (the default for -o FILE.json)")
    compile_.add_argument("-o", "--output", help="write here instead of standard output")

    live = command("live", "monitor live ROS 2 topics over Eclipse Zenoh (rmw_zenoh)")
    spec_argument(live)
    binding_argument(live)
    _endpoints(live)
    live.add_argument("-o", "--output", help="also write every record here (JSON Lines)")
    live.add_argument(
        "--key-style",
        choices=["rmw_zenoh", "bridge"],
        default="rmw_zenoh",
        help="rmw_zenoh keys (<domain>/<topic>/<type>/<hash>) or zenoh-bridge-ros2dds keys (<topic>)",
    )
    live.add_argument("--key-prefix", default="", help="with --key-style bridge: the bridge's namespace, if it has one")
    live.add_argument(
        "--prefix", default="rvmon", help="publish records under <prefix>/verdicts/<requirement>, <prefix>/modes, <prefix>/rejections"
    )
    live.add_argument("--period", type=float, default=0.01, help="timer period in seconds")
    live.add_argument(
        "--clock",
        choices=["system", "publisher"],
        default="system",
        help="system: stamps are this machine's clock (ROS 2 system time), silence counts from the start; "
        "publisher: a replay or simulated time, the first message sets the clock",
    )
    live.add_argument(
        "--stamp-bound",
        type=float,
        metavar="SECONDS",
        help="reject a stamp further than this ahead of or behind the live clock (default: the reorder window + 1 s)",
    )
    live.add_argument("--duration", type=float, help="stop after this many seconds (default: run until interrupted)")
    live.add_argument("--stop-after-silence", type=float, metavar="SECONDS", help="stop once nothing has arrived for this long")
    live.add_argument("--max-messages", type=int, help="stop after this many messages")
    live.add_argument(
        "--warn-after", type=float, default=3.0, metavar="SECONDS", help="warn on stderr when nothing has arrived after this long"
    )
    live.add_argument("--require-data", action="store_true", help="exit 1 when nothing at all arrived")

    publish = command("publish", "replay a recording onto live ROS 2 topics over Zenoh, keyed as rmw_zenoh keys them")
    spec_argument(publish)
    publish.add_argument("recording", help="a rosbag2 directory, or an .mcap / .db3 file")
    binding_argument(publish)
    _endpoints(publish)
    publish.add_argument("--rate", type=float, default=1.0, help="playback speed (1.0: the recorded pace)")
    publish.add_argument("--wait", type=float, default=10.0, help="seconds to wait for a subscriber before publishing")
    publish.add_argument(
        "--key-style", choices=["rmw_zenoh", "bridge"], default="rmw_zenoh", help="keys as rmw_zenoh or zenoh-bridge-ros2dds make them"
    )
    publish.add_argument("--key-prefix", default="", help="with --key-style bridge: a namespace before the topic")

    campaign = command("campaign", "run a test campaign: scenarios x hypotheses, as the paper's Table I")
    campaign.add_argument("campaign", type=Path, help="the campaign file (YAML)")
    campaign.add_argument("-o", "--output", type=Path, help="write campaign.md and campaign.json here (default: <campaign>-results)")
    campaign.add_argument("--evidence", type=Path, metavar="DIR", help="also write an evidence bundle of the campaign's runs")

    evidence = command("evidence", "run the monitor and write an evidence bundle an assessor can archive")
    spec_argument(evidence)
    evidence.add_argument("inputs", nargs="+", type=Path, help="recorded drives: JSON Lines, rosbag2 directories, .mcap or .db3 files")
    evidence.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="the bundle directory (new, or empty)")
    binding_argument(evidence)
    evidence.add_argument(
        "--calibration", type=Path, metavar="DIR", help="the rvmon calibrate results the spec's limits came from (included and checked)"
    )

    verify = command("verify", "check an evidence bundle or a fleet directory: every hash, and a byte-for-byte re-run")
    verify.add_argument("bundle", type=Path, help="the bundle directory, or the results directory of rvmon fleet")
    verify.add_argument("--rerun", type=int, default=0, metavar="N", help="fleet: also re-run a seeded sample of N drives")
    verify.add_argument("--seed", type=int, default=0, help="fleet: the seed of the --rerun sample")

    from rvmon.cli.fleet import add_fleet_command

    add_fleet_command(command, spec_argument, binding_argument)

    from rvmon.cli.calibrate import add_commands as add_calibration_commands

    add_calibration_commands(command, spec_argument)

    from rvmon.cli.authoring import add_commands as add_authoring_commands

    add_authoring_commands(command)

    from rvmon.cli.authoring import add_diff_command

    add_diff_command(command)

    from rvmon.cli.authoring import add_roi_command

    add_roi_command(command)
    command("lsp", "run the language server on standard input and output (for editors; see docs/editors.md)")

    selftest = command("selftest", "run the built-in known-answer suite against this build (tool qualification)")
    selftest.add_argument("-o", "--output", type=Path, metavar="DIR", help="write qualification.json and qualification.md here")

    command("demo", "run the paper's test scenarios TS 1-3 and print its Table I")
    return parser


def _endpoints(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (a zenohd router)",
    )
    parser.add_argument(
        "--listen", action="append", default=[], metavar="ENDPOINT", help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7448"
    )


def _check(args) -> int:
    spec, warnings = load_spec_with_warnings(args.spec)
    for warning in warnings:
        print(warning, file=sys.stderr)
    if warnings and args.strict:
        print(f"rvmon: {len(warnings)} warning{'s' if len(warnings) > 1 else ''}, and --strict makes them errors", file=sys.stderr)
        return EXIT_SPEC
    from rvmon.views.describe import describe_spec

    print(describe_spec(spec))
    if args.plot is not None:
        from rvmon.views.roi_picture import default_speeds, roi_figure, save

        if args.plot.suffix not in (".svg", ".png"):
            raise UsageError("--plot must end in .svg or .png")
        figure, _ = roi_figure(spec, [(v, 0.0) for v in default_speeds(spec)])
        save(figure, args.plot)
        print(f"written: {args.plot}", file=sys.stderr)
    return EXIT_OK


def _binding(args, spec_path: Path, what: str = "a recording"):
    from rvmon.io.ros.binding import default_binding_path, load_binding

    path = args.binding or default_binding_path(spec_path)
    if args.binding is None and not path.is_file():
        raise UsageError(f"{what} needs a topic binding: none given with --binding, and {path} does not exist")
    return load_binding(path)


def _positive_int(text: str) -> int:
    value = int(text) if text.isascii() and text.isdigit() else 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got {text!r}")
    return value


def _jobs(args, source: str, recorded: bool) -> int:
    """Processes for ``rvmon run``: pieces of a JSON Lines file written as JSON Lines (rvmon.fleet.parallel_replay)."""
    splittable = source != "-" and not recorded and not args.explain and not str(args.output or "").endswith(".mcap")
    if args.jobs is not None and args.jobs > 1 and not splittable:
        raise UsageError("--jobs applies to a JSON Lines file written as JSON Lines (not standard input, a recording, --explain or .mcap)")
    if args.jobs is not None:
        return args.jobs
    if not splittable:
        return 1
    from rvmon.fleet.parallel_replay import default_jobs

    return default_jobs(Path(source))


def _fail_kinds(text: str) -> tuple[str, ...]:
    kinds = tuple(k.strip() for k in text.split(",") if k.strip())
    if not kinds or any(k not in ("red", "black", "rejected") for k in kinds):
        raise argparse.ArgumentTypeError(f"{text!r}: say red, black or rejected (comma-separated)")
    return kinds


def run_status(summary, fail_on: list[tuple[str, ...]]) -> int:
    """The exit status of a run: 4 if a verdict kind named by --fail-on occurred, else 3 with rejected lines, else 0."""
    kinds = {k for group in fail_on for k in group}
    seen = {
        "red": summary.verdicts.get("inconsistent", 0) + summary.verdicts.get("violated", 0),
        "black": summary.verdicts.get("no_data", 0),
        "rejected": summary.rejected,
    }
    tripped = [k for k in ("red", "black", "rejected") if k in kinds and seen[k]]
    if tripped:  # said, so that a pipeline's log shows why the run failed
        noun = {"red": "red verdict", "black": "black verdict", "rejected": "rejected line"}
        said = ", ".join(f"{seen[k]} {noun[k]}{'s' if seen[k] != 1 else ''}" for k in tripped)
        named = ','.join(k for k in ("red", "black", "rejected") if k in kinds)
        print(f"rvmon: --fail-on {named}: {said} (exit {EXIT_FAIL_ON})", file=sys.stderr)
        return EXIT_FAIL_ON
    return EXIT_REJECTED if summary.rejected else EXIT_OK


def _run(args) -> int:
    from rvmon.cli.outputs import overwritten_input, refusal
    from rvmon.io.jsonl import read_events, record_sink, write_records
    from rvmon.io.replay import Summary, replay
    from rvmon.monitor.engine import compile_spec

    if args.explain and str(args.output or "").lower().endswith(".mcap"):
        raise UsageError(f"--explain writes lines of text, not MCAP: give -o a text file, or drop --explain for {args.output}")
    spec = load_spec(args.spec)
    source = args.events
    summary = Summary()
    recorded = source != "-" and is_recording(source)
    if source != "-" and not Path(source).exists():
        print(f"rvmon: cannot read events: {source}: no such file", file=sys.stderr)
        return EXIT_IO
    if (clash := overwritten_input(args.output, source, args.spec, args.binding)) is not None:
        print(refusal(args.output, clash), file=sys.stderr)
        return EXIT_IO
    if source != "-" and not recorded and Path(source).is_dir():
        print(
            f"rvmon: cannot read events: {source} is a directory but not a rosbag2 recording (it has no metadata.yaml); "
            "give a JSON Lines file, a rosbag2 directory, or an .mcap or .db3 file",
            file=sys.stderr,
        )
        return EXIT_IO
    frame = "base_link"
    if recorded:
        from rvmon.io.ros.drive import open_drive

        loaded = _binding(args, args.spec)
        frame = loaded.binding.vehicle_frame
        drive = open_drive(source, spec, loaded)
        items, summary.unit = drive.items(), "messages"
    else:
        items = read_events(source)

    def report(rejection):
        if args.quiet:
            return
        at = rejection.at or {}
        where = f"message {at['message']} on {at['topic']}" if "topic" in at else rejection.line
        print(f"{source}:{where}: rejected: {rejection.reason}" if where is not None else f"{source}: {rejection.reason}", file=sys.stderr)

    jobs = _jobs(args, source, recorded)
    if jobs > 1:
        from rvmon.fleet.parallel_replay import replay_file

        scratch = None if args.output in (None, "-") else Path(args.output).resolve().parent  # room for the output
        with record_sink(args.output) as out:
            summary = replay_file(spec, source, out, jobs, args.trace, report, scratch).summary
        print(summary.render(), file=sys.stderr)
        return run_status(summary, args.fail_on)
    monitor = compile_spec(spec, args.trace)
    records = replay(monitor, items, summary, report)
    if args.explain:
        from rvmon.views.explain import explain_all, explain_episodes

        with record_sink(args.output) as out:
            for line in (explain_all if args.explain == "all" else explain_episodes)(records):
                out.write(line.encode("utf-8") + b"\n")
    elif args.output and str(args.output).endswith(".mcap"):
        from rvmon.io.mcap_out import write_mcap

        write_mcap(records, args.output, monitor, frame)
    else:
        with record_sink(args.output) as out:
            write_records(records, out)
    text = summary.render()
    if recorded and drive.unread:
        text += f"; {drive.unread} messages on other topics not read"
    if recorded and (note := drive.ingest.reorder_note()):
        text += f"; {note}"
    print(text, file=sys.stderr)
    return run_status(summary, args.fail_on)


def _live(args) -> int:
    from rvmon.io.jsonl import record_sink
    from rvmon.io.ros.live import LiveSession, SessionUnavailable, run_live
    from rvmon.monitor.engine import compile_spec
    from rvmon.monitor.records import to_json_bytes

    spec = load_spec(args.spec)
    bound = None if args.stamp_bound is None else round(args.stamp_bound * 1e9)
    if bound is not None and bound < 0:
        raise UsageError("--stamp-bound must not be negative")
    binding = _binding(args, args.spec, "live topics")
    session = LiveSession(compile_spec(spec), spec, binding, args.key_style, args.key_prefix, clock=args.clock, stamp_bound_ns=bound)
    if not args.connect and not args.listen:
        raise UsageError("say where the ROS 2 system is: --connect tcp/HOST:7447 (its router) or --listen ENDPOINT")
    try:
        with record_sink(args.output or os.devnull) as out:
            stopped = run_live(
                session,
                args.connect,
                args.listen,
                lambda record: out.write(to_json_bytes(record)),
                prefix=args.prefix,
                period_s=args.period,
                duration_s=args.duration,
                silence_s=args.stop_after_silence,
                max_messages=args.max_messages,
                status=sys.stderr.isatty(),
                warn_after_s=args.warn_after,
                warn=lambda text: print(f"rvmon: warning: {text}", file=sys.stderr, flush=True),
            )
    except SessionUnavailable as error:
        print(f"rvmon: cannot open the Zenoh session: {error}", file=sys.stderr)
        return EXIT_IO
    return _live_summary(args, session, stopped)


def _live_summary(args, session, stopped: str | None) -> int:
    """The summary line of ``rvmon live`` and its exit status (a signal is a normal stop)."""
    text = session.summary.render()
    if session.ignored:
        text += f"; {session.ignored} samples on other keys ignored"
    if note := session.ingest.reorder_note():
        text += f"; {note}"
    if stopped is not None:
        text += f"; stopped by {stopped}"
    print(text, file=sys.stderr)
    if args.require_data and session.received == 0:
        where = ", ".join(args.connect + args.listen)
        print(f"rvmon: nothing arrived on the bound topics ({where}), and --require-data asks for data", file=sys.stderr)
        return EXIT_IO
    return EXIT_REJECTED if session.summary.rejected else EXIT_OK


def _publish(args) -> int:
    from rvmon.io.ros.publish import publish_recording

    spec = load_spec(args.spec)
    if not args.connect and not args.listen:
        raise UsageError("say where to publish: --connect tcp/HOST:7447 (a router) or --listen ENDPOINT")
    sent = publish_recording(
        args.recording,
        spec,
        _binding(args, args.spec, "a recording"),
        args.connect,
        args.listen,
        rate=args.rate,
        wait_s=args.wait,
        key_style=args.key_style,
        key_prefix=args.key_prefix,
        warn=lambda text: print(f"rvmon: warning: {text}", file=sys.stderr, flush=True),
    )
    print(f"published {sent} messages", file=sys.stderr)
    return EXIT_OK


def _progress():
    """A rich progress bar on a terminal; nothing otherwise."""
    if not sys.stderr.isatty():
        return None, None
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), transient=True)
    task = bar.add_task("records", total=None)
    return bar, lambda n: bar.advance(task, n)


def _fresh_dir(path: Path) -> None:
    if path.exists() and any(path.iterdir()):
        raise UsageError(f"{path} exists and is not empty; evidence goes into a new directory")


def _episodes(n: int) -> str:
    return f"{n} violation episode" + ("" if n == 1 else "s")


def _evidence(args) -> int:
    from rvmon.evidence.bundle import BundleOptions

    load_spec(args.spec)  # a spec error at the path as given (the bundle reads the spec by its resolved path)
    for path in args.inputs:
        if not path.exists():
            print(f"rvmon: cannot read input: {path}: no such file", file=sys.stderr)
            return EXIT_IO
    names = [p.name for p in args.inputs]
    if len(set(names)) < len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise UsageError(f"two inputs have the same file name ({', '.join(twice)}); an input is named by its file name in the bundle")
    _fresh_dir(args.output)
    calibration = args.calibration
    if calibration is not None and not (calibration / "calibration.json" if calibration.is_dir() else calibration).is_file():
        print(f"rvmon: no calibration.json at {calibration}", file=sys.stderr)
        return EXIT_IO
    options = BundleOptions(
        args.spec.resolve(),
        [(p.name, p.resolve()) for p in args.inputs],
        args.binding.resolve() if args.binding else None,
        calibration=calibration.resolve() if calibration else None,
    )
    evidence, _ = _bundle_with_progress(options, args.output)
    _print_evidence(evidence, args.output)
    return evidence_status(evidence)


def evidence_status(evidence: dict) -> int:
    """4 when an acceptance criterion of the spec is not met (or lacks exposure), else 3 with rejected input, else 0."""
    if any(criterion["status"] != "met" for criterion in evidence.get("acceptance", [])):
        return EXIT_FAIL_ON
    return EXIT_REJECTED if evidence["health"]["lines_rejected"] else EXIT_OK


def _bundle_with_progress(options, directory: Path):
    from rvmon.evidence.bundle import BundleInputError, write_bundle_atomically

    bar, advance = _progress()
    try:
        if bar is None:
            return write_bundle_atomically(options, directory)
        with bar:
            return write_bundle_atomically(options, directory, progress=advance)
    except BundleInputError as error:
        raise UsageError(str(error)) from None


def _print_evidence(evidence: dict, directory: Path) -> None:
    print(
        f"evidence written to {directory}/: evidence.json, verdicts.jsonl ({evidence['verdict_log']['records']} records), report.html, "
        "requirements.lobster, trace.lobster, safety-case.gsn.yaml, SHA256SUMS",
        file=sys.stderr,
    )
    for rid, entry in evidence["requirements"].items():
        counts = ", ".join(f"{v} {k}" for k, v in entry["counts"].items())
        print(f"  {rid}: {entry['evaluations']} evaluations ({counts}); {_episodes(entry['episodes'])}", file=sys.stderr)
    from rvmon.evidence.judge import describe

    for line in describe(evidence.get("acceptance", [])):
        print(f"  {line}", file=sys.stderr)
    case = evidence["safety_case"]
    if case["top_goal"] == "supported":
        print("  safety case: the top goal is supported by this evidence", file=sys.stderr)
    else:
        print(f"  safety case: the top goal is NOT supported by this evidence ({'; '.join(case['reasons'])})", file=sys.stderr)


def _campaign(args) -> int:
    from rvmon.evidence.campaign import load_campaign, render_text, run_campaign, write_results

    campaign = load_campaign(args.campaign)
    if args.evidence is not None:
        from rvmon.evidence.bundle import BundleOptions

        _fresh_dir(args.evidence)
        options = BundleOptions(
            Path(campaign.spec.path).resolve(), list(campaign.inputs.items()), campaign.binding, args.campaign.resolve()
        )
        evidence, result = _bundle_with_progress(options, args.evidence)
        _print_evidence(evidence, args.evidence)
    else:
        result = run_campaign(campaign)
    directory = args.output or Path(f"{args.campaign.stem}-results")
    md, js = write_results(result, directory)  # the files first: a closed standard output never costs the results
    print(render_text(result))
    print(f"written: {md}, {js}", file=sys.stderr)
    if not result.passed:
        return 1
    return EXIT_OK if result.accepted else EXIT_FAIL_ON


def _fleet_record(record: Path) -> bool:
    """Whether evidence.json is a fleet's (its ``kind``); anything unreadable goes to the bundle check, which says why."""

    from rvmon.evidence.bundle import MAX_EVIDENCE_BYTES

    if record.stat().st_size > MAX_EVIDENCE_BYTES:
        return False
    try:
        data = json.loads(record.read_bytes())
    except (ValueError, RecursionError):
        return False
    return isinstance(data, dict) and data.get("kind") == "rvmon fleet evidence"


def _verify(args) -> int:
    from rvmon.evidence.bundle import verify_bundle

    record = args.bundle / "evidence.json"
    if record.is_symlink() or not record.is_file():
        print(f"rvmon: {args.bundle} is not an evidence bundle (no evidence.json as a regular file)", file=sys.stderr)
        return EXIT_IO
    if _fleet_record(record):
        from rvmon.cli.fleet import verify_fleet

        return verify_fleet(args.bundle, args.rerun, args.seed)
    result = verify_bundle(args.bundle)
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    if result.ok and result.incomplete:
        print(f"{args.bundle}: reproduced, but NOT verified as complete evidence - every hash matches and a re-run reproduces")
        print("every file byte for byte, yet the evidence records input it did not evaluate:")
        for gap in result.incomplete:
            print(f"  {gap}")
        return EXIT_REJECTED
    if result.ok:
        print(
            f"{args.bundle}: verified - every hash matches, the verdict chain is intact, and a re-run reproduces every file byte for byte"
        )
        return EXIT_OK
    print(f"{args.bundle}: NOT verified", file=sys.stderr)
    for problem in result.problems:
        print(f"  {problem}", file=sys.stderr)
    return 1


#: Commands whose code lives in its own module, imported only when the command runs: name -> (module, function).
_LAZY = {
    "fleet": ("rvmon.cli.fleet", "run_fleet_command"),
    "calibrate": ("rvmon.cli.calibrate", "run_calibrate"),
    "inject": ("rvmon.cli.calibrate", "run_inject"),
    "fmt": ("rvmon.cli.authoring", "run_fmt"),
    "diff": ("rvmon.cli.authoring", "run_diff"),
    "roi": ("rvmon.cli.authoring", "run_roi"),
    "lsp": ("rvmon.lsp.server", "serve"),
}


def _lazy(name: str):
    def run(args) -> int:
        import importlib

        module, function = _LAZY[name]
        return getattr(importlib.import_module(module), function)(args)

    return run


def _selftest(args) -> int:
    from rvmon.evidence.selftest import exit_status, render, run_selftest, write_report

    results, identity = run_selftest()
    if args.output is not None:  # written before anything says pass: a report that cannot be written fails the run
        js, md = write_report(results, identity, args.output)
    print(render(results, identity))
    if args.output is not None:
        print(f"written: {js}, {md}", file=sys.stderr)
    return exit_status(results)


def _automata_format(args) -> bool:
    """Whether compile writes JSON: --json, --dot, or else the output's extension (.json: JSON; DOT otherwise)."""
    suffix = Path(args.output).suffix.lower() if args.output else ""
    if (args.json and suffix in (".dot", ".gv")) or (args.dot and suffix == ".json"):
        raise UsageError(f"-o {args.output} names one format and {'--json' if args.json else '--dot'} the other")
    return args.json or (not args.dot and suffix == ".json")


def _compile(args) -> int:
    from rvmon.cli.outputs import overwritten_input, refusal
    from rvmon.monitor.engine import compile_spec
    from rvmon.views.automata import automata_dot, automata_json

    if (clash := overwritten_input(args.output, args.spec)) is not None:
        print(refusal(args.output, clash), file=sys.stderr)
        return EXIT_IO
    as_json = _automata_format(args)
    monitor = compile_spec(load_spec(args.spec))
    text = automata_json(monitor) if as_json else automata_dot(monitor)
    if args.output:
        from rvmon.io.atomic import write_text_atomically

        write_text_atomically(args.output, text)
    else:
        sys.stdout.write(text)
    return EXIT_OK


def _demo(args) -> int:
    from rvmon.evidence.paper import paper_table, render_table  # the campaign machinery: only the demo needs it

    result = paper_table()
    print(render_table(result))
    return EXIT_OK if result.passed else 1


#: The top-level modules of the optional dependencies, each with the extra that installs it (pyproject.toml;
#: tests/test_install_table.py holds the two to each other).
OPTIONAL_MODULES = {
    "rosbags": "ros", "mcap": "ros", "foxglove": "ros",
    "zenoh": "live",
    "matplotlib": "evidence", "rich": "evidence",
    "dask": "fleet", "distributed": "fleet", "pyarrow": "fleet",
    "pygls": "lsp", "lsprotocol": "lsp",
}  # fmt: skip
#: Commands whose extra brings every optional module they use.
_COMMAND_EXTRAS = {"live": "live", "publish": "live", "fleet": "fleet", "lsp": "lsp"}


def missing_extra(error: ImportError, command: str | None) -> str | None:
    """The extra to install when ``error`` is an optional dependency that is not installed; None for any
    other import failure (a defect of rvmon or of the environment, which must not read as a missing extra)."""
    top = (error.name or "").split(".")[0]
    if not isinstance(error, ModuleNotFoundError) or top not in OPTIONAL_MODULES:
        return None
    return _COMMAND_EXTRAS.get(command or "", OPTIONAL_MODULES[top])


def main(argv: list[str] | None = None) -> int:
    """The command line; an interrupt anywhere, also while the options are parsed, is one line and 130 / 143."""
    from rvmon.cli import streams

    try:
        return _main(argv)
    except KeyboardInterrupt as error:
        text, status = streams.interrupted(error)
        print(text, file=sys.stderr)
        return status


#: Options that were removed, per command, and what to say instead of argparse's "unrecognized arguments"
#: (which names whatever argument is left over once the removed option's value was taken as a positional).
_REMOVED = {
    ("run", "--engine"): "--engine was removed: a file runs on the one engine, as live input does; --jobs 1 keeps one process",
    ("fleet", "--engine"): "--engine was removed: every unit runs on the one engine",
}


def _removed_option(argv: list[str]) -> str | None:
    """``rvmon COMMAND: error: ...`` for a removed option of COMMAND, else None."""
    command = next((a for a in argv if not a.startswith("-")), None)
    for arg in argv:
        given = arg.split("=", 1)[0]
        for (where, option), said in _REMOVED.items():  # argparse would take an abbreviation too (--eng)
            if where == command and len(given) > 3 and option.startswith(given):
                return f"rvmon {command}: error: {said}"
    return None


def _main(argv: list[str] | None) -> int:
    from rvmon.cli import streams

    streams.guard_std_streams()
    if (removed := _removed_option(sys.argv[1:] if argv is None else argv)) is not None:
        print(removed, file=sys.stderr)
        return EXIT_SPEC
    try:
        args = _parser().parse_args(argv)
    except BrokenPipeError:  # rvmon --help | true
        streams.quiet_broken_pipe()
        return streams.EXIT_PIPE
    except OSError as error:  # rvmon --version >&-
        print(f"rvmon: {os_error_text(error)}", file=sys.stderr)
        return EXIT_IO
    if args.command != "live":  # live stops on SIGTERM with its summary, as on Ctrl-C
        streams.handle_sigterm()
        streams.handle_sigint()
    if args.command in _MONITORING:
        _note_missing_kernels()
    try:
        commands = {
            "check": _check,
            "run": _run,
            "live": _live,
            "publish": _publish,
            "campaign": _campaign,
            "evidence": _evidence,
            "verify": _verify,
            **{name: _lazy(name) for name in _LAZY},
            "selftest": _selftest,
            "compile": _compile,
            "demo": _demo,
        }
        return commands[args.command](args)
    except SpecError as error:
        print(error.render(), file=sys.stderr)
        return EXIT_SPEC
    except RecordingDamaged as error:
        print(f"rvmon: cannot read the recording: {error}", file=sys.stderr)
        return EXIT_IO
    except UsageError as error:
        print(f"rvmon: {error}", file=sys.stderr)
        return EXIT_SPEC
    except ImportError as error:
        if streams.interrupted_import(error):  # numpy turns an interrupt during its import into an ImportError
            raise KeyboardInterrupt from error
        extra = missing_extra(error, args.command)
        if extra is None:  # not a missing optional dependency: a defect, said as one
            print(f"rvmon: internal error: {type(error).__name__}: {error}", file=sys.stderr)
            return EXIT_INTERNAL
        print(f"rvmon: this needs an optional dependency ({error.name}): pip install 'rvmon[{extra}]'", file=sys.stderr)
        return EXIT_SPEC
    except BrokenPipeError:  # the reader went away (rvmon ... | head): stop quietly, but not as a success
        streams.quiet_broken_pipe()
        return streams.EXIT_PIPE
    except OSError as error:
        print(f"rvmon: {os_error_text(error)}", file=sys.stderr)
        return EXIT_IO
    except KeyboardInterrupt as error:
        text, status = streams.interrupted(error)
        print(text, file=sys.stderr)
        return status
    except Exception as error:  # no Python traceback reaches a user
        if type(error).__name__ == "ZError":  # Zenoh: a bad endpoint, a port in use
            print(f"rvmon: Zenoh: {error}", file=sys.stderr)
            return EXIT_IO
        print(f"rvmon: internal error: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_INTERNAL


#: Commands that run the monitor: where a build without the compiled kernels is said on every run.
_MONITORING = ("run", "live", "campaign", "evidence", "verify", "fleet", "calibrate")


def _note_missing_kernels() -> None:
    """One line on stderr when the compiled kernels were not built (not when RVMON_NATIVE=0 chose the reference)."""
    from rvmon.kernel import implementation

    if implementation().startswith("python (the compiled"):
        note = "the compiled kernels are not built (no C compiler at install?): running the Python definitions"
        print(f"rvmon: note: {note}", file=sys.stderr)


def os_error_text(error: OSError) -> str:
    """``file: reason`` where the error names its file, else the reason alone."""
    reason = error.strerror or str(error)
    return f"{error.filename}: {reason}" if error.filename else reason


