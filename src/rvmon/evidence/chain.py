"""The verdict log of an evidence bundle, each record hash-chained to the one before.

Every line of ``verdicts.jsonl`` is one JSON object::

    {"seq": 0, "input": 0, "record": {...the verdict record...}, "prev": "<hex>", "hash": "<hex>"}

with ``hash = SHA-256(prev + body)``, where ``body`` is the line's JSON without
``prev`` and ``hash`` (orjson bytes, so a parsed line re-serialises to the same
bytes), and ``prev`` the previous line's hash; the first ``prev`` is the
genesis hash, which binds the chain to the spec and the inputs. A removed,
inserted, reordered or altered record breaks the chain at that line.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import orjson


def genesis(spec_sha256: str, input_sha256s: list[str]) -> str:
    text = "rvmon verdict chain v1\n" + spec_sha256 + "\n" + "\n".join(input_sha256s)
    return hashlib.sha256(text.encode()).hexdigest()


def _body(seq: int, input_index: int, record: dict) -> bytes:
    return orjson.dumps({"seq": seq, "input": input_index, "record": record})


class ChainWriter:
    """Appends records to a chained log."""

    def __init__(self, out: IO[bytes], first_prev: str):
        self._out = out
        self.head = first_prev
        self.count = 0

    def write(self, record: dict, input_index: int) -> None:
        self.write_encoded(orjson.dumps(record), input_index)

    def write_encoded(self, record: bytes, input_index: int) -> None:
        """Append a record given as its orjson bytes (the same line as :meth:`write` of the decoded record)."""
        body = b'{"seq":%d,"input":%d,"record":%b}' % (self.count, input_index, record)
        digest = hashlib.sha256(self.head.encode() + body).hexdigest()
        self._out.write(body[:-1] + b',"prev":"' + self.head.encode() + b'","hash":"' + digest.encode() + b'"}\n')
        self.head = digest
        self.count += 1


@dataclass(frozen=True)
class ChainCheck:
    ok: bool
    records: int
    head: str
    problem: str | None = None  # the first break: which line and why


def verify_chain(path: Path, first_prev: str) -> ChainCheck:
    """Recompute every link; report the first line where the chain breaks."""
    prev = first_prev
    count = 0
    with open(path, "rb") as handle:
        for number, line in enumerate(handle, start=1):
            try:
                entry = orjson.loads(line)
                given_prev, given_hash = entry.pop("prev"), entry.pop("hash")
                body = _body(entry["seq"], entry["input"], entry["record"])
            except (orjson.JSONDecodeError, KeyError, TypeError, AttributeError):
                return ChainCheck(False, count, prev, f"line {number}: not a chained record")
            if entry["seq"] != count:
                return ChainCheck(
                    False, count, prev, f"line {number}: sequence number {entry['seq']}, expected {count} (a record removed or inserted)"
                )
            if given_prev != prev:
                return ChainCheck(
                    False,
                    count,
                    prev,
                    f"line {number}: 'prev' does not match the hash of line {number - 1} (a record removed, inserted or reordered)",
                )
            digest = hashlib.sha256(prev.encode() + body).hexdigest()
            if digest != given_hash:
                return ChainCheck(False, count, prev, f"line {number}: the record does not match its hash (altered)")
            prev = digest
            count += 1
    return ChainCheck(True, count, prev)
