"""Output records: verdicts (with their traces) and rejected input lines.

Both serialise to one JSON object per line with a ``kind`` field, in input
order, so one stream accounts for every input line. Serialisation is
deterministic: fixed key order, no NaN, rounded trace numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import orjson


class VerdictValue(StrEnum):
    """The function monitor's flag: green, red or black in the paper's control centre."""

    CONSISTENT = "consistent"
    INCONSISTENT = "inconsistent"
    NO_DATA = "no_data"
    # verdicts of temporal requirements
    SATISFIED = "satisfied"
    VIOLATED = "violated"

    @property
    def colour(self) -> str:
        return {"consistent": "green", "satisfied": "green", "inconsistent": "red", "violated": "red", "no_data": "black"}[self.value]


@dataclass(frozen=True, slots=True)
class Verdict:
    """One requirement's verdict at one ``objects`` event, with the trace that explains it."""

    t: float
    requirement: str
    verdict: VerdictValue
    trigger: dict
    trace: dict

    def to_dict(self) -> dict:
        return {
            "kind": "verdict",
            "t": self.t,
            "requirement": self.requirement,
            "verdict": self.verdict.value,
            "trigger": self.trigger,
            "trace": self.trace,
        }


@dataclass(frozen=True, slots=True)
class Rejection:
    """An input line or event that was not accepted, and why; it carries no verdict."""

    line: int | None
    reason: str
    at: dict | None = None  # where in a recording or on the wire: topic, message index, log time, stamp

    def to_dict(self) -> dict:
        record = {"kind": "rejected", "line": self.line, "reason": self.reason}
        if self.at is not None:
            record["at"] = self.at
        return record


@dataclass(frozen=True, slots=True)
class ModeChange:
    """Mode Control switched the vehicle's mode, and why."""

    t: float
    source: str
    target: str
    because: dict

    def to_dict(self) -> dict:
        return {"kind": "mode", "t": self.t, "from": self.source, "to": self.target, "because": self.because}


Record = Verdict | Rejection | ModeChange


def to_json(record: Record) -> str:
    """One record as one line of compact JSON (no trailing newline).

    orjson writes floats in their shortest round-trip form, so the same record
    always gives the same bytes.
    """
    return orjson.dumps(record.to_dict()).decode()


def to_json_bytes(record: Record) -> bytes:
    """:func:`to_json` as UTF-8 bytes with the line's newline, for sinks."""
    return orjson.dumps(record.to_dict(), option=orjson.OPT_APPEND_NEWLINE)
