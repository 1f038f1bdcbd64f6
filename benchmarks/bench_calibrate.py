"""Calibration of a one-hour drive (target: under 30 s on this machine), whole process.

    python benchmarks/bench_calibrate.py [--minutes 60]

The drive is the calibration tests' known-noise drive (the model car at
standstill, one pedestrian in the ROI, camera and lidar at 30 Hz, ego 50 Hz:
216,000 object lists per hour), calibrated with specs/model_car.rv through
``rvmon calibrate`` (the gated run, statistics, proposals, the rates at the
current and proposed limits, the sensitivity table and the report).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.calibration_drives import noisy_drive  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=60.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        drive = noisy_drive(Path(tmp) / "hour.jsonl", args.minutes * 60, seed=1)
        lines = sum(1 for _ in drive.open("rb"))
        start = time.perf_counter()
        command = [
            sys.executable,
            "-m",
            "rvmon",
            "calibrate",
            str(ROOT / "specs" / "model_car.rv"),
            str(drive),
            "-o",
            str(Path(tmp) / "cal"),
        ]
        subprocess.run(command, check=True, capture_output=True)
        seconds = time.perf_counter() - start
    print(f"{args.minutes:g} min drive ({lines} lines): calibrated in {seconds:.1f} s (target for 60 min: < 30 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
