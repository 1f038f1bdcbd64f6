"""The language server's latencies on long specs: what an editor waits for after a keystroke.

    python benchmarks/bench_lsp.py [--lines 50 500 5000] [--rounds 5]

A spec of N lines (the model car's header, vehicle, sources and zones, then hazards and requirements
until N lines) is analysed as the server analyses it (rvmon.lsp.analysis, the functions behind every
request): diagnostics when the document opens, after a change inside one line, and after a new line
near the top (every later block moves); then hover, go-to-definition and completion on the changed
text, and formatting. Each figure is the median of ``--rounds`` fresh edits, in milliseconds.

The targets (issue 34): diagnostics after a change under 100 ms and hover under 50 ms at 5,000 lines.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SPEC = HERE.parent / "specs" / "model_car.rv"
TARGETS = {"diagnostics after a change": 100.0, "diagnostics after a new line": 100.0, "hover": 50.0}


def long_spec(lines_wanted: int) -> str:
    """The model car's spec grown to about ``lines_wanted`` lines with hazards and requirements."""
    head = SPEC.read_text().partition("hazard H-01")[0].rstrip("\n")
    out, k = [head], 1
    while sum(part.count("\n") + 1 for part in out) < lines_wanted:
        out.append(
            f'hazard H-{k:04d} "Obstacle {k} missed in the driving path" ASIL B:\n'
            "  class must be equal\n  distance may differ by at most 0.15 m\n  position may differ by at most 0.25 m\n"
            "  width may differ by at most 0.10 m\n  height may differ by at most 0.15 m\n"
            "  ignore detections with confidence below 0.30\n"
            f'requirement SR-{k:04d} "Consistent perception {k}" mitigates H-{k:04d}:\n'
            "  the perception system must always consistently detect the objects\n"
            "    located inside the region of interest using camera and lidar"
        )
        k += 1
    return "\n".join(out) + "\n"


def _ms(action) -> float:
    start = time.perf_counter()
    action()
    return (time.perf_counter() - start) * 1000


def measure(lines_wanted: int, rounds: int) -> dict[str, float]:
    from rvmon.dsl.fmt import format_spec
    from rvmon.lsp import analysis

    text = long_spec(lines_wanted)
    lines = text.split("\n")
    threshold = next(n for n, line in enumerate(lines, 1) if "position may differ" in line)
    figures: dict[str, list[float]] = {}

    def note(name: str, value: float) -> None:
        figures.setdefault(name, []).append(value)

    note("diagnostics on open", _ms(lambda: analysis.diagnostics(text)))
    for r in range(rounds):
        changed = text.replace("at most 0.25 m", f"at most 0.2{r + 6} m", 1)  # a keystroke inside one line
        note("diagnostics after a change", _ms(lambda changed=changed: analysis.diagnostics(changed)))
        moved = "\n".join([*lines[:threshold], *[""] * (r + 1), *lines[threshold:]])  # Enter near the top: every later block moves
        note("diagnostics after a new line", _ms(lambda moved=moved: analysis.diagnostics(moved)))
        at = threshold + r + 2
        note("hover", _ms(lambda moved=moved, at=at: analysis.hover(moved, at, 36)))
        note("definition", _ms(lambda moved=moved: analysis.definition(moved, len(lines) - 2, 15)))
        note("completion", _ms(lambda moved=moved, at=at: analysis.completions(moved, at, 3)))
    note("formatting", _ms(lambda: format_spec(text)))
    return {name: statistics.median(values) for name, values in figures.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lines", type=int, nargs="+", default=[50, 500, 5000])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; median of {args.rounds} edits, ms")
    for lines_wanted in args.lines:
        figures = measure(lines_wanted, args.rounds)
        said = ", ".join(f"{name} {value:.1f}" for name, value in figures.items())
        print(f"{lines_wanted} lines: {said}")
        if lines_wanted >= 5000:
            for name, target in TARGETS.items():
                verdict = "met" if figures[name] < target else "not met"
                print(f"  {name}: {figures[name]:.1f} ms (target under {target:g} ms: {verdict})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
