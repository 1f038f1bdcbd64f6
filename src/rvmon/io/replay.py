"""Offline replay of a recorded drive with full accounting of every input line."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

from rvmon.monitor.engine import Monitor
from rvmon.monitor.markers import Absorbed, Blank, LocatedEvent
from rvmon.monitor.records import Record, Rejection
from rvmon.monitor.stream import Summary, drive

__all__ = ["Summary", "replay"]


def replay(
    monitor: Monitor,
    items: Iterable[LocatedEvent | Rejection | Blank | Absorbed],
    summary: Summary,
    on_reject: Callable[[Rejection], None] | None = None,
) -> Iterator[Record]:
    """Run the monitor over located input items, counting each into ``summary``: the one engine, live and
    offline alike (a long file is split over processes by rvmon.fleet.parallel_replay, not run otherwise)."""
    return drive(monitor, items, summary, on_reject)
