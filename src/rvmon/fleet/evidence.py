"""``evidence.json`` of a fleet run: what was evaluated, with hashes, and a Merkle root over the drives.

Each drive's leaf is ``SHA-256(id NUL input hash NUL result hash NUL summary hash NUL units hash)``
(a failed drive: its reason in place of the units hash; the units hash is the SHA-256 of the
sorted JSON of the drive's units: each one's cache key, records hash and whether it came from
the cache of an earlier run); leaves are in drive-id
order, a level pairs neighbours as ``SHA-256(left right)`` and carries an odd
last node up unchanged, until one root remains. Changing any drive's input,
verdicts or summary changes its leaf and the root; ``rvmon verify DIR`` finds
which drive by its leaf alone, without re-running anything.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from rvmon.evidence.bundle import MAX_EVIDENCE_BYTES, Verification, regular_files, sha256_file, sha256_input
from rvmon.fleet.manifest import file_name, is_plain_id

KIND = "rvmon fleet evidence"
_HEX64 = re.compile(r"[0-9a-f]{64}")


def leaf(entry: dict) -> str:
    parts = [entry["id"], entry.get("input_sha256") or "", entry.get("result_sha256") or "", entry.get("summary_sha256") or ""]
    if entry.get("failed"):
        parts.append(entry["failed"])
    if "units" in entry:  # the cache entries the drive's results are made of
        parts.append(hashlib.sha256(json.dumps(entry["units"], sort_keys=True).encode()).hexdigest())
    if entry.get("rejected"):  # so that no edit can hide the rejections
        parts.append(f"rejected {entry['rejected']}")
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()


def merkle_root(leaves: list[str]) -> str:
    """The root over hex leaves (see the module docstring); of no leaves, SHA-256 of nothing."""
    level = [bytes.fromhex(h) for h in leaves]
    if not level:
        return hashlib.sha256(b"").hexdigest()
    while len(level) > 1:
        paired = [hashlib.sha256(level[k] + level[k + 1]).digest() for k in range(0, len(level) - 1, 2)]
        if len(level) % 2:
            paired.append(level[-1])
        level = paired
    return level[0].hex()


def build(spec_path: str, spec_text: str, binding: tuple[str, str | None] | None, options: dict, rows: list[dict], version: str) -> dict:
    """The evidence record; ``binding`` is (text, path) of the topic binding the recordings were read with."""
    drives = []
    for row in sorted(rows, key=lambda r: r["drive"]):
        entry = {
            "id": row["drive"],
            "path": row["path"],
            "input_sha256": row.get("input_sha256"),
            "result_sha256": row.get("result_sha256"),
            "summary_sha256": row.get("summary_sha256"),
        }
        if row["status"] == "failed":
            entry["failed"] = row["reason"]
        else:
            entry["units"] = row["units"]
            if row.get("rejected"):  # input the drive's evaluation did not take: the evidence is not whole
                entry["rejected"] = row["rejected"]
        entry["leaf"] = leaf(entry)
        drives.append(entry)
    return {
        "kind": KIND,
        "rvmon": version,
        "spec": {"path": spec_path, "sha256": hashlib.sha256(spec_text.encode()).hexdigest()},
        "binding": None if binding is None else {"path": binding[1], "sha256": hashlib.sha256(binding[0].encode()).hexdigest()},
        "options": options,
        "drives": drives,
        "merkle_root": merkle_root([d["leaf"] for d in drives]),
    }


def dumps(record: dict) -> str:
    """The text of evidence.json: keys sorted at every level, but ``kind`` first, so that a reader can
    tell a fleet record from the first bytes of the file, however many drives it holds."""

    def ordered(value):
        if isinstance(value, dict):
            return {k: ordered(value[k]) for k in sorted(value)}
        return [ordered(v) for v in value] if isinstance(value, list) else value

    return json.dumps({"kind": record["kind"]} | ordered(record), indent=1) + "\n"


def _sha(path: Path) -> str | None:
    return sha256_file(path) if path.is_file() else None


def check(directory: Path) -> tuple[dict, Verification]:
    """Recompute every drive's result and summary hashes, its cache entries', its input's when it is
    reachable, and the root; name each drive that differs. A drive the run could not evaluate, or a
    record of no drives, is a problem too: such a fleet is never verified."""
    result = Verification()
    regular_files(directory, result)  # before anything is hashed: no link may lead outside the results
    record = directory / "evidence.json"
    if result.problems or record.stat().st_size > MAX_EVIDENCE_BYTES:
        result.problems.append("the results directory holds links or special files, or an evidence.json too large: not read")
        return {"drives": []}, result
    evidence = json.loads(record.read_text())
    drives = evidence["drives"]
    if not drives:
        result.problems.append("evidence.json records no drives: there is nothing to verify")
    for entry in drives:
        _check_drive(directory, entry, result)
    if merkle_root([entry.get("leaf", "") for entry in drives]) != evidence.get("merkle_root"):
        result.problems.append("the Merkle root does not match the drives' leaves: evidence.json has been edited")
    earlier = sum(1 for e in drives for u in e.get("units", ()) if u.get("cached"))
    if earlier:
        result.notes.append(
            f"{earlier} units came from the cache of an earlier run; their entries are checked by hash here, "
            "which an edit that recomputes the hashes passes: --rerun re-computes drives"
        )
    return evidence, result


def _check_drive(directory: Path, entry: dict, result: Verification) -> None:
    drive = entry["id"]
    if not is_plain_id(drive):  # never a path to open
        raise ValueError(f"a drive id {drive!r} that rvmon never writes")
    if entry.get("failed"):
        result.problems.append(f"drive {drive}: was not evaluated: {entry['failed']}")
    else:
        _check_files(directory, entry, result)
        _check_units(directory, entry, result)
    if leaf(entry) != entry.get("leaf") and not any(p.startswith(f"drive {drive}:") for p in result.problems):
        result.problems.append(f"drive {drive}: its leaf does not match its hashes")
    source = Path(entry["path"])
    if source.exists() and entry.get("input_sha256"):
        if sha256_input(source)[0] != entry["input_sha256"]:
            result.problems.append(f"drive {drive}: its input {source} has changed since the run")
    elif entry.get("input_sha256"):
        result.notes.append(f"drive {drive}: its input {source} is not reachable here; its results are checked by hash only")


def _check_files(directory: Path, entry: dict, result: Verification) -> None:
    name = file_name(entry["id"])
    for file, key in (("verdicts.jsonl", "result_sha256"), ("summary.json", "summary_sha256")):
        actual = _sha(directory / "drives" / name / file)
        if actual != entry.get(key):
            state = "is missing" if actual is None else "has changed"
            result.problems.append(f"drive {entry['id']}: drives/{name}/{file} {state} (hash in evidence.json: {entry.get(key)})")


def _check_units(directory: Path, entry: dict, result: Verification) -> None:
    """The cache entries a drive's results were assembled from: each whole and with the records hash the
    run recorded, and together the drive's verdict file. Entries removed since are only noted."""
    from rvmon.fleet.cache import entry_problem, paths

    units, drive, cache = entry.get("units"), entry["id"], directory / "cache"
    if units is None:  # a record of an rvmon before the units were recorded
        result.notes.append(f"drive {drive}: evidence.json does not list its units; its cache entries are not checked")
        return
    if not isinstance(units, list) or not units:
        result.problems.append(f"drive {drive}: evidence.json does not list the units its results are made of")
        return
    digest, gone = hashlib.sha256(), 0
    for k, unit in enumerate(units):
        key = unit.get("key") if isinstance(unit, dict) else None
        if not isinstance(key, str) or not _HEX64.fullmatch(key):
            result.problems.append(f"drive {drive}: unit {k} has no cache key rvmon writes")
            return
        meta_path, part_path = paths(cache, key)
        if not (meta_path.is_file() and part_path.is_file()):
            gone += 1
            continue
        problem = entry_problem(meta_path.read_text(encoding="utf-8", errors="replace"), part_path, key, unit.get("part_sha256"))
        if problem:
            result.problems.append(f"drive {drive}: the cache entry {key[:16]} of its unit {k}: {problem}")
            return
        digest.update(part_path.read_bytes())
    if gone:
        result.notes.append(f"drive {drive}: {gone} of its {len(units)} cache entries are gone; its files are checked by hash only")
    elif digest.hexdigest() != entry.get("result_sha256"):
        result.problems.append(f"drive {drive}: its verdict file is not the records of its cache entries")
