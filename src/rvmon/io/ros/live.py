"""Live ROS 2 topics over Eclipse Zenoh, as ``rmw_zenoh`` carries them.

``rmw_zenoh`` publishes a topic ``/perception/lidar/objects`` of type
``autoware_perception_msgs/msg/DetectedObjects`` in ROS domain 0 on the key

    0/perception/lidar/objects/autoware_perception_msgs::msg::dds_::DetectedObjects_/RIHS01_<hash>

with the CDR-serialized message as payload. rvmon subscribes to
``<domain>/<topic>/<mangled type>/**`` (``*`` for the type when the binding
leaves it open, then learnt from the first key), so a differing type hash
loses nothing, and decodes with the same typestore and the same
:class:`~rvmon.io.ros.ingest.Ingest` pipeline as recordings: the same messages
give the same verdicts live and offline.

A timer runs besides arrivals. It moves the sensing-time clock on (wall time
plus the smallest delivery delay seen), commits the reorder window up to that
clock minus the window, and asks the monitor whether its inputs went stale
(:meth:`rvmon.monitor.engine.Monitor.tick`): a stack that falls silent is reported
``no_data`` within the staleness limit plus the reorder window plus one timer
period, even when nothing arrives at all.

:class:`LiveSession` holds the logic and no network; :func:`run_live` wires it
to a Zenoh session.
"""

from __future__ import annotations

import re
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from rvmon.dsl import ir
from rvmon.io.replay import Summary, replay
from rvmon.io.ros.binding import LoadedBinding, check_against_spec
from rvmon.io.ros.ingest import Ingest, Item, topic_problem
from rvmon.io.ros.recording import RawMessage
from rvmon.io.ros.types import build_typestore
from rvmon.monitor.engine import Monitor
from rvmon.monitor.records import ModeChange, Record, Rejection, Verdict, VerdictValue
from rvmon.monitor.trace import NoDataTrace

_MANGLED = re.compile(r"^(?P<package>[A-Za-z0-9_]+)::(?P<kind>msg|srv|action)::dds_::(?P<name>[A-Za-z0-9_]+)_$")


def mangle(msgtype: str) -> str:
    """``pkg/msg/Type`` -> ``pkg::msg::dds_::Type_`` (the DDS type name rmw_zenoh puts in keys)."""
    package, kind, name = msgtype.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def demangle(chunk: str) -> str | None:
    match = _MANGLED.match(chunk)
    return None if match is None else f"{match['package']}/{match['kind']}/{match['name']}"


def topic_key(domain: int, topic: str, msgtype: str | None) -> str:
    """The key expression to subscribe to for a ROS 2 topic."""
    return f"{domain}/{topic.strip('/')}/{mangle(msgtype) if msgtype else '*'}/**"


def publication_key(domain: int, topic: str, msgtype: str, type_hash: str) -> str:
    """The key a ROS 2 publisher under rmw_zenoh puts its samples on."""
    return f"{domain}/{topic.strip('/')}/{mangle(msgtype)}/{type_hash}"


def parse_key(key: str) -> tuple[int, str, str] | None:
    """(domain, topic, type) of an rmw_zenoh data key, or None for another kind of key."""
    chunks = key.split("/")
    for k in range(2, len(chunks)):
        msgtype = demangle(chunks[k])
        if msgtype is not None and chunks[0].isdigit():
            return int(chunks[0]), "/" + "/".join(chunks[1:k]), msgtype
    return None


@dataclass
class ClockEstimate:
    """Sensing time from wall time: the smallest delivery delay seen so far (stamp - arrival, maximised)."""

    offset_ns: int | None = None

    def observe(self, stamp_ns: int, arrival_ns: int) -> None:
        offset = stamp_ns - arrival_ns
        if self.offset_ns is None or offset > self.offset_ns:
            self.offset_ns = offset

    def now(self, wall_ns: int) -> int | None:
        return None if self.offset_ns is None else wall_ns + self.offset_ns


class LiveSession:
    """The live monitor's state: arrivals and timer ticks in, records out (thread-safe).

    ``key_style`` is ``rmw_zenoh`` (keys carry domain and type) or ``bridge``
    (``zenoh-bridge-ros2dds``: the key is the topic name under an optional
    ``key_prefix``, and the binding must give each topic's type).
    """

    def __init__(self, monitor: Monitor, spec: ir.Spec, loaded: LoadedBinding, key_style: str = "rmw_zenoh", key_prefix: str = ""):
        check_against_spec(loaded, spec)
        if key_style == "bridge":
            untyped = [topic for topic, entry in loaded.binding.topics.items() if entry.type is None]
            if untyped:
                raise loaded.fail(
                    [
                        loaded.error(("topics", t, "<key>"), f"topic {t} needs 'type:' with bridge keys (they carry no type)")
                        for t in untyped
                    ]
                )
        store = build_typestore()
        problems = [
            loaded.error(*problem)
            for topic, entry in loaded.binding.topics.items()
            if entry.type is not None and (problem := topic_problem(topic, entry, entry.type, store, spec)) is not None
        ]
        if problems:
            raise loaded.fail(problems)
        self.key_style = key_style
        self.key_prefix = key_prefix.strip("/") + "/" if key_prefix.strip("/") else ""
        self.monitor = monitor
        self.binding = loaded.binding
        self.ingest = Ingest(loaded, spec, store, {t: e.type for t, e in self.binding.topics.items() if e.type is not None})
        self.summary = Summary(unit="messages")
        self.clock = ClockEstimate()
        self.lock = threading.Lock()
        self.last_arrival_ns: int | None = None
        self.ignored = 0  # samples on keys that are not a bound topic
        self._index = 0
        self._announced = False

    @property
    def received(self) -> int:
        """Samples received on bound topics so far."""
        return self._index

    def subscriptions(self) -> list[str]:
        """The key expressions to subscribe to, one per bound topic."""
        if self.key_style == "bridge":
            return [self.key_prefix + topic.strip("/") for topic in self.binding.topics]
        return [topic_key(self.binding.domain, topic, entry.type) for topic, entry in self.binding.topics.items()]

    def _parse(self, key: str) -> tuple[int, str, str] | None:
        if self.key_style != "bridge":
            return parse_key(key)
        if not key.startswith(self.key_prefix):
            return None
        topic = "/" + key[len(self.key_prefix) :]
        entry = self.binding.topics.get(topic)
        return None if entry is None or entry.type is None else (self.binding.domain, topic, entry.type)

    def on_sample(self, key: str, payload: bytes, arrival_ns: int) -> list[Record]:
        """One sample from the middleware."""
        with self.lock:
            parsed = self._parse(key)
            if parsed is None or parsed[1] not in self.binding.topics or parsed[0] != self.binding.domain:
                self.ignored += 1
                return []
            _, topic, msgtype = parsed
            self._index += 1
            self.last_arrival_ns = arrival_ns
            raw = RawMessage(self._index, topic, arrival_ns, payload)
            known = self.ingest.type_of(topic)
            items: list[Item]
            if known is None and (problem := self.ingest.bind(topic, msgtype)) is not None:
                items = [Rejection(self._index, problem, {"topic": topic, "message": self._index})]
            elif known is not None and known != msgtype:
                items = [Rejection(self._index, f"{topic} carries {msgtype}, not {known}", {"topic": topic, "message": self._index})]
            else:
                before = self.ingest.last_stamp_ns
                items = self.ingest.push(raw)
                if self.ingest.last_stamp_ns is not None and self.ingest.last_stamp_ns != before:
                    self.clock.observe(self.ingest.last_stamp_ns, arrival_ns)
            return list(replay(self.monitor, items, self.summary))

    def on_timer(self, wall_ns: int) -> list[Record]:
        """A timer tick: commit the reorder window and report stale inputs."""
        with self.lock:
            now = self.clock.now(wall_ns)
            if now is None:  # nothing has arrived: no sensing time yet, but the monitor is black
                return self._announce(wall_ns)
            horizon = now - self.binding.reorder_window_ns
            records = list(replay(self.monitor, self.ingest.advance(horizon), self.summary))
            if self.monitor.clock is None:
                # The window has released nothing yet: the monitor has not started, and ticks
                # before the first input would count the window's own delay as silence.
                return records
            for record in self.monitor.tick_ns(horizon):
                if isinstance(record, Verdict):
                    self.summary.verdicts[record.verdict] += 1
                else:
                    self.summary.mode_changes += 1
                    self.summary.mode = record.target
                records.append(record)
            return records

    def _announce(self, wall_ns: int) -> list[Record]:
        if self._announced:
            return []
        self._announced = True
        names = [s.name for s in self.monitor.spec.object_sources] + ["ego"]
        trace = NoDataTrace((), None, tuple(names), (), note="nothing received yet; t is the wall clock")
        records: list[Record] = [
            Verdict(wall_ns / 1e9, r.id, VerdictValue.NO_DATA, {"timer": True}, trace, None, wall_ns) for r in self.monitor.requirements
        ]
        for record in records:
            self.summary.verdicts[record.verdict] += 1
        return records

    def close(self) -> list[Record]:
        """The end of the session: release what the reorder window still holds."""
        with self.lock:
            return list(replay(self.monitor, self.ingest.flush(), self.summary))


def zenoh_config(connect: list[str], listen: list[str], mode: str = "peer"):
    """A Zenoh configuration that reaches exactly the given endpoints (multicast scouting off)."""
    import json

    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("connect/endpoints", json.dumps(connect))
    config.insert_json5("listen/endpoints", json.dumps(listen))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


def status_line(session: LiveSession) -> str:
    flags = "  ".join(f"{k}: {v}" for k, v in session.monitor.latest_verdicts().items())
    mode = f"  mode: {session.monitor.mode}" if session.monitor.mode is not None else ""
    s = session.summary
    return f"{s.lines} messages ({s.rejected} rejected)  {flags}{mode}"


def run_live(
    session: LiveSession,
    connect: list[str],
    listen: list[str],
    emit: Callable[[Record], None],
    *,
    prefix: str = "rvmon",
    period_s: float = 0.01,
    duration_s: float | None = None,
    silence_s: float | None = None,
    max_messages: int | None = None,
    status: bool = False,
    warn_after_s: float | None = None,
    warn: Callable[[str], None] | None = None,
) -> None:
    """Subscribe, evaluate and publish until the duration, the silence limit or the message count is reached.

    When nothing has arrived after ``warn_after_s``, ``warn`` says so once (what
    was subscribed, and where), since a monitor that hears nothing only says black.
    """
    import orjson
    import zenoh

    done = threading.Event()
    with zenoh.open(zenoh_config(connect, listen)) as z:
        publishers: dict[str, zenoh.Publisher] = {}

        def publish(records: list[Record]) -> None:
            for record in records:
                emit(record)
                if isinstance(record, Verdict):
                    key = f"{prefix}/verdicts/{record.requirement}"
                elif isinstance(record, ModeChange):
                    key = f"{prefix}/modes"
                else:
                    key = f"{prefix}/rejections"
                if key not in publishers:
                    publishers[key] = z.declare_publisher(key)
                publishers[key].put(orjson.dumps(record.to_dict()))

        # One lock around evaluating and emitting, so that records leave in the order they were made.
        def on_sample(sample) -> None:
            with output_lock:
                publish(session.on_sample(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns()))
            if max_messages is not None and session.received >= max_messages:
                done.set()

        output_lock = threading.Lock()
        subscribers = [z.declare_subscriber(key, on_sample) for key in session.subscriptions()]
        started = time.monotonic()
        last_status = 0.0
        warned = False
        while not done.wait(period_s):
            with output_lock:
                publish(session.on_timer(time.time_ns()))
            now = time.monotonic()
            if status and now - last_status > 0.1:
                last_status = now
                print("\r" + status_line(session)[:160].ljust(100), end="", file=sys.stderr, flush=True)
            if not warned and warn is not None and warn_after_s is not None and session.received == 0 and now - started >= warn_after_s:
                warned = True
                where = ", ".join([*(f"connect {e}" for e in connect), *(f"listen {e}" for e in listen)])
                warn(
                    f"nothing has arrived after {warn_after_s:g} s ({where}; keys {', '.join(session.subscriptions())}): "
                    "is the stack running, and is this the right endpoint and domain?"
                )
            if duration_s is not None and now - started >= duration_s:
                break
            if silence_s is not None and session.last_arrival_ns is not None and time.time_ns() - session.last_arrival_ns > silence_s * 1e9:
                break
        for subscriber in subscribers:
            subscriber.undeclare()
        with output_lock:
            publish(session.close())
        if status:
            print(file=sys.stderr)
