"""One input through the monitor, with observers: what campaigns and evidence bundles see of a run.

The input is any supported format (JSON Lines, a rosbag2 directory, an MCAP or
sqlite3 file). Records stream past the observers in order and are not kept,
so a one-hour drive needs no more memory than its statistics.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rvmon.dsl import ir
from rvmon.evidence.hypotheses import RunView
from rvmon.io.jsonl import bounded_lines, parse_lines
from rvmon.io.once import Digest, ReadOnce, snapshot_recording
from rvmon.io.replay import Summary, replay
from rvmon.io.ros import is_recording
from rvmon.monitor.engine import Monitor, compile_spec
from rvmon.monitor.events import EgoEvent
from rvmon.monitor.markers import LocatedEvent
from rvmon.monitor.records import ModeChange, Record, Verdict

Observer = Callable[[Record, Monitor], None]


@dataclass
class Odometer:
    """Distance driven, integrating |speed| between ego states (zero-order hold, for at most ``max_gap`` s:
    the ego state's staleness limit; across a longer gap nothing is known of the motion), and time span."""

    max_gap: float = float("inf")
    metres: float = 0.0
    _last: tuple[float, float] | None = None
    first_t: float | None = None
    last_t: float | None = None

    def observe(self, items: Iterable) -> Iterator:
        for item in items:
            if isinstance(item, LocatedEvent):
                event = item.event
                if self.first_t is None:
                    self.first_t = event.t
                self.last_t = event.t if self.last_t is None else max(self.last_t, event.t)
                if isinstance(event, EgoEvent):
                    if self._last is not None and event.t > self._last[0]:
                        self.metres += abs(self._last[1]) * min(event.t - self._last[0], self.max_gap)
                    self._last = (event.t, event.speed)
            yield item


@dataclass
class InputRun:
    """What is known of one input after its run."""

    path: Path
    summary: Summary
    view: RunView
    metres: float
    start: float | None  # first and last event time (s)
    end: float | None
    unread: int = 0  # messages on topics not bound (recordings)
    requirements: list[str] = field(default_factory=list)
    digest: Digest = field(default_factory=Digest)  # of the bytes evaluated


class ViewCollector:
    """Keeps the compact verdict sequence hypotheses need."""

    def __init__(self) -> None:
        self.verdicts: list[tuple[float, str, str]] = []
        self.modes: list[tuple[float, str]] = []

    def __call__(self, record: Record, monitor: Monitor) -> None:
        if isinstance(record, Verdict):
            self.verdicts.append((record.t, record.requirement, record.verdict.value))
        elif isinstance(record, ModeChange):
            self.modes.append((record.t, record.target))


@dataclass
class OpenInput:
    """An input opened for one run: its items, and ``finish()`` for the digest of the bytes evaluated
    (InputChanged if the input changed while read) or ``close()`` on a failed run."""

    items: Iterable
    unit: str
    drive: Any
    finish: Callable[[], Digest]
    close: Callable[[], None] = lambda: None


def input_items(path: Path, spec: ir.Spec, binding: Path | None) -> OpenInput:
    """Any supported input format, opened once."""
    if is_recording(path):
        from rvmon.io.ros.binding import default_binding_path, load_binding
        from rvmon.io.ros.drive import open_drive

        loaded = load_binding(binding or default_binding_path(spec.path))
        snapshot = snapshot_recording(path)  # the run reads the copy it hashed
        try:
            drive = open_drive(snapshot.path, spec, loaded)
        except BaseException:
            snapshot.close()
            raise

        def evaluated() -> Digest:
            snapshot.close()
            return Digest(snapshot.sha256, snapshot.size, 0)

        return OpenInput(drive.items(), "messages", drive, evaluated, snapshot.close)
    reading = ReadOnce(path)
    return OpenInput(parse_lines(bounded_lines(reading.reader)), "lines", None, reading.finish, reading.close)


def run_input(
    spec: ir.Spec,
    path: Path,
    observers: Iterable[Observer] = (),
    binding: Path | None = None,
    progress: Callable[[int], None] | None = None,
    keep_view: bool = True,
) -> InputRun:
    """Run a fresh monitor over one input; every record goes to every observer, in order.
    The input is read once: its digest is of the very bytes evaluated (InputChanged if it changed).
    ``keep_view=False`` keeps no verdict sequence (a campaign's hypotheses need it; a bundle does not), so
    memory does not grow with the drive."""
    monitor = compile_spec(spec)
    source = input_items(path, spec, binding)
    summary = Summary(unit=source.unit)
    odometer = Odometer(max_gap=spec.ego.stale_after)
    collector = ViewCollector()
    observers = [collector, *observers] if keep_view else list(observers)
    counted = 0
    try:
        for record in replay(monitor, odometer.observe(source.items), summary):
            for observe in observers:
                observe(record, monitor)
            if progress is not None and summary.lines - counted >= 1000:
                progress(summary.lines - counted)
                counted = summary.lines
    except BaseException:
        source.close()
        raise
    digest = source.finish()
    if progress is not None:
        progress(summary.lines - counted)
    snapshot = monitor.snapshot()
    last_list = {name: objects.t for name, objects in snapshot.lists.items()}
    kinds = {r.id: "consistency" for r in monitor.requirements} | {t.requirement.id: "temporal" for t in monitor.temporal}
    view = RunView(collector.verdicts, collector.modes, last_list, kinds)
    unread = source.drive.unread if source.drive else 0
    return InputRun(path, summary, view, odometer.metres, odometer.first_t, odometer.last_t, unread, list(kinds), digest)
