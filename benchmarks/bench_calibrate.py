"""``rvmon calibrate`` against ``rvmon run`` on the same drive, whole processes.

    python benchmarks/bench_calibrate.py [--lists 12000] [--minutes 60]

The hard case (issue 34's target: calibrate at most 1.5x ``rvmon run`` on the same drive): a crowded
moving drive of ``--lists`` object lists (bench_monitor's scene layout: 20 objects a list, 5 inside
the ROI, camera 30 Hz, lidar 10 Hz, ego 50 Hz, the car moving and steering), calibrated with
specs/model_car.rv (the gated run, statistics, proposals, the rates at the current and proposed
limits, the sensitivity table and the report) beside ``rvmon run --jobs 1`` on it; best of two each.
Then the calibration tests' known-noise drive of ``--minutes`` (the model car at standstill, one
pedestrian in the ROI, 216,000 object lists an hour), the figure docs/calibration.md quotes.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from tests.calibration_drives import noisy_drive  # noqa: E402

from bench_monitor import synthetic_drive  # noqa: E402

SPEC = ROOT / "specs" / "model_car.rv"
TARGET = 1.5


def _best(command: list[str], rounds: int = 2) -> float:
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "rvmon", *command], check=True, capture_output=True)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lists", type=int, default=12_000)
    parser.add_argument("--minutes", type=float, default=60.0)
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        crowd = work / "crowd.jsonl"
        crowd.write_text("".join(json.dumps(e) + "\n" for e in synthetic_drive(args.lists, 20, layout="scene")))
        run = _best(["run", "-q", str(SPEC), str(crowd), "-o", str(work / "out.jsonl"), "--jobs", "1"])
        calibrate = _best(["calibrate", str(SPEC), str(crowd), "-o", str(work / "cal")])
        ratio = calibrate / run
        verdict = "met" if ratio <= TARGET else "not met"
        print(f"crowded moving drive, {args.lists} lists: rvmon run {run:.2f} s, rvmon calibrate {calibrate:.2f} s: "
              f"{ratio:.1f}x (target at most {TARGET:g}x: {verdict})")  # fmt: skip
        hour = noisy_drive(work / "hour.jsonl", args.minutes * 60, seed=1)
        lines = sum(1 for _ in hour.open("rb"))
        seconds = _best(["calibrate", str(SPEC), str(hour), "-o", str(work / "cal-hour")], rounds=1)
        print(f"known-noise drive, {args.minutes:g} min ({lines} lines): calibrated in {seconds:.1f} s")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
