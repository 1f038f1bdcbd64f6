"""Instructions per object list under callgrind: the steady figure where wall-clock is not.

    python benchmarks/bench_instructions.py [--lists 1000]

Runs ``rvmon run --jobs 1`` on the all-inside drive of ``bench_monitor.py`` (20 objects
per list, every one inside the ROI) under ``valgrind --tool=callgrind``, once
with ``--lists`` object lists and once with a tenth of them, and prints the
difference per list: start-up and compilation cancel out, what is left is the
cost of one list from input line to verdict line. Configurations: the
bird's-eye path, with time alignment, 2.5D camera boxes with alignment (the
objects give their velocities; see ``bench_monitor.synthetic_drive``), and the
bird's-eye path on the Python definitions (``RVMON_NATIVE=0``); then the
bird's-eye path on two harder layouts of ``bench_monitor.py``: 20 all inside
0.1 m apart (several partners each: the assignment) and 50 inside with a tenth
missing from the lidar list (red verdicts with full traces). Instruction
counts move by a few per cent between runs (hash seeds are fixed); this machine's
wall-clock moves by 30 % and more. Needs valgrind.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_monitor import CAMERA_SECTION, SPEC, as_boxes, synthetic_drive

ALIGNED = "  lists are aligned to the evaluation time by the ego motion\n"
EGO = "  ego state, stale after 200 ms\n"


def specs() -> dict[str, str]:
    """The bird's-eye spec, with alignment, and with a 2.5D camera and alignment."""
    plain = SPEC.read_text(encoding="utf-8")
    aligned = plain.replace(EGO, EGO + ALIGNED)
    boxes = aligned.replace("sources:\n", CAMERA_SECTION + "sources:\n").replace(
        "  camera object list, stale after 100 ms\n", "  camera image boxes with depth from camera front, stale after 100 ms\n"
    )
    return {"plain": plain, "aligned": aligned, "boxes": boxes}


#: The harder layouts: (drive name, objects per list, bench_monitor layout).
LAYOUTS = {"crowd": (20, "inside crowd"), "unmatched": (50, "inside missing")}


def write_drive(path: Path, n_lists: int, boxes: bool, per_list: int = 20, layout: str = "inside") -> None:
    events = synthetic_drive(n_lists, per_list, layout=layout, velocities=layout == "inside")
    if boxes:
        events = [as_boxes(e) if e.get("source") == "camera" else e for e in events]
    path.write_text("".join(json.dumps(e) + "\n" for e in events))


def instructions(spec: Path, drive: Path, native: bool) -> int:
    """Instructions of one whole ``rvmon run`` process under callgrind."""
    # One BLAS thread: an idle OpenBLAS worker polls, and callgrind, which runs threads one at a time,
    # would count its polling in proportion to the run's length (rvmon makes no BLAS call per list).
    env = dict(os.environ, PYTHONHASHSEED="0", OPENBLAS_NUM_THREADS="1", RVMON_NATIVE="1" if native else "0")
    out = drive.with_suffix(".callgrind")
    # One process: callgrind counts this process only, not the workers of a file split with --jobs.
    command = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, "-m", "rvmon", "run", "-q"]
    command += ["--jobs", "1"]
    done = subprocess.run([*command, str(spec), str(drive), "-o", os.devnull], capture_output=True, text=True, env=env, check=True)
    return int(re.search(r"Collected : (\d+)", done.stderr).group(1))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lists", type=int, default=1000, help="object lists in the long drive (the short one has a tenth)")
    args = parser.parse_args()
    if shutil.which("valgrind") is None:
        print("valgrind is not installed (apt-get install valgrind)", file=sys.stderr)
        return 1
    long, short = args.lists, args.lists // 10
    configurations = [  # label, spec, drive, compiled loops
        ("bird's-eye", "plain", "plain", True),
        ("aligned", "aligned", "plain", True),
        ("2.5D aligned", "boxes", "boxes", True),
        ("bird's-eye, Python definitions", "plain", "plain", False),
        ("20 inside 0.1 m apart", "plain", "crowd", True),
        ("50 inside, a tenth unmatched", "plain", "unmatched", True),
    ]
    per_list = {}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name, text in specs().items():
            (work / f"{name}.rv").write_text(text)
        for n in (long, short):
            write_drive(work / f"plain_{n}.jsonl", n, boxes=False)
            write_drive(work / f"boxes_{n}.jsonl", n, boxes=True)
            for name, (size, layout) in LAYOUTS.items():
                write_drive(work / f"{name}_{n}.jsonl", n, boxes=False, per_list=size, layout=layout)
        for label, spec, drive, native in configurations:
            counts = [instructions(work / f"{spec}.rv", work / f"{drive}_{n}.jsonl", native) for n in (long, short)]
            per_list[label] = (counts[0] - counts[1]) / (long - short)
            print(f"{label:>32}: {per_list[label] / 1e6:.3f} M instructions per list", flush=True)
    base = per_list["bird's-eye"]
    for label in ("aligned", "2.5D aligned"):
        print(f"{label} beside bird's-eye: {per_list[label] / base - 1:+.1%} (target at most +25%)")
    python = per_list["bird's-eye, Python definitions"]
    print(f"compiled beside the Python definitions: {python / base:.2f}x fewer instructions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
