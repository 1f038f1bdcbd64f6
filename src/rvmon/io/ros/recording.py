"""Recorded drives: rosbag2 directories (sqlite3 or mcap storage) and bare ``.mcap`` files.

``rosbags`` reads intact recordings, in log-time order, without a ROS
installation. A bare MCAP file whose end is missing (a recorder killed
mid-drive, a copy cut short) has no summary for ``rosbags`` to open; it is
then read record by record (each record parsed by the ``mcap`` library),
which yields every message up to the damage. Damage met while reading, in either
path, ends the stream with :class:`RecordingDamaged`, which says after which
message and where. The salvage also reads into a chunk that was cut short
(uncompressed, zstd or lz4), so a copy broken off mid-chunk keeps every
whole message before the cut.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from rosbags.rosbag2 import Reader

from rvmon.io.ros import RecordingDamaged


@dataclass(frozen=True, slots=True)
class RawMessage:
    """One serialized message as it arrived: ``index`` counts from 1 in arrival order."""

    index: int
    topic: str
    log_ns: int
    data: bytes | memoryview


@dataclass
class Recording:
    """What a recording holds (topics, their types and definitions) and a way to stream it."""

    path: Path
    storage: str
    topics: dict[str, str]  # topic -> message type
    counts: dict[str, int]  # topic -> number of messages (as the index says; salvaged: as read)
    definitions: dict[str, tuple[str, str]] = field(default_factory=dict)  # type -> (format, text)
    damaged: RecordingDamaged | None = None  # known before streaming (salvaged files)

    def messages(self, topics: set[str], start_ns: int | None = None, first_index: int = 1) -> Iterator[RawMessage]:
        """The messages on ``topics`` in log-time order; raise :class:`RecordingDamaged` at damage.

        ``start_ns``: begin at the first message logged at or after it, which is message
        ``first_index`` of the whole stream (rvmon.fleet resumes a recording this way)."""
        if self.storage.endswith("salvaged"):
            if start_ns is not None:
                raise ValueError("a salvaged recording is read from its start")
            yield from _stream_mcap(self.path, topics)
            return
        index = first_index - 1
        try:
            with Reader(self.path) as reader:
                wanted = [c for c in reader.connections if c.topic in topics]
                for connection, log_ns, data in reader.messages(connections=wanted, start=start_ns):
                    index += 1
                    yield RawMessage(index, connection.topic, log_ns, data)
        except Exception as error:  # any library or storage error: the file is damaged here
            raise RecordingDamaged(index, f"{self.storage} storage", f"{type(error).__name__}: {error}") from None


def open_recording(path: str | Path) -> Recording:
    """Inspect a recording's topics without reading its messages."""
    path = Path(path)
    try:
        with Reader(path) as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
            counts: dict[str, int] = {}
            for c in reader.connections:
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
            definitions = {
                c.msgtype: ("msg" if c.msgdef.format.name == "MSG" else c.msgdef.format.name.lower(), c.msgdef.data)
                for c in reader.connections
            }
            storage = _storage_name(path)
    except Exception as error:
        if path.suffix == ".mcap" or (path.is_dir() and any(path.glob("*.mcap"))):
            return _salvage(path, error)
        raise RecordingDamaged(0, str(path), f"cannot open: {type(error).__name__}: {error}") from None
    return Recording(path, storage, topics, counts, definitions)


def _storage_name(path: Path) -> str:
    if path.is_dir():
        return "rosbag2 sqlite3" if any(path.glob("*.db3*")) else "rosbag2 mcap"
    return "mcap" if path.suffix == ".mcap" else "sqlite3"


def _mcap_file(path: Path) -> Path:
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if len(files) != 1:
            raise RecordingDamaged(0, str(path), "a damaged rosbag2 directory can only be salvaged with exactly one .mcap file")
        return files[0]
    return path


def _salvage(path: Path, opened: Exception) -> Recording:
    """A pre-pass over a damaged MCAP: its channels and schemas, and where it breaks."""
    topics: dict[str, str] = {}
    counts: dict[str, int] = {}
    definitions: dict[str, tuple[str, str]] = {}
    damaged = None
    try:
        for _ in _records(_mcap_file(path), topics, counts, definitions, set()):
            pass
    except RecordingDamaged as error:
        damaged = error
    if not topics:
        reason = damaged.reason if damaged else str(opened)
        raise RecordingDamaged(0, str(path), f"no readable channels: {reason}")
    return Recording(path, "mcap, salvaged", topics, counts, definitions, damaged)


def _stream_mcap(path: Path, topics: set[str]) -> Iterator[RawMessage]:
    yield from _records(_mcap_file(path), {}, {}, {}, topics)


_MAGIC = b"\x89MCAP0\r\n"
_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _FOOTER = 0x03, 0x04, 0x05, 0x06, 0x02


class _Cut(Exception):
    def __init__(self, offset: int, reason: str):
        self.offset = offset
        self.reason = reason


def _parse(opcode: int, body: bytes):
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Message, Schema

    stream = ReadDataStream(BytesIO(body))
    if opcode == _SCHEMA:
        return Schema.read(stream)
    if opcode == _CHANNEL:
        return Channel.read(stream)
    if opcode == _MESSAGE:
        return Message.read(stream, len(body))
    return None


def _inner(records: bytes, offset: int, complete: bool) -> Iterator:
    """The records inside a chunk; a cut chunk yields the records that are whole."""
    pos = 0
    while pos < len(records):
        if pos + 9 > len(records):
            break
        opcode, length = records[pos], struct.unpack_from("<Q", records, pos + 1)[0]
        end = pos + 9 + length
        if end > len(records):
            break
        record = _parse(opcode, records[pos + 9 : end])
        if record is not None:
            yield record
        pos = end
    if complete and pos != len(records):
        raise _Cut(offset, "a chunk's records do not add up")


def _chunk(body: bytes, offset: int, complete: bool) -> Iterator:
    """A chunk's records: decompressed whole, or as far as a cut chunk's bytes go."""
    head = 8 + 8 + 8 + 4
    (size,) = struct.unpack_from("<I", body, head)
    compression = body[head + 4 : head + 4 + size].decode()
    data = body[head + 4 + size + 8 :]
    if compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompressobj().decompress(data)
    elif compression == "lz4":
        import lz4.frame

        data = lz4.frame.LZ4FrameDecompressor().decompress(data)
    elif compression:
        raise _Cut(offset, f"unknown chunk compression '{compression}'")
    if complete:
        (expected_crc,) = struct.unpack_from("<I", body, 24)
        if expected_crc and zlib.crc32(data) != expected_crc:
            raise _Cut(offset, "a chunk fails its CRC check")
    yield from _inner(data, offset, complete)


def _salvaged_records(data: bytes) -> Iterator:
    """Schema, Channel and Message records of a possibly damaged MCAP, in file order.

    Raises :class:`_Cut` where the damage starts; a chunk cut short still yields
    the whole records inside it (uncompressed, zstd or lz4).
    """
    if data[:8] != _MAGIC:
        raise _Cut(0, "not an MCAP file (bad magic)")
    pos = 8
    while pos < len(data):
        if pos + 9 > len(data):
            raise _Cut(pos, "the file ends inside a record header")
        opcode, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        end = pos + 9 + length
        if end > len(data):
            if opcode == _CHUNK:
                yield from _chunk(data[pos + 9 :], pos, complete=False)
            raise _Cut(pos, f"the file ends inside a record (opcode 0x{opcode:02x}, {len(data) - pos - 9} of {length} bytes)")
        if opcode == _FOOTER:
            return
        body = data[pos + 9 : end]
        if opcode == _CHUNK:
            yield from _chunk(body, pos, complete=True)
        else:
            record = _parse(opcode, body)
            if record is not None:
                yield record
        pos = end
    raise _Cut(pos, "the file ends without its footer")


def _records(
    path: Path, topics: dict[str, str], counts: dict[str, int], definitions: dict[str, tuple[str, str]], wanted: set[str]
) -> Iterator[RawMessage]:
    """Stream a damaged MCAP file's messages in file order, filling in its channels as they appear."""
    from mcap.records import Channel, Message, Schema

    schemas: dict[int, Schema] = {}
    channels: dict[int, str] = {}
    index = 0
    data = path.read_bytes()
    try:
        for record in _salvaged_records(data):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record.topic
                schema = schemas.get(record.schema_id)
                if schema is not None:
                    topics[record.topic] = schema.name
                    fmt = "msg" if schema.encoding == "ros2msg" else schema.encoding
                    definitions[schema.name] = (fmt, schema.data.decode("utf-8", "replace"))
            elif isinstance(record, Message):
                topic = channels.get(record.channel_id)
                if topic is None:
                    continue
                counts[topic] = counts.get(topic, 0) + 1
                if topic in wanted:
                    index += 1
                    yield RawMessage(index, topic, record.log_time, record.data)
    except _Cut as cut:
        raise RecordingDamaged(index, f"byte {cut.offset} of {len(data)}", cut.reason) from None
    except Exception as error:  # a record that does not parse: the damage is in it
        raise RecordingDamaged(index, f"{len(data)} bytes", f"{type(error).__name__}: {error}") from None
