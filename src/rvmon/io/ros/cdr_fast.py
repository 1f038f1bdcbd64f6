"""Fast CDR readers for the hot message types: only the fields the monitor needs.

``rosbags`` deserializes a 20-object ``DetectedObjects`` into a full object
tree (covariance matrices as numpy arrays included) in about 1 ms; the monitor
needs six numbers per object. These readers walk the CDR bytes of the
*shipped* message layouts (little-endian CDR as ROS 2 writes it, alignment
relative to the end of the 4-byte encapsulation header) and skip the rest, at
about a tenth of the time (see benchmarks/bench_ros.py).

They are used only when the message's definition is exactly the shipped one
(:func:`layouts_match`); any other layout goes through ``rosbags``. A
differential property test checks both paths on random messages.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

from rosbags.typesys.store import Typestore

_I32_U32 = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_F32 = struct.Struct("<f")
_F64 = struct.Struct("<d")
_F64X2 = struct.Struct("<dd")
_F64X3 = struct.Struct("<ddd")
_F64X4 = struct.Struct("<dddd")
_BBOX = struct.Struct("<10d")

# byte sizes of the skipped fixed-size blocks
_POSE_WITH_COVARIANCE = (3 + 4 + 36) * 8
_TWIST_WITH_COVARIANCE = (6 + 36) * 8
_POSE = (3 + 4) * 8


def object_velocity(twist_x: float, twist_y: float, qx: float, qy: float, qz: float, qw: float) -> tuple[float, float]:
    """An Autoware object's velocity in the message frame: its twist is in the object's own frame,
    so it is turned by the object's yaw (from its orientation quaternion)."""
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    cos, sin = math.cos(yaw), math.sin(yaw)
    return cos * twist_x - sin * twist_y, sin * twist_x + cos * twist_y


class CdrError(ValueError):
    """Bytes that do not hold a message of the expected type."""


@dataclass(frozen=True, slots=True)
class Detections:
    """What an object-list message says, before any rvmon interpretation.

    ``rows`` are (class key, confidence, x, y, width, height, id or None, vx, vy), the
    velocity over ground where the message gives one (else None); the
    class key is Autoware's integer label or a vision_msgs class_id string.
    ``problems`` name objects that cannot be used (no classification).
    """

    stamp_ns: int
    frame_id: str
    rows: list[tuple]
    problems: list[str]


#: Decoded strings (class ids, object ids) by their bytes: few distinct ones, seen millions of
#: times. Bounded: cleared when it grows past _MAX_STRINGS (ids of a long drive never repeat).
_STRINGS: dict[bytes, str] = {}
_MAX_STRINGS = 4096


def _cached_string(data: bytes, pos: int, size: int) -> str:
    raw = data[pos + 4 : pos + 3 + size]
    text = _STRINGS.get(raw)
    if text is None:
        if len(_STRINGS) >= _MAX_STRINGS:
            _STRINGS.clear()
        text = _STRINGS[raw] = _string_at(data, pos)[0]
    return text


def _string_at(data: bytes | memoryview, pos: int) -> tuple[str, int]:
    """A CDR string at ``pos`` (absolute, already 4-aligned relative to the payload): (text, next pos)."""
    (size,) = _U32.unpack_from(data, pos)
    end = pos + 4 + size
    if size == 0 or end > len(data):
        raise CdrError("a string runs past the end of the message")
    return bytes(data[pos + 4 : end - 1]).decode("utf-8"), end


def _a4(pos: int) -> int:
    # alignment relative to the payload start at byte 4: 4-alignment is absolute 4-alignment,
    # 8-alignment is absolute (pos - 4) % 8 == 0
    return (pos + 3) & -4


def _a8(pos: int) -> int:
    return ((pos - 4 + 7) & -8) + 4


def _check_header(data: bytes | memoryview) -> None:
    if len(data) < 12 or data[0] != 0 or data[1] != 1:  # CDR_LE; SteeringReport is the shortest (12 bytes)
        raise CdrError("not little-endian CDR (bad encapsulation header)")


def autoware_detections(data: bytes | memoryview) -> Detections:
    """``autoware_perception_msgs/msg/DetectedObjects``."""
    _check_header(data)
    u32, f32, f64x2, f64x3 = _U32.unpack_from, _F32.unpack_from, _F64X2.unpack_from, _F64X3.unpack_from
    try:
        sec, nanosec = _I32_U32.unpack_from(data, 4)
        frame_id, pos = _string_at(data, 12)
        pos = _a4(pos)
        (n,) = u32(data, pos)
        pos += 4
        if n * 700 > len(data) - pos:
            raise CdrError(f"a sequence of {n} objects runs past the end of the message")
        rows, problems = [], []
        for k in range(n):
            pos = _a4(pos) + 4  # existence_probability
            (n_class,) = u32(data, pos)
            pos += 4
            best_label, best_p = -1, -1.0
            for _ in range(n_class):
                label = data[pos]
                (p,) = f32(data, pos + 4)
                pos += 8
                if p > best_p:
                    best_label, best_p = label, p
            pos = _a8(pos)
            x, y = f64x2(data, pos)
            qx, qy, qz, qw = _F64X4.unpack_from(data, pos + 24)
            pos += _POSE_WITH_COVARIANCE + 2  # then has_position_covariance, orientation_availability
            pos = _a8(pos)
            twist_x, twist_y = f64x2(data, pos)
            has_twist = data[pos + _TWIST_WITH_COVARIANCE]
            pos += _TWIST_WITH_COVARIANCE + 3  # then has_twist, has_twist_covariance, shape.type
            pos = _a4(pos)
            (n_points,) = u32(data, pos)
            pos = _a8(pos + 4 + 12 * n_points)
            _, width, height = f64x3(data, pos)
            pos += 24
            if best_label < 0:
                problems.append(f"objects.{k}.classification: empty; an object needs at least one class")
            vx, vy = object_velocity(twist_x, twist_y, qx, qy, qz, qw) if has_twist else (None, None)
            rows.append((best_label, best_p, x, y, width, height, None, vx, vy))
    except (struct.error, IndexError, UnicodeDecodeError) as error:
        raise CdrError(f"truncated or malformed DetectedObjects ({error})") from None
    return Detections(sec * 1_000_000_000 + nanosec, frame_id, rows, problems)


def vision_detections(data: bytes | memoryview) -> Detections:
    """``vision_msgs/msg/Detection3DArray`` (vision_msgs 4.x)."""
    _check_header(data)
    data = bytes(data)
    u32, f64, bbox = _U32.unpack_from, _F64.unpack_from, _BBOX.unpack_from
    try:
        sec, nanosec = _I32_U32.unpack_from(data, 4)
        frame_id, pos = _string_at(data, 12)
        pos = (pos + 3) & -4
        (n,) = u32(data, pos)
        pos += 4
        if n * 100 > len(data) - pos:
            raise CdrError(f"a sequence of {n} detections runs past the end of the message")
        rows, problems = [], []
        for k in range(n):
            pos = ((pos + 3) & -4) + 8  # the detection's own header: its stamp, then its frame_id
            (size,) = u32(data, pos)
            pos = (pos + 7 + size) & -4
            (n_results,) = u32(data, pos)
            pos += 4
            best_class, best_score = None, -1.0
            for _ in range(n_results):
                pos = (pos + 3) & -4
                (size,) = u32(data, pos)
                class_id = _cached_string(data, pos, size)
                pos = ((pos + 7 + size) & -8) + 4  # 8-aligned relative to the payload
                (score,) = f64(data, pos)
                pos += 8 + _POSE_WITH_COVARIANCE
                if best_class is None or score > best_score:
                    best_class, best_score = class_id, score
            pos = ((pos + 3) & -8) + 4
            x, y, _, _, _, _, _, _, width, height = bbox(data, pos)  # bbox.center (Pose), bbox.size (Vector3)
            pos += 80
            (size,) = u32(data, pos)
            det_id = _cached_string(data, pos, size) if size > 1 else None
            pos += 4 + size
            if best_class is None:
                problems.append(f"detections.{k}.results: empty; a detection needs at least one hypothesis")
            rows.append((best_class, best_score, x, y, width, height, det_id, None, None))
    except (struct.error, IndexError, UnicodeDecodeError) as error:
        raise CdrError(f"truncated or malformed Detection3DArray ({error})") from None
    return Detections(sec * 1_000_000_000 + nanosec, frame_id, rows, problems)


def odometry_speed(data: bytes | memoryview) -> tuple[int, float, float]:
    """(stamp, twist.twist.linear.x, twist.twist.angular.z) of ``nav_msgs/msg/Odometry``."""
    _check_header(data)
    u32 = _U32.unpack_from
    try:
        sec, nanosec = _I32_U32.unpack_from(data, 4)
        (size,) = u32(data, 12)  # header.frame_id
        pos = _a4(16 + size)
        (size,) = u32(data, pos)  # child_frame_id
        pos = _a8(_a8(pos + 4 + size) + _POSE_WITH_COVARIANCE)
        (speed,) = _F64.unpack_from(data, pos)
        (yaw_rate,) = _F64.unpack_from(data, pos + 5 * 8)  # linear x, y, z, angular x, y, z
    except struct.error as error:
        raise CdrError(f"truncated or malformed Odometry ({error})") from None
    return sec * 1_000_000_000 + nanosec, speed, yaw_rate


def steering_angle(data: bytes | memoryview) -> tuple[int, float]:
    """(stamp, steering_tire_angle) of ``autoware_vehicle_msgs/msg/SteeringReport``."""
    _check_header(data)
    try:
        sec, nanosec = _I32_U32.unpack_from(data, 4)
        (angle,) = _F32.unpack_from(data, 12)
    except struct.error as error:
        raise CdrError(f"truncated or malformed SteeringReport ({error})") from None
    return sec * 1_000_000_000 + nanosec, angle


OBJECT_READERS: dict[str, Callable[[bytes | memoryview], Detections]] = {
    "autoware_perception_msgs/msg/DetectedObjects": autoware_detections,
    "vision_msgs/msg/Detection3DArray": vision_detections,
}
#: msgtype -> (the ego quantities it carries, a reader of (stamp, *their values)).
EGO_READERS: dict[str, tuple[tuple[str, ...], Callable[[bytes | memoryview], tuple]]] = {
    "nav_msgs/msg/Odometry": (("speed", "yaw_rate"), odometry_speed),
    "autoware_vehicle_msgs/msg/SteeringReport": (("steering_angle",), steering_angle),
}


def layouts_match(store: Typestore, msgtype: str, reference: Typestore) -> bool:
    """The type's definition (and every nested one) is the same in ``store`` as in ``reference``."""
    seen: set[str] = set()
    pending = [msgtype]
    while pending:
        name = pending.pop()
        if name in seen:
            continue
        seen.add(name)
        if name not in store.fielddefs or name not in reference.fielddefs:
            return False
        mine, theirs = store.fielddefs[name][1], reference.fielddefs[name][1]
        if mine != theirs:
            return False
        pending.extend(_nested(mine))
    return True


def _nested(fields) -> list[str]:
    from rosbags.typesys.base import Nodetype

    out = []
    for _, (nodetype, detail) in fields:
        if nodetype == Nodetype.NAME:
            out.append(detail)
        elif nodetype in (Nodetype.ARRAY, Nodetype.SEQUENCE) and detail[0][0] == Nodetype.NAME:
            out.append(detail[0][1])
    return out
