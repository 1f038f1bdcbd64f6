"""Shared helpers for the ROS 2 tests: recordings built from scenario logs with the real writers."""

from __future__ import annotations

import json
from pathlib import Path

from rvmon.dsl import load_spec
from rvmon.io.jsonl import read_events
from rvmon.io.replay import Summary, replay
from rvmon.io.ros.binding import load_binding
from rvmon.io.ros.convert import AUTOWARE_OBJECTS, ODOMETRY, STEERING_REPORT, VISION_DETECTIONS
from rvmon.io.ros.drive import open_drive
from rvmon.io.ros.encode import Outgoing, Publisher, encode_drive, write_rosbag
from rvmon.io.ros.types import build_typestore
from rvmon.monitor.engine import compile_spec
from rvmon.monitor.markers import LocatedEvent
from rvmon.monitor.records import Rejection, Verdict

from .conftest import MODEL_CAR, SPECS

BINDING = SPECS / "model_car.binding.yaml"
SCENARIOS = SPECS / "scenarios"
RECORDINGS = SPECS / "recordings"
CAMERA = Publisher("/perception/camera/detections", VISION_DETECTIONS, "camera_link", latency_ns=25_000_000, offset_x=0.25)
LIDAR = Publisher("/perception/lidar/objects", AUTOWARE_OBJECTS, "base_link", latency_ns=40_000_000)
ODOM = Publisher("/localization/kinematic_state", ODOMETRY, latency_ns=2_000_000)
STEER = Publisher("/vehicle/status/steering_status", STEERING_REPORT, latency_ns=2_000_000)


def events_of(name: str) -> list:
    return [item.event for item in read_events(SCENARIOS / f"{name}.jsonl") if isinstance(item, LocatedEvent)]


def outgoing(name: str, camera: Publisher = CAMERA, lidar: Publisher = LIDAR, events: list | None = None) -> list[Outgoing]:
    return encode_drive(build_typestore(), events_of(name) if events is None else events, {"camera": camera, "lidar": lidar}, ODOM, STEER)


def bag(tmp_path: Path, messages: list[Outgoing], storage: str = "mcap", name: str = "drive") -> Path:
    path = tmp_path / name
    write_rosbag(path, build_typestore(), messages, storage)
    return path


def bag_with_stores(tmp_path: Path, messages: list[Outgoing], store_of, name: str = "drive") -> Path:
    """A rosbag2 (mcap) directory whose connections take their definitions from ``store_of(message)``:
    for recordings that carry another layout than the shipped one."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    path = tmp_path / name
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for m in messages:
            if m.topic not in connections:
                connections[m.topic] = writer.add_connection(m.topic, m.msgtype, typestore=store_of(m))
            writer.write(connections[m.topic], m.log_ns, m.data)
    return path


def run_recording(path: Path, binding: Path = BINDING, spec: Path = MODEL_CAR) -> tuple[list, Summary]:
    parsed = load_spec(spec)
    monitor = compile_spec(parsed)
    summary = Summary(unit="messages")
    drive = open_drive(path, parsed, load_binding(binding))
    return list(replay(monitor, drive.items(), summary)), summary


def run_jsonl(path: Path, spec: Path = MODEL_CAR) -> list:
    return list(replay(compile_spec(load_spec(spec)), read_events(path), Summary()))


def verdicts(records: list) -> list[tuple]:
    return [(r.t, r.requirement, r.verdict.value) for r in records if isinstance(r, Verdict)]


def rejections(records: list) -> list[Rejection]:
    return [r for r in records if isinstance(r, Rejection)]


def write_binding(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "binding.yaml"
    path.write_text(text)
    return path


def json_lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]
