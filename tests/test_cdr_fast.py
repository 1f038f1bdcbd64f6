"""The fast CDR readers agree with rosbags' full deserialization on random messages."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rvmon.io.ros.cdr_fast import CdrError, autoware_detections, layouts_match, odometry_speed, steering_angle, vision_detections
from rvmon.io.ros.convert import AUTOWARE_OBJECTS, ODOMETRY, STEERING_REPORT, VISION_DETECTIONS, autoware_rows, vision_rows
from rvmon.io.ros.types import build_typestore

STORE = build_typestore()
T = STORE.types
numbers = st.floats(allow_nan=True, allow_infinity=True, width=64)
f32 = st.floats(allow_nan=False, width=32)
text = st.text(alphabet="abcdefghij_/0123456789", max_size=9)


def _header(sec, nanosec, frame):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame)


def _pose(x, y, yaw: float = 0.0):
    orientation = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.5), orientation=orientation)


def _cov(seed: float):
    return np.full(36, seed)


@st.composite
def autoware_messages(draw):
    objects = []
    for _ in range(draw(st.integers(0, 4))):
        classes = [
            T["autoware_perception_msgs/msg/ObjectClassification"](label=draw(st.integers(0, 11)), probability=draw(f32))
            for _ in range(draw(st.integers(0, 3)))
        ]
        kinematics = T["autoware_perception_msgs/msg/DetectedObjectKinematics"](
            pose_with_covariance=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=_pose(draw(numbers), draw(numbers), draw(st.floats(-4, 4))), covariance=_cov(1.5)
            ),
            has_position_covariance=draw(st.booleans()),
            orientation_availability=draw(st.integers(0, 2)),
            twist_with_covariance=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](
                    linear=T["geometry_msgs/msg/Vector3"](x=draw(numbers), y=draw(numbers), z=3.0),
                    angular=T["geometry_msgs/msg/Vector3"](x=4.0, y=5.0, z=6.0),
                ),
                covariance=_cov(2.5),
            ),
            has_twist=draw(st.booleans()),
            has_twist_covariance=draw(st.booleans()),
        )
        points = [T["geometry_msgs/msg/Point32"](x=1.0, y=2.0, z=3.0) for _ in range(draw(st.integers(0, 3)))]
        shape = T["autoware_perception_msgs/msg/Shape"](
            type=draw(st.integers(0, 2)),
            footprint=T["geometry_msgs/msg/Polygon"](points=points),
            dimensions=T["geometry_msgs/msg/Vector3"](x=draw(numbers), y=draw(numbers), z=draw(numbers)),
        )
        objects.append(
            T["autoware_perception_msgs/msg/DetectedObject"](
                existence_probability=draw(f32), classification=classes, kinematics=kinematics, shape=shape
            )
        )
    header = _header(draw(st.integers(0, 2**31 - 1)), draw(st.integers(0, 999_999_999)), draw(text))
    return T[AUTOWARE_OBJECTS](header=header, objects=objects)


@st.composite
def vision_messages(draw):
    detections = []
    for _ in range(draw(st.integers(0, 4))):
        results = [
            T["vision_msgs/msg/ObjectHypothesisWithPose"](
                hypothesis=T["vision_msgs/msg/ObjectHypothesis"](class_id=draw(text), score=draw(numbers)),
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(0.1, 0.2), covariance=_cov(0.5)),
            )
            for _ in range(draw(st.integers(0, 3)))
        ]
        bbox = T["vision_msgs/msg/BoundingBox3D"](
            center=_pose(draw(numbers), draw(numbers)),
            size=T["geometry_msgs/msg/Vector3"](x=draw(numbers), y=draw(numbers), z=draw(numbers)),
        )
        detections.append(T["vision_msgs/msg/Detection3D"](header=_header(1, 2, draw(text)), results=results, bbox=bbox, id=draw(text)))
    header = _header(draw(st.integers(0, 2**31 - 1)), draw(st.integers(0, 999_999_999)), draw(text))
    return T[VISION_DETECTIONS](header=header, detections=detections)


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return a == b


def _agree(fast, full) -> None:
    assert (fast.stamp_ns, fast.frame_id, fast.problems) == (full.stamp_ns, full.frame_id, full.problems)
    assert len(fast.rows) == len(full.rows)
    for r, s in zip(fast.rows, full.rows, strict=True):
        assert all(_same(x, y) for x, y in zip(r, s, strict=True)), (r, s)


@settings(max_examples=300, deadline=None)
@given(autoware_messages())
def test_autoware_reader_agrees_with_rosbags(msg):
    data = bytes(STORE.serialize_cdr(msg, AUTOWARE_OBJECTS))
    _agree(autoware_detections(data), autoware_rows(STORE.deserialize_cdr(data, AUTOWARE_OBJECTS)))


@settings(max_examples=300, deadline=None)
@given(vision_messages())
def test_vision_reader_agrees_with_rosbags(msg):
    data = bytes(STORE.serialize_cdr(msg, VISION_DETECTIONS))
    _agree(vision_detections(data), vision_rows(STORE.deserialize_cdr(data, VISION_DETECTIONS)))


@given(st.floats(allow_nan=False, width=64), st.floats(allow_nan=False, width=64), text, text, st.integers(0, 2**31 - 1))
def test_ego_readers_agree_with_rosbags(speed, yaw_rate, frame, child, sec):
    odo = T[ODOMETRY](
        header=_header(sec, 7, frame),
        child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(1.0, 2.0), covariance=_cov(3.0)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=speed, y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=yaw_rate),
            ),
            covariance=_cov(4.0),
        ),
    )
    assert odometry_speed(bytes(STORE.serialize_cdr(odo, ODOMETRY))) == (sec * 10**9 + 7, speed, yaw_rate)
    report = T[STEERING_REPORT](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=9), steering_tire_angle=0.25)
    assert steering_angle(bytes(STORE.serialize_cdr(report, STEERING_REPORT))) == (sec * 10**9 + 9, 0.25)


@given(autoware_messages(), st.integers(1, 400))
def test_a_cut_message_is_an_error_never_garbage(msg, cut):
    data = bytes(STORE.serialize_cdr(msg, AUTOWARE_OBJECTS))
    if cut >= len(data):
        return
    try:
        result = autoware_detections(data[:-cut])
    except CdrError:
        return
    # the cut removed only padding-free trailing bytes that the reader does not need: never fewer rows
    assert len(result.rows) == len(msg.objects)


def test_the_fast_path_only_applies_to_the_shipped_layouts():
    assert layouts_match(STORE, AUTOWARE_OBJECTS, build_typestore())
    other = build_typestore({VISION_DETECTIONS: ("msg", "std_msgs/Header header\nstring note\n")})
    assert not layouts_match(other, VISION_DETECTIONS, build_typestore())


def test_bad_encapsulation_is_rejected():
    with pytest.raises(CdrError, match="little-endian CDR"):
        autoware_detections(b"\x00\x00\x00\x00" + bytes(40))
