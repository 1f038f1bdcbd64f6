"""Serialized ROS 2 messages -> located events and rejections, in sensing-time order.

The same pipeline serves recordings and live topics, so that both give the
same verdicts for the same messages:

    raw CDR --decode--> message --convert--> part --reorder window--> ego assembly --> event

Every message ends up as exactly one item: an event (``LocatedEvent``, its
``line`` the message's arrival index) or a :class:`~rvmon.verdict.Rejection`
that says why, with the topic, arrival index, log time and stamp.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass

from rosbags.typesys.store import Typestore

from rvmon import ir
from rvmon.dsl.diagnostics import Diagnostic
from rvmon.events import EventError
from rvmon.io.ros.binding import LoadedBinding
from rvmon.io.ros.convert import (
    EGO_FIELDS,
    EGO_QUANTITIES,
    OBJECT_TYPES,
    ConversionError,
    Converter,
    EgoPart,
    ObjectsPart,
    converter_for,
    ego_fields,
)
from rvmon.io.ros.ego_state import EgoAssembler, EgoIncomplete, EgoPending
from rvmon.io.ros.recording import RawMessage
from rvmon.monitor import LocatedEvent
from rvmon.reorder import ReorderWindow, TooLate
from rvmon.replay import Absorbed
from rvmon.verdict import Rejection

Item = LocatedEvent | Rejection | Absorbed


@dataclass(frozen=True, slots=True)
class _Held:
    raw: RawMessage
    part: EgoPart | ObjectsPart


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


def check_topics(loaded: LoadedBinding, available: Mapping[str, str], store: Typestore, origin: str) -> dict[str, str]:
    """Each bound topic exists in ``available`` (topic -> type) with a type rvmon can read.

    Returns topic -> message type. Raises a located binding error naming every
    problem before any message is read.
    """
    problems: list[Diagnostic] = []
    types: dict[str, str] = {}
    for topic, entry in loaded.binding.topics.items():
        where = ("topics", topic, "<key>")
        msgtype = available.get(topic)
        if msgtype is None:
            listed = ", ".join(sorted(available)) or "none"
            problems.append(loaded.error(where, f"topic {topic} is not in {origin}", f"one of its topics: {listed}"))
            continue
        if entry.type is not None and entry.type != msgtype:
            problems.append(loaded.error(("topics", topic, "type"), f"topic {topic} carries {msgtype}, not {entry.type}"))
            continue
        if msgtype not in store.fielddefs:
            problems.append(loaded.error(where, f"unknown message type {msgtype} on {topic}: no definition shipped or recorded"))
            continue
        if entry.source == "ego":
            fields = ego_fields(entry, msgtype)
            unknown = [q for q in fields if q not in (*EGO_QUANTITIES, "stamp")]
            missing = [f"{q} ({p})" for q, p in fields.items() if q not in unknown and not _field_exists(store, msgtype, p)]
            if unknown:
                problems.append(
                    loaded.error(("topics", topic, "fields"), f"unknown ego quantity: {', '.join(unknown)}", ", ".join(EGO_QUANTITIES))
                )
            elif missing:
                problems.append(loaded.error(where, f"{msgtype} has no field {', '.join(missing)}", "a field path in the message"))
            elif not set(fields) & set(EGO_QUANTITIES):
                known = ", ".join(EGO_FIELDS)
                problems.append(
                    loaded.error(
                        where,
                        f"rvmon does not know which field of {msgtype} is the speed or steering angle",
                        f"'fields:' or one of {known}",
                    )
                )
        elif msgtype not in OBJECT_TYPES:
            problems.append(loaded.error(where, f"{msgtype} on {topic} is not an object list rvmon reads", " or ".join(OBJECT_TYPES)))
        types[topic] = msgtype
    steering = [
        t for t in loaded.binding.topics_of("ego") if t in types and "steering_angle" in ego_fields(loaded.binding.topics[t], types[t])
    ]
    speed = [t for t in loaded.binding.topics_of("ego") if t in types and "speed" in ego_fields(loaded.binding.topics[t], types[t])]
    for quantity, found in (("speed", speed), ("steering angle", steering)):
        if not found and not problems:
            problems.append(
                loaded.error(("topics",), f"no ego topic gives the {quantity}", "an ego topic of a type that has it, or 'fields:'")
            )
    if problems:
        raise loaded.fail(problems)
    return types


class Ingest:
    """Stateful: converters per topic, the reorder window and the ego assembly."""

    def __init__(self, loaded: LoadedBinding, spec: ir.Spec, store: Typestore, types: Mapping[str, str]):
        binding = loaded.binding
        self._store = store
        self._types = dict(types)
        self._converters: dict[str, Converter] = {t: converter_for(binding.topics[t], m, binding) for t, m in types.items()}
        self._seq = dict.fromkeys(types, 0)
        self._window: ReorderWindow[_Held] = ReorderWindow(binding.reorder_window_ns)
        self._ego = EgoAssembler(next(s.stale_after_ns for s in spec.sources if s.kind == "ego"))
        self.reorder_rejections = 0
        self.held_max = 0

    def push(self, raw: RawMessage) -> list[Item]:
        """One arrived message; returns what becomes ready (possibly nothing yet)."""
        try:
            msg = self._store.deserialize_cdr(raw.data, self._types[raw.topic])
        except Exception as error:  # a payload that does not decode as its type
            return [Rejection(raw.index, f"cannot decode {self._types[raw.topic]}: {type(error).__name__}: {error}", _position(raw))]
        seq = self._seq[raw.topic]
        try:
            part = self._converters[raw.topic](msg, seq)
        except (ConversionError, AttributeError, TypeError) as error:
            return [Rejection(raw.index, str(error), _position(raw))]
        self._seq[raw.topic] = seq + 1
        try:
            released = self._window.push(part.stamp_ns, _Held(raw, part))
        except TooLate as error:
            self.reorder_rejections += 1
            return [Rejection(raw.index, f"out of order: {error}", _position(raw, part.stamp_ns))]
        self.held_max = max(self.held_max, len(self._window))
        return self._finish(released)

    def release_until(self, stamp_ns: int) -> list[Item]:
        """Release what is held up to ``stamp_ns`` (a live timer: the window has passed)."""
        return self._finish(self._window.release_until(stamp_ns))

    def flush(self) -> list[Item]:
        """The end of the input: release everything held."""
        return self._finish(self._window.flush())

    def run(self, messages: Iterable[RawMessage]) -> Iterator[Item]:
        for raw in messages:
            yield from self.push(raw)
        yield from self.flush()

    def _finish(self, held: list[_Held]) -> list[Item]:
        out: list[Item] = []
        for item in held:
            part, raw = item.part, item.raw
            if isinstance(part, ObjectsPart):
                out.append(LocatedEvent(raw.index, part.event))
                continue
            try:
                out.append(LocatedEvent(raw.index, self._ego.add(part)))
            except EgoPending:
                out.append(Absorbed(raw.index))
            except (EgoIncomplete, EventError) as error:
                out.append(Rejection(raw.index, str(error), _position(raw, part.stamp_ns)))
        return out
