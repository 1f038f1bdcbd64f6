"""Generate the shipped ROS 2 recordings in specs/recordings/ from the scenario logs.

Each JSON Lines scenario in specs/scenarios/ becomes a bare MCAP file holding
what the model car's ROS 2 stack would have recorded (topics as in
specs/model_car.binding.yaml): the camera as vision_msgs/Detection3DArray in
its own frame, the lidar as autoware_perception_msgs/DetectedObjects (as
vision_msgs where Autoware has no class for the object, TS 3's traffic light),
the ego state as Odometry plus SteeringReport. Messages are logged after a
pipeline latency, so log order differs from stamp order.

The passenger car's highway drive (specs/scenarios/highway.jsonl, for
specs/passenger_car.rv and its binding) becomes highway.mcap: the 2.5D camera
as vision_msgs/Detection2DArray with a sensor_msgs/CameraInfo per image, the
lidar as DetectedObjects with each object's velocity, delivered 80 ms after
sensing (the camera 30 ms), the ego state as Odometry with its yaw rate.

    python tools/make_recordings.py            # rewrite the files
    python tools/make_recordings.py --check    # fail if the files' messages differ
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from rvmon.dsl import load_spec
from rvmon.io.jsonl import read_events
from rvmon.io.ros.convert import AUTOWARE_OBJECTS, CAMERA_INFO, ODOMETRY, STEERING_REPORT, VISION_2D, VISION_DETECTIONS
from rvmon.io.ros.encode import Outgoing, Publisher, encode_drive, write_rosbag
from rvmon.io.ros.recording import open_recording
from rvmon.io.ros.types import build_typestore
from rvmon.monitor.markers import LocatedEvent

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "specs" / "scenarios"
OUT = ROOT / "specs" / "recordings"
NAMES = ["ts1_pedestrian_outside_roi", "ts2_pedestrian_inside_roi", "ts3_traffic_light_inside_roi", "moving_vehicle", "highway"]

CAMERA = Publisher("/perception/camera/detections", VISION_DETECTIONS, "camera_link", latency_ns=25_000_000, offset_x=0.25)
LIDAR = Publisher("/perception/lidar/objects", AUTOWARE_OBJECTS, "base_link", latency_ns=40_000_000)
LIDAR_VISION = Publisher("/perception/lidar/objects", VISION_DETECTIONS, "base_link", latency_ns=40_000_000)
ODOM = Publisher("/localization/kinematic_state", ODOMETRY, latency_ns=2_000_000)
STEER = Publisher("/vehicle/status/steering_status", STEERING_REPORT, latency_ns=2_000_000)


FRONT_CAMERA = Publisher("/perception/camera/front/detections", VISION_2D, "camera_front", latency_ns=30_000_000)
FRONT_INFO = Publisher("/sensing/camera/front/camera_info", CAMERA_INFO, "camera_front", latency_ns=30_000_000)
ROAD_LIDAR = Publisher("/perception/lidar/objects", AUTOWARE_OBJECTS, "base_link", latency_ns=80_000_000)


def messages(name: str) -> list[Outgoing]:
    store = build_typestore()
    events = [item.event for item in read_events(SCENARIOS / f"{name}.jsonl") if isinstance(item, LocatedEvent)]
    if name == "highway":
        camera = load_spec(ROOT / "specs" / "passenger_car.rv").camera("front")
        publishers = {"camera": FRONT_CAMERA, "lidar": ROAD_LIDAR}
        return encode_drive(store, events, publishers, ODOM, STEER, {"camera": (FRONT_INFO, camera)})
    lidar = LIDAR_VISION if name.startswith("ts3") else LIDAR
    return encode_drive(store, events, {"camera": CAMERA, "lidar": lidar}, ODOM, STEER)


def write(name: str, target: Path, storage: str = "mcap") -> None:
    """Write one scenario as a bare .mcap file (or, for sqlite3, a rosbag2 directory)."""
    store = build_typestore()
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / name
        write_rosbag(bag, store, messages(name), storage)
        if storage == "mcap":
            shutil.copyfile(bag / f"{name}.mcap", target)
        else:
            shutil.copytree(bag, target)


def _content(path: Path) -> list[tuple[str, int, bytes]]:
    recording = open_recording(path)
    return [(m.topic, m.log_ns, bytes(m.data)) for m in recording.messages(set(recording.topics))]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only compare with the files on disk (message by message)")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    stale = []
    for name in NAMES:
        path = OUT / f"{name}.mcap"
        if args.check:
            expected = [(m.topic, m.log_ns, m.data) for m in messages(name)]
            if not path.is_file() or _content(path) != expected:
                stale.append(path.name)
        else:
            write(name, path)
    if stale:
        print("out of date: " + ", ".join(stale), file=sys.stderr)
        return 1
    if args.check:
        print(f"make_recordings: {len(NAMES)} files fresh")
    return 0


if __name__ == "__main__":
    sys.exit(main())
