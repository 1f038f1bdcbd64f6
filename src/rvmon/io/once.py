"""Inputs read once: what evidence says it evaluated is the very bytes it evaluated.

A bundle, a campaign record or a calibration that hashes its input in one pass
and evaluates it in another can attest an input it never saw: a FIFO gives
other bytes on the second open, a file may grow or be replaced in between.
Here a JSON Lines input is hashed while it is read, so its SHA-256, size and
line count describe exactly the lines the monitor got. A recording (rosbag2
directory, MCAP or sqlite3 file) is read by its own library, which seeks and
reopens; so evidence copies it into a private scratch directory while hashing
it (``snapshot_recording``), and the run reads the copy: the hash is of the
bytes evaluated, whatever happens to the original meanwhile (a change while it
is copied fails the run). Where a copy is too costly (a fleet of thousands of
hours), ``seal_recording`` hashes the files first and checks their identity
(device, inode, size, modification time) again when the run ends.

Only regular files and FIFOs are read; a device, a socket or a directory that
is not a recording is refused before anything is read (``/dev/zero`` would
otherwise never end).
"""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

_BLOCK = 1 << 20


class InputChanged(OSError):
    """An input that changed while it was read, or that is not a file rvmon reads."""


def kind_of(mode: int) -> str:
    """A file type as a person names it."""
    for test, name in (
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISLNK, "a symbolic link"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def check_readable(path: Path, fifo_ok: bool = True) -> os.stat_result:
    """The input's status, or InputChanged for a file type rvmon does not read."""
    status = os.stat(path)
    if stat.S_ISREG(status.st_mode) or (fifo_ok and stat.S_ISFIFO(status.st_mode)):
        return status
    raise InputChanged(f"{path} is {kind_of(status.st_mode)}; rvmon reads regular files{' and FIFOs' if fifo_ok else ''}")


def file_identity(status: os.stat_result) -> tuple[int, int, int, int]:
    """What tells a file from another or from its earlier self: device, inode, size, modification time."""
    return (status.st_dev, status.st_ino, status.st_size, status.st_mtime_ns)


@dataclass
class Digest:
    """What was read of one input: SHA-256, bytes and lines."""

    sha256: str = ""
    size: int = 0
    lines: int = 0


class HashingReader:
    """A binary stream whose every byte read is hashed and counted (``readline`` is all the readers use)."""

    def __init__(self, handle: IO[bytes]):
        self._handle = handle
        self._hash = hashlib.sha256()
        self._tail = b"\n"
        self.size = 0
        self.newlines = 0

    def readline(self, limit: int = -1) -> bytes:
        return self._count(self._handle.readline(limit))

    def read(self, limit: int = -1) -> bytes:
        return self._count(self._handle.read(limit))

    def _count(self, data: bytes) -> bytes:
        if data:
            self._hash.update(data)
            self.size += len(data)
            self.newlines += data.count(b"\n")
            self._tail = data[-1:]
        return data

    def digest(self) -> Digest:
        """SHA-256, bytes and lines (a last line without a newline counts) of everything read."""
        return Digest(self._hash.hexdigest(), self.size, self.newlines + (self._tail != b"\n"))


@dataclass
class ReadOnce:
    """One file opened once and hashed while read; ``finish`` checks it did not change and gives its digest."""

    path: Path
    handle: IO[bytes] = field(init=False)
    reader: HashingReader = field(init=False)
    _before: os.stat_result | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        check_readable(self.path)
        self.handle = open(self.path, "rb")
        status = os.fstat(self.handle.fileno())
        if not (stat.S_ISREG(status.st_mode) or stat.S_ISFIFO(status.st_mode)):  # replaced between stat and open
            self.handle.close()
            raise InputChanged(f"{self.path} is {kind_of(status.st_mode)}; rvmon reads regular files and FIFOs")
        self._before = status if stat.S_ISREG(status.st_mode) else None
        self.reader = HashingReader(self.handle)

    def finish(self) -> Digest:
        """The digest of what was read; InputChanged if the file is not, at the end, what was read."""
        try:
            if self._before is not None:
                self._check_unchanged()
            return self.reader.digest()
        finally:
            self.handle.close()

    def _check_unchanged(self) -> None:
        assert self._before is not None
        if self.handle.read(1):
            raise InputChanged(f"{self.path} grew while it was read; nothing was written")
        after = os.fstat(self.handle.fileno())
        now = os.stat(self.path)
        read = file_identity(self._before)
        if file_identity(after) != read or file_identity(now) != read or self.reader.size != after.st_size:
            raise InputChanged(f"{self.path} changed while it was read (size or modification time); nothing was written")

    def close(self) -> None:
        self.handle.close()


def recording_members(path: Path) -> list[Path]:
    """The files of a recording in a fixed order: the file itself, or a directory's files (sorted)."""
    if not path.is_dir():
        check_readable(path, fifo_ok=False)
        return [path]
    members = []
    for member in sorted(path.rglob("*")):
        if member.is_symlink():  # its target could be swapped unseen, and is not the recording's own file
            raise InputChanged(f"{member} is a symbolic link; a recording's files must be regular files inside it")
        if member.is_dir():
            continue
        check_readable(member, fifo_ok=False)
        members.append(member)
    return members


def _file_digest(path: Path) -> tuple[str, os.stat_result]:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        before = os.fstat(handle.fileno())
        for block in iter(lambda: handle.read(_BLOCK), b""):
            digest.update(block)
    return digest.hexdigest(), before


@dataclass
class RecordingSeal:
    """A recording hashed before its run, with the identity of each of its files to check after it."""

    path: Path
    sha256: str
    size: int
    identities: dict[Path, tuple[int, int, int, int]]

    def check_unchanged(self) -> None:
        """InputChanged if any file of the recording is not, now, the file that was hashed."""
        for member, identity in self.identities.items():
            try:
                now = file_identity(os.stat(member))
            except OSError as error:
                raise InputChanged(f"{member} vanished while the recording was read ({error.strerror})") from None
            if now != identity:
                raise InputChanged(f"{member} changed while the recording was read (size or modification time); nothing was written")
        if self.path.is_dir() and set(recording_members(self.path)) != set(self.identities):
            raise InputChanged(f"{self.path}: files were added or removed while the recording was read; nothing was written")


def _member_entry(relative: Path, sha256: str) -> bytes:
    """What a rosbag2 directory's hash takes of one file: its name in the directory and its SHA-256 (one
    rule for the seal and the snapshot, so a fleet and a bundle hash a recording alike)."""
    return relative.as_posix().encode() + b"\0" + sha256.encode() + b"\n"


def seal_recording(path: Path) -> RecordingSeal:
    """Hash a recording (a directory hashes its files' names and digests in order) and note each file's identity."""
    members = recording_members(path)
    identities: dict[Path, tuple[int, int, int, int]] = {}
    if not path.is_dir():
        sha, status = _file_digest(path)
        identities[path] = file_identity(status)
        return RecordingSeal(path, sha, status.st_size, identities)
    digest, size = hashlib.sha256(), 0
    for member in members:
        sha, status = _file_digest(member)
        identities[member] = file_identity(status)
        digest.update(_member_entry(member.relative_to(path), sha))
        size += status.st_size
    return RecordingSeal(path, digest.hexdigest(), size, identities)


@dataclass
class RecordingSnapshot:
    """A private copy of a recording, hashed as it was copied: the run reads ``path``, the copy, so what
    was hashed is what was evaluated. ``close()`` removes the copy."""

    path: Path
    sha256: str
    size: int
    scratch: tempfile.TemporaryDirectory

    def close(self) -> None:
        self.scratch.cleanup()


def _copy_hashing(source: Path, target: Path) -> tuple[str, int]:
    """Copy ``source`` to ``target`` and hash the bytes copied; InputChanged if the source changed meanwhile."""
    digest, size = hashlib.sha256(), 0
    with open(source, "rb") as handle, open(target, "xb") as out:
        before = file_identity(os.fstat(handle.fileno()))
        for block in iter(lambda: handle.read(_BLOCK), b""):
            digest.update(block)
            out.write(block)
            size += len(block)
        if file_identity(os.stat(source)) != before or size != before[2]:
            raise InputChanged(f"{source} changed while it was read; nothing was written")
    return digest.hexdigest(), size


def snapshot_recording(path: Path) -> RecordingSnapshot:
    """Copy a recording (a file, or a rosbag2 directory's files under their relative names) into a new
    private directory, hashing it as ``seal_recording`` does."""
    members = recording_members(path)
    scratch = tempfile.TemporaryDirectory(prefix="rvmon-recording-")
    try:
        copy = Path(scratch.name) / (path.resolve().name or "recording")  # '..' or '.' named by what they are
        if not path.is_dir():
            sha, size = _copy_hashing(path, copy)
            return RecordingSnapshot(copy, sha, size, scratch)
        digest, total = hashlib.sha256(), 0
        for member in members:
            relative = member.relative_to(path)
            (copy / relative).parent.mkdir(parents=True, exist_ok=True)
            sha, size = _copy_hashing(member, copy / relative)
            digest.update(_member_entry(relative, sha))
            total += size
        if set(recording_members(path)) != set(members):
            raise InputChanged(f"{path}: files were added or removed while the recording was read; nothing was written")
        return RecordingSnapshot(copy, digest.hexdigest(), total, scratch)
    except InputChanged:
        scratch.cleanup()
        raise
    except OSError as error:  # most often a full scratch disk: said of the recording and of where it was copied
        scratch.cleanup()
        needed = sum(m.stat().st_size for m in members if m.exists())
        where = f"copying it into {tempfile.gettempdir()} (needs {needed} bytes free there; TMPDIR chooses the directory)"
        raise OSError(error.errno, f"{error.strerror}: {where}", str(path)) from None
    except BaseException:
        scratch.cleanup()
        raise
