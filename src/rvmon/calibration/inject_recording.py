"""``rvmon inject`` on ROS 2 recordings: the same faults, written back as the same message types.

The object lists of the topics the binding feeds into object sources are
decoded as ``rvmon run`` decodes them, the faults are applied to them exactly
as to a JSON Lines drive (rvmon.calibration.inject), and each changed message
is encoded again with its own type (Autoware DetectedObjects, vision_msgs
Detection3DArray or Detection2DArray) in the vehicle frame, at its own log
time. Every other message (and every list of 2.5D image boxes: object
faults apply to bird's-eye lists) is copied byte for byte. The result is a
bare ``.mcap`` file.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import msgspec

from rvmon.calibration.inject import Label, apply, plan
from rvmon.dsl import ir
from rvmon.monitor.events import parse_event


def inject_recording(
    path: Path, out: Path, spec: ir.Spec, binding_path: Path, faults, count: int, duration: float, seed: int
) -> list[Label]:
    from rvmon.io.ros.binding import check_against_spec, load_binding
    from rvmon.io.ros.convert import ObjectsPart, decoder_for
    from rvmon.io.ros.encode import _BUILDERS, Outgoing, write_rosbag
    from rvmon.io.ros.ingest import check_topics
    from rvmon.io.ros.recording import open_recording
    from rvmon.io.ros.types import build_typestore

    loaded = load_binding(binding_path)
    check_against_spec(loaded, spec)
    recording = open_recording(path)
    store = build_typestore(recording.definitions)
    bound = check_topics(loaded, recording.topics, store, f"the recording {path}", spec, recording.damaged)
    binding = loaded.binding
    object_topics = {t: m for t, m in bound.items() if binding.topics[t].source != "ego" and m in _BUILDERS}
    decoders = {t: decoder_for(binding.topics[t], m, binding, store, fast=False) for t, m in object_topics.items()}
    messages, events, where = [], [], {}
    for raw in recording.messages(set(recording.topics)):
        messages.append(raw)
        if raw.topic in decoders:
            try:
                part = decoders[raw.topic](raw.data, len(events))
            except ValueError:
                continue  # a message rvmon run rejects stays as it is
            if isinstance(part, ObjectsPart) and part.event.boxes is None:
                where[len(messages) - 1] = len(events)
                events.append(_plain(msgspec.to_builtins(part.event)))
    order = sorted(range(len(events)), key=lambda k: events[k]["t_ns"])  # faults follow sensing time
    labels = plan([events[k] for k in order], faults, count, duration, seed)
    faulty_sorted = apply([events[k] for k in order], labels)
    faulty = [None] * len(events)
    for rank, k in enumerate(order):
        faulty[k] = faulty_sorted[rank]
    outgoing = []
    for position, raw in enumerate(messages):
        msgtype = recording.topics[raw.topic]
        k = where.get(position)
        if k is None or faulty[k] == events[k]:
            outgoing.append(Outgoing(raw.topic, msgtype, raw.log_ns, bytes(raw.data)))
            continue
        event = parse_event(faulty[k])
        message = _BUILDERS[msgtype](store, event, binding.vehicle_frame)
        outgoing.append(Outgoing(raw.topic, msgtype, raw.log_ns, bytes(store.serialize_cdr(message, msgtype))))
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "faulty"
        write_rosbag(bag, store, outgoing, "mcap")
        shutil.copyfile(next(bag.glob("*.mcap")), out)
    return labels


def _plain(value):
    """An event as JSON Lines would give it: without the fields it does not set."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value
