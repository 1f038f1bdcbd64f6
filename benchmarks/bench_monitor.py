"""Offline replay throughput and per-event latency, beside a naive baseline.

    python benchmarks/bench_monitor.py [--events 4000] [--sizes 0 5 20 50]

For each list size: a synthetic drive (camera 30 Hz, lidar 10 Hz, ego 50 Hz,
the car moving and steering slightly, a quarter of the objects inside the
ROI with a matching partner) is written as JSON Lines, then

* throughput: object-list events per second, parse to verdict file;
* latency: p50 / p99 of ``Monitor.feed`` per object-list event (pre-parsed);
* baseline: the straightforward pure-Python check of ``naive.py`` on the
  same file, its throughput, and the ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rvmon
from naive import NaiveMonitor
from rvmon.io.jsonl import read_events, write_records
from rvmon.io.replay import Summary, replay

SPEC = Path(__file__).resolve().parents[1] / "specs" / "model_car.rv"


#: Where the inside objects stand: a staggered grid in the ROI, 0.35 m apart (a
#: busy but physical scene: pedestrians are 0.3 m wide), a grid of rows of four
#: 0.23 m apart filling the focus zone (every object inside, a checkerboard of two
#: classes, so objects of one class are 0.33 m apart: one compatible partner each), or 0.1 m apart (a crowd in
#: which every object has several compatible partners: the assignment path).
SPACING = {"scene": 0.35, "crowd": 0.10, "inside": 0.23, "inside crowd": 0.10}
#: The share of each list inside the ROI: a quarter in the street scene; all of it in the
#: "inside" layouts (a crowded crossing: the scene where the monitor matters most).
INSIDE = {"scene": 0.25, "crowd": 0.25, "inside": 1.0, "inside crowd": 1.0}


def _class(i: int, layout: str) -> str:
    """Two classes; in the "inside" grid a checkerboard, so that objects of one class stand diagonally, 0.33 m apart."""
    if layout == "inside":
        return "car" if (i // 4 + i % 4) % 2 else "pedestrian"
    return "pedestrian" if i % 3 else "car"


def synthetic_drive(n_lists: int, per_list: int, seed: int = 7, layout: str = "scene") -> list[dict]:
    rng = np.random.default_rng(seed)
    spacing = SPACING[layout]
    events: list[tuple[float, int, dict]] = []
    duration = n_lists / 40.0
    for k in range(int(duration * 50)):
        t = round(k / 50, 4)
        speed = 0.8 + 0.2 * np.sin(t)
        events.append(
            (t, 0, {"kind": "ego", "t": t, "speed": round(float(speed), 3), "steering_angle": round(float(0.1 * np.sin(t / 3)), 3)})
        )
    n_inside = int(per_list * INSIDE[layout])
    if INSIDE[layout] < 1:
        truth_inside = [(0.75 + spacing * (i // 3), spacing * (i % 3 - 1)) for i in range(n_inside)]
    elif layout == "inside":  # rows of four across the focus zone
        truth_inside = [(0.95 + spacing * (i // 4), spacing * (i % 4 - 1.5)) for i in range(n_inside)]
    else:  # a crowd: rows of four, 0.067 m x 0.1 m apart
        truth_inside = [(1.0 + spacing * (i // 4) / 1.5, spacing * (i % 4 - 1.5)) for i in range(n_inside)]
    for source, rate, order in (("camera", 30.0, 1), ("lidar", 10.0, 2)):
        for seq in range(int(duration * rate)):
            t = round(seq / rate + 0.003 * order, 4)
            objs = []
            for i in range(per_list):
                if i < n_inside:
                    x, y = truth_inside[i]
                else:
                    x, y = 3.0 + 0.5 * i, -4.0 + 0.37 * i
                objs.append(
                    {
                        "id": f"{source[0]}{i}",
                        "class": _class(i, layout),
                        "x": round(x + float(rng.normal(0, 0.01)), 4),
                        "y": round(y + float(rng.normal(0, 0.01)), 4),
                        "width": round(0.3 + float(rng.normal(0, 0.01)), 4),
                        "height": round(0.9 + float(rng.normal(0, 0.01)), 4),
                        "confidence": round(float(rng.uniform(0.5, 0.99)), 3),
                    }
                )
            events.append((t, order, {"kind": "objects", "source": source, "t": t, "seq": seq, "objects": objs}))
    events.sort(key=lambda e: (e[0], e[1]))
    return [e[2] for e in events]


def bench_size(per_list: int, n_lists: int, workdir: Path, layout: str = "scene") -> dict:
    events = synthetic_drive(n_lists, per_list, layout=layout)
    path = workdir / f"drive_{per_list}.jsonl"
    path.write_text("".join(json.dumps(e) + "\n" for e in events))
    n_objects = sum(e["kind"] == "objects" for e in events)
    spec = rvmon.load_spec(SPEC)

    # throughput: parse -> verdicts -> file
    best = float("inf")
    for _ in range(3):
        monitor = rvmon.compile(spec)
        start = time.perf_counter()
        with open(workdir / "out.jsonl", "wb") as out:
            write_records(replay(monitor, read_events(path), Summary()), out)
        best = min(best, time.perf_counter() - start)
    rate = n_objects / best

    # latency of feed() per object-list event, inputs already parsed
    parsed = [rvmon.parse_event(e) for e in events]
    monitor = rvmon.compile(spec)
    latencies = []
    for event in parsed:
        start = time.perf_counter_ns()
        monitor.feed(event)
        elapsed = time.perf_counter_ns() - start
        if event.kind == "objects":
            latencies.append(elapsed)
    p50, p99 = np.percentile(latencies, [50, 99]) / 1e3

    # the naive baseline over the same file, and agreement of the verdicts
    naive = NaiveMonitor(spec)
    lines = path.read_text().splitlines()
    start = time.perf_counter()
    naive_verdicts = [v for v in (naive.feed_line(line) for line in lines) if v is not None]
    naive_rate = n_objects / (time.perf_counter() - start)
    ours = [json.loads(line)["verdict"] for line in (workdir / "out.jsonl").read_text().splitlines()]
    return {
        "objects_per_list": f"{per_list}" if layout == "scene" else f"{per_list} {layout}",
        "events_per_s": rate,
        "p50_us": p50,
        "p99_us": p99,
        "naive_events_per_s": naive_rate,
        "ratio": rate / naive_rate,
        "agree": ours == naive_verdicts,
    }


def bench_worst_list(size: int = 1000) -> dict:
    """The hostile list at the default limit: ``size`` same-class objects 1 µm apart, every pair
    compatible, compared with itself (matching decides over size x size compatible pairs)."""
    spec = rvmon.load_spec(SPEC)
    crowd = [
        {"id": f"o{k}", "class": "pedestrian", "x": 1.0 + k * 1e-6, "y": 0.0, "width": 0.3, "height": 0.9, "confidence": 0.9}
        for k in range(size)
    ]
    times = []
    for _ in range(3):
        monitor = rvmon.compile(spec)
        monitor.feed({"kind": "ego", "t": 0.0, "speed": 0.0, "steering_angle": 0.0})
        monitor.feed({"kind": "objects", "source": "camera", "t": 0.01, "objects": crowd})
        start = time.perf_counter()
        (verdict,) = monitor.feed({"kind": "objects", "source": "lidar", "t": 0.02, "objects": crowd})
        times.append(time.perf_counter() - start)
    return {"size": size, "seconds": min(times), "verdict": verdict.verdict.value}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--events", type=int, default=4000, help="object-list events per drive")
    parser.add_argument("--sizes", type=int, nargs="+", default=[0, 5, 20, 50])
    parser.add_argument("--crowd", type=int, nargs="*", default=[20], help="sizes to repeat with the crowd layout")
    parser.add_argument("--inside", type=int, nargs="*", default=[20], help="sizes to repeat with every object inside the ROI")
    args = parser.parse_args()
    print(f"rvmon {rvmon.__version__}, {os.cpu_count()} cores, {args.events} object-list events per drive")
    header = f"{'objects/list':>12} {'events/s':>10} {'p50 us':>8} {'p99 us':>8} {'naive ev/s':>11} {'ratio':>6} agree"
    print(header)
    with tempfile.TemporaryDirectory() as tmp:
        runs = [(s, "scene") for s in args.sizes] + [(s, "crowd") for s in args.crowd]
        runs += [(s, "inside") for s in args.inside] + [(s, "inside crowd") for s in args.inside]
        for size, layout in runs:
            r = bench_size(size, args.events, Path(tmp), layout)
            print(
                f"{r['objects_per_list']:>12} {r['events_per_s']:>10.0f} {r['p50_us']:>8.1f} {r['p99_us']:>8.1f} "
                f"{r['naive_events_per_s']:>11.0f} {r['ratio']:>5.1f}x {r['agree']}"
            )
    worst = bench_worst_list()
    milliseconds = worst["seconds"] * 1000
    print(f"worst list at the default limit: {worst['size']} objects, every pair compatible: {milliseconds:.0f} ms ({worst['verdict']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
