"""A bounded reorder window: restores sensing-time order within a fixed lateness.

Recordings and live middleware deliver messages in arrival (log-time) order,
while the monitor needs them in sensing-time (stamp) order. The window holds
items until an item at least ``window`` newer has been seen, then releases
them in stamp order. An item older than something already released arrived
too late to be put in order: :meth:`ReorderWindow.push` says so and the
caller rejects it (it is counted, never silently dropped). Ties keep arrival
order. A zero window releases each item at once.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from typing import Generic, TypeVar

T = TypeVar("T")


class TooLate(ValueError):
    """An item older than the newest released one; ``str()`` says by how much."""


@dataclass
class ReorderWindow(Generic[T]):
    window_ns: int
    _heap: list[tuple[int, int, T]] = field(default_factory=list)
    _arrivals: int = 0
    _newest_ns: int | None = None
    released_ns: int | None = None  # stamp of the newest released item
    too_late: int = 0  # items refused as too late
    needed_ns: int = 0  # the smallest window that would have kept every refused item

    def note(self) -> str | None:
        """What the summary says when items were too late, or None."""
        if not self.too_late:
            return None
        return (
            f"{self.too_late} message{'s' if self.too_late != 1 else ''} arrived too late for the reorder window "
            f"({self.window_ns / 1e6:g} ms); a window of {self.needed_ns / 1e6:g} ms would have kept "
            f"{'them' if self.too_late != 1 else 'it'}"
        )

    def push(self, stamp_ns: int, item: T) -> list[T]:
        """Add an item; return what the window now releases (in stamp order).

        Raises :class:`TooLate` when ``stamp_ns`` is before an already released item.
        """
        if self.released_ns is not None and stamp_ns < self.released_ns:
            late_ms = (self.released_ns - stamp_ns) / 1e6
            self.too_late += 1
            newest = self._newest_ns if self._newest_ns is not None else self.released_ns
            self.needed_ns = max(self.needed_ns, max(newest, self.released_ns + self.window_ns) - stamp_ns)
            raise TooLate(
                f"stamp {stamp_ns / 1e9} s arrived after a message stamped {late_ms:g} ms later was already released "
                f"(reorder window {self.window_ns / 1e6:g} ms)"
            )
        heap = self._heap
        heapq.heappush(heap, (stamp_ns, self._arrivals, item))
        self._arrivals += 1
        if self._newest_ns is None or stamp_ns > self._newest_ns:
            self._newest_ns = stamp_ns
        horizon = self._newest_ns - self.window_ns
        if heap[0][0] > horizon:  # the common case: nothing settled yet
            return []
        return self.release_until(horizon)

    def release_until(self, stamp_ns: int) -> list[T]:
        """Release every held item stamped at or before ``stamp_ns`` (for timers and the end)."""
        out = []
        heap = self._heap
        while heap and heap[0][0] <= stamp_ns:
            stamp, _, item = heapq.heappop(heap)
            self.released_ns = stamp
            out.append(item)
        return out

    def advance(self, stamp_ns: int) -> list[T]:
        """Commit to ``stamp_ns`` (a live timer): release what is held up to it, and from now
        on treat anything stamped earlier as too late."""
        out = self.release_until(stamp_ns)
        if self.released_ns is None or stamp_ns > self.released_ns:
            self.released_ns = stamp_ns
        return out

    def flush(self) -> list[T]:
        """Release everything held (the end of a recording)."""
        if not self._heap:
            return []
        return self.release_until(max(stamp for stamp, _, _ in self._heap))

    def state_key(self, arrival=lambda item: None) -> tuple:
        """The held items (by stamp, and ``arrival(item)``: their order of arrival) and the clock (rvmon.fleet)."""
        held = tuple(sorted((stamp, arrival(item)) for stamp, _, item in self._heap))
        return (held, self.released_ns, self._newest_ns)

    def __len__(self) -> int:
        return len(self._heap)
