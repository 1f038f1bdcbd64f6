"""Replay a recorded drive onto live ROS 2 topics over Zenoh, keyed as rmw_zenoh keys them.

For integration tests of a stack (or of ``rvmon live``) without a vehicle:
each bound topic's messages go out at their recorded log-time pace (scaled by
``rate``) on ``<domain>/<topic>/<mangled type>/<RIHS01 type hash>``, their CDR
payload unchanged.
"""

from __future__ import annotations

import time
from pathlib import Path

from rvmon.dsl import ir
from rvmon.io.ros.binding import LoadedBinding, check_against_spec
from rvmon.io.ros.ingest import check_topics
from rvmon.io.ros.live import publication_key, zenoh_config
from rvmon.io.ros.recording import open_recording
from rvmon.io.ros.types import build_typestore


def publish_recording(
    path: str | Path,
    spec: ir.Spec,
    loaded: LoadedBinding,
    connect: list[str],
    listen: list[str],
    *,
    rate: float = 1.0,
    wait_s: float = 10.0,
    key_style: str = "rmw_zenoh",
    key_prefix: str = "",
    warn=None,
) -> int:
    """Publish every bound message once; returns how many were sent. Waits up to ``wait_s``
    for a subscriber on every topic first, so that nothing is sent into the void; ``warn``
    is told which topics no subscriber matched by then (their messages go out all the same)."""
    import zenoh

    check_against_spec(loaded, spec)
    recording = open_recording(path)
    store = build_typestore(recording.definitions)
    types = check_topics(loaded, recording.topics, store, f"the recording {path}", damaged=recording.damaged)
    domain = loaded.binding.domain
    sent = 0
    with zenoh.open(zenoh_config(connect, listen)) as z:
        prefix = key_prefix.strip("/") + "/" if key_prefix.strip("/") else ""

        def key(topic: str, msgtype: str) -> str:
            if key_style == "bridge":  # zenoh-bridge-ros2dds: the topic name only
                return prefix + topic.strip("/")
            return publication_key(domain, topic, msgtype, store.hash_rihs01(msgtype))

        block = zenoh.CongestionControl.BLOCK
        publishers = {topic: z.declare_publisher(key(topic, msgtype), congestion_control=block) for topic, msgtype in types.items()}
        deadline = time.monotonic() + wait_s
        while not all(p.matching_status.matching for p in publishers.values()) and time.monotonic() < deadline:
            time.sleep(0.02)
        unmatched = [topic for topic, p in publishers.items() if not p.matching_status.matching]
        if unmatched and warn is not None:
            warn(f"no subscriber matched {', '.join(sorted(unmatched))} within {wait_s:g} s: publishing anyway, nobody may be listening")
        start_wall, first_log = time.monotonic(), None
        for raw in recording.messages(set(types)):
            if first_log is None:
                first_log = raw.log_ns
            delay = (raw.log_ns - first_log) / 1e9 / rate - (time.monotonic() - start_wall)
            if delay > 0:
                time.sleep(delay)
            publishers[raw.topic].put(bytes(raw.data))
            sent += 1
        time.sleep(0.2)  # let the last samples leave before the session closes
    return sent
