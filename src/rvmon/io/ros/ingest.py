"""Serialized ROS 2 messages -> located events and rejections, in sensing-time order.

The same pipeline serves recordings and live topics, so that both give the
same verdicts for the same messages:

    raw CDR --decode--> message --convert--> part --reorder window--> ego assembly --> event

Every message ends up as exactly one item: an event (``LocatedEvent``, its
``line`` the message's arrival index) or a :class:`~rvmon.monitor.records.Rejection`
that says why, with the topic, arrival index, log time and stamp.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping

from rosbags.typesys.store import Typestore

from rvmon.diagnostics import Diagnostic
from rvmon.dsl import ir
from rvmon.io.reorder import ReorderWindow, TooLate
from rvmon.io.ros import RecordingDamaged
from rvmon.io.ros.binding import LoadedBinding, TopicBinding
from rvmon.io.ros.cdr_fast import layouts_match
from rvmon.io.ros.convert import (
    CAMERA_INFO,
    EGO_FIELDS,
    EGO_QUANTITIES,
    OBJECT_TYPES,
    VISION_2D,
    CalibrationPart,
    ConversionError,
    DecodeError,
    Decoder,
    EgoPart,
    ObjectsPart,
    decoder_for,
    ego_fields,
)
from rvmon.io.ros.ego_state import EgoAssembler, EgoIncomplete, EgoPending
from rvmon.io.ros.recording import RawMessage
from rvmon.io.ros.types import build_typestore
from rvmon.monitor.events import EventError
from rvmon.monitor.markers import Absorbed, LocatedEvent
from rvmon.monitor.records import Rejection

Item = LocatedEvent | Rejection | Absorbed


def _position(raw: RawMessage, stamp_ns: int | None = None) -> dict:
    at = {"topic": raw.topic, "message": raw.index, "log_time": raw.log_ns / 1e9}
    if stamp_ns is not None:
        at["stamp"] = stamp_ns / 1e9
    return at


def _field_exists(store: Typestore, typename: str, path: str) -> bool:
    from rosbags.typesys.base import Nodetype

    for name in path.split("."):
        if typename not in store.fielddefs:
            return False
        fields = dict(store.fielddefs[typename][1])
        if name not in fields:
            return False
        nodetype, detail = fields[name]
        typename = detail if nodetype == Nodetype.NAME else ""
    return True


def topic_problem(
    topic: str, entry: TopicBinding, msgtype: str, store: Typestore, spec: ir.Spec | None = None
) -> tuple[tuple, str, str | None] | None:
    """Why ``topic`` of ``msgtype`` cannot feed its binding entry: (binding key, message, expected), or None."""
    where = ("topics", topic, "<key>")
    if entry.type is not None and entry.type != msgtype:
        return ("topics", topic, "type"), f"topic {topic} carries {msgtype}, not {entry.type}", None
    if msgtype not in store.fielddefs:
        return where, f"unknown message type {msgtype} on {topic}: no definition shipped or recorded", None
    if entry.source != "ego":
        camera = _camera_of(spec, entry.source)
        if msgtype in (CAMERA_INFO, VISION_2D) and spec is not None and camera is None:
            what = "a camera calibration" if msgtype == CAMERA_INFO else "image boxes"
            return where, f"{msgtype} on {topic} is {what}, but '{entry.source}' is a bird's-eye object list in the spec", None
        if msgtype == CAMERA_INFO:
            return None
        if camera is not None and msgtype != VISION_2D:
            return where, f"'{entry.source}' gives image boxes with depth in the spec, but {topic} carries {msgtype}", VISION_2D
        if msgtype not in OBJECT_TYPES:
            return where, f"{msgtype} on {topic} is not an object list rvmon reads", " or ".join(OBJECT_TYPES)
        return None
    fields = ego_fields(entry, msgtype)
    unknown = [q for q in fields if q not in (*EGO_QUANTITIES, "stamp")]
    if unknown:
        return ("topics", topic, "fields"), f"unknown ego quantity: {', '.join(unknown)}", ", ".join(EGO_QUANTITIES)
    missing = [f"{q} ({p})" for q, p in fields.items() if not _field_exists(store, msgtype, p)]
    if missing:
        return where, f"{msgtype} has no field {', '.join(missing)}", "a field path in the message"
    if not set(fields) & set(EGO_QUANTITIES):
        known = ", ".join(EGO_FIELDS)
        return where, f"rvmon does not know which field of {msgtype} is the speed or steering angle", f"'fields:' or one of {known}"
    return None


def _camera_of(spec: ir.Spec | None, source: str) -> ir.Camera | None:
    """The spec's camera of a source of image boxes (None for a bird's-eye source or without a spec)."""
    if spec is None:
        return None
    declared = next((s for s in spec.object_sources if s.name == source), None)
    return None if declared is None or declared.camera is None else spec.camera(declared.camera)


def check_topics(
    loaded: LoadedBinding,
    available: Mapping[str, str],
    store: Typestore,
    origin: str,
    spec: ir.Spec | None = None,
    damaged: RecordingDamaged | None = None,
) -> dict[str, str]:
    """Each bound topic exists in ``available`` (topic -> type) with a type rvmon can read.

    Returns topic -> message type. Raises a located binding error naming every
    problem before any message is read; for a recording whose readable part ends
    early (``damaged``), a bound topic it lacks is the damage, not the binding's
    fault: :class:`RecordingDamaged`.
    """
    missing = sorted(topic for topic in loaded.binding.topics if topic not in available)
    if missing and damaged is not None:
        said = f"{damaged.reason}; before the damage there is no channel of {', '.join(missing)}"
        raise RecordingDamaged(damaged.after, damaged.where, said)
    problems: list[Diagnostic] = []
    types: dict[str, str] = {}
    for topic, entry in loaded.binding.topics.items():
        msgtype = available.get(topic)
        if msgtype is None:
            listed = ", ".join(sorted(available)) or "none"
            problems.append(loaded.error(("topics", topic, "<key>"), f"topic {topic} is not in {origin}", f"one of its topics: {listed}"))
            continue
        problem = topic_problem(topic, entry, msgtype, store, spec)
        if problem is not None:
            problems.append(loaded.error(*problem))
            continue
        types[topic] = msgtype
    for source in [s.name for s in spec.object_sources] if spec is not None else []:
        fed = [t for t in loaded.binding.topics_of(source) if types.get(t, "") != CAMERA_INFO]
        if loaded.binding.topics_of(source) and not fed:
            problems.append(loaded.error(("topics",), f"only a camera calibration feeds '{source}'", "a topic with its detections"))
    if not problems:
        problems.extend(_ego_coverage(loaded, types))
    if problems:
        raise loaded.fail(problems)
    return types


def _ego_coverage(loaded: LoadedBinding, types: Mapping[str, str]) -> list[Diagnostic]:
    """Some bound ego topic gives the speed and some the steering angle."""
    given: set[str] = set()
    for topic in loaded.binding.topics_of("ego"):
        if topic in types:
            given |= set(ego_fields(loaded.binding.topics[topic], types[topic]))
    return [
        loaded.error(("topics",), f"no ego topic gives the {name.replace('_', ' ')}", "an ego topic of a type that has it, or 'fields:'")
        for name in ("speed", "steering_angle")
        if name not in given
    ]


class Ingest:
    """Stateful: converters per topic, the reorder window and the ego assembly."""

    def __init__(self, loaded: LoadedBinding, spec: ir.Spec, store: Typestore, types: Mapping[str, str]):
        self._binding = loaded.binding
        self._spec = spec
        self._store = store
        self._shipped = build_typestore()
        self._types: dict[str, str] = {}
        self._decoders: dict[str, Decoder] = {}
        self._seq: dict[str, int] = {}
        for topic, msgtype in types.items():
            self._add(topic, msgtype)
        self._window: ReorderWindow[tuple[RawMessage, EgoPart | ObjectsPart]] = ReorderWindow(self._binding.reorder_window_ns)
        self._ego = EgoAssembler(next(s.stale_after_ns for s in spec.sources if s.kind == "ego"))
        self.reorder_rejections = 0
        self.last_stamp_ns: int | None = None  # of the last message that converted

    def _add(self, topic: str, msgtype: str) -> None:
        self._types[topic] = msgtype
        fast = layouts_match(self._store, msgtype, self._shipped)  # the fast readers know the shipped layouts only
        entry = self._binding.topics[topic]
        camera = _camera_of(self._spec, entry.source)
        self._decoders[topic] = decoder_for(entry, msgtype, self._binding, self._store, fast, camera)
        self._seq[topic] = 0

    def type_of(self, topic: str) -> str | None:
        return self._types.get(topic)

    def bind(self, topic: str, msgtype: str) -> str | None:
        """Learn a live topic's type (from its key expression); returns why it cannot be read, or None."""
        problem = topic_problem(topic, self._binding.topics[topic], msgtype, self._store, self._spec)
        if problem is not None:
            return problem[1]
        self._add(topic, msgtype)
        return None

    def resume(self, seq: dict[str, int]) -> None:
        """Continue a stream read from its middle: each topic's messages decoded before it (rvmon.fleet)."""
        self._seq.update({topic: n for topic, n in seq.items() if topic in self._seq})

    @property
    def seq(self) -> dict[str, int]:
        return dict(self._seq)

    def state_key(self) -> tuple:
        """Everything this stage holds that can reach a later item: the held messages (by stamp and arrival),
        the reorder window's clock, the ego parts and each topic's sequence number."""
        window = self._window.state_key(lambda held: held[0].index)  # items are (raw message, part)
        return (window, self._ego.state_key(), tuple(sorted(self._seq.items())))

    def decode(self, raw: RawMessage) -> EgoPart | ObjectsPart | CalibrationPart:
        """One message as a part, without changing any state (raises DecodeError or ConversionError)."""
        return self._decoders[raw.topic](raw.data, self._seq[raw.topic])

    def push(self, raw: RawMessage) -> list[Item]:
        """One arrived message; returns what becomes ready (possibly nothing yet)."""
        seq = self._seq[raw.topic]
        try:
            part = self._decoders[raw.topic](raw.data, seq)
        except (DecodeError, ConversionError) as error:
            return [Rejection(raw.index, str(error), _position(raw))]
        self._seq[raw.topic] = seq + 1
        self.last_stamp_ns = part.stamp_ns
        try:
            released = self._window.push(part.stamp_ns, (raw, part))
        except TooLate as error:
            self.reorder_rejections += 1
            return [Rejection(raw.index, f"out of order: {error}", _position(raw, part.stamp_ns))]
        return self._finish(released)

    def reorder_note(self) -> str | None:
        """The summary's note on messages the reorder window refused (which window would have kept them)."""
        return self._window.note()

    def advance(self, stamp_ns: int) -> list[Item]:
        """Commit to ``stamp_ns`` (a live timer): release what is held up to it; later
        messages stamped before it are rejected as out of order."""
        return self._finish(self._window.advance(stamp_ns))

    def flush(self) -> list[Item]:
        """The end of the input: release everything held."""
        return self._finish(self._window.flush())

    def run(self, messages: Iterable[RawMessage]) -> Iterator[Item]:
        for raw in messages:
            yield from self.push(raw)
        yield from self.flush()

    def _finish(self, held: list[tuple[RawMessage, EgoPart | ObjectsPart | CalibrationPart]]) -> list[Item]:
        out: list[Item] = []
        for raw, part in held:
            if type(part) is ObjectsPart:
                out.append(LocatedEvent(raw.index, part.event))
                continue
            if type(part) is CalibrationPart:  # checked against the spec's camera, nothing to monitor
                if part.problem is None:
                    out.append(Absorbed(raw.index, "calibration"))
                else:
                    out.append(Rejection(raw.index, part.problem, _position(raw, part.stamp_ns)))
                continue
            try:
                out.append(LocatedEvent(raw.index, self._ego.add(part)))
            except EgoPending:
                out.append(Absorbed(raw.index))
            except (EgoIncomplete, EventError) as error:
                out.append(Rejection(raw.index, str(error), _position(raw, part.stamp_ns)))
        return out
