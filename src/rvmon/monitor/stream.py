"""The one stream driver: every input item stepped through a monitor and counted.

``Monitor.run`` (the Python API), ``rvmon.replay`` and every command that reads
a file or a recording drive the monitor through :func:`drive`, so an item is
accounted for the same way everywhere: a located event gives its records (or a
rejection with its line), a blank line and an absorbed input are counted and
give none, a rejection is passed on.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

from rvmon.monitor.events import EgoEvent
from rvmon.monitor.markers import Absorbed, Blank, LocatedEvent
from rvmon.monitor.records import EventRejected, ModeChange, Record, Rejection

if TYPE_CHECKING:
    from rvmon.monitor.engine import Monitor

_VERDICT_KEYS = ("consistent", "inconsistent", "no_data", "satisfied", "violated")


@dataclass
class Summary:
    """What happened to the input: ``lines == accepted + rejected + blank``.

    For a recording, ``lines`` counts its messages on bound topics (``unit``).
    """

    unit: str = "lines"
    lines: int = 0
    accepted: int = 0
    rejected: int = 0
    blank: int = 0
    ego_events: int = 0
    object_events: int = 0
    calibrations: int = 0  # camera calibration messages that agree with the spec (recordings)
    verdicts: Counter = field(default_factory=Counter)
    mode_changes: int = 0
    mode: str | None = None

    def add(self, later: Summary) -> None:
        """Count in the input that followed this summary's (a piece of the same drive)."""
        for name in (f.name for f in fields(self)):
            if isinstance(count := getattr(later, name), int):
                setattr(self, name, getattr(self, name) + count)
        self.verdicts.update(later.verdicts)
        if later.mode is not None:  # the mode after the latest change
            self.mode = later.mode

    @property
    def verdicts_emitted(self) -> int:
        return sum(self.verdicts.values())

    def to_dict(self) -> dict:
        return {
            "lines": self.lines,
            "accepted": self.accepted,
            "rejected": self.rejected,
            "blank": self.blank,
            "events": {"ego": self.ego_events, "objects": self.object_events}
            | ({"calibrations": self.calibrations} if self.calibrations else {}),
            "verdicts": {"total": self.verdicts_emitted, **{k: self.verdicts.get(k, 0) for k in _VERDICT_KEYS}},
            "mode_changes": self.mode_changes,
            "mode": self.mode,
        }

    def render(self) -> str:
        v = self.to_dict()["verdicts"]
        unit = self.unit if self.lines != 1 else self.unit.removesuffix("s")
        text = (
            f"{self.lines} {unit}: {self.accepted} accepted ({self.ego_events} ego, "
            + (f"{_count(self.calibrations, 'camera calibration')}, " if self.calibrations else "")
            + f"{_count(self.object_events, 'object list')}), "
            f"{self.rejected} rejected"
        )
        if self.unit == "lines" or self.blank:  # recordings have no blank lines
            text += f", {self.blank} blank"
        text += f"; {_count(v['total'], 'verdict')}: {v['consistent']} consistent, {v['inconsistent']} inconsistent, {v['no_data']} no_data"
        if v["satisfied"] or v["violated"]:
            text += f", {v['satisfied']} satisfied, {v['violated']} violated"
        if self.mode is not None or self.mode_changes:
            text += f"; {_count(self.mode_changes, 'mode change')}, final mode: {self.mode}"
        return text


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def drive(
    monitor: Monitor,
    items: Iterable[LocatedEvent | Rejection | Blank | Absorbed],
    summary: Summary,
    on_reject: Callable[[Rejection], None] | None = None,
) -> Iterator[Record]:
    """Step ``monitor`` through ``items`` in order, counting each into ``summary``; yield its records and
    the rejections (each also to ``on_reject``)."""
    for item in items:
        summary.lines += 1
        if isinstance(item, LocatedEvent):  # the common case first
            try:
                verdicts = monitor.feed(item.event, item.line)
            except EventRejected as error:
                item = Rejection(item.line, str(error))
            except Exception as error:  # contained: one line never ends the run
                item = Rejection(item.line, f"internal error on this line, which is not evaluated: {type(error).__name__}: {error}")
            else:
                summary.accepted += 1
                if isinstance(item.event, EgoEvent):
                    summary.ego_events += 1
                    continue
                summary.object_events += 1
                for record in verdicts:
                    if isinstance(record, ModeChange):
                        summary.mode_changes += 1
                        summary.mode = record.target
                    else:
                        summary.verdicts[record.verdict] += 1  # a StrEnum: counts by its string
                yield from verdicts
                continue
        elif isinstance(item, Blank):
            summary.blank += 1
            continue
        elif isinstance(item, Absorbed):
            summary.accepted += 1
            if item.kind == "calibration":
                summary.calibrations += 1
            else:
                summary.ego_events += 1
            continue
        summary.rejected += 1
        if on_reject is not None:
            on_reject(item)
        yield item
