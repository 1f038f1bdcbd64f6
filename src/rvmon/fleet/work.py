"""Work units of a fleet run and what a worker does with one.

A unit is a whole drive, or a time chunk of a long drive. A JSON Lines chunk
owns the lines from one byte offset to the next; a recording's chunk the
messages from one index to the next. Before its first own line or message the
worker replays the preceding input of the warm-up horizon
(:mod:`rvmon.fleet.horizon`) without writing anything, so that the monitor
(and, for a recording, the reorder window, the ego assembly and each topic's
sequence number) holds the state a run over the whole drive would hold there.
The worker reports the state key (:meth:`rvmon.monitor.engine.Monitor.state_key`)
after the warm-up and after its last own input: where a chunk's start key
differs from the end key of the chunk before it, the warm-up was not enough
and the client runs that chunk again (rvmon.fleet.runner). The verdicts are
therefore byte-identical to ``rvmon run`` on the whole drive, for any spec.

Workers write only their own files, under a name derived from the unit's
content (spec, binding, input hash, byte range, options, rvmon version):
a temporary file renamed when complete, the metadata last. A unit whose
metadata exists is done: an interrupted or extended run computes only what is
missing.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
from collections import deque
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import msgspec

from rvmon.io.once import InputChanged, RecordingSeal, check_readable, file_identity, seal_recording

#: The smallest chunk (bytes): one far-off accepted stamp makes the time span huge, never the chunks tiny.
MIN_CHUNK_BYTES = 4 * 1024
#: Bytes read per step when hashing, counting lines or scanning back for the warm-up.
BLOCK = 4 * 1024 * 1024
#: Part of every cache key: entries of another layout are never looked up.
CACHE_FORMAT = "rvmon fleet unit 2"
#: The first read back from a chunk's start when looking for its warm-up's (each further one doubles, up to BLOCK).
_FIRST_STEP_BACK = 64 * 1024


@dataclass(frozen=True)
class DriveInfo:
    """What the index pass learned about a drive (on a worker, reading it once)."""

    id: str
    path: str
    kind: str  # "jsonl" | "recording" | "missing"
    sha256: str | None
    size: int
    boundaries: tuple[tuple[int, int], ...] = ()  # (byte offset, line number) of each chunk start after the first
    # recordings: per chunk after the first, (message index, warm-up message index, its log time, the seq per topic there)
    resume_points: tuple[tuple[int, int, int, tuple[tuple[str, int], ...]], ...] = ()
    problem: str | None = None
    # (path, (device, inode, size, modification time)) of each file read: a unit checks them before and after it runs
    identity: tuple[tuple[str, tuple[int, int, int, int]], ...] = ()


@dataclass(frozen=True)
class Unit:
    drive: str
    path: str
    kind: str
    index: int  # chunk number within the drive, from 0
    count: int  # chunks of the drive
    start: int  # byte offset of the first own line
    end: int | None  # byte offset after the last own line (None: the end of the file)
    first_line: int
    warmup_ns: int
    input_sha256: str
    from_start: bool = False  # replay the warm-up from the file's first line (exact by construction)
    # recordings: ``start``/``end`` are message indexes; the warm-up resumes at this message, log time and seq per topic
    warm_index: int = 1
    warm_ns: int | None = None
    warm_seq: tuple[tuple[str, int], ...] = ()
    # the mode Mode Control cannot leave that the run before this chunk ended in: the warm-up starts in it
    mode: str | None = None
    identity: tuple[tuple[str, tuple[int, int, int, int]], ...] = ()  # the drive's files as indexed (not in the key)

    def key(self, context: str) -> str:
        """The content address of this unit's result under a run context (:meth:`RunContext.digest`):
        the drive's hash and the unit's place in it, not its id; a recording's path too (the messages
        of a damaged recording can name its files)."""
        content = asdict(self)
        del content["drive"], content["identity"]
        if self.kind != "recording":
            del content["path"]
        return hashlib.sha256(json.dumps([CACHE_FORMAT, context, content], sort_keys=True).encode()).hexdigest()


class _Stamp(msgspec.Struct):
    t: float | None = None
    t_ns: int | None = None


_STAMP = msgspec.json.Decoder(_Stamp)


def stamp_of(line: bytes) -> float | None:
    """The stamp of an input line in seconds (for placing warm-ups only), or None; a stamp outside the
    range the reader accepts (+-2^63 ns) is none."""
    from rvmon.monitor.events import MAX_ABS_T_NS

    try:
        stamp = _STAMP.decode(line)
    except (msgspec.DecodeError, msgspec.ValidationError, RecursionError):  # the reader rejects such a line itself
        return None
    if stamp.t_ns is not None:
        return stamp.t_ns / 1e9 if abs(stamp.t_ns) <= MAX_ABS_T_NS else None
    if not isinstance(stamp.t, float | int) or not abs(stamp.t) <= MAX_ABS_T_NS / 1e9:
        return None
    return stamp.t


def accepted_stamp(line: bytes) -> float | None:
    """The stamp of a line the reader accepts as an event, in seconds, or None (chunks are placed by these)."""
    from rvmon.monitor.events import EventError, parse_event_json

    try:
        return parse_event_json(line).t_ns / 1e9
    except (EventError, ValueError, RecursionError):
        return None


def index_drive(drive_id: str, path: str, chunk_s: float | None, context: RunContext | None = None, warmup: int = 0) -> DriveInfo:
    """Hash a drive (as evidence bundles hash inputs) and, when it is longer than ``chunk_s``, place its chunks.

    JSON Lines boundaries fall at line starts, about ``chunk_s`` of input apart
    (by bytes, at the drive's average rate), in one pass that also hashes and
    counts the lines; a recording's in one decoding pass (:func:`_resume_points`).
    """
    from rvmon.io.ros import is_recording

    p = Path(path)
    if not p.exists():
        return DriveInfo(drive_id, path, "missing", None, 0, problem=f"cannot read the drive: {path}: no such file or directory")
    try:
        if is_recording(p):
            seal = seal_recording(p)
            points = _resume_points(p, chunk_s, context, warmup) if chunk_s and context is not None and context.binding_text else ()
            seal.check_unchanged()
            return DriveInfo(drive_id, path, "recording", seal.sha256, seal.size, resume_points=points, identity=_identities(seal))
        check_readable(p, fifo_ok=False)  # a FIFO could not be read again by each chunk
        return _index_jsonl(drive_id, p, chunk_s)
    except OSError as error:
        return DriveInfo(drive_id, path, "missing", None, 0, problem=f"cannot read the drive: {path}: {error.strerror or error}")


def _identities(seal: RecordingSeal) -> tuple[tuple[str, tuple[int, int, int, int]], ...]:
    return tuple(sorted((str(member), identity) for member, identity in seal.identities.items()))


def check_unchanged(unit: Unit) -> None:
    """InputChanged if a file of the unit's drive is not, now, the file that was indexed and hashed."""
    for name, identity in unit.identity:
        try:
            now = os.stat(name)
        except OSError as error:
            raise InputChanged(f"{name} vanished while the fleet read it ({error.strerror})") from None
        if file_identity(now) != tuple(identity):
            raise InputChanged(f"{name} changed while the fleet read it (size or modification time): its hash is not of what was evaluated")


def _index_jsonl(drive_id: str, path: Path, chunk_s: float | None) -> DriveInfo:
    """Hash a JSON Lines drive in one pass that also places a chunk boundary at the first line start after
    each of ``pieces - 1`` equally spaced byte offsets (with its line number)."""
    size = path.stat().st_size
    first_t, last_t = _first_stamp(path), _last_stamp(path, size)
    pieces = 1
    if chunk_s and first_t is not None and last_t is not None and last_t - first_t > chunk_s:
        pieces = min(int((last_t - first_t) // chunk_s) + 1, max(size // MIN_CHUNK_BYTES, 1))  # a far stamp never makes a chunk a line

    def targets_below(offset: int) -> int:  # how many of the offsets size * k // pieces (0 < k < pieces) lie below
        return min(pieces - 1, (offset * pieces + size - 1) // size - 1) if offset > 0 else 0

    digest, lines, pos, passed = hashlib.sha256(), 0, 0, 0
    boundaries: list[tuple[int, int]] = []
    with open(path, "rb") as handle:
        before = os.fstat(handle.fileno())
        while block := handle.read(BLOCK):
            digest.update(block)
            start = 0
            while pieces > 1 and (nl := block.find(b"\n", start)) >= 0:
                lines += 1
                line_start = pos + nl + 1
                below = targets_below(line_start)
                if below > passed and line_start < size:
                    boundaries.append((line_start, lines + 1))
                passed, start = below, nl + 1
            pos += len(block)
    identity = file_identity(before)
    if pos != before.st_size or pos != size:
        raise InputChanged(f"{path} changed while it was indexed")
    return DriveInfo(drive_id, str(path), "jsonl", digest.hexdigest(), size, tuple(boundaries), identity=((str(path), identity),))


def _resume_points(path: Path, chunk_s: float, context: RunContext, warmup: int) -> tuple:
    """Where the chunks of a recording begin and their warm-ups resume: one decoding pass over the bound topics.

    A chunk begins at the first message logged ``chunk_s`` after the previous
    chunk's start; its warm-up resumes at the first message logged the warm-up
    horizon plus the reorder window earlier. Both fall where the log time
    strictly increases, so that reading from that log time starts exactly
    there. A recording with damage, or one that is not long enough, is one unit.
    """
    from rvmon.diagnostics import SpecError
    from rvmon.io.ros import RecordingDamaged
    from rvmon.io.ros.binding import parse_binding
    from rvmon.io.ros.convert import ConversionError, DecodeError
    from rvmon.io.ros.drive import open_drive

    binding = parse_binding(context.binding_text, context.binding_path or "<binding>")
    try:
        drive = open_drive(path, _spec(context.spec_text, context.spec_path), binding)
    except (RecordingDamaged, SpecError, ValueError):
        return ()
    if drive.recording.damaged is not None:
        return ()
    reach = warmup + binding.binding.reorder_window_ns
    chunk_ns = round(chunk_s * 1e9)
    seq = {topic: 0 for topic in drive.bound}
    # Places where the log time increases, (index, log_ns, seq): only those within ``reach`` of the newest are
    # kept, and the latest one older than that (a warm-up start), so memory stays bounded on long recordings.
    recent: deque[tuple[int, int, tuple]] = deque()
    candidate: tuple[int, int, tuple] | None = None
    points: list[tuple] = []
    first_ns = next_ns = previous_ns = None
    try:
        for raw in drive.recording.messages(set(drive.bound)):
            log_ns = raw.log_ns
            if previous_ns is None or log_ns > previous_ns:
                if first_ns is None:
                    first_ns, next_ns = log_ns, log_ns + chunk_ns
                recent.append((raw.index, log_ns, tuple(sorted(seq.items()))))
                while recent[0][1] <= log_ns - reach:
                    candidate = recent.popleft()
                if log_ns >= next_ns:
                    warm = candidate if candidate is not None and candidate[1] > first_ns else (1, None, ())
                    points.append((raw.index, *warm))
                    next_ns = log_ns + chunk_ns
            previous_ns = log_ns
            try:
                drive.ingest.decode(raw)
            except (DecodeError, ConversionError):
                continue
            seq[raw.topic] += 1
    except RecordingDamaged:
        return ()
    return tuple(points)


def _first_stamp(path: Path) -> float | None:
    """The stamp of the first accepted line among the first thousand (None: no chunks)."""
    with open(path, "rb") as handle:
        for _ in range(1000):
            line = handle.readline(1 << 20)
            if not line:
                return None
            if (t := accepted_stamp(line)) is not None:
                return t
    return None


def _last_stamp(path: Path, size: int) -> float | None:
    """The stamp of the last accepted line in the last MiB (None: no chunks)."""
    with open(path, "rb") as handle:
        handle.seek(max(0, size - (1 << 20)))
        for line in reversed(handle.read().splitlines()):
            if (t := accepted_stamp(line)) is not None:
                return t
    return None


def plan_units(info: DriveInfo, warmup: int) -> list[Unit]:
    """The units of one indexed drive, in order, each carrying the drive's indexed file identities."""
    return [replace(unit, identity=info.identity) for unit in _units(info, warmup)]


def _units(info: DriveInfo, warmup: int) -> list[Unit]:
    if info.kind == "recording" and info.resume_points:
        starts = [(1, 1, None, ()), *info.resume_points]
        ends = [point[0] for point in info.resume_points] + [None]
        count = len(starts)
        return [
            Unit(info.id, info.path, "recording", k, count, start, end, start, warmup, info.sha256 or "", False, warm, warm_ns, warm_seq)
            for k, ((start, warm, warm_ns, warm_seq), end) in enumerate(zip(starts, ends, strict=True))
        ]
    if info.kind == "recording" or not info.boundaries:
        return [Unit(info.id, info.path, info.kind, 0, 1, 0, None, 1, warmup, info.sha256 or "")]
    starts = [(0, 1), *info.boundaries]
    ends = [offset for offset, _ in info.boundaries] + [None]
    count = len(starts)
    return [
        Unit(info.id, info.path, "jsonl", k, count, offset, end, line, warmup, info.sha256 or "")
        for k, ((offset, line), end) in enumerate(zip(starts, ends, strict=True))
    ]


# ---- on a worker -------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunContext:
    """What every unit of one fleet run shares (sent to workers once per unit; small)."""

    spec_text: str
    spec_path: str
    binding_text: str | None
    binding_path: str | None
    trace: str
    version: str

    def digest(self) -> str:
        """What of the context the results depend on: the spec's and the binding's text (by hash, not
        their paths), the trace and the rvmon version."""
        content = [_text_sha(self.spec_text), _text_sha(self.binding_text), self.trace, self.version]
        return hashlib.sha256(json.dumps(content).encode()).hexdigest()


def _text_sha(text: str | None) -> str | None:
    return None if text is None else hashlib.sha256(text.encode()).hexdigest()


@functools.lru_cache(maxsize=8)
def _spec(text: str, path: str):
    from rvmon.dsl.loader import parse_spec

    return parse_spec(text, path)


class ByteRange:
    """A binary file between two offsets, with ``readline`` as :func:`rvmon.io.jsonl.bounded_lines` uses it."""

    def __init__(self, handle, start: int, end: int | None):
        handle.seek(start)
        self._handle, self._left = handle, (end - start) if end is not None else None

    def readline(self, limit: int = -1) -> bytes:
        if self._left is not None:
            if self._left <= 0:
                return b""
            limit = self._left if limit < 0 else min(limit, self._left)
        line = self._handle.readline(limit)
        if self._left is not None:
            self._left -= len(line)
        return line


def warmup_start(handle, start: int, first_line: int, horizon_ns: int) -> tuple[int, int]:
    """(byte offset, line number) from which the warm-up replays: walking back from ``start`` line by
    line, just after the first line stamped more than the horizon before the first stamped line at or
    after ``start`` (unstamped lines are passed over). ``start`` is a line start."""
    handle.seek(start)
    t_start = None
    for _ in range(10_000):
        line = handle.readline(1 << 20)
        if not line:
            break
        if (t_start := stamp_of(line)) is not None:
            break
    if t_start is None:
        return 0, 1
    limit = t_start - horizon_ns / 1e9
    region_start, data, line_no = start, b"", first_line
    step = _FIRST_STEP_BACK  # a warm-up is usually far shorter than a block: read back little, then more
    while region_start > 0:
        new_start = max(0, region_start - step)
        step = min(2 * step, BLOCK)
        handle.seek(new_start)
        data = handle.read(region_start - new_start) + data
        region_start = new_start
        end = len(data)  # data[end - 1] is the newline ending the line just before the part already checked
        while end > 0:
            newline = data.rfind(b"\n", 0, end - 1)
            if newline < 0 and region_start > 0:
                break  # the line begins before what was read: read further back
            begin = newline + 1
            t = stamp_of(data[begin : end - 1])
            if t is not None and t < limit:
                return region_start + end, line_no
            line_no, end = line_no - 1, begin
        data = data[:end]
    return 0, 1


def absorbing(monitor) -> str | None:
    """The monitor's mode when Mode Control can never leave it (every transition open to it leads back
    into it), else None."""
    modes = monitor.modes
    if modes is None:
        return None
    mode = modes.mode
    return mode if all(tr.target == mode for tr in modes.control.transitions if tr.source in (None, mode)) else None


def resume_key(monitor) -> str:
    """The monitor's state key, where a chunk may resume (rvmon.monitor.engine.Monitor.state_key); in a mode
    that cannot be left, without what only a change of mode reads — the held transitions' automata and the
    latest witnesses (a mode change's reason) —, which then can never reach a record, however far back
    they remember."""
    if absorbing(monitor) is None:
        return monitor.state_key()
    modes = monitor.modes
    held, witnesses = modes._held, monitor._witnesses
    modes._held, monitor._witnesses = {}, {}  # a key without them; nothing else runs meanwhile
    try:
        return monitor.state_key()
    finally:
        modes._held, monitor._witnesses = held, witnesses


def _enter(monitor, unit: Unit) -> None:
    """Before a chunk's warm-up: the mode that cannot be left, where the run before the chunk ended in one."""
    if unit.mode is not None and not unit.from_start:
        monitor.modes.mode = unit.mode


def _joint_key(monitor, drive) -> str:
    """The state key of a recording's whole pipeline: the monitor's and the ingest stage's."""
    return hashlib.sha256((resume_key(monitor) + repr(drive.ingest.state_key())).encode()).hexdigest()


def _recording_chunk(unit: Unit, drive, monitor, summary, write) -> str | None:
    """A chunk of a recording: the warm-up from its resume point (nothing written), then its own messages.
    Returns the joint state key after the warm-up (None for the first chunk)."""
    from rvmon.io.replay import Summary, replay
    from rvmon.io.ros import RecordingDamaged
    from rvmon.monitor.records import Rejection

    ingest = drive.ingest
    if unit.from_start:
        warm_index, warm_ns, warm_seq = 1, None, ()
    else:
        warm_index, warm_ns, warm_seq = unit.warm_index, unit.warm_ns, unit.warm_seq
    ingest.resume(dict(warm_seq))
    stream = iter(drive.recording.messages(set(drive.bound), warm_ns, warm_index))
    held: list = []

    def items(until: int | None, last: bool):
        for raw in stream:
            if until is not None and raw.index >= until:
                held.append(raw)
                return
            yield from ingest.push(raw)
        if last:
            yield from ingest.flush()

    def own():
        while held:
            yield from ingest.push(held.pop())
        try:
            yield from items(unit.end, unit.end is None)
        except RecordingDamaged as damage:  # damage met mid-chunk: as rvmon run reports it
            yield from ingest.flush()
            yield Rejection(None, str(damage), {"damage": damage.where, "after_message": damage.after})

    start_key = None
    if unit.index > 0:
        _enter(monitor, unit)
        for _ in replay(monitor, items(unit.start, False), Summary(unit="messages")):
            pass
        start_key = _joint_key(monitor, drive)
    write(replay(monitor, own(), summary))
    return start_key


class Unreadable(ValueError):
    """A drive that cannot be opened as what it claims to be."""


def _failure(error: Exception, unit: Unit) -> dict:
    """Why a unit failed, and whether that is its drive being unreadable (not, say, a full disk)."""
    if isinstance(error, InputChanged):
        return {"failed": str(error), "unreadable": True}
    if isinstance(error, Unreadable):
        return {"failed": f"cannot read the drive: {error}", "unreadable": True}
    if isinstance(error, OSError) and error.strerror:
        where = f"{error.filename}: " if error.filename else ""
        if error.filename == unit.path:
            return {"failed": f"cannot read the drive: {where}{error.strerror}", "unreadable": True}
        return {"failed": f"{where}{error.strerror}"}
    return {"failed": f"{type(error).__name__}: {error}"}


def run_unit(unit: Unit, context: RunContext, cache: str) -> dict:
    """Evaluate one unit into its cache entry (rvmon.fleet.cache), or take the entry that is there and whole.

    A failed unit (a drive that cannot be read) is not cached: the next run
    tries again. ``recomputed`` says why an entry that was there was not used."""
    from rvmon.fleet import cache as entries

    key = unit.key(context.digest())
    meta, problem = entries.load(Path(cache), key)
    mark = {"drive": unit.drive, "index": unit.index}
    if meta is not None:
        return meta | mark | {"cached": True}
    part_path = entries.paths(Path(cache), key)[1]
    try:
        meta = entries.store(Path(cache), key, _evaluate(unit, context, part_path) | {"index": unit.index})
    except Exception as error:  # recorded with the reason, never half a result
        meta = _failure(error, unit) | {"key": key}
    return meta | mark | {"cached": False} | ({"recomputed": problem} if problem else {})


def _evaluate(unit: Unit, context: RunContext, part_path: Path) -> dict:
    """Run one unit, its records into ``part_path`` (whole or not at all); its metadata."""
    from rvmon.fleet.cache import HashingWriter, temporary
    from rvmon.io.jsonl import write_records
    from rvmon.io.replay import Summary
    from rvmon.monitor.engine import compile_spec

    spec = _spec(context.spec_text, context.spec_path)
    monitor = compile_spec(spec, context.trace)
    summary, modes = Summary(), []
    tmp = temporary(part_path)
    with _removed_unless_renamed(tmp):
        check_unchanged(unit)
        with open(tmp, "wb") as target:
            out = HashingWriter(target)
            run = _recording_unit if unit.kind == "recording" else _jsonl_unit
            start_key, end_key = run(unit, context, spec, monitor, summary, lambda rs: write_records(_noting_modes(rs, modes), out))
        check_unchanged(unit)  # the bytes evaluated are the bytes the index hashed
        tmp.replace(part_path)
    return {
        "summary": summary.to_dict() | {"unit": summary.unit},
        "start_key": start_key,
        "end_key": end_key,
        "first_t_ns": monitor._first_t_ns if unit.index == 0 else None,  # the drive's: only its first chunk knows it
        "last_t_ns": monitor._last_t_ns,
        "part": part_path.name,
        "part_sha256": out.digest.hexdigest(),
        "modes": modes,
        "absorbing": absorbing(monitor),
    }


def _noting_modes(records, modes: list):
    from rvmon.monitor.records import ModeChange

    for record in records:
        if isinstance(record, ModeChange):
            modes.append([record.t_ns, record.source, record.target])
        yield record


def _jsonl_unit(unit: Unit, context: RunContext, spec, monitor, summary, write) -> tuple[str | None, str]:
    """A JSON Lines unit: the warm-up (nothing written), then its own lines; (start key, end key)."""
    from rvmon.io.jsonl import bounded_lines, parse_lines
    from rvmon.io.replay import Summary, replay

    start_key = None
    with open(unit.path, "rb") as handle:
        if unit.index > 0:
            _enter(monitor, unit)
            offset, line = (0, 1) if unit.from_start else warmup_start(handle, unit.start, unit.first_line, unit.warmup_ns)
            warm = parse_lines(bounded_lines(ByteRange(handle, offset, unit.start)), first_line=line)
            for _ in replay(monitor, warm, Summary()):
                pass
            start_key = resume_key(monitor)
        own = parse_lines(bounded_lines(ByteRange(handle, unit.start, unit.end)), first_line=unit.first_line)
        write(replay(monitor, own, summary))
    return start_key, resume_key(monitor)


def _recording_unit(unit: Unit, context: RunContext, spec, monitor, summary, write) -> tuple[str | None, str | None]:
    """A recording, whole or a chunk of it (:func:`_recording_chunk`); (start key, end key)."""
    from rvmon.diagnostics import SpecError
    from rvmon.io.replay import replay
    from rvmon.io.ros import RecordingDamaged
    from rvmon.io.ros.binding import parse_binding
    from rvmon.io.ros.drive import open_drive

    if context.binding_text is None:
        raise ValueError("a recording needs a binding: --binding, or <spec>.binding.yaml beside the spec")
    try:
        drive = open_drive(unit.path, spec, parse_binding(context.binding_text, context.binding_path or "<binding>"))
    except (RecordingDamaged, SpecError) as error:
        raise Unreadable(str(error).splitlines()[0]) from None
    summary.unit = "messages"
    if unit.count == 1:
        write(replay(monitor, drive.items(), summary))
        return None, None
    start_key = _recording_chunk(unit, drive, monitor, summary, write)
    return start_key, _joint_key(monitor, drive)


@contextlib.contextmanager
def _removed_unless_renamed(tmp: Path):
    """A temporary file that does not survive an error (a drive that cannot be read, an interrupt)."""
    try:
        yield
    finally:
        tmp.unlink(missing_ok=True)
