"""Outputs written whole or not at all.

A file is written under a hidden temporary name beside the target
(``.NAME.XXXX.tmp``, on the same file system) and only when it is complete is
it given the target's name, by one ``rename``. A failed or interrupted write
removes its temporary file and leaves the previous file, or none; never a torn
one. A process killed with SIGKILL cannot remove it: what remains is the
hidden ``.tmp`` file, never a torn target, and the next write of the same
target removes it (its name carries the dead writer's process id). (Linux's unnamed ``O_TMPFILE``
files would leave nothing, but naming them needs a link through ``/proc``
that sandboxes refuse.) Missing parent directories are made. An error names the
file it was writing (a full disk says which file it could not write).
"""

from __future__ import annotations

import glob
import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import IO


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _mode_of(target: Path) -> int:
    """The permissions the written file gets: the replaced file's, else the usual ``0666 & ~umask``."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        return 0o666 & ~_umask()


def _special(target: Path) -> bool:
    """A target that exists and is no regular file (``/dev/null``, a FIFO, a terminal): written in place,
    never replaced by a file of the same name."""
    try:
        return not stat.S_ISREG(os.stat(target).st_mode)
    except FileNotFoundError:
        return False


@contextmanager
def atomic_output(path: str | Path) -> Iterator[IO[bytes]]:
    """A binary file that appears at ``path`` only when the block ends without an error; a device or a
    FIFO at ``path`` is written in place."""
    target = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)  # a link's target is written, the link kept
    directory = target.parent if str(target.parent) else Path(".")
    try:
        if _special(target):
            with open(target, "wb") as handle:
                yield handle
            return
        yield from _write(target, directory)
    except OSError as error:
        if not error.filename:
            error.filename = str(target)
        raise


def _write(target: Path, directory: Path) -> Iterator[IO[bytes]]:
    directory.mkdir(parents=True, exist_ok=True)  # `-o out/verdicts.jsonl` in a fresh clone: out/ is made, as for bundles
    _remove_abandoned(target, directory)
    try:
        fd, temporary = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}-", suffix=".tmp", dir=directory)
    except OSError as error:  # said of the path the user gave, not of a temporary name they never wrote
        raise OSError(error.errno, f"{error.strerror} (cannot write a file beside it in {directory})", str(target)) from None
    try:
        os.fchmod(fd, _mode_of(target))
        with os.fdopen(fd, "wb") as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, target)
    except BaseException:
        with suppress(FileNotFoundError):
            os.unlink(temporary)
        raise


def _remove_abandoned(target: Path, directory: Path) -> None:
    """Temporary files of ``target`` that a killed process (SIGKILL) left behind: removed by the next write."""
    for stale in directory.glob(f".{glob.escape(target.name)}.*-*.tmp"):
        pid = stale.name.removeprefix(f".{target.name}.").split("-", 1)[0]
        if pid.isdigit() and not process_alive(int(pid)):
            with suppress(FileNotFoundError):
                stale.unlink()


def process_alive(pid: int) -> bool:
    """Whether a process of this id runs (a writer whose leftovers must not be removed yet)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def write_bytes_atomically(path: str | Path, data: bytes) -> None:
    """``path.write_bytes(data)``, whole or not at all."""
    with atomic_output(path) as handle:
        handle.write(data)


def write_text_atomically(path: str | Path, text: str) -> None:
    """``path.write_text(text)`` in UTF-8, whole or not at all."""
    write_bytes_atomically(path, text.encode("utf-8"))
