"""JSON Lines events in, JSON Lines records out (the embedded default format)."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from rvmon.events import EventError, parse_event_json
from rvmon.monitor import LocatedEvent
from rvmon.verdict import Record, Rejection, to_json_bytes


class Blank:
    """An empty line: not an event, but counted so that every line is accounted for."""

    __slots__ = ("line",)

    def __init__(self, line: int):
        self.line = line


def parse_lines(lines: Iterable[bytes | str]) -> Iterator[LocatedEvent | Rejection | Blank]:
    """Validate JSON Lines one by one; line numbers start at 1."""
    for number, raw in enumerate(lines, start=1):
        if raw[:1] not in (b"{", "{") and not raw.strip():  # an object line is never blank
            yield Blank(number)
            continue
        try:
            yield LocatedEvent(number, parse_event_json(raw))
        except EventError as error:
            yield Rejection(number, str(error))


def read_events(path: str | Path) -> Iterator[LocatedEvent | Rejection | Blank]:
    """Read a JSON Lines event file (``-`` for standard input), lazily, line by line."""
    if str(path) == "-":
        yield from parse_lines(sys.stdin.buffer)
        return
    with open(path, "rb") as handle:
        yield from parse_lines(handle)


@contextmanager
def record_sink(path: str | Path | None) -> Iterator[IO[bytes]]:
    """A binary stream for records (UTF-8 JSON Lines): a file, or standard output for ``None`` / ``-``."""
    if path is None or str(path) == "-":
        stdout = sys.stdout
        binary = getattr(stdout, "buffer", None)
        stdout.flush()
        yield binary if binary is not None else _TextSink(stdout)  # a redirected, text-only stdout
        stdout.flush() if binary is None else binary.flush()
        return
    with open(path, "wb") as handle:
        yield handle


class _TextSink:
    """Bytes in, text out: for a standard output that has no binary buffer."""

    def __init__(self, stream: IO[str]):
        self._stream = stream

    def write(self, data: bytes) -> int:
        return self._stream.write(data.decode("utf-8"))


def write_records(records: Iterable[Record], out: IO[bytes]) -> None:
    """One JSON object per line, in order."""
    write = out.write
    for record in records:
        write(to_json_bytes(record))
