"""Evidence generation for a one-hour drive: time and report size.

    python benchmarks/bench_evidence.py [--minutes 60] [--objects 10]

The synthetic drive of bench_monitor.py (camera 30 Hz, lidar 10 Hz, ego 50 Hz,
the car moving and steering) with ``--objects`` objects per list, one hour by
default (144 000 object lists), with the lidar missing an object in the ROI
for half a second every minute (60 violation episodes), is written as JSON
Lines; then ``rvmon
evidence`` is timed end to end (the run, the chained verdict log, statistics,
the report with its plots, the traceability files), and ``rvmon verify`` on
the result. Targets: under 60 s, a report under 5 MB.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rvmon
from bench_monitor import SPEC, synthetic_drive
from rvmon.evidence.bundle import BundleOptions, verify_bundle, write_bundle


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--objects", type=int, default=10)
    parser.add_argument("--no-verify", action="store_true")
    args = parser.parse_args()
    lists = round(args.minutes * 60 * 40)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        drive = work / "drive.jsonl"
        start = time.perf_counter()
        with open(drive, "w") as out:
            for event in synthetic_drive(lists, args.objects):
                if event["kind"] == "objects" and event["source"] == "lidar" and event["t"] % 60 < 0.5:
                    del event["objects"][1]  # the lidar misses the object ahead in the clear zone: a violation episode a minute
                out.write(json.dumps(event) + "\n")
        written = time.perf_counter() - start
        bundle = work / "evidence"
        start = time.perf_counter()
        evidence, _ = write_bundle(BundleOptions(SPEC, [("one-hour drive", drive)]), bundle)
        took = time.perf_counter() - start
        sizes = {p.name: p.stat().st_size for p in bundle.iterdir() if p.is_file()}
        verified = None
        if not args.no_verify:
            start = time.perf_counter()
            ok = verify_bundle(bundle).ok
            verified = (time.perf_counter() - start, ok)
        input_mb = drive.stat().st_size / 1e6
    sr1 = evidence["requirements"]["SR-1"]
    print(f"rvmon {rvmon.__version__}, {os.cpu_count()} cores")
    print(f"drive: {args.minutes:g} min, {lists} object lists of {args.objects} objects, {input_mb:.0f} MB of JSON Lines")
    print(f"(the drive was written in {written:.1f} s)")
    print(
        f"evidence: {took:.1f} s ({lists / took:.0f} object lists/s), {evidence['verdict_log']['records']} chained records, "
        f"SR-1 {sr1['counts']}, {sr1['episodes']} episodes"
    )
    for name in sorted(sizes):
        print(f"  {name:24} {sizes[name] / 1e6:9.2f} MB")
    print(
        f"targets: under 60 s ({'met' if took < 60 else 'MISSED'}), report under 5 MB ({'met' if sizes['report.html'] < 5e6 else 'MISSED'})"
    )
    if verified is not None:
        print(f"verify (hashes, chain, byte-for-byte re-run): {verified[0]:.1f} s, {'ok' if verified[1] else 'FAILED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
