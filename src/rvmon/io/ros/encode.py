"""The inverse adapter: rvmon events -> ROS 2 messages, for recordings and test publishers.

It turns a JSON Lines drive into what a ROS 2 stack would have published:
object lists as ``autoware_perception_msgs/msg/DetectedObjects`` or
``vision_msgs/msg/Detection3DArray``, the ego state as ``nav_msgs/msg/Odometry``
plus ``autoware_vehicle_msgs/msg/SteeringReport``. Each message is logged a
fixed latency after its stamp, as a real pipeline would deliver it, so that log
order and stamp order differ the way they do on a vehicle.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.typesys.store import Typestore

from rvmon.io.ros.convert import AUTOWARE_LABELS, AUTOWARE_OBJECTS, ODOMETRY, STEERING_REPORT, VISION_DETECTIONS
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


def _twist(store: Typestore, vx: float):
    t = store.types
    twist = t["geometry_msgs/msg/Twist"](linear=_vector(store, vx, 0.0, 0.0), angular=_vector(store, 0.0, 0.0, 0.0))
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
            twist_with_covariance=_twist(store, 0.0),
            has_twist=False,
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


def encode_drive(
    store: Typestore,
    events: Iterable[EgoEvent | ObjectsEvent],
    objects: Mapping[str, Publisher],
    odometry: Publisher,
    steering: Publisher,
) -> list[Outgoing]:
    """Serialized messages in log-time order (ties keep event order)."""
    out: list[tuple[int, int, Outgoing]] = []
    for order, event in enumerate(events):
        t_ns = event.t_ns
        if isinstance(event, EgoEvent):
            report = store.types[STEERING_REPORT](stamp=_time(store, t_ns), steering_tire_angle=event.steering_angle)
            odo = store.types[ODOMETRY](
                header=_header(store, t_ns, "odom"),
                child_frame_id="base_link",
                pose=store.types["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(store, 0.0, 0.0, 0.0), covariance=np.zeros(36)),
                twist=_twist(store, event.speed),
            )
            for rank, (pub, msg) in enumerate(((steering, report), (odometry, odo))):
                out.append((t_ns + pub.latency_ns, 2 * order + rank, _serialize(store, pub, msg, t_ns + pub.latency_ns)))
            continue
        pub = objects[event.source]
        build = autoware_objects if pub.msgtype == AUTOWARE_OBJECTS else vision_detections
        msg = build(store, event, pub.frame_id, pub.offset_x)
        out.append((t_ns + pub.latency_ns, 2 * order, _serialize(store, pub, msg, t_ns + pub.latency_ns)))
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
