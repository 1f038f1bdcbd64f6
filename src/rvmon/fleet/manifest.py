"""Which drives a fleet run reads: files, directories of recordings, or a ``fleet.yaml`` manifest.

A manifest is YAML loaded as data (safe loading, located errors like the other
configuration files)::

    drives:
      - path: drives/2026-05-01-a.mcap      # relative to the manifest
        id: may-01-a                        # optional; default: the file name without its suffix
        vehicle: AV-3
        date: 2026-05-01
        km: 42.5
        weather: rain
        software: 1.4.2

Every metadata key is optional. A directory given on the command line is
searched (sorted, recursively) for ``.jsonl`` files, ``.mcap`` / ``.db3``
files and rosbag2 directories (a ``metadata.yaml`` inside).
"""

from __future__ import annotations

import datetime as dt
import re
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from rvmon.diagnostics import Diagnostic, SpecError
from rvmon.io.config import load_located, read_config, validation_diagnostics
from rvmon.io.ros import is_recording

MANIFEST_SUFFIXES = (".yaml", ".yml")
DRIVE_SUFFIXES = (".jsonl", ".mcap", ".db3")
METADATA = ("vehicle", "date", "km", "weather", "software")
_ID = re.compile(r"[A-Za-z0-9._-]{1,240}")  # room for a -2 suffix of a 200-character id
#: Parquet readers (pyarrow, so pandas) skip files whose names start with these: escaped in file names.
_HIDDEN = {"_": "%5F", ".": "%2E"}


def is_plain_id(value) -> bool:
    """Whether ``value`` can be a drive id: letters, digits, ``.``, ``_``, ``-``, not ``.`` or ``..``."""
    return isinstance(value, str) and _ID.fullmatch(value) is not None and value not in (".", "..")


def file_name(drive_id: str) -> str:
    """The name of a drive's files: its id, a leading ``_`` or ``.`` written ``%5F`` / ``%2E`` (``%`` is
    never in an id, so two ids never share a name)."""
    return _HIDDEN[drive_id[0]] + drive_id[1:] if drive_id[:1] in _HIDDEN else drive_id


class DriveEntry(BaseModel):
    """One drive of a manifest: where it is and what is known about it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    path: str = Field(min_length=1)
    id: str | None = None
    vehicle: str | None = None
    date: dt.date | None = None
    km: float | None = Field(None, ge=0, allow_inf_nan=False)
    weather: str | None = None
    software: str | None = None

    @field_validator("id")
    @classmethod
    def _plain(cls, value: str | None) -> str | None:
        if value is not None and not (is_plain_id(value) and len(value) <= 200):
            raise ValueError(
                "a drive id names its files: 1 to 200 letters, digits, '.', '_' or '-' (no path separator), and not '.' or '..'"
            )
        return value


class Manifest(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    drives: list[DriveEntry] = Field(min_length=1)


class Drive(BaseModel):
    """A drive to evaluate: an id unique in the run, its path, and its metadata."""

    model_config = ConfigDict(frozen=True)

    id: str
    path: Path
    vehicle: str | None = None
    date: dt.date | None = None
    km: float | None = None
    weather: str | None = None
    software: str | None = None

    def metadata(self) -> dict:
        return {key: getattr(self, key) for key in METADATA}


def load_manifest(path: Path) -> list[Drive]:
    """A manifest's drives, paths relative to it; located errors for anything else."""
    text = read_config(path, "fleet manifest")
    data, marks = load_located(text, str(path))
    if not isinstance(data, dict):
        raise SpecError(str(path), text, [Diagnostic("a fleet manifest is a YAML mapping with 'drives:'", *marks.get((), (1, 1)))])
    try:
        manifest = Manifest.model_validate(data)
    except ValidationError as error:
        raise SpecError(str(path), text, list(validation_diagnostics(error, marks))) from None
    drives = []
    for entry in manifest.drives:
        fields = entry.model_dump(exclude={"path", "id"})
        drive_path = (path.parent / entry.path).resolve()
        drives.append(Drive(id=entry.id or _default_id(drive_path), path=drive_path, **fields))
    return drives


def _default_id(path: Path) -> str:
    stem = path.name[: -len(path.suffix)] if path.suffix in DRIVE_SUFFIXES else path.name
    name = re.sub(r"[^A-Za-z0-9._-]", "_", stem)[:200] or "drive"
    return name if name not in (".", "..") else name.replace(".", "_")


def _search(directory: Path, output: Path | None, skipped: list[Path]) -> list[Path]:
    found = []
    for child in sorted(directory.iterdir()):
        if _within(child, output):
            skipped.append(child)
        elif child.is_dir() and is_recording(child):  # a rosbag2 directory
            found.append(child)
        elif child.is_dir():
            found.extend(_search(child, output, skipped))
        elif child.suffix in DRIVE_SUFFIXES and not child.name.startswith("."):
            found.append(child)
    return found


def _within(path: Path, output: Path | None) -> bool:
    return output is not None and path.resolve().is_relative_to(output)


def discover(inputs: list[Path], output: Path | None = None, skipped: list[Path] | None = None) -> list[Drive]:
    """The drives of the command line, in the order given (directories sorted); ids made unique.

    A path that does not exist is still listed: the run records it as a drive
    that cannot be read, with the reason, and goes on with the others.
    Nothing inside the results directory ``output`` is a drive: what is
    passed over is added to ``skipped``.
    """
    output = output.resolve() if output is not None else None
    skipped = [] if skipped is None else skipped
    drives: list[Drive] = []
    for item in inputs:
        if _within(item, output):
            skipped.append(item)
        elif item.suffix in MANIFEST_SUFFIXES and item.is_file():
            listed = load_manifest(item)
            skipped.extend(d.path for d in listed if _within(d.path, output))
            drives.extend(d for d in listed if not _within(d.path, output))
        elif item.is_dir() and not is_recording(item):
            drives.extend(Drive(id=_default_id(p), path=p.resolve()) for p in _search(item, output, skipped))
        else:
            drives.append(Drive(id=_default_id(item), path=item.resolve()))
    return _unique(drives)


def _unique(drives: list[Drive]) -> list[Drive]:
    """Ids as given; a repeated one gets the first free ``-2``, ``-3``... in input order."""
    taken: set[str] = set()
    out = []
    for drive in drives:
        name, count = drive.id, 1
        while name in taken:
            count += 1
            name = f"{drive.id}-{count}"
        taken.add(name)
        out.append(drive if name == drive.id else drive.model_copy(update={"id": name}))
    return out
