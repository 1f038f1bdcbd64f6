"""``rvmon inject``: a copy of a JSON Lines drive with labelled perception faults.

Each fault hits one source during a window ``[start, end)``; object faults hit
one object of it, chosen by id at the window's first list. Seeded: the same
drive, faults and seed give the same bytes.

=============  =======================================================================
kind           what the source delivers in the window (``magnitude``, its unit)
=============  =======================================================================
dropped        the object is missing
shift          the object is moved sideways (y) by ``magnitude`` (m, default 0.5)
size           the object's width and height grow by ``magnitude`` (m, default 0.3)
misclassified  the object has the class ``unknown``
ghost          an extra object beside the chosen one, ``magnitude`` (m, default 1.0) to its left
delayed        every list carries the objects of ``magnitude`` (s, default 0.2) earlier; stamps unchanged
frozen         every list repeats the objects of the window's first list; stamps fresh
=============  =======================================================================

The labels (kind, source, object, start, end, magnitude) go to a side file.
Lines that ``rvmon run`` would reject are copied unchanged.
"""

from __future__ import annotations

import copy
import json
import random
from dataclasses import asdict, dataclass
from pathlib import Path

from rvmon.io.atomic import atomic_output, write_text_atomically

KINDS = {"dropped": None, "shift": 0.5, "size": 0.3, "misclassified": None, "ghost": 1.0, "delayed": 0.2, "frozen": None}
OBJECT_KINDS = ("dropped", "shift", "size", "misclassified", "ghost")


@dataclass(frozen=True)
class Label:
    kind: str
    source: str
    object: str | None
    start: float
    end: float
    magnitude: float | None


def parse_fault(text: str) -> tuple[str, float | None]:
    """``KIND`` or ``KIND=MAGNITUDE``."""
    kind, _, value = text.partition("=")
    if kind not in KINDS:
        raise ValueError(f"unknown fault '{kind}'; known: {', '.join(KINDS)}")
    if value:
        try:
            magnitude = float(value)
        except ValueError:
            raise ValueError(f"--fault {text}: the magnitude must be a positive number, e.g. {kind}=0.3 (got {value!r})") from None
        if not magnitude > 0 or magnitude != magnitude or magnitude == float("inf"):
            raise ValueError(f"fault {kind}: the magnitude must be a positive number (got {value})")
        return kind, magnitude
    return kind, KINDS[kind]


def _t(event: dict) -> float:
    return event["t_ns"] / 1e9 if "t_ns" in event else float(event["t"])


def plan(events: list[dict], faults: list[tuple[str, float | None]], count: int, duration: float, seed: int) -> list[Label]:
    """``count`` windows per fault kind at seeded times, not overlapping, each on a random source and object."""
    rng = random.Random(seed)
    lists = [e for e in events if e.get("kind") == "objects" and isinstance(e.get("objects"), list)]
    if not lists:
        raise ValueError("the drive has no object lists to inject faults into")
    sources = sorted({e["source"] for e in lists})
    first, last = _t(lists[0]), _t(lists[-1])
    slots = int((last - first - duration) // (2 * duration))
    wanted = count * len(faults)
    if slots < wanted:
        room, kinds_given = max(slots, 0), len(faults)
        fits = room // kinds_given
        said = f"--count {fits} fits" if fits else "no --count fits: give a shorter --duration or fewer --fault kinds"
        raise ValueError(
            f"the drive ({last - first:g} s of object lists) is too short for {count} windows of {duration:g} s per fault kind "
            f"({wanted} for {kinds_given} kind{'s' if kinds_given != 1 else ''}; each needs twice its length, room for {room}): {said}"
        )
    starts = sorted(rng.sample(range(slots), wanted))
    kinds = [f for f in faults for _ in range(count)]
    rng.shuffle(kinds)
    labels = []
    for slot, (kind, magnitude) in zip(starts, kinds, strict=True):
        start = round(first + duration + slot * 2 * duration, 6)
        source = rng.choice(sources)
        target = None
        if kind in OBJECT_KINDS:
            at_start = next((e for e in lists if e["source"] == source and _t(e) >= start and e["objects"]), None)
            if at_start is None:
                continue
            chosen = rng.randrange(len(at_start["objects"]))
            target = str(at_start["objects"][chosen].get("id", f"#{chosen}"))
        labels.append(Label(kind, source, target, start, round(start + duration, 6), magnitude))
    return labels


def _object_index(objects: list[dict], target: str) -> int | None:
    for k, o in enumerate(objects):
        if str(o.get("id", f"#{k}")) == target:
            return k
    return None


def apply(events: list[dict | None], labels: list[Label]) -> list[dict | None]:
    """The events with the labelled faults (``None``: a line that is not a JSON object, kept as is)."""
    out = [copy.deepcopy(e) for e in events]
    history: dict[str, list[tuple[float, list]]] = {}
    for k, event in enumerate(events):
        if event is None or event.get("kind") != "objects" or not isinstance(event.get("objects"), list):
            continue
        t, source = _t(event), event.get("source")
        history.setdefault(source, []).append((t, event["objects"]))
        for label in labels:
            if label.source != source or not label.start <= t < label.end:
                continue
            target = out[k]
            if label.kind == "delayed":
                earlier = [objs for ts, objs in history[source] if ts <= t - label.magnitude]
                target["objects"] = copy.deepcopy(earlier[-1]) if earlier else []
            elif label.kind == "frozen":
                frozen = next(objs for ts, objs in history[source] if ts >= label.start)
                target["objects"] = copy.deepcopy(frozen)
            else:
                _object_fault(target["objects"], label)
    return out


def _object_fault(objects: list[dict], label: Label) -> None:
    k = _object_index(objects, label.object or "")
    if k is None:
        return
    obj = objects[k]
    if label.kind == "dropped":
        del objects[k]
    elif label.kind == "shift":
        obj["y"] = round(obj["y"] + label.magnitude, 6)
    elif label.kind == "size":
        obj["width"] = round(obj["width"] + label.magnitude, 6)
        obj["height"] = round(obj["height"] + label.magnitude, 6)
    elif label.kind == "misclassified":
        obj["class"] = "unknown"
    elif label.kind == "ghost":
        ghost = dict(obj, y=round(obj["y"] + label.magnitude, 6))
        if "id" in ghost:
            ghost["id"] = f"ghost-{ghost['id']}"
        objects.append(ghost)


def inject_file(path: Path, out: Path, faults: list[tuple[str, float | None]], count: int, duration: float, seed: int) -> list[Label]:
    """Write ``out`` (the faulty drive) and return its labels."""
    lines = path.read_bytes().splitlines()
    events = [_event(line) for line in lines]
    labels = plan([e for e in events if e is not None], faults, count, duration, seed)
    faulty = apply(events, labels)
    with atomic_output(out) as handle:
        for raw, event, changed in zip(lines, events, faulty, strict=True):
            handle.write((raw if event is None or changed == event else json.dumps(changed, separators=(",", ":")).encode()) + b"\n")
    return labels


def _event(line: bytes) -> dict | None:
    """A line as a JSON object when ``rvmon run`` accepts it as an event (else None: the line is copied as it is)."""
    from rvmon.monitor.events import EventError, parse_event_json

    try:
        parse_event_json(line)
        return json.loads(line)
    except (EventError, ValueError, UnicodeDecodeError):
        return None


def write_labels(path: Path, drive: Path, faulty: Path, labels: list[Label], seed: int) -> None:
    """The side file: the nominal drive, the faulty copy, the seed and every fault."""
    record = {"drive": str(drive), "faulty": str(faulty), "seed": seed, "faults": [asdict(label) for label in labels]}
    write_text_atomically(path, json.dumps(record, indent=1) + "\n")
