"""The unit cache of a fleet run: one entry per unit, by content, that carries the hashes of its content.

An entry is ``<key>.jsonl`` (the unit's records) and ``<key>.json`` (its
metadata, written last). The metadata holds ``part_sha256``, the SHA-256 of
the records, and ``sha256``, the SHA-256 of the metadata itself (its sorted
JSON without that field). Both are checked whenever the entry is used: an
entry that is incomplete or does not match its hashes is not used, and the
unit is computed again (the run says so). The hashes detect damage and edits
that do not recompute them; they prove nothing against someone who does:
only ``rvmon verify --rerun`` re-computes.

Every file of a fleet run is written under a temporary name (``.<name>.<id>.tmp``,
which Parquet readers and the globs of the docs skip) and renamed when
complete; :func:`sweep` removes what a killed process left behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
from pathlib import Path

#: Bytes hashed per read.
_BLOCK = 1 << 20


def temporary(path: Path) -> Path:
    """A temporary name beside ``path``, unique to this writer (several machines may share the directory)."""
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def write_atomic(path: Path, data: bytes) -> None:
    """``data`` into ``path``, whole or not at all."""
    tmp = temporary(path)
    try:
        tmp.write_bytes(data)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def sweep(out: Path) -> int:
    """Remove the temporary files a killed run left under ``out``; how many there were."""
    removed = 0
    found = [*out.glob(".evidence.json.*.tmp"), *out.glob(".report.html.*.tmp")]
    for place in (out / "cache", out / "drives", out / "fleet.parquet"):
        found += place.rglob(".*.tmp") if place.is_dir() else []
    for path in found:
        if path.is_file():
            with contextlib.suppress(OSError):
                path.unlink()
                removed += 1
    return removed


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(_BLOCK):
            digest.update(block)
    return digest.hexdigest()


def meta_digest(meta: dict) -> str:
    """The SHA-256 of an entry's metadata: its sorted JSON without ``sha256``."""
    body = {k: v for k, v in meta.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


class HashingWriter:
    """A binary file that hashes what is written to it."""

    def __init__(self, handle):
        self._handle, self.digest = handle, hashlib.sha256()

    def write(self, data) -> int:
        self.digest.update(data)
        return self._handle.write(data)


def paths(cache: Path, key: str) -> tuple[Path, Path]:
    """(metadata, records) of the entry ``key``."""
    return cache / f"{key}.json", cache / f"{key}.jsonl"


def store(cache: Path, key: str, meta: dict) -> dict:
    """Write an entry's metadata (its records are already in place), with its own hash; return it."""
    meta = meta | {"key": key}
    meta["sha256"] = meta_digest(meta)
    write_atomic(paths(cache, key)[0], json.dumps(meta, sort_keys=True).encode())
    return meta


def load(cache: Path, key: str) -> tuple[dict | None, str | None]:
    """(metadata, None) of an entry that is whole and matches its hashes; (None, why not) of one that
    is not; (None, None) where there is none."""
    meta_path, part_path = paths(cache, key)
    try:
        text = meta_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, None
    except (OSError, UnicodeDecodeError) as error:
        return None, f"its metadata cannot be read ({type(error).__name__})"
    problem = entry_problem(text, part_path, key)
    return (None, problem) if problem else (json.loads(text), None)


def entry_problem(text: str, part_path: Path, key: str, part_sha256: str | None = None) -> str | None:
    """Why an entry (its metadata's text, its records' path) is not whole, or None; ``part_sha256``:
    the hash its records must also have (the one a fleet's evidence recorded)."""
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError):
        return "its metadata is not JSON"
    if not isinstance(meta, dict) or meta.get("sha256") != meta_digest(meta) or meta.get("key") != key:
        return "its metadata does not match its hash"
    if meta.get("part") != part_path.name:
        return "its metadata names another records file"
    try:
        actual = sha256_of(part_path)
    except FileNotFoundError:
        return "its records file is missing"
    except OSError as error:
        return f"its records file cannot be read ({error.strerror})"
    if actual != meta.get("part_sha256") or (part_sha256 is not None and actual != part_sha256):
        return "its records do not match their hash"
    return None
