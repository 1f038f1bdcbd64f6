"""``rvmon run`` against the decode floor: the whole process, file to file, as a ratio to doing nothing but read.

    python benchmarks/bench_floor.py [--lists 48000] [--rounds 3]

The floor is a fresh interpreter that decodes every line of the same file with msgspec into typed
structs (a tagged union of an ego state and an object list of typed objects) and does nothing else:
what any monitor written in Python must at least pay. Beside it, ``rvmon run SPEC FILE -o OUT --jobs 1``
as a user runs it (interpreter start, spec, every verdict written), best of ``--rounds`` each,
interleaved. Two drives of ``--lists`` object lists (camera 30 Hz, lidar 10 Hz, ego 50 Hz, the car
moving and steering): 20 objects a list all inside the ROI, and 20 with 5 inside. Then the feed's
p50 / p99 per object list (``Monitor.feed`` on pre-parsed events of the all-inside drive).

The targets (issue 31): at most 3x the floor at 20 all inside, 2.5x at 5 of 20 inside, the feed p99
under 50 us. Figures depend on the machine and its load: the run prints both, and the hypervisor's
share of the cores (steal) over the run.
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

import rvmon

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_monitor import SPEC, _stolen, synthetic_drive  # noqa: E402

#: The floor: decode each line into typed structs, nothing else (a fresh interpreter, as rvmon run is).
FLOOR = r"""
import sys
import msgspec

class Ego(msgspec.Struct, tag_field="kind", tag="ego"):
    t: float
    speed: float
    steering_angle: float

class Obj(msgspec.Struct, rename={"class_": "class"}):
    id: str
    class_: str
    x: float
    y: float
    width: float
    height: float
    confidence: float

class Objects(msgspec.Struct, tag_field="kind", tag="objects"):
    source: str
    t: float
    seq: int
    objects: list[Obj]

decode = msgspec.json.Decoder(Ego | Objects).decode
n = 0
with open(sys.argv[1], "rb") as handle:
    for line in handle:
        decode(line)
        n += 1
print(n)
"""

TARGETS = {"20 all inside": 3.0, "5 of 20 inside": 2.5}
P99_TARGET_US = 50.0


def _best(command: list[str], rounds: int) -> float:
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        best = min(best, time.perf_counter() - start)
    return best


def _feed_percentiles(path: Path) -> tuple[float, float]:
    """p50 and p99 of Monitor.feed per object list (microseconds), events parsed beforehand."""
    monitor = rvmon.compile(rvmon.load_spec(SPEC))
    events = [rvmon.parse_event(json.loads(line)) for line in path.read_bytes().splitlines()]
    times = []
    for event in events:
        start = time.perf_counter_ns()
        monitor.feed(event)
        if event.__class__.__name__ == "ObjectsEvent":
            times.append(time.perf_counter_ns() - start)
    times.sort()
    return times[len(times) // 2] / 1e3, times[int(len(times) * 0.99)] / 1e3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lists", type=int, default=48_000, help="object lists per drive (default 48000)")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each process, best kept (default 3)")
    args = parser.parse_args()
    before = _stolen()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; {args.lists} lists a drive; spec {SPEC.name}")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        drives = {}
        for label, layout in (("20 all inside", "inside"), ("5 of 20 inside", "scene")):
            path = work / f"{layout}.jsonl"
            events = synthetic_drive(args.lists, 20, layout=layout)
            path.write_text("".join(json.dumps(e) + "\n" for e in events))
            drives[label] = (path, sum(e["kind"] == "objects" for e in events))
        floor_script = work / "floor.py"
        floor_script.write_text(FLOOR)
        for label, (path, lists) in drives.items():
            floor = _best([sys.executable, str(floor_script), str(path)], args.rounds)
            command = [sys.executable, "-m", "rvmon", "run", "-q", str(SPEC), str(path), "-o", str(work / "out.jsonl"), "--jobs", "1"]
            run = _best(command, args.rounds)
            ratio, target = run / floor, TARGETS[label]
            print(
                f"{label}: rvmon run {lists / run:,.0f} lists/s ({run:.2f} s), floor {lists / floor:,.0f} lists/s ({floor:.2f} s), "
                f"{ratio:.1f}x the floor (target at most {target}x: {'met' if ratio <= target else 'not met'})"
            )
        p50, p99 = _feed_percentiles(drives["20 all inside"][0])
        met = "met" if p99 < P99_TARGET_US else "not met"
        print(f"feed at 20 all inside: p50 {p50:.1f} us, p99 {p99:.1f} us (target p99 under {P99_TARGET_US:g} us: {met})")
    after = _stolen()
    share = (after[0] - before[0]) / max(1, after[1] - before[1]) if before and after else 0.0
    print(f"load average at the end {os.getloadavg()[0]:.2f}; the hypervisor took {share:.1%} of the cores' busy time (steal)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
