"""Recorded drives: rosbag2 directories (sqlite3 or mcap storage) and bare ``.mcap`` files.

``rosbags`` reads intact recordings, in log-time order, without a ROS
installation. A bare MCAP file whose end is missing (a recorder killed
mid-drive, a copy cut short) has no summary for ``rosbags`` to open; it is
then read record by record with the ``mcap`` library's stream reader, which
yields every message up to the damage. Damage met while reading, in either
path, ends the stream with :class:`RecordingDamaged`, which says after which
message and where.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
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


def is_recording(path: str | Path) -> bool:
    """A rosbag2 directory, a ``.mcap`` or a ``.db3`` file (JSON Lines otherwise)."""
    path = Path(path)
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or path.suffix in (".mcap", ".db3")


@dataclass
class Recording:
    """What a recording holds (topics, their types and definitions) and a way to stream it."""

    path: Path
    storage: str
    topics: dict[str, str]  # topic -> message type
    counts: dict[str, int]  # topic -> number of messages (as the index says; salvaged: as read)
    definitions: dict[str, tuple[str, str]] = field(default_factory=dict)  # type -> (format, text)
    damaged: RecordingDamaged | None = None  # known before streaming (salvaged files)

    def messages(self, topics: set[str]) -> Iterator[RawMessage]:
        """The messages on ``topics`` in log-time order; raise :class:`RecordingDamaged` at damage."""
        if self.storage.endswith("salvaged"):
            yield from _stream_mcap(self.path, topics)
            return
        index = 0
        try:
            with Reader(self.path) as reader:
                wanted = [c for c in reader.connections if c.topic in topics]
                for connection, log_ns, data in reader.messages(connections=wanted):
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
        return "rosbag2 sqlite3" if any(path.glob("*.db3")) else "rosbag2 mcap"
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


def _records(
    path: Path, topics: dict[str, str], counts: dict[str, int], definitions: dict[str, tuple[str, str]], wanted: set[str]
) -> Iterator[RawMessage]:
    """Stream an MCAP file's messages in file order, filling in its channels as they appear."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Schema] = {}
    channels: dict[int, str] = {}
    index = 0
    with open(path, "rb") as handle:
        try:
            for record in StreamReader(handle, validate_crcs=True).records:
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
        except Exception as error:  # EndOfFile, a bad CRC, a cut record: the damage is here
            detail = str(error) or "the file ends in the middle of a record"
            raise RecordingDamaged(index, f"byte {handle.tell()} of {path.stat().st_size}", f"{type(error).__name__}: {detail}") from None
