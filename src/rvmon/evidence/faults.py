"""Fault injection into recorded drives: what a broken stack delivers, as JSON Lines events.

Each fault turns a nominal event stream (decoded JSON Lines records, in input
order) into the stream a stack with that fault would deliver, deterministically
(seeded). The self-test replays the faulty streams and checks that no fault
makes the monitor say ``consistent`` where the documented semantics say
otherwise. Times are rewritten through integer nanoseconds, so that the
written decimals stay exact.

==============  ==============================================================
fault           what the stack delivers inside the fault window [start, end)
==============  ==============================================================
dropped         no list of ``source``
delayed         every list of ``source`` arrives ``magnitude`` s late (its stamp unchanged)
duplicated      every list of ``source`` twice
frozen          ``source`` repeats its last list before the window, stamp and all
ego_jitter      ego stamps moved by up to +-``magnitude`` s (uniform, seeded)
clock_jump      ``source``'s clock runs ``magnitude`` s ahead
nan_ego         ego states whose speed (``magnitude`` m/s) overflows the ROI
==============  ==============================================================
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from decimal import Decimal

FAULTS = ("dropped", "delayed", "duplicated", "frozen", "ego_jitter", "clock_jump", "nan_ego")
_NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class Fault:
    """One fault: its kind, the source it hits, its window (seconds) and its size."""

    kind: str
    source: str = "lidar"
    start: float = 1.0
    end: float = 2.0
    magnitude: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.kind not in FAULTS:
            raise ValueError(f"unknown fault '{self.kind}'; known: {', '.join(FAULTS)}")


def _ns(event: dict) -> int:
    return int(Decimal(repr(event["t"])) * _NS) if isinstance(event["t"], float) else int(Decimal(event["t"]) * _NS)


def _at(event: dict, ns: int) -> dict:
    seconds = Decimal(ns) / _NS
    return {**event, "t": int(seconds) if seconds == seconds.to_integral_value() else float(seconds)}


def inject(events: list[dict], fault: Fault) -> list[dict]:
    """The stream with the fault applied (the input is not changed)."""
    start, end = round(fault.start * _NS), round(fault.end * _NS)

    def hit(event: dict, kind: str = "objects") -> bool:
        if event.get("kind") != kind or not start <= _ns(event) < end:
            return False
        return kind == "ego" or event.get("source") == fault.source

    return _APPLY[fault.kind](events, fault, hit)


def _dropped(events, fault, hit):
    return [e for e in events if not hit(e)]


def _delayed(events, fault, hit):
    late = round(fault.magnitude * _NS)
    out = [(_ns(e) + late if hit(e) else _ns(e), k, e) for k, e in enumerate(events)]
    return [e for _, _, e in sorted(out, key=lambda item: (item[0], item[1]))]


def _duplicated(events, fault, hit):
    return [copy for e in events for copy in ((e, e) if hit(e) else (e,))]


def _frozen(events, fault, hit):
    out, last = [], None
    for e in events:
        if hit(e):
            if last is not None:
                out.append(last)
            continue
        if e.get("kind") == "objects" and e.get("source") == fault.source:
            last = e
        out.append(e)
    return out


def _ego_jitter(events, fault, hit):
    rng = random.Random(fault.seed)
    spread = abs(round(fault.magnitude * _NS))
    return [_at(e, _ns(e) + rng.randint(-spread, spread)) if hit(e, "ego") else e for e in events]


def _clock_jump(events, fault, hit):
    ahead = round(fault.magnitude * _NS)
    return [_at(e, _ns(e) + ahead) if hit(e) else e for e in events]


def _nan_ego(events, fault, hit):
    return [{**e, "speed": fault.magnitude} if hit(e, "ego") else e for e in events]


_APPLY: dict[str, Callable] = {
    "dropped": _dropped,
    "delayed": _delayed,
    "duplicated": _duplicated,
    "frozen": _frozen,
    "ego_jitter": _ego_jitter,
    "clock_jump": _clock_jump,
    "nan_ego": _nan_ego,
}
