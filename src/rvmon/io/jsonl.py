"""JSON Lines events in, JSON Lines records out (the embedded default format).

Every line is accounted for: an event, a blank line, or a rejection with its
reason. A line must be valid UTF-8 throughout (also inside keys that rvmon
ignores) and at most :data:`MAX_LINE_BYTES` long; a longer line is rejected
without ever being held in memory whole.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from rvmon.io.atomic import atomic_output
from rvmon.monitor.events import EventError, parse_event_json
from rvmon.monitor.markers import Blank, LocatedEvent
from rvmon.monitor.records import Record, Rejection, append_json_line

#: The longest input line (bytes): room for about 50 000 objects, far beyond the default list limit.
MAX_LINE_BYTES = 8 * 1024 * 1024
_CHUNK = 1024 * 1024
#: Records are written in blocks of about this many bytes (the size of a file's own write buffer).
WRITE_BLOCK = 8 * 1024


class _TooLong:
    """A line longer than the limit: only its length is kept."""

    __slots__ = ("limit", "size")

    def __init__(self, size: int, limit: int):
        self.size, self.limit = size, limit


def parse_lines(lines: Iterable[bytes | str | _TooLong], first_line: int = 1) -> Iterator[LocatedEvent | Rejection | Blank]:
    """Validate JSON Lines one by one; line numbers start at ``first_line`` (1: a whole file)."""
    for number, raw in enumerate(lines, start=first_line):
        if raw.__class__ is _TooLong:
            yield Rejection(number, f"the line is {raw.size} bytes long, more than the limit of {raw.limit} bytes")
            continue
        if raw[:1] not in (b"{", "{") and not raw.strip():  # an object line is never blank
            yield Blank(number)
            continue
        if raw.__class__ is bytes and not raw.isascii():
            try:
                raw.decode("utf-8")
            except UnicodeDecodeError as error:
                yield Rejection(number, f"the line is not valid UTF-8 (byte {error.start + 1}: {raw[error.start : error.start + 1]!r})")
                continue
        try:
            yield LocatedEvent(number, parse_event_json(raw))
        except EventError as error:
            yield Rejection(number, str(error))


def bounded_lines(handle: IO[bytes], limit: int = MAX_LINE_BYTES) -> Iterator[bytes | _TooLong]:
    """The lines of a binary stream; a line longer than ``limit`` is skipped in chunks and reported by its size."""
    while True:
        line = handle.readline(limit + 1)
        if not line:
            return
        if len(line) <= limit:  # the newline counts
            yield line
            continue
        size = len(line)
        while not line.endswith(b"\n"):
            line = handle.readline(_CHUNK)
            if not line:
                break
            size += len(line)
        yield _TooLong(size, limit)


def read_events(path: str | Path) -> Iterator[LocatedEvent | Rejection | Blank]:
    """Read a JSON Lines event file (``-`` for standard input), lazily, line by line."""
    if str(path) == "-":
        yield from parse_lines(bounded_lines(sys.stdin.buffer))
        return
    with open(path, "rb") as handle:
        yield from parse_lines(bounded_lines(handle))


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
    with atomic_output(path) as handle:  # whole or not at all: never a torn last line
        yield handle


class _TextSink:
    """Bytes in, text out: for a standard output that has no binary buffer."""

    def __init__(self, stream: IO[str]):
        self._stream = stream

    def write(self, data: bytes) -> int:
        return self._stream.write(data.decode("utf-8"))


def write_records(records: Iterable[Record], out: IO[bytes]) -> None:
    """One JSON object per line, in order: encoded into one buffer, written a block at a time."""
    buffer = bytearray()
    for record in records:
        append_json_line(record, buffer)
        if len(buffer) >= WRITE_BLOCK:
            out.write(buffer)
            buffer.clear()
    if buffer:
        out.write(buffer)
