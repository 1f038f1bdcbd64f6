"""``evidence.json`` of a fleet run: what was evaluated, with hashes, and a Merkle root over the drives.

Each drive's leaf is ``SHA-256(id NUL input hash NUL result hash NUL summary hash)``
(a failed drive: its reason in place of the result hashes); leaves are in drive-id
order, a level pairs neighbours as ``SHA-256(left right)`` and carries an odd
last node up unchanged, until one root remains. Changing any drive's input,
verdicts or summary changes its leaf and the root; ``rvmon verify DIR`` finds
which drive by its leaf alone, without re-running anything.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from rvmon.evidence.bundle import Verification, sha256_file, sha256_input

KIND = "rvmon fleet evidence"


def leaf(entry: dict) -> str:
    parts = [entry["id"], entry.get("input_sha256") or "", entry.get("result_sha256") or "", entry.get("summary_sha256") or ""]
    if entry.get("failed"):
        parts.append(entry["failed"])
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


def _sha(path: Path) -> str | None:
    return sha256_file(path) if path.is_file() else None


def check(directory: Path) -> tuple[dict, Verification]:
    """Recompute every drive's result and summary hashes, its input's when it is reachable, and the root;
    name each drive that differs."""
    evidence = json.loads((directory / "evidence.json").read_text())
    result = Verification()
    leaves = []
    for entry in evidence["drives"]:
        recomputed = dict(entry)
        if not entry.get("failed"):
            base = directory / "drives" / entry["id"]
            recomputed["result_sha256"] = _sha(base / "verdicts.jsonl")
            recomputed["summary_sha256"] = _sha(base / "summary.json")
            for name, key in (("verdicts.jsonl", "result_sha256"), ("summary.json", "summary_sha256")):
                if recomputed[key] != entry.get(key):
                    state = "is missing" if recomputed[key] is None else "has changed"
                    result.problems.append(
                        f"drive {entry['id']}: drives/{entry['id']}/{name} {state} (hash in evidence.json: {entry.get(key)})"
                    )
        if leaf(recomputed) != entry.get("leaf"):
            if not any(p.startswith(f"drive {entry['id']}:") for p in result.problems):
                result.problems.append(f"drive {entry['id']}: its leaf does not match its hashes")
        source = Path(entry["path"])
        if source.exists() and entry.get("input_sha256"):
            if sha256_input(source)[0] != entry["input_sha256"]:
                result.problems.append(f"drive {entry['id']}: its input {source} has changed since the run")
        elif entry.get("input_sha256"):
            result.notes.append(f"drive {entry['id']}: its input {source} is not reachable here; its results are checked by hash only")
        leaves.append(entry.get("leaf", ""))
    if merkle_root(leaves) != evidence.get("merkle_root"):
        result.problems.append("the Merkle root does not match the drives' leaves: evidence.json has been edited")
    return evidence, result
