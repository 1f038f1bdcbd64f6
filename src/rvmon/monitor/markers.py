"""The items of an input stream, as every reader yields them and every engine consumes them.

A stream accounts for every input line or message: a :class:`LocatedEvent`
(an event with where it came from), a :class:`Blank` line, an :class:`Absorbed`
input that completes no event by itself, or a
:class:`~rvmon.monitor.records.Rejection` with its reason.
"""

from __future__ import annotations

import msgspec

from rvmon.monitor.events import EgoEvent, ObjectsEvent
from rvmon.monitor.records import Rejection


class LocatedEvent(msgspec.Struct, frozen=True, gc=False):
    """An event together with the input line it came from (immutable; one per input line, so a
    cheap struct)."""

    line: int | None
    event: EgoEvent | ObjectsEvent


class Blank:
    """An empty line: not an event, but counted so that every line is accounted for."""

    __slots__ = ("line",)

    def __init__(self, line: int):
        self.line = line


class Absorbed:
    """An accepted input that completes no event by itself (e.g. the first part of an ego
    state assembled from several topics): counted as accepted, it yields no record."""

    __slots__ = ("kind", "line")

    def __init__(self, line: int | None, kind: str = "ego"):
        self.line = line
        self.kind = kind  # "ego" (part of an ego state) or "calibration" (a camera calibration that agrees with the spec)


StreamItem = LocatedEvent | Blank | Absorbed | Rejection

__all__ = ["Absorbed", "Blank", "LocatedEvent", "Rejection", "StreamItem"]
