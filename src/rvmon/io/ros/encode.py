"""The inverse adapter: rvmon events -> ROS 2 messages, for recordings and test publishers.

It turns a JSON Lines drive into what a ROS 2 stack would have published:
object lists as ``autoware_perception_msgs/msg/DetectedObjects`` (with the
objects' velocities, when they give one) or ``vision_msgs/msg/Detection3DArray``,
2.5D image boxes as ``vision_msgs/msg/Detection2DArray`` (the depth in the best
hypothesis's position z) with a ``sensor_msgs/msg/CameraInfo`` per list, the
ego state as ``nav_msgs/msg/Odometry`` (speed and yaw rate) plus
``autoware_vehicle_msgs/msg/SteeringReport``. Each message is logged a
fixed latency after its stamp, as a real pipeline would deliver it, so that log
order and stamp order differ the way they do on a vehicle.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.typesys.store import Typestore

from rvmon.dsl import ir
from rvmon.io.ros.convert import AUTOWARE_LABELS, AUTOWARE_OBJECTS, CAMERA_INFO, ODOMETRY, STEERING_REPORT, VISION_2D, VISION_DETECTIONS
from rvmon.monitor.events import EgoEvent, ObjectsEvent


@dataclass(frozen=True)
class Publisher:
    """Where one source is published: topic, type, frame and delivery latency."""

    topic: str
    msgtype: str
    frame_id: str = "base_link"
    latency_ns: int = 0
    offset_x: float = 0.0  # the frame's origin in the vehicle frame (a sensor mounted ahead)


@dataclass(frozen=True, slots=True)
class Outgoing:
    topic: str
    msgtype: str
    log_ns: int
    data: bytes


def _time(store: Typestore, t_ns: int):
    return store.types["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def _header(store: Typestore, t_ns: int, frame_id: str):
    return store.types["std_msgs/msg/Header"](stamp=_time(store, t_ns), frame_id=frame_id)


def _pose(store: Typestore, x: float, y: float, z: float):
    t = store.types
    return t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=x, y=y, z=z),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )


def _vector(store: Typestore, x: float, y: float, z: float):
    return store.types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _twist(store: Typestore, vx: float, vy: float = 0.0, yaw_rate: float = 0.0):
    t = store.types
    twist = t["geometry_msgs/msg/Twist"](linear=_vector(store, vx, vy, 0.0), angular=_vector(store, 0.0, 0.0, yaw_rate))
    return t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36))


def autoware_objects(store: Typestore, event: ObjectsEvent, frame_id: str, offset_x: float = 0.0):
    t = store.types
    objects = []
    for o in event.objects:
        label = AUTOWARE_LABELS.index(o.class_) if o.class_ in AUTOWARE_LABELS else 0
        kinematics = t["autoware_perception_msgs/msg/DetectedObjectKinematics"](
            pose_with_covariance=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=_pose(store, o.x - offset_x, o.y, o.height / 2), covariance=np.zeros(36)
            ),
            has_position_covariance=False,
            orientation_availability=0,
            twist_with_covariance=_twist(store, o.vx or 0.0, o.vy or 0.0),  # the pose's orientation is the identity
            has_twist=o.vx is not None,
            has_twist_covariance=False,
        )
        shape = t["autoware_perception_msgs/msg/Shape"](
            type=0, footprint=t["geometry_msgs/msg/Polygon"](points=[]), dimensions=_vector(store, o.width, o.width, o.height)
        )
        classification = [t["autoware_perception_msgs/msg/ObjectClassification"](label=label, probability=o.confidence)]
        objects.append(
            t["autoware_perception_msgs/msg/DetectedObject"](
                existence_probability=o.confidence, classification=classification, kinematics=kinematics, shape=shape
            )
        )
    return t[AUTOWARE_OBJECTS](header=_header(store, event.t_ns, frame_id), objects=objects)


def vision_detections(store: Typestore, event: ObjectsEvent, frame_id: str, offset_x: float = 0.0):
    t = store.types
    header = _header(store, event.t_ns, frame_id)
    detections = []
    for o in event.objects:
        hypothesis = t["vision_msgs/msg/ObjectHypothesisWithPose"](
            hypothesis=t["vision_msgs/msg/ObjectHypothesis"](class_id=o.class_, score=o.confidence),
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(store, o.x - offset_x, o.y, o.height / 2), covariance=np.zeros(36)),
        )
        bbox = t["vision_msgs/msg/BoundingBox3D"](
            center=_pose(store, o.x - offset_x, o.y, o.height / 2), size=_vector(store, o.width, o.width, o.height)
        )
        detections.append(
            t["vision_msgs/msg/Detection3D"](header=header, results=[hypothesis], bbox=bbox, id="" if o.id is None else str(o.id))
        )
    return t[VISION_DETECTIONS](header=header, detections=detections)


def image_detections(store: Typestore, event: ObjectsEvent, frame_id: str, offset_x: float = 0.0):
    """A list of 2.5D detections: pixel boxes (centre and size), the depth as the hypothesis's position z."""
    t = store.types
    header = _header(store, event.t_ns, frame_id)
    detections = []
    for d in event.boxes or []:
        box = d.box
        hypothesis = t["vision_msgs/msg/ObjectHypothesisWithPose"](
            hypothesis=t["vision_msgs/msg/ObjectHypothesis"](class_id=d.class_, score=d.confidence),
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(store, 0.0, 0.0, d.depth), covariance=np.zeros(36)),
        )
        centre = t["vision_msgs/msg/Pose2D"](
            position=t["vision_msgs/msg/Point2D"](x=box.left + box.width / 2, y=box.top + box.height / 2), theta=0.0
        )
        bbox = t["vision_msgs/msg/BoundingBox2D"](center=centre, size_x=box.width, size_y=box.height)
        detections.append(
            t["vision_msgs/msg/Detection2D"](header=header, results=[hypothesis], bbox=bbox, id="" if d.id is None else str(d.id))
        )
    return t[VISION_2D](header=header, detections=detections)


def camera_info(store: Typestore, t_ns: int, frame_id: str, camera: ir.Camera):
    """The calibration of a rectified pinhole camera as a camera driver publishes it."""
    k = np.array([camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0])
    p = np.array([camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    roi = store.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return store.types[CAMERA_INFO](
        header=_header(store, t_ns, frame_id),
        height=int(camera.height),
        width=int(camera.width),
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=k,
        r=np.eye(3).reshape(9),
        p=p,
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


_BUILDERS = {AUTOWARE_OBJECTS: autoware_objects, VISION_DETECTIONS: vision_detections, VISION_2D: image_detections}


def encode_drive(
    store: Typestore,
    events: Iterable[EgoEvent | ObjectsEvent],
    objects: Mapping[str, Publisher],
    odometry: Publisher,
    steering: Publisher,
    calibrations: Mapping[str, tuple[Publisher, ir.Camera]] | None = None,
) -> list[Outgoing]:
    """Serialized messages in log-time order (ties keep event order). ``calibrations``: per source
    of image boxes, where its camera's CameraInfo goes (one message with each list)."""
    out: list[tuple[int, int, Outgoing]] = []
    calibrations = calibrations or {}
    for order, event in enumerate(events):
        t_ns = event.t_ns
        if isinstance(event, EgoEvent):
            report = store.types[STEERING_REPORT](stamp=_time(store, t_ns), steering_tire_angle=event.steering_angle)
            odo = store.types[ODOMETRY](
                header=_header(store, t_ns, "odom"),
                child_frame_id="base_link",
                pose=store.types["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(store, 0.0, 0.0, 0.0), covariance=np.zeros(36)),
                twist=_twist(store, event.speed, 0.0, event.yaw_rate or 0.0),
            )
            for rank, (pub, msg) in enumerate(((steering, report), (odometry, odo))):
                out.append((t_ns + pub.latency_ns, 2 * order + rank, _serialize(store, pub, msg, t_ns + pub.latency_ns)))
            continue
        pub = objects[event.source]
        msg = _BUILDERS[pub.msgtype](store, event, pub.frame_id, pub.offset_x)
        out.append((t_ns + pub.latency_ns, 2 * order, _serialize(store, pub, msg, t_ns + pub.latency_ns)))
        if event.source in calibrations:
            info_pub, camera = calibrations[event.source]
            info = camera_info(store, t_ns, info_pub.frame_id, camera)
            out.append((t_ns + info_pub.latency_ns, 2 * order + 1, _serialize(store, info_pub, info, t_ns + info_pub.latency_ns)))
    out.sort(key=lambda item: (item[0], item[1]))
    return [item[2] for item in out]


def _serialize(store: Typestore, pub: Publisher, msg, log_ns: int) -> Outgoing:
    return Outgoing(pub.topic, pub.msgtype, log_ns, bytes(store.serialize_cdr(msg, pub.msgtype)))


def write_rosbag(path: str | Path, store: Typestore, messages: Iterable[Outgoing], storage: str = "mcap") -> None:
    """A rosbag2 directory (``storage`` ``mcap`` or ``sqlite3``) holding these messages."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(Path(path), version=9, storage_plugin=plugin) as writer:
        connections = {}
        for message in messages:
            if message.topic not in connections:
                connections[message.topic] = writer.add_connection(message.topic, message.msgtype, typestore=store)
            writer.write(connections[message.topic], message.log_ns, message.data)
