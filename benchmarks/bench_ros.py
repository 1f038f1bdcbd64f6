"""Replay throughput from a ROS 2 recording (MCAP) beside the JSON Lines path, in the same run.

    python benchmarks/bench_ros.py [--events 4000] [--objects 20]

The synthetic drive of bench_monitor.py (camera 30 Hz, lidar 10 Hz, ego 50 Hz,
``--objects`` objects per list) is written twice: as JSON Lines, and as a bare
MCAP the way the model car's stack records it (camera as
vision_msgs/Detection3DArray, lidar as autoware_perception_msgs/DetectedObjects,
the ego state as Odometry plus SteeringReport, so twice the ego messages).
Each is replayed to a verdict file, best of three; the verdicts must agree.
The ratio compares the time to replay the same drive.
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
from rvmon.io.jsonl import read_events, write_records
from rvmon.io.replay import Summary, replay
from rvmon.io.ros.binding import load_binding
from rvmon.io.ros.convert import AUTOWARE_OBJECTS, ODOMETRY, STEERING_REPORT, VISION_DETECTIONS
from rvmon.io.ros.drive import open_drive
from rvmon.io.ros.encode import Publisher, encode_drive, write_rosbag
from rvmon.io.ros.types import build_typestore

BINDING = SPEC.with_name("model_car.binding.yaml")
PUBLISHERS = {
    "camera": Publisher("/perception/camera/detections", VISION_DETECTIONS, "camera_link", 25_000_000, offset_x=0.25),
    "lidar": Publisher("/perception/lidar/objects", AUTOWARE_OBJECTS, "base_link", 40_000_000),
}
ODOM = Publisher("/localization/kinematic_state", ODOMETRY, latency_ns=2_000_000)
STEER = Publisher("/vehicle/status/steering_status", STEERING_REPORT, latency_ns=2_000_000)


def _best(run, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--events", type=int, default=4000, help="object-list events per drive")
    parser.add_argument("--objects", type=int, default=20, help="objects per list")
    args = parser.parse_args()
    spec = rvmon.load_spec(SPEC)
    binding = load_binding(BINDING)
    events = synthetic_drive(args.events, args.objects)
    lists = sum(e["kind"] == "objects" for e in events)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        jsonl = work / "drive.jsonl"
        jsonl.write_text("".join(json.dumps(e) + "\n" for e in events))
        store = build_typestore()
        messages = encode_drive(store, [rvmon.parse_event(e) for e in events], PUBLISHERS, ODOM, STEER)
        write_rosbag(work / "bag", store, messages, "mcap")
        mcap = work / "bag" / "bag.mcap"

        def run_jsonl():
            with open(work / "a.jsonl", "wb") as out:
                write_records(replay(rvmon.compile(spec), read_events(jsonl), Summary()), out)

        def run_mcap():
            drive = open_drive(mcap, spec, binding)
            with open(work / "b.jsonl", "wb") as out:
                write_records(replay(rvmon.compile(spec), drive.items(), Summary(unit="messages")), out)

        t_jsonl, t_mcap = _best(run_jsonl), _best(run_mcap)
        verdicts = [[json.loads(line)["verdict"] for line in (work / name).read_text().splitlines()] for name in ("a.jsonl", "b.jsonl")]
        sizes = {"JSON Lines": jsonl.stat().st_size, "MCAP": mcap.stat().st_size}
    print(f"rvmon {rvmon.__version__}, {os.cpu_count()} cores, {lists} object lists of {args.objects} objects, {len(events)} events")
    print(f"{'input':>10} {'messages':>9} {'messages/s':>11} {'lists/s':>8} {'MB':>6}")
    for name, count, seconds in (("JSON Lines", len(events), t_jsonl), ("MCAP", len(messages), t_mcap)):
        print(f"{name:>10} {count:>9} {count / seconds:>11.0f} {lists / seconds:>8.0f} {sizes[name] / 1e6:>6.1f}")
    agree = verdicts[0] == verdicts[1]
    print(f"MCAP replays the drive at {t_jsonl / t_mcap:.2f}x the JSON Lines rate (target >= 0.5); verdicts agree: {agree}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
