"""2.5D cameras over ROS 2: Detection2DArray boxes with depth, CameraInfo checked against the spec."""

from __future__ import annotations

import msgspec
import pytest

from rvmon.dsl import SpecError, ir, load_spec
from rvmon.io.ros.binding import load_binding
from rvmon.io.ros.convert import CAMERA_INFO, VISION_2D, VISION_DETECTIONS
from rvmon.io.ros.drive import open_drive
from rvmon.io.ros.encode import Outgoing, Publisher, camera_info, encode_drive
from rvmon.io.ros.types import build_typestore
from rvmon.monitor.events import ObjectsEvent

from .conftest import SPECS
from .helpers import rvmon_cli
from .ros_helpers import ODOM, RECORDINGS, SCENARIOS, STEER, bag, rejections, run_jsonl, run_recording, verdicts, write_binding

SPEC = SPECS / "passenger_car.rv"
BINDING = SPECS / "passenger_car.binding.yaml"
FRONT = load_spec(SPEC).camera("front")
CAMERA = Publisher("/perception/camera/front/detections", VISION_2D, "camera_front", latency_ns=30_000_000)
INFO = Publisher("/sensing/camera/front/camera_info", CAMERA_INFO, "camera_front", latency_ns=30_000_000)
LIDAR = Publisher("/perception/lidar/objects", "autoware_perception_msgs/msg/DetectedObjects", "base_link", latency_ns=80_000_000)


def highway_events(until_s: float = 2.0) -> list:
    from .ros_helpers import events_of

    return [e for e in events_of("highway") if e.t_ns < until_s * 1e9]


def recording(tmp_path, events, camera=FRONT, name="drive"):
    store = build_typestore()
    messages = encode_drive(store, events, {"camera": CAMERA, "lidar": LIDAR}, ODOM, STEER, {"camera": (INFO, camera)})
    return bag(tmp_path, messages, name=name)


def test_the_shipped_highway_recording_gives_the_verdicts_of_its_json_lines_log():
    records, summary = run_recording(RECORDINGS / "highway.mcap", BINDING, SPEC)
    expected = verdicts(run_jsonl(SCENARIOS / "highway.jsonl", SPEC))
    assert verdicts(records) == expected and len(expected) > 700
    assert summary.rejected == 0 and summary.calibrations > 500  # one CameraInfo per image, each checked


def test_its_lidar_arrives_late_and_the_reorder_window_restores_sensing_order():
    from rvmon.io.ros.recording import open_recording

    recording_ = open_recording(RECORDINGS / "highway.mcap")
    raw = [m for m in recording_.messages({"/perception/lidar/objects"})]
    store = build_typestore()
    stamps = [store.deserialize_cdr(m.data, "autoware_perception_msgs/msg/DetectedObjects").header.stamp for m in raw[:5]]
    assert [m.log_ns - (s.sec * 10**9 + s.nanosec) for m, s in zip(raw, stamps, strict=False)] == [80_000_000] * 5


def test_a_camera_info_that_disagrees_with_the_spec_is_a_located_error_before_any_verdict(tmp_path):
    path = recording(tmp_path, highway_events(0.5), ir.replace(FRONT, fx=1390.0))
    with pytest.raises(SpecError) as caught:
        open_drive(path, load_spec(SPEC), load_binding(BINDING))
    message = str(caught.value)
    assert "/sensing/camera/front/camera_info" in message and "fx 1390 px (spec: 1400 px)" in message
    result = rvmon_cli("run", str(SPEC), str(path), "--binding", str(BINDING), "-o", str(tmp_path / "out.jsonl"))
    assert result.returncode == 2 and "camera calibration disagrees" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out.jsonl").exists() or (tmp_path / "out.jsonl").read_text() == ""


def test_a_camera_info_within_half_a_pixel_agrees(tmp_path):
    path = recording(tmp_path, highway_events(0.5), ir.replace(FRONT, fx=1400.4, cy=539.6))
    records, summary = run_recording(path, BINDING, SPEC)
    assert summary.rejected == 0 and verdicts(records)


def test_a_later_disagreeing_camera_info_is_rejected_with_the_reason(tmp_path):
    store = build_typestore()
    events = highway_events(0.5)
    good = encode_drive(store, events, {"camera": CAMERA, "lidar": LIDAR}, ODOM, STEER, {"camera": (INFO, FRONT)})
    late_ns = good[-1].log_ns + 1
    wrong = camera_info(store, late_ns, "camera_front", ir.replace(FRONT, width=1280.0))
    path = bag(tmp_path, [*good, Outgoing(INFO.topic, CAMERA_INFO, late_ns, bytes(store.serialize_cdr(wrong, CAMERA_INFO)))])
    records, _ = run_recording(path, BINDING, SPEC)
    (rejected,) = rejections(records)
    assert "image 1280 x 1080 px (spec: 1920 x 1080 px)" in rejected.reason


def boxes_event(**changes) -> ObjectsEvent:
    event = next(e for e in highway_events() if isinstance(e, ObjectsEvent) and e.boxes)
    first = event.boxes[0]
    detection = msgspec.structs.replace(first, **{k: v for k, v in changes.items() if k != "box"})
    if "box" in changes:
        detection = msgspec.structs.replace(detection, box=msgspec.structs.replace(first.box, **changes["box"]))
    return msgspec.structs.replace(event, boxes=[detection, *event.boxes[1:]])


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({"depth": -2.0}, "detections.0.results.pose.pose.position.z: the depth must be a positive distance"),
        ({"box": {"width": 0.0}}, "detections.0.bbox: a box needs a positive size"),
        ({"confidence": 1.5}, "a confidence must lie in [0, 1]"),
        ({"box": {"left": 1900.0}}, "leaves the 1920 x 1080 px image of camera front"),
    ],
)
def test_bad_2d_detections_are_rejected_never_consistent(tmp_path, changes, reason):
    events = [e for e in highway_events(0.3) if not (isinstance(e, ObjectsEvent) and e.boxes)]
    bad = boxes_event(**changes)
    path = recording(tmp_path, sorted([*events, bad], key=lambda e: e.t_ns))
    records, _ = run_recording(path, BINDING, SPEC)
    assert [r.reason for r in rejections(records)] and reason in rejections(records)[0].reason
    assert not [r for r in records if getattr(r, "trigger", {}).get("source") == "camera" and r.t == bad.t_ns / 1e9]


def test_a_birds_eye_type_on_a_source_of_image_boxes_is_named(tmp_path):
    text = BINDING.read_text().replace("type: vision_msgs/msg/Detection2DArray", f"type: {VISION_DETECTIONS}")
    before, after = text.split("  /sensing/camera/front/camera_info:")[0], text.split("  /perception/lidar/objects:")[1]
    text = before + "  /perception/lidar/objects:" + after
    binding = write_binding(tmp_path, text)
    store = build_typestore()
    camera = Publisher(CAMERA.topic, VISION_DETECTIONS, "base_link")
    events = [
        ObjectsEvent(e.source, e.t_ns, [], e.seq) if isinstance(e, ObjectsEvent) and e.boxes is not None else e for e in highway_events(0.3)
    ]
    path = bag(tmp_path, encode_drive(store, events, {"camera": camera, "lidar": LIDAR}, ODOM, STEER))
    with pytest.raises(SpecError, match="gives image boxes with depth in the spec"):
        open_drive(path, load_spec(SPEC), load_binding(binding))
