"""Output records: verdicts (with their traces) and rejected input lines.

Both serialise to one JSON object per line with a ``kind`` field, in input
order, so one stream accounts for every input line. Serialisation is
deterministic: fixed key order, no NaN, rounded trace numbers.

Records are immutable all the way down: traces are frozen records
(:mod:`rvmon.monitor.trace`), other dicts are :class:`FrozenDict` and lists
:class:`FrozenList`, so a sink that edits a record it was handed fails loudly
instead of changing what other sinks see. One msgspec encoder writes every
record, traces straight from their typed fields.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import msgspec

from rvmon.monitor.safe_zone import RoiError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from rvmon.monitor.events import EgoEvent
    from rvmon.monitor.objects import ObjectList
    from rvmon.monitor.safe_zone import RegionOfInterest, SafeZone
    from rvmon.monitor.trace import Trace


class EventRejected(ValueError):
    """The monitor refused an event; its state is unchanged. ``str()`` is the reason (a :class:`Rejection`)."""


class Evaluation:
    """What one instant of the monitor saw: the ego state, its ROI and the latest lists (immutable).

    The ROI depends only on the ego state, so it is computed on first use (and
    shared with the monitor's own cache); ``roi`` is None without an ego state or
    when no ROI can be computed from it.
    """

    __slots__ = ("_lists", "_roi", "_safe_zone", "ego")

    def __init__(self, ego: EgoEvent | None, roi: RegionOfInterest | None, lists: Mapping[str, ObjectList], safe_zone: SafeZone):
        self.ego = ego
        self._lists = dict(lists)  # a copy: the monitor's latest lists move on
        self._roi = roi
        self._safe_zone = safe_zone

    @property
    def lists(self) -> Mapping[str, ObjectList]:
        """The latest list of each source at that instant (read-only)."""
        return MappingProxyType(self._lists)

    @property
    def roi(self) -> RegionOfInterest | None:
        if self._roi is None and self.ego is not None:
            try:
                self._roi = self._safe_zone.region(self.ego.speed, self.ego.steering_angle)
            except RoiError:
                return None
        return self._roi


class FrozenDict(dict):
    """A dict that refuses every change (written as a plain JSON object)."""

    __slots__ = ()

    def _refuse(self, *args, **kwargs):
        raise TypeError("records are immutable: copy with dict(...) to change one")

    __setitem__ = __delitem__ = __ior__ = clear = pop = popitem = setdefault = update = _refuse  # type: ignore[assignment]

    def __hash__(self) -> int:  # type: ignore[override]
        return hash(tuple(self.items()))

    def __copy__(self) -> FrozenDict:
        return self

    def __deepcopy__(self, memo) -> FrozenDict:
        return self


class FrozenList(list):
    """A list that refuses every change; equal to the plain list with the same items."""

    __slots__ = ()

    def _refuse(self, *args, **kwargs):
        raise TypeError("records are immutable: copy with list(...) to change one")

    __setitem__ = __delitem__ = __iadd__ = __imul__ = append = clear = extend = insert = pop = remove = reverse = sort = _refuse  # type: ignore[assignment]

    def __hash__(self) -> int:  # type: ignore[override]
        return hash(tuple(self))

    def __copy__(self) -> FrozenList:
        return self

    def __deepcopy__(self, memo) -> FrozenList:
        return self


def freeze(value: Any) -> Any:
    """Dicts to :class:`FrozenDict`, lists and tuples to :class:`FrozenList`, recursively; frozen parts are shared."""
    cls = value.__class__
    if cls is FrozenDict or cls is FrozenList:
        return value
    if cls is dict:
        return FrozenDict({k: freeze(v) for k, v in value.items()})
    if cls is list or cls is tuple:
        return FrozenList([freeze(v) for v in value])
    return value


class VerdictValue(StrEnum):
    """The function monitor's flag: green, red or black in the paper's control centre."""

    CONSISTENT = "consistent"
    INCONSISTENT = "inconsistent"
    NO_DATA = "no_data"
    # verdicts of temporal requirements
    SATISFIED = "satisfied"
    VIOLATED = "violated"

    @property
    def colour(self) -> str:
        return {"consistent": "green", "satisfied": "green", "inconsistent": "red", "violated": "red", "no_data": "black"}[self.value]


class Verdict:
    """One requirement's verdict at one instant, with the trace that explains it (immutable).

    ``evaluated`` is what the monitor saw at that instant (ego state, ROI, lists);
    ``t_ns`` the exact instant (``t`` is its display form in seconds); ``trace``
    a typed, frozen record of :mod:`rvmon.monitor.trace`.
    """

    __slots__ = ("evaluated", "requirement", "t_ns", "trace", "trigger", "verdict")

    def __init__(
        self,
        t: float | None,
        requirement: str,
        verdict: VerdictValue,
        trigger: dict,
        trace: Trace,
        evaluated: Evaluation | None = None,
        t_ns: int | None = None,
    ):
        setter = object.__setattr__
        setter(self, "requirement", requirement)
        setter(self, "verdict", verdict)
        setter(self, "trigger", trigger if trigger.__class__ is FrozenDict else freeze(trigger))
        setter(self, "trace", trace)
        setter(self, "evaluated", evaluated)
        if t_ns is None:
            t_ns = round(t * 1e9)
        elif t is not None and t != t_ns / 1e9:  # two instants for one verdict: refuse rather than pick one
            raise ValueError(f"a verdict at t = {t!r} s and t_ns = {t_ns!r} ns: give one instant (t_ns, or t = t_ns / 1e9)")
        setter(self, "t_ns", t_ns)

    @property
    def t(self) -> float:
        """Seconds, for display: the double nearest to the exact instant ``t_ns``."""
        return self.t_ns / 1e9

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"records are immutable: cannot set '{name}'")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"records are immutable: cannot delete '{name}'")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Verdict):
            return NotImplemented
        return (self.t_ns, self.requirement, self.verdict, self.trigger, self.trace) == (
            other.t_ns, other.requirement, other.verdict, other.trigger, other.trace,
        )  # fmt: skip

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        fields = f"t={self.t!r}, requirement={self.requirement!r}, verdict={self.verdict!r}"
        return f"Verdict({fields}, trigger={self.trigger!r}, trace={self.trace!r})"

    def to_dict(self) -> dict:
        """The record as plain data (a fresh copy), exactly as it is written to JSON."""
        return msgspec.json.decode(to_json_bytes(self))

    def _serialisable(self) -> dict:
        return {
            "kind": "verdict",
            "t": self.t,
            "requirement": self.requirement,
            "verdict": self.verdict._value_,
            "trigger": self.trigger,
            "trace": self.trace,
        }


@dataclass(frozen=True, slots=True)
class Rejection:
    """An input line or event that was not accepted, and why; it carries no verdict."""

    line: int | None
    reason: str
    at: dict | None = None  # where in a recording or on the wire: topic, message index, log time, stamp

    def __post_init__(self) -> None:
        object.__setattr__(self, "at", freeze(self.at))

    def to_dict(self) -> dict:
        record = {"kind": "rejected", "line": self.line, "reason": self.reason}
        if self.at is not None:
            record["at"] = self.at
        return record


@dataclass(frozen=True, slots=True)
class ModeChange:
    """Mode Control switched the vehicle's mode, and why."""

    t: float
    source: str
    target: str
    because: dict
    t_ns: int | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "because", freeze(self.because))
        if self.t_ns is None:
            object.__setattr__(self, "t_ns", round(self.t * 1e9))

    def to_dict(self) -> dict:
        return {"kind": "mode", "t": self.t, "from": self.source, "to": self.target, "because": self.because}


Record = Verdict | Rejection | ModeChange


_ENCODER = msgspec.json.Encoder()


def to_json(record: Record) -> str:
    """One record as one line of compact JSON (no trailing newline).

    Floats are written in their shortest round-trip form and fields in a fixed
    order, so the same record always gives the same bytes.
    """
    return to_json_bytes(record)[:-1].decode()


def to_json_bytes(record: Record) -> bytes:
    """:func:`to_json` as UTF-8 bytes with the line's newline, for sinks."""
    buffer = bytearray()
    append_json_line(record, buffer)
    return bytes(buffer)


def append_json_line(record: Record, buffer: bytearray) -> None:
    """Append :func:`to_json_bytes` of ``record`` to ``buffer`` (sinks that write many records at once)."""
    _ENCODER.encode_into(record._serialisable() if record.__class__ is Verdict else record.to_dict(), buffer, -1)
    buffer.append(10)  # the newline
