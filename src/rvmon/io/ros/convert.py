"""ROS 2 messages -> the core's events.

One converter per supported message type, chosen by the binding: object lists
from ``autoware_perception_msgs/msg/DetectedObjects`` and
``vision_msgs/msg/Detection3DArray``; parts of the ego state from
``nav_msgs/msg/Odometry``, ``geometry_msgs/msg/TwistStamped``,
``autoware_vehicle_msgs/msg/SteeringReport`` or any message whose fields the
binding names. Sensing time is always the message's own stamp
(``header.stamp``), never the time it was logged.

A message that cannot become an event raises :class:`ConversionError` with the
field path and value at fault: a non-finite number, a negative size, an object
without a classification, a frame the binding cannot transform.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import msgspec

from rvmon.events import ObjectsEvent
from rvmon.io.ros.binding import Binding, TopicBinding, Transform

AUTOWARE_OBJECTS = "autoware_perception_msgs/msg/DetectedObjects"
VISION_DETECTIONS = "vision_msgs/msg/Detection3DArray"
ODOMETRY = "nav_msgs/msg/Odometry"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
STEERING_REPORT = "autoware_vehicle_msgs/msg/SteeringReport"

#: Autoware's ObjectClassification label enum, by value, as spec class names.
AUTOWARE_LABELS = (
    "unknown", "car", "truck", "bus", "trailer", "motorcycle",
    "bicycle", "pedestrian", "animal", "hazard", "over_drivable", "under_drivable",
)  # fmt: skip

#: Default field paths of the ego quantities per known type.
EGO_FIELDS: dict[str, dict[str, str]] = {
    ODOMETRY: {"speed": "twist.twist.linear.x"},
    TWIST_STAMPED: {"speed": "twist.linear.x"},
    STEERING_REPORT: {"steering_angle": "steering_tire_angle", "stamp": "stamp"},
}
EGO_QUANTITIES = ("speed", "steering_angle", "acceleration")
OBJECT_TYPES = (AUTOWARE_OBJECTS, VISION_DETECTIONS)


class ConversionError(ValueError):
    """A message that cannot become an event; ``str()`` names the field and the problem."""


@dataclass(frozen=True, slots=True)
class EgoPart:
    """Some of the ego state at one stamp: a speed, a steering angle, or both."""

    stamp_ns: int
    values: dict[str, float]


@dataclass(frozen=True, slots=True)
class ObjectsPart:
    stamp_ns: int
    event: ObjectsEvent


Converted = EgoPart | ObjectsPart
Converter = Callable[[object, int], Converted]


def stamp_ns(stamp: object) -> int:
    """``builtin_interfaces/Time`` as integer nanoseconds (exact, no float detour)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec  # type: ignore[attr-defined]


def _finite(value: float, where: str) -> float:
    if not math.isfinite(value):
        raise ConversionError(f"{where}: must be a finite number (got {value!r})")
    return float(value)


def _size(value: float, where: str) -> float:
    value = _finite(value, where)
    if value < 0:
        raise ConversionError(f"{where}: a size cannot be negative (got {value!r})")
    return value


def _frame(frame_id: str, binding: Binding) -> Transform | None:
    """None for the vehicle frame itself, else the binding's static transform."""
    if frame_id == binding.vehicle_frame:
        return None
    transform = binding.transforms.get(frame_id)
    if transform is None:
        raise ConversionError(
            f"header.frame_id: objects are in frame '{frame_id}', not the vehicle frame '{binding.vehicle_frame}', "
            f"and the binding gives no static transform for it (add transforms: {frame_id}: {{x: .., y: .., yaw: ..}})"
        )
    return transform


def _placer(transform: Transform | None) -> Callable[[float, float], tuple[float, float]]:
    if transform is None:
        return lambda x, y: (x, y)
    c, s = math.cos(transform.yaw), math.sin(transform.yaw)
    tx, ty = transform.x, transform.y
    return lambda x, y: (tx + c * x - s * y, ty + s * x + c * y)


def _objects_event(source: str, t_ns: int, seq: int, objects: list[dict]) -> ObjectsEvent:
    try:
        return msgspec.convert({"source": source, "t": t_ns / 1e9, "seq": seq, "objects": objects}, ObjectsEvent, strict=True)
    except (msgspec.ValidationError, ValueError) as error:
        raise ConversionError(str(error).replace(" - at `$.", " at ").replace("`", "")) from None


def autoware_converter(entry: TopicBinding, binding: Binding) -> Converter:
    """``DetectedObjects``: class = the most probable classification label."""
    names = dict(enumerate(AUTOWARE_LABELS))
    for key, name in entry.labels.items():
        label = AUTOWARE_LABELS.index(key.lower()) if key.lower() in AUTOWARE_LABELS else int(key)
        names[label] = name

    def convert(msg, seq: int) -> ObjectsPart:
        t_ns = stamp_ns(msg.header.stamp)
        place = _placer(_frame(msg.header.frame_id, binding))
        objects = []
        for k, obj in enumerate(msg.objects):
            where = f"objects.{k}"
            if not len(obj.classification):
                raise ConversionError(f"{where}.classification: empty; an object needs at least one class")
            best = max(obj.classification, key=lambda c: c.probability)  # the first of equals
            position = obj.kinematics.pose_with_covariance.pose.position
            x, y = place(
                _finite(position.x, f"{where}.kinematics.pose_with_covariance.pose.position.x"),
                _finite(position.y, f"{where}.kinematics.pose_with_covariance.pose.position.y"),
            )
            dims = obj.shape.dimensions
            objects.append(
                {
                    "class": names.get(best.label, f"label_{best.label}"),
                    "x": x,
                    "y": y,
                    "width": _size(dims.y, f"{where}.shape.dimensions.y"),
                    "height": _size(dims.z, f"{where}.shape.dimensions.z"),
                    "confidence": _finite(best.probability, f"{where}.classification.probability"),
                }
            )
        return ObjectsPart(t_ns, _objects_event(entry.source, t_ns, seq, objects))

    return convert


def vision_converter(entry: TopicBinding, binding: Binding) -> Converter:
    """``Detection3DArray``: class = the best hypothesis' class_id through the label map."""
    labels = entry.labels

    def convert(msg, seq: int) -> ObjectsPart:
        t_ns = stamp_ns(msg.header.stamp)
        place = _placer(_frame(msg.header.frame_id, binding))
        objects = []
        for k, det in enumerate(msg.detections):
            where = f"detections.{k}"
            if not len(det.results):
                raise ConversionError(f"{where}.results: empty; a detection needs at least one hypothesis")
            best = max(det.results, key=lambda r: r.hypothesis.score).hypothesis
            center = det.bbox.center.position
            x, y = place(_finite(center.x, f"{where}.bbox.center.position.x"), _finite(center.y, f"{where}.bbox.center.position.y"))
            size = det.bbox.size
            record = {
                "class": labels.get(best.class_id, best.class_id),
                "x": x,
                "y": y,
                "width": _size(size.y, f"{where}.bbox.size.y"),
                "height": _size(size.z, f"{where}.bbox.size.z"),
                "confidence": _finite(best.score, f"{where}.results.hypothesis.score"),
            }
            if det.id:
                record["id"] = det.id
            objects.append(record)
        return ObjectsPart(t_ns, _objects_event(entry.source, t_ns, seq, objects))

    return convert


def read_path(msg: object, path: str) -> object:
    for name in path.split("."):
        msg = getattr(msg, name)
    return msg


def ego_converter(entry: TopicBinding, msgtype: str) -> Converter:
    """Ego quantities at the fields the binding (or the type's defaults) name."""
    fields = {**EGO_FIELDS.get(msgtype, {}), **entry.fields}
    stamp_path = fields.pop("stamp", "header.stamp")
    quantities = tuple(fields.items())

    def convert(msg, seq: int) -> EgoPart:
        values = {name: _finite(read_path(msg, path), path) for name, path in quantities}
        return EgoPart(stamp_ns(read_path(msg, stamp_path)), values)

    return convert


def converter_for(entry: TopicBinding, msgtype: str, binding: Binding) -> Converter:
    if entry.source == "ego":
        return ego_converter(entry, msgtype)
    if msgtype == AUTOWARE_OBJECTS:
        return autoware_converter(entry, binding)
    if msgtype == VISION_DETECTIONS:
        return vision_converter(entry, binding)
    raise ValueError(f"no object-list converter for {msgtype}")


def ego_fields(entry: TopicBinding, msgtype: str) -> dict[str, str]:
    """The field paths an ego topic is read from (for checks before any work starts)."""
    return {"stamp": "header.stamp", **EGO_FIELDS.get(msgtype, {}), **entry.fields}
