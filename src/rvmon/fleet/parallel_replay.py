"""One JSON Lines drive replayed on several local processes (``rvmon run --jobs N``), with the bytes of one.

The drive is cut at line starts into pieces of about equal size. This process
evaluates the first piece and writes its records while worker processes
evaluate the others, each after a warm-up over the spec's horizon
(:mod:`rvmon.fleet.horizon`) that writes nothing, as a fleet unit does
(:mod:`rvmon.fleet.work`). A worker's records are taken only where its
monitor's state key after the warm-up equals the key that a run over the whole
drive holds at that line: the end key of the piece before, itself taken or
recomputed. Where they differ (a source silent for longer than the horizon, an
unbounded temporal operator, input out of time order), or a worker failed,
this process recomputes the piece from the true state. A worker whose
warm-up has not settled (one over twice the horizon ends in another state)
evaluates nothing, so as not to compete for the cores with that recomputation.
So the records are byte for byte those of one process, for any spec and any
input; only the time depends on the jobs.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import msgspec

from rvmon.dsl import ir
from rvmon.fleet.horizon import warmup_ns
from rvmon.fleet.work import BLOCK, ByteRange, warmup_start
from rvmon.io.jsonl import bounded_lines, parse_lines, write_records
from rvmon.io.replay import Summary, replay
from rvmon.monitor.engine import Monitor, compile_spec
from rvmon.monitor.records import Rejection

#: A piece smaller than this is not worth a process (its start-up and warm-up cost more than it saves).
MIN_PIECE_BYTES = 1 << 20
_REJECTED = b'{"kind":"rejected"'


@dataclass(frozen=True)
class FileRun:
    """What a parallel replay did: the input's accounting, and which pieces this process recomputed."""

    summary: Summary
    pieces: int
    recomputed: tuple[int, ...] = ()


@dataclass(frozen=True)
class _PieceResult:
    """A worker's piece: its monitor's state keys after the warm-up and at the piece's end (None, None:
    the warm-up did not settle and nothing was evaluated), and its accounting."""

    start_key: str | None
    end_key: str | None
    summary: Summary


class _RejectionLine(msgspec.Struct):
    line: int | None
    reason: str


_DECODE_REJECTION = msgspec.json.Decoder(_RejectionLine)


def available_cores() -> int:
    """The cores this process may run on (its affinity where the system tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def default_jobs(path: Path) -> int:
    """Jobs for a file: every available core, but no piece smaller than :data:`MIN_PIECE_BYTES` (a pipe: one)."""
    if not path.is_file():
        return 1
    return max(1, min(available_cores(), path.stat().st_size // MIN_PIECE_BYTES))


def split_points(path: Path, pieces: int) -> list[tuple[int, int]]:
    """(byte offset, line number) of the start of each piece after the first: the first line start at
    or after each of ``pieces - 1`` equally spaced offsets; fewer where lines are longer than a piece."""
    size = path.stat().st_size
    points: list[tuple[int, int]] = []
    lines, counted = 1, 0  # the line number at byte offset ``counted``, a line start
    with open(path, "rb") as handle:
        for k in range(1, pieces):
            target = size * k // pieces
            if target <= counted:
                continue
            start = _line_start_from(handle, target - 1)  # the byte before target ends its line, or a later one does
            if start is None or start >= size:
                break
            handle.seek(counted)
            while counted < start:
                block = handle.read(min(BLOCK, start - counted))
                if not block:  # the file shrank meanwhile: no further piece
                    return points
                lines += block.count(b"\n")
                counted += len(block)
            points.append((start, lines))
    return points


def _line_start_from(handle, offset: int) -> int | None:
    """The offset just after the first newline at or after ``offset`` (None: none), read a block at a
    time, so that a line of any length costs no more memory than a block."""
    handle.seek(offset)
    while block := handle.read(BLOCK):
        newline = block.find(b"\n")
        if newline >= 0:
            return offset + newline + 1
        offset += len(block)
    return None


def replay_file(
    spec: ir.Spec,
    path: str | Path,
    out: IO[bytes],
    jobs: int,
    trace: str = "lean",
    on_reject: Callable[[Rejection], None] | None = None,
    scratch: Path | None = None,
) -> FileRun:
    """Replay a JSON Lines drive with up to ``jobs`` processes, writing its records to ``out`` in input order.

    The workers' records wait in a temporary directory under ``scratch`` (default: the system's)."""
    path = Path(path)
    monitor = compile_spec(spec, trace)
    summary = Summary()
    starts = [(0, 1), *split_points(path, jobs)] if jobs > 1 and path.is_file() else [(0, 1)]  # a pipe is read once
    ends = [offset for offset, _ in starts[1:]] + [None]
    with open(path, "rb") as handle:
        if len(starts) == 1:
            _own_piece(monitor, handle, (0, 1), None, summary, out, on_reject)
            return FileRun(summary, 1)
        horizon = warmup_ns(spec)
        method = _start_method()
        with (
            _part_files(len(starts), scratch, inherited=method == "fork") as (parts, names),
            ProcessPoolExecutor(
                len(starts) - 1, mp_context=multiprocessing.get_context(method), initializer=_die_with_parent, initargs=(os.getpid(),)
            ) as pool,
        ):
            try:
                futures: list[Future[_PieceResult]] = [
                    pool.submit(_evaluate_piece, spec, trace, str(path), starts[k], ends[k], horizon, names[k])
                    for k in range(1, len(starts))
                ]
                recomputed = _assemble(monitor, handle, starts, ends, futures, parts, summary, out, on_reject)
            except BaseException:  # a closed output (| head), an interrupt: the workers' pieces are not wanted any more
                _stop_workers(pool)
                raise
    return FileRun(summary, len(starts), tuple(recomputed))


def _assemble(monitor, handle, starts, ends, futures, parts, summary, out, on_reject) -> list[int]:
    """This process's piece, then each worker's records where they continue the run, else the piece
    recomputed here; the pieces recomputed."""
    _own_piece(monitor, handle, starts[0], ends[0], summary, out, on_reject)
    at, expected, recomputed = 1, monitor.state_key(), []  # this process's monitor holds the true state at starts[at]
    for k, future in enumerate(futures, start=1):
        result = _result_of(future)
        if result is not None and result.start_key == expected:
            _copy_part(parts[k], out, on_reject if result.summary.rejected else None)
            summary.add(result.summary)
            expected = result.end_key
            continue
        for skipped in range(at, k):  # the true state at this piece's start: the pieces taken since, silently
            _warm(monitor, handle, starts[skipped], ends[skipped])
        _own_piece(monitor, handle, starts[k], ends[k], summary, out, on_reject)
        at, expected = k + 1, monitor.state_key()
        recomputed.append(k)
    return recomputed


@contextmanager
def _part_files(count: int, scratch: Path | None, inherited: bool) -> Iterator[tuple[list[IO[bytes]], list[int | str]]]:
    """Where the workers' records wait: files with no name, opened here and inherited by forked workers
    (named by descriptor), so that not even a SIGKILL leaves them behind; with spawned workers, files in a
    temporary directory under ``scratch`` (default: the system's), removed on every exit but SIGKILL."""
    if inherited:
        with ExitStack() as files:
            parts = [files.enter_context(tempfile.TemporaryFile(dir=scratch)) for _ in range(count)]
            yield parts, [part.fileno() for part in parts]
        return
    with tempfile.TemporaryDirectory(prefix=".rvmon-run-", dir=scratch) as directory, ExitStack() as files:
        names: list[int | str] = [str(Path(directory) / f"{k}.jsonl") for k in range(count)]
        yield [files.enter_context(open(name, "w+b")) for name in names], names


def _die_with_parent(parent: int) -> None:
    """A worker ends when the process that started it ends, even by SIGKILL (Linux: PR_SET_PDEATHSIG);
    Ctrl-C and SIGTERM are the parent's to handle (it stops the workers)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform == "linux":
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:  # the parent ended before the call above took effect
        os._exit(1)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """End the workers now rather than when their pieces are done (the executor has no public way before Python 3.14)."""
    seen: set = set()
    for _ in range(2):  # the executor's own thread may act on the pool meanwhile: look again
        processes = [p for p in list((getattr(pool, "_processes", None) or {}).values()) if p not in seen]
        seen.update(processes)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(5)
            if process.is_alive():  # a worker that did not take SIGTERM yet
                process.kill()
                process.join()
    pool.shutdown(wait=False, cancel_futures=True)


def _start_method() -> str:
    """Fork where it is safe (Linux, one thread): the workers start at once with the spec compiled; else spawn."""
    return "fork" if sys.platform == "linux" and threading.active_count() == 1 else "spawn"


def _result_of(future: Future[_PieceResult]) -> _PieceResult | None:
    """A worker's result, or None when it failed (the piece is then recomputed here: nothing is lost)."""
    try:
        return future.result()
    except Exception:
        return None


def _lines(handle, start: tuple[int, int], end: int | None):
    offset, line = start
    whole = offset == 0 and end is None  # the whole input, read as it comes (a pipe cannot seek)
    return parse_lines(bounded_lines(handle if whole else ByteRange(handle, offset, end)), first_line=line)


def _warm(monitor: Monitor, handle, start: tuple[int, int], end: int | None) -> None:
    """Replay lines without writing or counting anything: only the monitor's state moves."""
    for _ in replay(monitor, _lines(handle, start, end), Summary()):
        pass


def _own_piece(monitor, handle, start, end, summary: Summary, out: IO[bytes], on_reject) -> None:
    write_records(replay(monitor, _lines(handle, start, end), summary, on_reject), out)


def _evaluate_piece(
    spec: ir.Spec, trace: str, path: str, start: tuple[int, int], end: int | None, horizon_ns: int, part: int | str
) -> _PieceResult:
    """On a worker: the warm-up before ``start`` (nothing written), then the piece's records into ``part``;
    nothing but an unsettled result where the warm-up's state is unsettled (:func:`_settled`)."""
    summary = Summary()
    with open(path, "rb") as handle:
        monitor = _settled(spec, trace, handle, start, end, horizon_ns)
        if monitor is None:
            return _PieceResult(None, None, summary)
        start_key = monitor.state_key()
        with open(part, "wb") if isinstance(part, str) else os.fdopen(os.dup(part), "wb") as out:  # a name, or an inherited file
            _own_piece(monitor, handle, start, end, summary, out, None)
    return _PieceResult(start_key, monitor.state_key(), summary)


def _settled(spec: ir.Spec, trace: str, handle, start: tuple[int, int], end: int | None, horizon_ns: int) -> Monitor | None:
    """A monitor warmed up over the horizon before ``start``, or None where a warm-up over twice the
    horizon ends in another state: that state then depends on older input (a verdict unchanged since
    before the warm-up, say, whose run a held mode transition's witness dates), so the piece's records
    would most likely not be taken. Giving up at once leaves the core to this process, which recomputes
    the piece; only the state key decides what is taken either way. The check is skipped where the
    longer warm-up would read more than half as much input as the piece itself (a long horizon)."""
    warm_from = warmup_start(handle, start[0], start[1], horizon_ns)
    monitor = _warmed(spec, trace, handle, warm_from, start)
    longer_from = warmup_start(handle, start[0], start[1], 2 * horizon_ns)
    piece_bytes = (os.fstat(handle.fileno()).st_size if end is None else end) - start[0]
    if longer_from == warm_from or start[0] - longer_from[0] > piece_bytes / 2:
        return monitor
    if _warmed(spec, trace, handle, longer_from, start).state_key() != monitor.state_key():
        return None
    return monitor


def _warmed(spec: ir.Spec, trace: str, handle, warm_from: tuple[int, int], start: tuple[int, int]) -> Monitor:
    monitor = compile_spec(spec, trace)
    _warm(monitor, handle, warm_from, start[0])
    return monitor


def _copy_part(part: IO[bytes], out: IO[bytes], on_reject: Callable[[Rejection], None] | None) -> None:
    """A worker's records into ``out``, in blocks cut at line ends (a stopped output ends on a whole
    line); its rejections reported in order where they are reported."""
    part.seek(0)
    if on_reject is None:
        rest = b""
        while block := part.read(BLOCK):
            block = rest + block
            cut = block.rfind(b"\n") + 1
            out.write(block[:cut])
            rest = block[cut:]
        out.write(rest)
        return
    for record in part:
        out.write(record)
        if record.startswith(_REJECTED):
            rejected = _DECODE_REJECTION.decode(record)
            on_reject(Rejection(rejected.line, rejected.reason))
