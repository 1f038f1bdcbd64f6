"""ROS 2 messages -> the core's events.

One converter per supported message type, chosen by the binding: object lists
from ``autoware_perception_msgs/msg/DetectedObjects`` and
``vision_msgs/msg/Detection3DArray``; 2.5D image boxes from
``vision_msgs/msg/Detection2DArray`` (pixel boxes, with the depth at a field
the binding names); camera calibrations from ``sensor_msgs/msg/CameraInfo``,
checked against the spec's camera; parts of the ego state from
``nav_msgs/msg/Odometry``, ``geometry_msgs/msg/TwistStamped``,
``autoware_vehicle_msgs/msg/SteeringReport``, ``autoware_vehicle_msgs/msg/VelocityReport`` or any message whose fields the
binding names. Sensing time is always the message's own stamp
(``header.stamp``), never the time it was logged.

A message that cannot become an event raises :class:`ConversionError` with the
field path and value at fault: a non-finite number, a negative size, an object
without a classification, a frame the binding cannot transform.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from rosbags.typesys.store import Typestore

from rvmon.dsl import ir
from rvmon.io.ros.binding import Binding, TopicBinding, Transform
from rvmon.io.ros.cdr_fast import EGO_READERS, OBJECT_READERS, CdrError, Detections, object_velocity
from rvmon.monitor.events import MAX_SPEED, DetectedObject, ImageBox, ImageDetection, ObjectsEvent

AUTOWARE_OBJECTS = "autoware_perception_msgs/msg/DetectedObjects"
AUTOWARE_AUTO_OBJECTS = "autoware_auto_perception_msgs/msg/DetectedObjects"  # Autoware.Auto's, the same fields
VISION_DETECTIONS = "vision_msgs/msg/Detection3DArray"
VISION_2D = "vision_msgs/msg/Detection2DArray"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
#: Where a Detection2D's depth is read by default: its best hypothesis's position z (the optical axis).
DEFAULT_DEPTH_FIELD = "results.pose.pose.position.z"
#: How far (px) a CameraInfo's focal lengths and principal point may lie from the spec's camera.
INTRINSICS_TOLERANCE_PX = 0.5
ODOMETRY = "nav_msgs/msg/Odometry"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
STEERING_REPORT = "autoware_vehicle_msgs/msg/SteeringReport"
VELOCITY_REPORT = "autoware_vehicle_msgs/msg/VelocityReport"

#: Autoware's ObjectClassification label enum, by value, as spec class names.
AUTOWARE_LABELS = (
    "unknown", "car", "truck", "bus", "trailer", "motorcycle",
    "bicycle", "pedestrian", "animal", "hazard", "over_drivable", "under_drivable",
)  # fmt: skip

#: Default field paths of the ego quantities per known type.
EGO_FIELDS: dict[str, dict[str, str]] = {
    ODOMETRY: {"speed": "twist.twist.linear.x", "yaw_rate": "twist.twist.angular.z"},
    TWIST_STAMPED: {"speed": "twist.linear.x"},
    STEERING_REPORT: {"steering_angle": "steering_tire_angle", "stamp": "stamp"},
    VELOCITY_REPORT: {"speed": "longitudinal_velocity"},
}
EGO_QUANTITIES = ("speed", "steering_angle", "acceleration", "yaw_rate")
#: Object-list types and the family whose fields they have.
FAMILY = {AUTOWARE_OBJECTS: "autoware", AUTOWARE_AUTO_OBJECTS: "autoware", VISION_DETECTIONS: "vision", VISION_2D: "vision2d"}
OBJECT_TYPES = tuple(FAMILY)


class ConversionError(ValueError):
    """A message that cannot become an event; ``str()`` names the field and the problem."""


class DecodeError(ValueError):
    """Bytes that do not decode as the topic's message type."""


@dataclass(frozen=True, slots=True)
class EgoPart:
    """Some of the ego state at one stamp: a speed (and yaw rate), a steering angle, or both."""

    stamp_ns: int
    values: dict[str, float]


@dataclass(frozen=True, slots=True)
class ObjectsPart:
    stamp_ns: int
    event: ObjectsEvent


@dataclass(frozen=True, slots=True)
class CalibrationPart:
    """A camera calibration message, already compared with the spec's camera: ``problem`` says how it disagrees."""

    stamp_ns: int
    problem: str | None


Converted = EgoPart | ObjectsPart | CalibrationPart
Decoder = Callable[[bytes | memoryview, int], Converted]  # (CDR bytes, sequence number) -> part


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


#: Field paths of the row values, for messages (per message type).
_PATHS = {
    "autoware": (
        "objects",
        "classification.probability",
        "kinematics.pose_with_covariance.pose.position.x",
        "kinematics.pose_with_covariance.pose.position.y",
        "shape.dimensions.y",
        "shape.dimensions.z",
    ),
    "vision2d": (
        "detections",
        "results.hypothesis.score",
        "bbox.center.position.x",
        "bbox.center.position.y",
        "bbox.size_x",
        "bbox.size_y",
    ),
    "vision": (
        "detections",
        "results.hypothesis.score",
        "bbox.center.position.x",
        "bbox.center.position.y",
        "bbox.size.y",
        "bbox.size.z",
    ),
}


def autoware_rows(msg) -> Detections:
    """A deserialized ``DetectedObjects``: the most probable classification of each object."""
    rows, problems = [], []
    for k, obj in enumerate(msg.objects):
        best_label, best_p = -1, -1.0
        for c in obj.classification:  # the first of equals, as the fast reader
            if c.probability > best_p:
                best_label, best_p = c.label, c.probability
        if best_label < 0:
            problems.append(f"objects.{k}.classification: empty; an object needs at least one class")
        kinematics, dims = obj.kinematics, obj.shape.dimensions
        pose = kinematics.pose_with_covariance.pose
        vx = vy = None
        if kinematics.has_twist:
            q, twist = pose.orientation, kinematics.twist_with_covariance.twist.linear
            vx, vy = object_velocity(twist.x, twist.y, q.x, q.y, q.z, q.w)
        rows.append((best_label, float(best_p), pose.position.x, pose.position.y, dims.y, dims.z, None, vx, vy))
    return Detections(stamp_ns(msg.header.stamp), msg.header.frame_id, rows, problems)


def vision_rows(msg) -> Detections:
    """A deserialized ``Detection3DArray``: the best-scoring hypothesis of each detection."""
    rows, problems = [], []
    for k, det in enumerate(msg.detections):
        best_class, best_score = None, -1.0
        for result in det.results:
            # vision_msgs 4.x nests hypothesis.class_id / .score; 2.x and 3.x had id / score directly
            hypothesis = getattr(result, "hypothesis", None)
            class_id, score = (hypothesis.class_id, hypothesis.score) if hypothesis is not None else (str(result.id), result.score)
            if best_class is None or score > best_score:
                best_class, best_score = class_id, score
        if best_class is None:
            problems.append(f"detections.{k}.results: empty; a detection needs at least one hypothesis")
        center, size = det.bbox.center.position, det.bbox.size
        rows.append((best_class, best_score, center.x, center.y, size.y, size.z, getattr(det, "id", "") or None, None, None))
    return Detections(stamp_ns(msg.header.stamp), msg.header.frame_id, rows, problems)


def _best_result(results):
    """The best-scoring hypothesis (the first of equals), or None; vision_msgs 2.x/3.x or 4.x layout."""
    best, best_score = None, -1.0
    for result in results:
        hypothesis = getattr(result, "hypothesis", None)
        score = hypothesis.score if hypothesis is not None else result.score
        if best is None or score > best_score:
            best, best_score = result, score
    return best


def image_part(msg, source: str, seq: int, names: Mapping, depth_path: str) -> ObjectsPart:
    """A deserialized ``Detection2DArray`` as a list of 2.5D detections (rvmon.monitor.camera).

    The box centre and size are pixels; ``bbox.center.theta`` must be 0 (the
    monitor's boxes are axis-aligned). The depth is read at ``depth_path``
    (``results.`` means the best hypothesis) and must be a positive distance
    along the optical axis in metres.
    """
    detections = []
    _, path_score, path_u, path_v, path_w, path_h = _PATHS["vision2d"]
    for k, det in enumerate(msg.detections):
        where = f"detections.{k}"
        best = _best_result(det.results)
        if best is None:
            raise ConversionError(f"{where}.results: empty; a detection needs at least one hypothesis")
        hypothesis = getattr(best, "hypothesis", best)
        class_id, score = (hypothesis.class_id if hasattr(hypothesis, "class_id") else str(hypothesis.id)), hypothesis.score
        bbox = det.bbox
        u, v, w, h = (
            _finite(value, f"{where}.{path}")
            for value, path in zip(
                (bbox.center.position.x, bbox.center.position.y, bbox.size_x, bbox.size_y), (path_u, path_v, path_w, path_h), strict=True
            )
        )
        if w <= 0 or h <= 0:
            raise ConversionError(f"{where}.bbox: a box needs a positive size in pixels (got {w!r} x {h!r})")
        if _finite(bbox.center.theta, f"{where}.bbox.center.theta") != 0:
            raise ConversionError(f"{where}.bbox.center.theta: rotated boxes are not compared (got {bbox.center.theta!r} rad; 0 expected)")
        if not 0 <= _finite(score, f"{where}.{path_score}") <= 1:
            raise ConversionError(f"{where}.{path_score}: a confidence must lie in [0, 1] (got {score!r})")
        depth = _depth(det, best, depth_path, where)
        name = names.get(class_id, class_id)
        if not name:
            raise ConversionError(f"{where}.results.hypothesis.class_id: the class name is empty")
        box = ImageBox(u - w / 2, v - h / 2, w, h)
        detections.append(ImageDetection(name, box, depth, float(score), getattr(det, "id", "") or None))
    t_ns = stamp_ns(msg.header.stamp)
    try:
        return ObjectsPart(t_ns, ObjectsEvent(source, t_ns, [], seq, detections))
    except ValueError as error:  # e.g. an id twice in one list
        raise ConversionError(str(error)) from None


def _depth(det, best, path: str, where: str) -> float:
    head, _, rest = path.partition(".")
    try:
        value = read_path(best, rest) if head == "results" else read_path(det, path)
    except AttributeError:
        raise ConversionError(f"{where}: no field {path} for the depth") from None
    if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConversionError(f"{where}.{path}: the depth must be a positive distance in metres (got {value!r})")
    return float(value)


def calibration_part(msg, camera: ir.Camera) -> CalibrationPart:
    """A ``CameraInfo`` compared with the spec's camera: image size exactly, ``k``'s focal lengths and
    principal point within :data:`INTRINSICS_TOLERANCE_PX`."""
    k = msg.k
    recorded = {"fx": k[0], "fy": k[4], "cx": k[2], "cy": k[5]}
    differ = [
        f"{name} {value:g} px (spec: {getattr(camera, name):g} px)"
        for name, value in recorded.items()
        if not abs(value - getattr(camera, name)) <= INTRINSICS_TOLERANCE_PX
    ]
    if (msg.width, msg.height) != (camera.width, camera.height):
        differ.append(f"image {msg.width} x {msg.height} px (spec: {camera.width:g} x {camera.height:g} px)")
    problem = None
    if differ:
        problem = (
            f"the camera calibration disagrees with camera {camera.name} of the spec (line {camera.line}) "
            f"beyond {INTRINSICS_TOLERANCE_PX:g} px: {', '.join(differ)}"
        )
    return CalibrationPart(stamp_ns(msg.header.stamp), problem)


def objects_part(detections: Detections, msgtype: str, source: str, seq: int, names: Mapping, binding: Binding) -> ObjectsPart:
    """Detections in the vehicle frame as the core's event.

    Every number is checked here with the constraints of the JSON Lines format
    (finite positions, finite non-negative sizes, confidence in [0, 1], a class
    name), so the structs can be built directly: the message is the data, and
    it is validated exactly once.
    """
    if detections.problems:
        raise ConversionError(detections.problems[0])
    transform = _frame(detections.frame_id, binding)
    if transform is not None:
        c, s, tx, ty = math.cos(transform.yaw), math.sin(transform.yaw), transform.x, transform.y
    objects = []
    isfinite = math.isfinite
    for k, (key, score, x, y, width, height, oid, vx, vy) in enumerate(detections.rows):
        if not (isfinite(x) and isfinite(y) and 0 <= width < math.inf and 0 <= height < math.inf and 0 <= score <= 1):
            _raise_for_row(msgtype, k, score, x, y, width, height)
        name = names.get(key, key if isinstance(key, str) else f"label_{key}")
        if not name:
            raise ConversionError(f"{_PATHS[FAMILY[msgtype]][0]}.{k}: the class name is empty")
        if vx is not None:
            if not (abs(vx) <= MAX_SPEED and abs(vy) <= MAX_SPEED):
                where = f"objects.{k}.kinematics.twist_with_covariance.twist.linear"
                raise ConversionError(f"{where}: the velocity must be finite and within +-{MAX_SPEED:g} m/s (got {vx!r}, {vy!r})")
            if transform is not None:
                vx, vy = c * vx - s * vy, s * vx + c * vy
        if transform is not None:
            x, y = tx + c * x - s * y, ty + s * x + c * y
        objects.append(DetectedObject(name, x, y, width, height, score, oid, None, vx, vy))
    t_ns = detections.stamp_ns
    try:
        return ObjectsPart(t_ns, ObjectsEvent(source, t_ns, objects, seq))
    except ValueError as error:  # e.g. an object id twice in one list
        raise ConversionError(str(error)) from None


def _raise_for_row(msgtype: str, k: int, score: float, x: float, y: float, width: float, height: float) -> None:
    array, confidence, x_path, y_path, width_path, height_path = _PATHS[FAMILY[msgtype]]
    where = f"{array}.{k}"
    _finite(x, f"{where}.{x_path}")
    _finite(y, f"{where}.{y_path}")
    _size(width, f"{where}.{width_path}")
    _size(height, f"{where}.{height_path}")
    _finite(score, f"{where}.{confidence}")
    raise ConversionError(f"{where}.{confidence}: a confidence must lie in [0, 1] (got {score!r})")


def label_names(entry: TopicBinding, msgtype: str) -> dict:
    """Class key -> spec class name: Autoware's enum (overridable by name or value), else the binding's map."""
    if FAMILY.get(msgtype) != "autoware":
        return dict(entry.labels)
    names: dict = dict(enumerate(AUTOWARE_LABELS))
    for key, name in entry.labels.items():
        names[AUTOWARE_LABELS.index(key.lower()) if key.lower() in AUTOWARE_LABELS else int(key)] = name
    return names


def read_path(msg: object, path: str) -> object:
    for name in path.split("."):
        msg = getattr(msg, name)
    return msg


def _deserializer(store: Typestore, msgtype: str) -> Callable[[bytes | memoryview], object]:
    def deserialize(data: bytes | memoryview) -> object:
        try:
            return store.deserialize_cdr(data, msgtype)
        except Exception as error:  # rosbags raises several kinds for bytes that are not this type
            raise DecodeError(f"cannot decode {msgtype}: {type(error).__name__}: {error}") from None

    return deserialize


def _fast(read: Callable, msgtype: str) -> Callable:
    def decode(data: bytes | memoryview):
        try:
            return read(data)
        except CdrError as error:
            raise DecodeError(f"cannot decode {msgtype}: {error}") from None

    return decode


def ego_decoder(entry: TopicBinding, msgtype: str, store: Typestore, fast: bool) -> Decoder:
    """Ego quantities at the fields the binding (or the type's defaults) name."""
    if fast and msgtype in EGO_READERS and not entry.fields:
        quantities, read = EGO_READERS[msgtype]
        paths = [EGO_FIELDS[msgtype][quantity] for quantity in quantities]
        fast_read = _fast(read, msgtype)

        def decode_fast(data: bytes | memoryview, seq: int) -> EgoPart:
            stamp, *values = fast_read(data)
            return EgoPart(stamp, {q: _finite(v, path) for q, v, path in zip(quantities, values, paths, strict=True)})

        return decode_fast
    fields = {**EGO_FIELDS.get(msgtype, {}), **entry.fields}
    stamp_path = fields.pop("stamp", "header.stamp")
    quantities = tuple(fields.items())
    deserialize = _deserializer(store, msgtype)

    def decode(data: bytes | memoryview, seq: int) -> EgoPart:
        msg = deserialize(data)
        try:
            values = {name: _finite(read_path(msg, path), path) for name, path in quantities}
            return EgoPart(stamp_ns(read_path(msg, stamp_path)), values)
        except (AttributeError, TypeError) as error:  # a recorded layout without the named fields
            raise DecodeError(f"{msgtype} does not have the fields the binding names: {error}") from None

    return decode


def decoder_for(
    entry: TopicBinding, msgtype: str, binding: Binding, store: Typestore, fast: bool = True, camera: ir.Camera | None = None
) -> Decoder:
    """CDR bytes -> a part, for one bound topic. ``fast`` selects the field-skipping
    readers of :mod:`rvmon.io.ros.cdr_fast` (only valid for the shipped layouts);
    ``camera`` is the spec's camera of a source of image boxes."""
    if entry.source == "ego":
        return ego_decoder(entry, msgtype, store, fast)
    if msgtype == CAMERA_INFO:
        if camera is None:
            raise ValueError(f"{entry.source} is not a source of image boxes")
        deserialize_info = _deserializer(store, msgtype)
        return lambda data, seq: calibration_part(deserialize_info(data), camera)
    if msgtype not in OBJECT_TYPES:
        raise ValueError(f"no object-list decoder for {msgtype}")
    names = label_names(entry, msgtype)
    if msgtype == VISION_2D:
        deserialize_2d, source, depth_path = _deserializer(store, msgtype), entry.source, entry.depth or DEFAULT_DEPTH_FIELD

        def decode_2d(data: bytes | memoryview, seq: int) -> ObjectsPart:
            msg = deserialize_2d(data)
            try:
                return image_part(msg, source, seq, names, depth_path)
            except (AttributeError, TypeError) as error:  # a recorded layout without the fields rvmon reads
                raise DecodeError(f"{msgtype} does not have the fields rvmon reads: {error}") from None

        return decode_2d
    if fast and msgtype in OBJECT_READERS:
        extract = _fast(OBJECT_READERS[msgtype], msgtype)
    else:
        deserialize = _deserializer(store, msgtype)
        rows = autoware_rows if FAMILY[msgtype] == "autoware" else vision_rows

        def extract(data: bytes | memoryview) -> Detections:
            try:
                return rows(deserialize(data))
            except (AttributeError, TypeError) as error:  # a recorded layout without the fields rvmon reads
                raise DecodeError(f"{msgtype} does not have the fields rvmon reads: {error}") from None

    source = entry.source

    def decode(data: bytes | memoryview, seq: int) -> ObjectsPart:
        return objects_part(extract(data), msgtype, source, seq, names, binding)

    return decode


def ego_fields(entry: TopicBinding, msgtype: str) -> dict[str, str]:
    """The field paths an ego topic is read from (for checks before any work starts)."""
    return {"stamp": "header.stamp", **EGO_FIELDS.get(msgtype, {}), **entry.fields}
