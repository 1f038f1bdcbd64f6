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

A timer runs besides arrivals. It reads the live clock (sensing time from
wall time, :class:`LiveClock`), commits the reorder window up to that clock
minus the window, and ticks the monitor there from the start of monitoring
(:meth:`rvmon.monitor.engine.Monitor.tick_ns`): silence escalates from the
first instant, even when nothing ever arrives. A stamp further from the live
clock than a bound is rejected before it can move the clock or the window.

:class:`LiveSession` holds the logic and no network; :func:`run_live` wires it
to a Zenoh session.
"""

from __future__ import annotations

import re
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable

from rvmon.dsl import ir
from rvmon.io.replay import Summary, replay
from rvmon.io.ros.binding import LoadedBinding, check_against_spec
from rvmon.io.ros.convert import ConversionError, DecodeError
from rvmon.io.ros.ingest import Ingest, Item, topic_problem
from rvmon.io.ros.recording import RawMessage
from rvmon.io.ros.types import build_typestore
from rvmon.monitor.engine import Monitor
from rvmon.monitor.records import ModeChange, Record, Rejection, Verdict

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


class LiveClock:
    """Sensing time from wall time: ``wall + offset``, all in integer nanoseconds.

    The offset is ``stamp - arrival`` maximised over the accepted messages of the
    last second (the smallest recent delivery delay). Before the first one it
    is 0 for ``system`` stamps (ROS 2 stamps with the system clock) and unknown
    for ``publisher`` stamps (a replay or simulation: the first message sets it).
    """

    SPAN_NS = 1_000_000_000

    def __init__(self, kind: str = "system"):
        if kind not in ("system", "publisher"):
            raise ValueError(f"clock must be 'system' or 'publisher', not {kind!r}")
        self.kind = kind
        self._recent: deque[tuple[int, int]] = deque()  # (arrival, offset), offsets decreasing

    @property
    def offset_ns(self) -> int | None:
        if self._recent:
            return self._recent[0][1]
        return 0 if self.kind == "system" else None

    def observe(self, stamp_ns: int, arrival_ns: int) -> None:
        offset, recent = stamp_ns - arrival_ns, self._recent
        while recent and recent[-1][1] <= offset:
            recent.pop()
        recent.append((arrival_ns, offset))
        while recent[0][0] < arrival_ns - self.SPAN_NS:
            recent.popleft()

    def now(self, wall_ns: int) -> int | None:
        offset = self.offset_ns
        return None if offset is None else wall_ns + offset


class LiveSession:
    """The live monitor's state: arrivals and timer ticks in, records out (thread-safe).

    ``key_style`` is ``rmw_zenoh`` (keys carry domain and type) or ``bridge``
    (``zenoh-bridge-ros2dds``: the key is the topic name under an optional
    ``key_prefix``, and the binding must give each topic's type). ``clock`` is
    ``system`` or ``publisher`` (:class:`LiveClock`); ``stamp_bound_ns`` (default:
    the reorder window + 1 s) is how far a stamp may be from the live clock.
    """

    def __init__(
        self,
        monitor: Monitor,
        spec: ir.Spec,
        loaded: LoadedBinding,
        key_style: str = "rmw_zenoh",
        key_prefix: str = "",
        *,
        clock: str = "system",
        stamp_bound_ns: int | None = None,
    ):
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
        self.clock = LiveClock(clock)
        window = self.binding.reorder_window_ns
        self.stamp_bound_ns = window + 1_000_000_000 if stamp_bound_ns is None else stamp_bound_ns
        self.start_ns: int | None = None  # sensing time of the start of monitoring
        self.lock = threading.Lock()
        self.last_arrival_ns: int | None = None
        self.ignored = 0  # samples on keys that are not a bound topic
        self._index = 0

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
            self._begin(arrival_ns)
            raw = RawMessage(self._index, topic, arrival_ns, payload)
            known = self.ingest.type_of(topic)
            items: list[Item]
            if known is None and (problem := self.ingest.bind(topic, msgtype)) is not None:
                items = [Rejection(self._index, problem, {"topic": topic, "message": self._index})]
            elif known is not None and known != msgtype:
                items = [Rejection(self._index, f"{topic} carries {msgtype}, not {known}", {"topic": topic, "message": self._index})]
            elif (rejection := self._off_clock(raw)) is not None:
                items = [rejection]
            else:
                items = self.ingest.push(raw)
            return list(replay(self.monitor, items, self.summary))

    def start(self, wall_ns: int) -> None:
        """The start of monitoring (else the first sample or tick): silence counts from its sensing time."""
        with self.lock:
            self._begin(wall_ns)

    def _begin(self, wall_ns: int) -> None:
        if self.start_ns is None:
            self.start_ns = self.clock.now(wall_ns)

    def _off_clock(self, raw: RawMessage) -> Rejection | None:
        """A rejection for a stamp too far from the live clock; else the clock learns from the stamp."""
        try:
            stamp = self.ingest.decode(raw).stamp_ns
        except (DecodeError, ConversionError):  # Ingest.push rejects it with its reason
            return None
        now = self.clock.now(raw.log_ns)
        if now is None:  # publisher clock: the first message sets it, and monitoring starts there
            self.start_ns = stamp
        elif abs(stamp - now) > self.stamp_bound_ns:
            at = {"topic": raw.topic, "message": raw.index, "log_time": raw.log_ns / 1e9, "stamp": stamp / 1e9}
            return Rejection(raw.index, self._skew_reason(stamp, now), at)
        self.clock.observe(stamp, raw.log_ns)
        return None

    def _skew_reason(self, stamp: int, now: int) -> str:
        bound = f"more than the bound of {self.stamp_bound_ns / 1e9:g} s, --stamp-bound"
        head = f"stamp {stamp / 1e9} s is {abs(stamp - now) / 1e9:g} s"
        if stamp > now:
            return f"{head} ahead of the live clock ({bound}): not evaluated, the clock does not move"
        hint = "restart rvmon live to follow it"
        if self.clock.kind == "system":
            hint = "for a replay or simulated time use --clock publisher"
        return f"{head} behind the live clock ({bound}): the publisher restarted, runs on another clock or was delayed that long; {hint}"

    def on_timer(self, wall_ns: int) -> list[Record]:
        """A timer tick: commit the reorder window and tick the monitor from the start of monitoring on."""
        with self.lock:
            self._begin(wall_ns)
            now = self.clock.now(wall_ns)
            if now is None or self.start_ns is None:  # publisher clock, nothing arrived: no sensing time yet
                return []
            horizon = now - self.binding.reorder_window_ns
            records = list(replay(self.monitor, self.ingest.advance(horizon), self.summary))
            if horizon < self.start_ns:  # the window still covers the start of monitoring
                return records
            for record in self.monitor.tick_ns(horizon):
                if isinstance(record, Verdict):
                    self.summary.verdicts[record.verdict] += 1
                else:
                    self.summary.mode_changes += 1
                    self.summary.mode = record.target
                records.append(record)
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


class SessionUnavailable(Exception):
    """The Zenoh session cannot be opened (a bad endpoint, a port in use); ``str()`` is one line."""


def open_session(connect: list[str], listen: list[str]):
    """``zenoh.open`` on exactly these endpoints; raises :class:`SessionUnavailable` with Zenoh's reason."""
    import zenoh

    try:
        return zenoh.open(zenoh_config(connect, listen))
    except zenoh.ZError as error:
        text = re.sub(r" at \S+\.rs:\d+\.?", "", str(error)).strip()
        raise SessionUnavailable(" ".join(text.split())) from None


def status_line(session: LiveSession) -> str:
    flags = "  ".join(f"{k}: {v}" for k, v in session.monitor.latest_verdicts().items())
    mode = f"  mode: {session.monitor.mode}" if session.monitor.mode is not None else ""
    s = session.summary
    return f"{s.lines} messages ({s.rejected} rejected)  {flags}{mode}"


class _Stop:
    """SIGINT and SIGTERM end the loop like ``--duration`` does (the main thread only; restored on exit)."""

    def __init__(self, done: threading.Event):
        self.done, self.signal, self._saved = done, None, {}

    def __enter__(self) -> _Stop:
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                self._saved[number] = signal.signal(number, self._handle)
        return self

    def _handle(self, number, frame) -> None:
        self.signal = signal.Signals(number).name
        self.done.set()

    def __exit__(self, *exc) -> None:
        for number, handler in self._saved.items():
            signal.signal(number, handler)


class _Publisher:
    """Records out: to ``emit`` and onto ``<prefix>/verdicts/<id>``, ``<prefix>/modes``, ``<prefix>/rejections``."""

    def __init__(self, z, prefix: str, emit: Callable[[Record], None]):
        self.z, self.prefix, self.emit, self.keys = z, prefix, emit, {}

    def __call__(self, records: list[Record]) -> None:
        import orjson

        for record in records:
            self.emit(record)
            if isinstance(record, Verdict):
                key = f"{self.prefix}/verdicts/{record.requirement}"
            elif isinstance(record, ModeChange):
                key = f"{self.prefix}/modes"
            else:
                key = f"{self.prefix}/rejections"
            if key not in self.keys:
                self.keys[key] = self.z.declare_publisher(key)
            self.keys[key].put(orjson.dumps(record.to_dict()))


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
) -> str | None:
    """Subscribe, evaluate and publish until the duration, the silence limit, the message count
    or SIGINT / SIGTERM; returns the name of the signal that stopped it, or None.

    When nothing has arrived after ``warn_after_s``, ``warn`` says so once (what
    was subscribed, and where), since a monitor that hears nothing only says black.
    """
    done = threading.Event()
    with open_session(connect, listen) as z, _Stop(done) as stop:
        publish, output_lock = _Publisher(z, prefix, emit), threading.Lock()

        def on_sample(sample) -> None:  # one lock around evaluating and emitting: records leave in order
            with output_lock:
                publish(session.on_sample(str(sample.key_expr), sample.payload.to_bytes(), time.time_ns()))
            if max_messages is not None and session.received >= max_messages:
                done.set()

        subscribers = [z.declare_subscriber(key, on_sample) for key in session.subscriptions()]
        session.start(time.time_ns())
        where = ", ".join([*(f"connect {e}" for e in connect), *(f"listen {e}" for e in listen)])
        limits = (duration_s, silence_s, warn_after_s, warn, where)
        _loop(session, done, publish, output_lock, period_s, status, limits)
        for subscriber in subscribers:
            subscriber.undeclare()
        with output_lock:
            publish(session.close())
    if status:
        print(file=sys.stderr)
    return stop.signal


def _loop(session, done, publish, output_lock, period_s, status, limits) -> None:
    """Timer ticks every ``period_s`` until ``done`` or a limit; the status line and the nothing-arrived warning."""
    duration_s, silence_s, warn_after_s, warn, where = limits
    started, last_status, warned = time.monotonic(), 0.0, warn is None or warn_after_s is None
    while not done.wait(period_s):
        with output_lock:
            publish(session.on_timer(time.time_ns()))
        now = time.monotonic()
        if status and now - last_status > 0.1:
            last_status = now
            print("\r" + status_line(session)[:160].ljust(100), end="", file=sys.stderr, flush=True)
        if not warned and session.received == 0 and now - started >= warn_after_s:
            warned = True
            warn(_nothing_arrived(session, warn_after_s, where))
        if duration_s is not None and now - started >= duration_s:
            return
        if silence_s is not None and session.last_arrival_ns is not None and time.time_ns() - session.last_arrival_ns > silence_s * 1e9:
            return


def _nothing_arrived(session: LiveSession, after_s: float, where: str) -> str:
    return (
        f"nothing has arrived after {after_s:g} s ({where}; keys {', '.join(session.subscriptions())}): "
        "is the stack running, and is this the right endpoint and domain?"
    )
