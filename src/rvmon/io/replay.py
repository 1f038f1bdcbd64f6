"""Offline replay of a recorded drive with full accounting of every input line."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

from rvmon.monitor.batch import chunks, prepare, prepares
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
    engine: str = "stream",
) -> Iterator[Record]:
    """Run the monitor over located input items, counting each into ``summary``.

    ``engine="stream"`` feeds them one by one; ``"batch"`` prepares a chunk of
    items at a time where that saves work (:func:`rvmon.monitor.batch.prepares`),
    else feeds them one by one too. The records are the same, byte for byte.
    """
    if engine not in ("batch", "stream"):
        raise ValueError(f"engine must be 'batch' or 'stream', not {engine!r}")
    if engine == "stream" or not prepares(monitor):
        return drive(monitor, items, summary, on_reject)  # the records straight from the stepping loop
    return _replay_prepared(monitor, items, summary, on_reject)


def _replay_prepared(
    monitor: Monitor,
    items: Iterable[LocatedEvent | Rejection | Blank | Absorbed],
    summary: Summary,
    on_reject: Callable[[Rejection], None] | None,
) -> Iterator[Record]:
    """The batch engine where preparing saves work: a chunk of items prepared, then stepped."""
    try:
        for chunk in chunks(items):
            prepare(monitor, chunk)
            yield from drive(monitor, chunk, summary, on_reject)
    finally:
        monitor._prepared.clear()
        monitor._prebuilt.clear()
