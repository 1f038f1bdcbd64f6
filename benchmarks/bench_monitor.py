"""Offline replay throughput and per-event latency, beside a naive baseline.

    python benchmarks/bench_monitor.py [--events 4000] [--sizes 0 5 20 50] [--long 20000]

For each layout: a synthetic drive (camera 30 Hz, lidar 10 Hz, ego 50 Hz,
the car moving and steering slightly) is written as JSON Lines, then

* throughput: object-list events per second, parse to verdict file, with the
  engine in one process (``stream``) and as ``rvmon run`` runs a file by
  default (``batch``: in pieces on every core, one per MiB of input; its
  output must be the same bytes); ``cpu/s``: the one process's
  lists per second of processor time, which, unlike the wall clock, does not
  count the time a virtual machine's hypervisor gave the cores to others
  (steal; the run ends with its share);
* latency: p50 / p99 of ``Monitor.feed`` per object-list event (pre-parsed);
* baseline: the straightforward pure-Python check of ``naive.py`` on the
  same file, its throughput, and the ratio; the verdicts must agree.

Layouts: a street scene (a quarter of each list inside the ROI, each seen by
both sensors), a crowd (the same, 0.1 m apart), every object inside the ROI
(a checkerboard grid 0.23 m apart: one compatible partner each), every
object inside 0.1 m apart (several partners each), and 50 inside with a
tenth of them missing from the lidar list (red verdicts with full traces).
Then a long drive of 20 all inside through whole ``rvmon run`` processes,
``--jobs 1`` beside the default (in pieces on every core). The issue's
targets are printed beside the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import rvmon
from naive import NaiveMonitor
from rvmon.fleet.parallel_replay import default_jobs, replay_file
from rvmon.io.jsonl import read_events, write_records
from rvmon.io.replay import Summary, replay

SPEC = Path(__file__).resolve().parents[1] / "specs" / "model_car.rv"


#: Where the inside objects stand: a staggered grid in the ROI, 0.35 m apart (a
#: busy but physical scene: pedestrians are 0.3 m wide), a grid of rows of four
#: 0.23 m apart filling the focus zone (every object inside, a checkerboard of two
#: classes, so objects of one class are 0.33 m apart: one compatible partner each), or 0.1 m apart (a crowd in
#: which every object has several compatible partners: the assignment path).
SPACING = {"scene": 0.35, "crowd": 0.10, "inside": 0.23, "inside crowd": 0.10, "inside missing": 0.17}
#: The share of each list inside the ROI: a quarter in the street scene; all of it in the
#: "inside" layouts (a crowded crossing: the scene where the monitor matters most).
INSIDE = {"scene": 0.25, "crowd": 0.25, "inside": 1.0, "inside crowd": 1.0, "inside missing": 1.0}


def _class(i: int, layout: str) -> str:
    """Two classes; in the "inside" grid a checkerboard, so that objects of one class stand diagonally, 0.33 m apart."""
    if layout == "inside":
        return "car" if (i // 4 + i % 4) % 2 else "pedestrian"
    if layout == "inside missing":
        return "car" if (i // 5 + i % 5) % 2 else "pedestrian"
    return "pedestrian" if i % 3 else "car"


#: The model car's wheelbase (specs/model_car.rv): the yaw rate of the synthetic drive's steering.
WHEELBASE = 0.36


def _ego_motion(t: float) -> tuple[float, float]:
    """The synthetic drive's speed (m/s) and steering angle (rad) at ``t`` seconds."""
    return 0.8 + 0.2 * np.sin(t), 0.1 * np.sin(t / 3)


def synthetic_drive(n_lists: int, per_list: int, seed: int = 7, layout: str = "scene", velocities: bool = False) -> list[dict]:
    """The objects keep their place in the vehicle frame while the car drives (they move with it).
    ``velocities``: each object also gives its velocity over ground (vx, vy in the vehicle frame,
    as a tracker would), so that time alignment predicts it where it is; without, alignment takes
    the objects for standing still and moves an older list by the car's motion."""
    rng = np.random.default_rng(seed)
    spacing = SPACING[layout]
    events: list[tuple[float, int, dict]] = []
    duration = n_lists / 40.0
    for k in range(int(duration * 50)):
        t = round(k / 50, 4)
        speed, steering = _ego_motion(t)
        events.append((t, 0, {"kind": "ego", "t": t, "speed": round(float(speed), 3), "steering_angle": round(float(steering), 3)}))
    n_inside = int(per_list * INSIDE[layout])
    if INSIDE[layout] < 1:
        truth_inside = [(0.75 + spacing * (i // 3), spacing * (i % 3 - 1)) for i in range(n_inside)]
    elif layout == "inside":  # rows of four across the focus zone
        truth_inside = [(0.95 + spacing * (i // 4), spacing * (i % 4 - 1.5)) for i in range(n_inside)]
    elif layout == "inside missing":  # rows of five, 0.09 m deep: 50 objects fill the focus zone
        truth_inside = [(0.95 + 0.09 * (i // 5), spacing * (i % 5 - 2)) for i in range(n_inside)]
    else:  # a crowd: rows of four, 0.067 m x 0.1 m apart
        truth_inside = [(1.0 + spacing * (i // 4) / 1.5, spacing * (i % 4 - 1.5)) for i in range(n_inside)]
    for source, rate, order in (("camera", 30.0, 1), ("lidar", 10.0, 2)):
        for seq in range(int(duration * rate)):
            t = round(seq / rate + 0.003 * order, 4)
            speed, steering = _ego_motion(t)
            yaw_rate = speed * np.tan(steering) / WHEELBASE
            objs = []
            for i in range(per_list):
                if layout == "inside missing" and source == "lidar" and i % 10 == 9:
                    continue  # a tenth of the objects: the lidar misses them
                if i < n_inside:
                    x, y = truth_inside[i]
                else:
                    x, y = 3.0 + 0.5 * i, -4.0 + 0.37 * i
                obj = {
                    "id": f"{source[0]}{i}",
                    "class": _class(i, layout),
                    "x": round(x + float(rng.normal(0, 0.01)), 4),
                    "y": round(y + float(rng.normal(0, 0.01)), 4),
                    "width": round(0.3 + float(rng.normal(0, 0.01)), 4),
                    "height": round(0.9 + float(rng.normal(0, 0.01)), 4),
                    "confidence": round(float(rng.uniform(0.5, 0.99)), 3),
                }
                if velocities:  # a point fixed in the vehicle frame moves over ground at (v - w y, w x)
                    obj["vx"] = round(float(speed - yaw_rate * obj["y"]), 4)
                    obj["vy"] = round(float(yaw_rate * obj["x"]), 4)
                objs.append(obj)
            events.append((t, order, {"kind": "objects", "source": source, "t": t, "seq": seq, "objects": objs}))
    events.sort(key=lambda e: (e[0], e[1]))
    return [e[2] for e in events]


def bench_size(per_list: int, n_lists: int, workdir: Path, layout: str = "scene") -> dict:
    events = synthetic_drive(n_lists, per_list, layout=layout)
    path = workdir / f"drive_{per_list}.jsonl"
    path.write_text("".join(json.dumps(e) + "\n" for e in events))
    n_objects = sum(e["kind"] == "objects" for e in events)
    spec = rvmon.load_spec(SPEC)

    # throughput: parse -> verdicts -> file, both engines as `rvmon run` runs them (interleaved, best of three each):
    # "stream": one process; "batch": the file in pieces on every core (rvmon.fleet.parallel_replay)
    best = {"stream": float("inf"), "batch": float("inf")}
    outputs = {}
    jobs = default_jobs(path)
    cpu = {"stream": float("inf"), "batch": float("inf")}  # processor seconds, the workers' included
    for _ in range(3):
        for engine in best:
            start, start_cpu = time.perf_counter(), _cpu_seconds()
            with open(workdir / f"out_{engine}.jsonl", "wb") as out:
                if engine == "stream":
                    write_records(replay(rvmon.compile(spec), read_events(path), Summary()), out)
                else:
                    replay_file(spec, path, out, jobs)
            best[engine] = min(best[engine], time.perf_counter() - start)
            cpu[engine] = min(cpu[engine], _cpu_seconds() - start_cpu)
            outputs[engine] = (workdir / f"out_{engine}.jsonl").read_bytes()
    rate, batch_rate = n_objects / best["stream"], n_objects / best["batch"]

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
    ours = [json.loads(line)["verdict"] for line in outputs["stream"].decode().splitlines()]
    return {
        "objects_per_list": f"{per_list}" if layout == "scene" else f"{per_list} {layout}",
        "events_per_s": rate,
        "cpu_events_per_s": n_objects / cpu["stream"],
        "batch_events_per_s": batch_rate,
        "jobs": jobs,
        "batch_cpu_ratio": cpu["batch"] / cpu["stream"],
        "identical": outputs["batch"] == outputs["stream"],
        "p50_us": p50,
        "p99_us": p99,
        "naive_events_per_s": naive_rate,
        "ratio": rate / naive_rate,
        "agree": ours == naive_verdicts,
    }


def _stolen() -> tuple[int, int] | None:
    """(steal, busy) clock ticks of all cores so far, from /proc/stat (None where there is none): the
    time a hypervisor ran something else while this machine's cores had work, and all time with work."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError):
        return None
    if len(fields) != 8:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = fields
    return steal, user + nice + system + irq + softirq + steal


def _cpu_seconds() -> float:
    """Processor time of this process and of its finished children (the parallel replay's workers)."""
    t = os.times()  # its children's in clock ticks; this process's to the nanosecond
    return time.process_time() + t.children_user + t.children_system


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


#: The issue's targets (object lists per second, streaming, file to file) by layout.
TARGETS = {"20": 30_000, "20 inside": 15_000, "50 inside missing": 5_000, "20 inside crowd": 8_000}
#: And a file's, in pieces on every core (rvmon run's default).
BATCH_TARGETS = {"20 inside": 40_000}


#: The model car's camera for the 2.5D rows: 300 px focal length, 1280 x 720 px, 0.30 m ahead of the rear axle, 0.20 m up.
CAMERA = {"fx": 300.0, "fy": 300.0, "cx": 640.0, "cy": 360.0, "x": 0.30, "y": 0.0, "z": 0.20}
CAMERA_SECTION = (
    "cameras:\n  camera front: focal lengths 300 px and 300 px, principal point 640 px and 360 px, image 1280 px by 720 px,\n"
    "    mounted at 0.30 m, 0.00 m, 0.20 m, yaw 0 deg, pitch 0 deg, roll 0 deg\n"
)


def as_boxes(event: dict) -> dict:
    """A camera list of the synthetic drive as the 2.5D detector would give it: boxes at the object's depth."""
    boxes = []
    for o in event["objects"]:
        depth = o["x"] - CAMERA["x"]
        u = CAMERA["cx"] + CAMERA["fx"] * -(o["y"] - CAMERA["y"]) / depth
        w, h = o["width"] * CAMERA["fx"] / depth, o["height"] * CAMERA["fy"] / depth
        box = {"left": u - w / 2, "top": CAMERA["cy"] - h / 2, "width": w, "height": h}
        boxes.append({"id": o["id"], "class": o["class"], "box": box, "depth": depth, "confidence": o["confidence"]})
    return {k: v for k, v in event.items() if k != "objects"} | {"boxes": boxes}


def bench_alignment(n_lists: int, workdir: Path, per_list: int = 20, velocities: bool = True, rounds: int = 21) -> dict[str, dict]:
    """Time per object list on the all-inside drive: bird's-eye lists, with time alignment, and 2.5D
    camera boxes with alignment (the same objects; only the camera's form and the spec differ).

    Measured in paired rounds: each round runs the three configurations back to back (in alternating
    order, the first one again at the end) and takes each one's time beside the bird's-eye time of
    the same round; the figure is the median of those ratios over ``rounds``, with its quartiles.
    This machine's speed drifts by 30 % and more within minutes, so minima taken at different moments
    compare moments, not configurations; configurations run a second apart see the same machine.

    ``velocities``: the objects give their velocities (see synthetic_drive), so alignment puts the
    older list where the newer one sees the objects. Without, alignment moves the older list by the
    car's motion (0.1 m at most) and a quarter of the comparisons find a second compatible partner
    for some object: the cost of the exact assignment, beside what alignment itself costs.
    """
    text = SPEC.read_text(encoding="utf-8")
    ego = "  ego state, stale after 200 ms\n"
    clause = "  lists are aligned to the evaluation time by the ego motion\n"
    aligned = text.replace(ego, ego + clause)
    boxes = aligned.replace("sources:\n", CAMERA_SECTION + "sources:\n").replace(
        "  camera object list, stale after 100 ms\n", "  camera image boxes with depth from camera front, stale after 100 ms\n"
    )
    events = synthetic_drive(n_lists, per_list, layout="inside", velocities=velocities)
    drives = {"plain": events, "aligned": events, "2.5D aligned": [as_boxes(e) if e.get("source") == "camera" else e for e in events]}
    specs = {"plain": text, "aligned": aligned, "2.5D aligned": boxes}
    n_objects = sum(e["kind"] == "objects" for e in events)
    paths = {}
    for name, drive in drives.items():
        paths[name] = workdir / f"drive_{name.replace(' ', '_')}.jsonl"
        paths[name].write_text("".join(json.dumps(e) + "\n" for e in drive))
    compiled = {name: rvmon.parse_spec(spec_text, f"{name}.rv") for name, spec_text in specs.items()}

    def seconds(name: str) -> float:
        monitor = rvmon.compile(compiled[name])
        start = time.perf_counter()
        with open(workdir / "out_aligned.jsonl", "wb") as out:
            write_records(replay(monitor, read_events(paths[name]), Summary()), out)
        return time.perf_counter() - start

    names = list(specs)
    for name in names:  # warm-up: imports, caches
        seconds(name)
    ratios: dict[str, list[float]] = {name: [] for name in names[1:]}
    plain_times = []
    for round_ in range(rounds):
        order = [*names, names[0]] if round_ % 2 == 0 else [*reversed(names), names[-1]]
        times: dict[str, list[float]] = {}
        for name in order:
            times.setdefault(name, []).append(seconds(name))
        plain = statistics.mean(times["plain"])
        plain_times.append(plain)
        for name in ratios:
            ratios[name].append(statistics.mean(times[name]) / plain)
    result = {"plain": {"lists_per_s": n_objects / statistics.median(plain_times)}}
    for name, values in ratios.items():
        low, median, high = statistics.quantiles(values, n=4)
        result[name] = {"slower": median - 1, "quartiles": (low - 1, high - 1), "lists_per_s": result["plain"]["lists_per_s"] / median}
    return result


def bench_long_drive(n_lists: int, workdir: Path, rounds: int = 3) -> dict:
    """The whole ``rvmon run`` process over a long drive of 20 all inside, as a user runs it on a file:
    ``--jobs 1`` (one process) beside the default (in pieces on every core),
    interleaved, best of ``rounds`` each; their outputs must be the same bytes."""
    path = workdir / "long_drive.jsonl"
    path.write_text("".join(json.dumps(e) + "\n" for e in synthetic_drive(n_lists, 20, layout="inside")))
    best = {"stream": float("inf"), "batch": float("inf")}
    cpu = dict(best)
    outputs = {}
    for _ in range(rounds):
        for engine in best:
            out = workdir / f"long_{engine}.jsonl"
            one_process = ["--jobs", "1"] if engine == "stream" else []
            command = [sys.executable, "-m", "rvmon", "run", str(SPEC), str(path), "-o", str(out), *one_process]
            start, start_cpu = time.perf_counter(), _cpu_seconds()
            subprocess.run(command, check=True, capture_output=True)
            best[engine] = min(best[engine], time.perf_counter() - start)
            cpu[engine] = min(cpu[engine], _cpu_seconds() - start_cpu)
            outputs[engine] = out.read_bytes()
    return {
        "lists": n_lists,
        "megabytes": path.stat().st_size / 1e6,
        "jobs": default_jobs(path),
        "stream": n_lists / best["stream"],
        "stream_cpu": n_lists / cpu["stream"],
        "batch": n_lists / best["batch"],
        "identical": outputs["stream"] == outputs["batch"],
    }


def bench_check(repeats: int = 5) -> float:
    """Seconds of the whole `rvmon check specs/model_car.rv` process (best of ``repeats``), as an installed
    rvmon runs: with its bytecode cached (a first run writes the cache, even where the environment says not to)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    command = [sys.executable, "-m", "rvmon", "check", str(SPEC)]
    subprocess.run(command, check=True, capture_output=True, env=env)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True, env=env)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--events", type=int, default=4000, help="object-list events per drive")
    parser.add_argument("--sizes", type=int, nargs="+", default=[0, 5, 20, 50])
    parser.add_argument("--crowd", type=int, nargs="*", default=[20], help="sizes to repeat with the crowd layout")
    parser.add_argument("--inside", type=int, nargs="*", default=[20], help="sizes to repeat with every object inside the ROI")
    parser.add_argument("--long", type=int, default=20_000, help="object lists of the long drive (whole rvmon run processes; 0: none)")
    args = parser.parse_args()
    print(f"rvmon {rvmon.__version__}, {os.cpu_count()} cores, {args.events} object-list events per drive")
    header = (
        f"{'objects/list':>18} {'stream/s':>9} {'cpu/s':>7} {'batch/s':>9} {'jobs':>4} {'p50 us':>7} {'p99 us':>7} "
        f"{'naive/s':>8} {'ratio':>6} {'target':>7} {'of it':>6} agree same-bytes"
    )
    print(header)
    stolen_before = _stolen()
    batch_line = ""
    with tempfile.TemporaryDirectory() as tmp:
        runs = [(s, "scene") for s in args.sizes] + [(s, "crowd") for s in args.crowd]
        runs += [(s, "inside") for s in args.inside] + [(s, "inside crowd") for s in args.inside] + [(50, "inside missing")]
        for size, layout in runs:
            r = bench_size(size, args.events, Path(tmp), layout)
            target = TARGETS.get(r["objects_per_list"])
            share = f"{r['events_per_s'] / target:>5.0%}" if target else f"{'':>5}"
            print(
                f"{r['objects_per_list']:>18} {r['events_per_s']:>9.0f} {r['cpu_events_per_s']:>7.0f} {r['batch_events_per_s']:>9.0f} "
                f"{r['jobs']:>4} {r['p50_us']:>7.1f} {r['p99_us']:>7.1f} {r['naive_events_per_s']:>8.0f} {r['ratio']:>5.1f}x "
                f"{target or '':>7} {share} {r['agree']} {r['identical']}"
            )
            if r["objects_per_list"] in BATCH_TARGETS:
                batch_target = BATCH_TARGETS[r["objects_per_list"]]
                batch_line = f"in pieces at {r['objects_per_list']}: {r['batch_events_per_s']:.0f} lists/s on {r['jobs']} processes"
                batch_line += f", {r['batch_events_per_s'] / batch_target:.0%} of the target {batch_target}"
                batch_line += f"; processor time {r['batch_cpu_ratio'] - 1:+.0%} beside one process's"
        print(batch_line)
        if args.long:
            r = bench_long_drive(args.long, Path(tmp))
            target = BATCH_TARGETS["20 inside"]
            print(
                f"long drive, 20 all inside, {r['lists']} lists ({r['megabytes']:.0f} MB), whole rvmon run process: "
                f"streaming {r['stream']:.0f} lists/s ({r['stream_cpu']:.0f} per processor second), "
                f"in pieces {r['batch']:.0f} lists/s on {r['jobs']} processes "
                f"({r['batch'] / r['stream']:.2f}x; {r['batch'] / target:.0%} of the target {target}); same bytes: {r['identical']}"
            )
        for velocities, given in ((True, "velocities given"), (False, "no velocities")):
            rates = bench_alignment(max(1000, args.events // 4), Path(tmp), velocities=velocities)
            plain = rates["plain"]["lists_per_s"]
            for name in ("aligned", "2.5D aligned"):
                r = rates[name]
                low, high = r["quartiles"]
                target = "; target at most +25%" if velocities else "; the matching is harder, see bench_alignment"
                print(
                    f"20 all inside, {given}, {name}: {r['lists_per_s']:.0f} lists/s, {r['slower']:+.0%} time per list "
                    f"beside {plain:.0f} (median of paired rounds, quartiles {low:+.0%} to {high:+.0%}{target})"
                )
        worst = bench_worst_list()
    milliseconds = worst["seconds"] * 1000
    print(f"worst list at the default limit: {worst['size']} objects, every pair compatible: {milliseconds:.0f} ms ({worst['verdict']})")
    print(f"rvmon check specs/model_car.rv, whole process: {bench_check():.2f} s (target < 0.30 s)")
    stolen_after = _stolen()
    if stolen_before is not None and stolen_after is not None and stolen_after[1] > stolen_before[1]:
        share = (stolen_after[0] - stolen_before[0]) / (stolen_after[1] - stolen_before[1])
        print(f"the hypervisor took {share:.1%} of the cores' busy time during the run (steal): the wall-clock figures move with it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
