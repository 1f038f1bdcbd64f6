"""``rvmon fmt``, ``rvmon diff`` and ``rvmon roi``: the command-line edge of the authoring tools."""

from __future__ import annotations

import difflib
import sys
from pathlib import Path

EXIT_OK, EXIT_CHANGED, EXIT_SPEC = 0, 1, 2


def add_commands(command) -> None:
    fmt = command("fmt", "rewrite spec files in the canonical layout (comments kept)")
    fmt.add_argument("files", nargs="+", type=Path, help="spec files (.rv)")
    fmt.add_argument("--check", action="store_true", help="write nothing; print a diff and exit 1 when a file is not formatted")
    fmt.add_argument("--stdout", action="store_true", help="print the formatted text instead of rewriting the file")


def run_fmt(args) -> int:
    from rvmon.dsl.fmt import format_spec
    from rvmon.dsl.loader import read_spec_text
    from rvmon.io.atomic import write_text_atomically

    changed = 0
    for path in args.files:
        text = read_spec_text(path).replace("\r\n", "\n").replace("\r", "\n")  # line ends as text mode reads them
        formatted = format_spec(text, str(path))
        if args.stdout:
            sys.stdout.write(formatted)
            continue
        if formatted == text:
            continue
        changed += 1
        if args.check:
            diff = difflib.unified_diff(text.splitlines(True), formatted.splitlines(True), f"{path}", f"{path} (formatted)")
            sys.stdout.writelines(diff)
            continue
        write_text_atomically(path, formatted)  # whole or not at all, its mode kept
        print(f"formatted {path}", file=sys.stderr)
    if args.check and changed:
        print(f"{changed} of {len(args.files)} files would be reformatted", file=sys.stderr)
        return EXIT_CHANGED
    return EXIT_OK


def add_diff_command(command) -> None:
    diff = command("diff", "what changed in meaning between two specs, and which results must be re-run")
    diff.add_argument("old", type=Path, help="the spec before")
    diff.add_argument("new", type=Path, help="the spec after")
    diff.add_argument("--evidence", type=Path, metavar="DIR", help="an evidence bundle or campaign results made with OLD")
    diff.add_argument(
        "--rerun", action="store_true", help="with --evidence: re-run the affected results with NEW and show the verdict changes"
    )


def run_diff(args) -> int:
    from rvmon.dsl import load_spec
    from rvmon.dsl.diff import affected, diff

    old, new = load_spec(args.old), load_spec(args.new)
    changes = diff(old, new)
    if not changes:
        print(f"{args.old} -> {args.new}: the same meaning (only the layout, comments or order differ)")
    for change in changes:
        print(change.render())
    hit = affected(old, new, changes)
    if changes:
        print(f"affects: {', '.join(sorted(hit)) or 'nothing that is evaluated'}")
    if args.evidence is None:
        return EXIT_OK if not changes else EXIT_CHANGED
    try:
        stale = _stale_results(args.evidence, hit)
    except (KeyError, TypeError, AttributeError) as error:  # an edited record: said, never a traceback
        problem = f"a field is missing or mistyped: {error!r}"
        raise SystemExit(f"rvmon: {args.evidence}: not a bundle or campaign record rvmon writes ({problem})") from None
    if (other := _made_with_another_spec(args.evidence, old)) is not None:
        said = f"rvmon: {args.evidence} was made with {other}, not with {args.old}: its results say nothing about this change"
        print(said, file=sys.stderr)
        return EXIT_SPEC
    if not stale:
        print(f"{args.evidence}: every result still holds for {args.new}")
    for line in stale:
        print(f"must be re-run: {line}")
    if args.rerun and stale:
        _rerun(args.evidence, old, new, hit)
    return EXIT_CHANGED if stale else EXIT_OK


def _record(path: Path) -> dict:
    """A bundle's evidence.json or a campaign's campaign.json, or a SpecError that says it is not one."""
    from rvmon.diagnostics import Diagnostic, SpecError
    from rvmon.io.config import read_json

    record, text = read_json(path, "record")
    if isinstance(record, dict):
        return record
    raise SpecError(str(path), text, [Diagnostic("not a record rvmon writes (a JSON object)", 0, 0)])


def _made_with_another_spec(directory: Path, old) -> str | None:
    """The spec a bundle was made with when its meaning is not OLD's (by the canonical hash, so layout and
    comments do not count); None when it is OLD's, or the record does not say."""
    from rvmon.evidence.bundle import canonical_spec

    path = directory / "evidence.json"
    if not path.is_file():
        return None
    recorded = _record(path).get("spec")
    if not isinstance(recorded, dict) or not isinstance(recorded.get("canonical_sha256"), str):
        return "a spec it does not name by its canonical hash (evidence.json has no spec.canonical_sha256)"
    if recorded["canonical_sha256"] == canonical_spec(old):
        return None
    return f"another spec ({recorded.get('file', '?')}, canonical SHA-256 {str(recorded['canonical_sha256'])[:12]})"


def _stale_results(directory: Path, hit: set[str]) -> list[str]:
    if (directory / "evidence.json").is_file():
        evidence = _record(directory / "evidence.json")
        requirements = [r for r in evidence.get("requirements", {}) if r in hit]
        if "mode control" in hit and evidence.get("modes"):
            requirements.append("mode control")
        return [f"input {i['label']}: {', '.join(requirements)}" for i in evidence.get("inputs", []) if requirements]
    if (directory / "campaign.json").is_file():
        campaign = _record(directory / "campaign.json")
        hypotheses = campaign.get("hypotheses", {})
        return [
            f"{cell['hypothesis']} on {cell['scenario']} ({hypotheses[cell['hypothesis']]['requirement']})"
            for cell in campaign.get("cells", [])
            if hypotheses.get(cell["hypothesis"], {}).get("requirement") in hit
        ]
    raise SystemExit(f"rvmon: {directory} has neither evidence.json nor campaign.json")


def _rerun(directory: Path, old, new, hit: set[str]) -> None:
    """Each input of the bundle through both specs: per affected requirement, verdict counts and the first difference."""
    from rvmon.evidence.bundle import plain_name
    from rvmon.evidence.run import run_input
    from rvmon.monitor.records import Verdict

    if not (directory / "evidence.json").is_file():
        print("note: --rerun re-runs evidence bundles; re-run a campaign with rvmon campaign and the new spec", file=sys.stderr)
        return
    evidence = _record(directory / "evidence.json")
    named = evidence.get("options", {}).get("binding")
    binding = directory / named if plain_name(named) and (directory / named).is_file() else None  # the bundle's own copy
    for entry in evidence.get("inputs", []):
        path = Path(entry["path"])
        if not path.exists():
            print(f"input {entry['label']}: {path} is not there to re-run", file=sys.stderr)
            continue
        runs = []
        for spec in (old, new):
            verdicts: list = []

            def keep(record, monitor, verdicts=verdicts) -> None:
                if isinstance(record, Verdict) and record.requirement in hit:
                    verdicts.append((record.t_ns, record.requirement, record.verdict.value))

            run_input(spec, path, [keep], binding)  # any input kind the bundle holds: JSON Lines or a recording
            runs.append(verdicts)
        for requirement in sorted({r for _, r, _ in runs[0] + runs[1]}):
            before = [(t, v) for t, r, v in runs[0] if r == requirement]
            after = [(t, v) for t, r, v in runs[1] if r == requirement]
            print(f"  {entry['label']} {requirement}: {_counts(before)} -> {_counts(after)}; {_first_change(before, after)}")


def _counts(verdicts: list[tuple[int, str]]) -> str:
    """'150 consistent, 50 inconsistent': each verdict kind that occurs, in name order."""
    from collections import Counter

    counted = sorted(Counter(v for _, v in verdicts).items())
    return ", ".join(f"{n} {kind}" for kind, n in counted) or "no verdicts"


def _first_change(before: list[tuple[int, str]], after: list[tuple[int, str]]) -> str:
    """Where two verdict sequences first differ: the instant of the first verdict that is not the same."""
    if before == after:
        return "no verdict changes"
    k = next((k for k, (b, a) in enumerate(zip(before, after, strict=False)) if b != a), min(len(before), len(after)))
    t_ns = min(x[k][0] for x in (before, after) if k < len(x))
    return f"first change at t = {t_ns / 1e9:.4f} s"


def add_roi_command(command) -> None:
    roi = command("roi", "draw a spec's clear and focus zones for some ego states (SVG or PNG)")
    roi.add_argument("spec", type=Path, help="the spec file (.rv)")
    roi.add_argument("--speed", default=None, help="speeds, comma-separated, with a unit (default m/s): 0,0.5,1.0 or 0,36km/h")
    roi.add_argument("--steering", default="0", help="steering angles, comma-separated, with a unit (default rad): 0,15deg")
    roi.add_argument("-o", "--output", type=Path, required=True, help="roi.svg or roi.png")


def parse_values(text: str, dimension, default_unit: str) -> list[float]:
    """``0,0.5,1.0`` or ``0,15deg``: a unit written on any value applies to those without one."""
    from rvmon.units import split_quantity, to_si

    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:
        raise ValueError("no values given")
    parsed = []
    for part in parts:
        split = split_quantity(part)
        if split is None:
            raise ValueError(f"'{part}' is not a number with an optional unit")
        parsed.append((float(split[0]), split[1]))
    unit = next((u for _, u in parsed if u), default_unit)
    return [to_si(value, u or unit, dimension) for value, u in parsed]


def run_roi(args) -> int:
    from rvmon.dsl import load_spec
    from rvmon.monitor.safe_zone import RoiError
    from rvmon.units import Dimension, UnitError
    from rvmon.views.roi_picture import default_speeds, roi_figure, save

    spec = load_spec(args.spec)
    if args.output.suffix not in (".svg", ".png"):
        print("rvmon: -o must end in .svg or .png", file=sys.stderr)
        return EXIT_SPEC
    try:
        speeds = parse_values(args.speed, Dimension.SPEED, "m/s") if args.speed else default_speeds(spec)
        steering = parse_values(args.steering, Dimension.ANGLE, "rad")
    except (ValueError, UnitError) as error:
        print(f"rvmon: {error}", file=sys.stderr)
        return EXIT_SPEC
    try:
        figure, drawn = roi_figure(spec, [(v, d) for d in steering for v in speeds])
    except RoiError as error:  # e.g. a speed whose stopping distance is not a finite number
        print(f"rvmon: {error}", file=sys.stderr)
        return EXIT_SPEC
    save(figure, args.output)
    print(f"written: {args.output} ({len(drawn) // 2} ego states)", file=sys.stderr)
    return EXIT_OK
