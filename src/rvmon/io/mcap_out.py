"""Verdicts back into the stack's tools: an MCAP file that Foxglove opens.

Channels (all stamped with sensing time, so playback lines up with the drive):

``/rvmon/verdicts``    every verdict record (JSON, with a JSON Schema)
``/rvmon/modes``       Mode Control's changes (JSON)
``/rvmon/rejections``  rejected input (JSON)
``/rvmon/scene``       one ``foxglove.SceneUpdate`` per consistency evaluation (protobuf):
                       clear and focus zone, the vehicle, each object's box coloured
                       by its match status, and the flag in the verdict's colour

The file is written with the ``mcap`` library's writer (zstd chunks) and
``foxglove-sdk``'s message classes; the same spec and input give the same bytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import IO

import orjson
from foxglove.messages import (
    Color,
    CubePrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)
from mcap.writer import CompressionType, Writer

from rvmon import __version__
from rvmon.io.atomic import atomic_output
from rvmon.monitor.engine import Monitor
from rvmon.monitor.records import ModeChange, Record, Rejection, Verdict, to_json_bytes
from rvmon.views.scene import IGNORED, MATCHED, OUTSIDE, UNEVALUATED, UNMATCHED, Scene, build_scene

VERDICTS, MODES, REJECTIONS, SCENE = "/rvmon/verdicts", "/rvmon/modes", "/rvmon/rejections", "/rvmon/scene"

_RGBA = {
    "green": (0.13, 0.70, 0.30, 1.0),
    "red": (0.86, 0.15, 0.15, 1.0),
    "black": (0.05, 0.05, 0.05, 1.0),
    MATCHED: (0.13, 0.70, 0.30, 0.8),
    UNMATCHED: (0.86, 0.15, 0.15, 0.9),
    IGNORED: (0.45, 0.55, 0.80, 0.5),
    OUTSIDE: (0.60, 0.60, 0.60, 0.5),
    UNEVALUATED: (0.30, 0.30, 0.30, 0.5),
    "clear": (0.95, 0.40, 0.10, 1.0),
    "focus": (0.95, 0.80, 0.10, 1.0),
    "vehicle": (0.20, 0.45, 0.90, 0.6),
}

_VERDICT_SCHEMA = {
    "$id": "rvmon.Verdict",
    "title": "rvmon verdict record",
    "type": "object",
    "properties": {
        "kind": {"type": "string"},
        "t": {"type": "number"},
        "requirement": {"type": "string"},
        "verdict": {"type": "string", "enum": ["consistent", "inconsistent", "no_data", "satisfied", "violated"]},
        "trigger": {"type": "object"},
        "trace": {"type": "object"},
    },
}
_MODE_SCHEMA = {
    "$id": "rvmon.ModeChange",
    "title": "rvmon mode change",
    "type": "object",
    "properties": {"kind": {"type": "string"}, "t": {"type": "number"}, "from": {"type": "string"}, "to": {"type": "string"}},
}
_REJECTION_SCHEMA = {
    "$id": "rvmon.Rejection",
    "title": "rvmon rejected input",
    "type": "object",
    "properties": {
        "kind": {"type": "string"},
        "line": {"type": ["integer", "null"]},
        "reason": {"type": "string"},
        "at": {"type": "object"},
    },
}


def _color(name: str) -> Color:
    r, g, b, a = _RGBA[name]
    return Color(r=r, g=g, b=b, a=a)


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def _pose(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def scene_update(scene: Scene, t_ns: int, frame_id: str) -> SceneUpdate:
    """A Scene as Foxglove entities: zones as line loops, objects as boxes, the flag as a text."""
    stamp = _stamp(t_ns)
    prefix = f"{scene.requirement}/"
    entities = []
    for zone, rings in (("clear", scene.clear), ("focus", scene.focus)):
        lines = [
            LinePrimitive(
                type=LinePrimitiveLineType.LineStrip,
                pose=_pose(),
                thickness=0.02,
                points=[Point3(x=x, y=y, z=0.0) for x, y in ring],
                color=_color(zone),
            )
            for ring in rings
        ]
        entities.append(SceneEntity(timestamp=stamp, frame_id=frame_id, id=prefix + zone + " zone", lines=lines))
    rear, front, width = scene.vehicle
    entities.append(
        SceneEntity(
            timestamp=stamp,
            frame_id=frame_id,
            id=prefix + "vehicle",
            cubes=[
                CubePrimitive(
                    pose=_pose((rear + front) / 2, 0.0, 0.05), size=Vector3(x=front - rear, y=width, z=0.1), color=_color("vehicle")
                )
            ],
        )
    )
    for source in scene.sources:  # an entity per source, empty ones too: it replaces the last picture
        own = [o for o in scene.objects if o.source == source]
        entities.append(
            SceneEntity(
                timestamp=stamp,
                frame_id=frame_id,
                id=f"{prefix}{source} objects",
                cubes=[
                    CubePrimitive(
                        pose=_pose(o.x, o.y, o.height / 2),
                        size=Vector3(x=max(o.width, 0.01), y=max(o.width, 0.01), z=max(o.height, 0.01)),
                        color=_color(o.status),
                    )
                    for o in own
                ],
                texts=[
                    TextPrimitive(
                        pose=_pose(o.x, o.y, o.height + 0.05),
                        billboard=True,
                        font_size=12.0,
                        scale_invariant=True,
                        color=_color(o.status),
                        text=f"{source} {o.id}: {o.class_} {o.confidence:.2f} ({o.status})",
                    )
                    for o in own
                ],
            )
        )
    entities.append(
        SceneEntity(
            timestamp=stamp,
            frame_id=frame_id,
            id=prefix + "flag",
            cubes=[CubePrimitive(pose=_pose(rear, 0.0, 0.35), size=Vector3(x=0.08, y=0.08, z=0.08), color=_color(scene.colour))],
            texts=[
                TextPrimitive(
                    pose=_pose(rear, 0.0, 0.5),
                    billboard=True,
                    font_size=16.0,
                    scale_invariant=True,
                    color=_color(scene.colour),
                    text=f"{scene.requirement}: {scene.verdict} ({scene.colour})",
                )
            ],
        )
    )
    return SceneUpdate(entities=entities)


class McapSink:
    """Writes records (and, for consistency verdicts, their scenes) into one MCAP file."""

    def __init__(self, stream: IO[bytes], monitor: Monitor, frame_id: str = "base_link"):
        self._monitor = monitor
        self._frame = frame_id
        self._consistency = {r.id: r.sources for r in monitor.requirements}
        self._writer = Writer(stream, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"rvmon {__version__}")
        json_channel = {}
        for topic, schema in ((VERDICTS, _VERDICT_SCHEMA), (MODES, _MODE_SCHEMA), (REJECTIONS, _REJECTION_SCHEMA)):
            schema_id = self._writer.register_schema(schema["$id"], "jsonschema", orjson.dumps(schema))
            json_channel[topic] = self._writer.register_channel(topic, "json", schema_id)
        self._channels = json_channel
        fox = SceneUpdate.get_schema()
        scene_schema = self._writer.register_schema(fox.name, fox.encoding, bytes(fox.data))
        self._scene = self._writer.register_channel(SCENE, "protobuf", scene_schema)
        self._sequence: dict[int, int] = {}
        self._last_ns = 0
        self.scenes = 0

    def _add(self, channel: int, t_ns: int, data: bytes) -> None:
        sequence = self._sequence.get(channel, 0)
        self._sequence[channel] = sequence + 1
        self._writer.add_message(channel, log_time=t_ns, data=data, publish_time=t_ns, sequence=sequence)

    def write(self, record: Record) -> None:
        if isinstance(record, Rejection):
            t_ns = self._last_ns  # a rejected input has no trusted time: file it at the latest one
            self._add(self._channels[REJECTIONS], t_ns, to_json_bytes(record)[:-1])
            return
        t_ns = max(0, record.t_ns)
        self._last_ns = max(self._last_ns, t_ns)
        if isinstance(record, ModeChange):
            self._add(self._channels[MODES], t_ns, to_json_bytes(record)[:-1])
            return
        self._add(self._channels[VERDICTS], t_ns, to_json_bytes(record)[:-1])
        if isinstance(record, Verdict) and record.requirement in self._consistency and record.evaluated is not None:
            scene = build_scene(record, self._monitor.spec.vehicle, self._consistency[record.requirement])
            self._add(self._scene, t_ns, scene_update(scene, t_ns, self._frame).encode())
            self.scenes += 1

    def close(self) -> None:
        self._writer.finish()


def write_mcap(records, path: str | Path, monitor: Monitor, frame_id: str = "base_link") -> int:
    """Consume records into an MCAP file; returns the number of scenes written."""
    with atomic_output(path) as handle:  # a file the mcap reader opens, or none
        sink = McapSink(handle, monitor, frame_id)
        for record in records:
            sink.write(record)
        sink.close()
    return sink.scenes
