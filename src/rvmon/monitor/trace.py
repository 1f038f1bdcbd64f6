"""The trace schema: what every verdict records to explain itself, as typed records.

One module defines the trace; the engines produce these records and every
reader (scenes, explanations, evidence indicators) uses their fields, never
string keys. Records are frozen msgspec Structs with tuples for sequences, so
they are immutable all the way down and encode straight to JSON in field order
(docs/formats.md shows one example of each verdict).

A consistency verdict carries a :class:`CheckedTrace` (consistent or
inconsistent) or a :class:`NoDataTrace`; a temporal requirement's verdict a
:class:`TemporalTrace`. In a *lean* trace (the default) a consistent
comparison lists its pairs as ids with zones, and per attribute the largest
difference with its limit and spec line: what an assessor needs to re-check
it. A *full* trace adds every pair's differences; inconsistent and no-data
verdicts are always full, and every unmatched object always names its
nearest candidate and each threshold it violates.
"""

from __future__ import annotations

from typing import Any

import msgspec

#: Trace detail: ``lean`` (pairs as ids and zones, largest differences) or ``full``.
TRACE_LEVELS = ("lean", "full")


class _Record(msgspec.Struct, frozen=True, omit_defaults=True, gc=False):
    """Base of every trace record: frozen, fields in declaration order, unset optionals omitted.

    Records hold only numbers, strings, tuples and frozen dicts of those, never
    themselves: they cannot form reference cycles, so the garbage collector
    need not track them (``gc=False``; measured at a third of a columnar replay's time otherwise).
    """


class Differences(_Record):
    """Attribute differences of one pair (metres, to the micrometre)."""

    distance: float
    position: float
    width: float
    height: float


class Pair(_Record):
    """Two matched objects: their ids and zones in the order of the comparison's sources."""

    ids: tuple[str, str]
    zones: tuple[str, str]
    difference: Differences | None = None  # full traces only


class Largest(_Record):
    """The largest difference of one attribute over the matched pairs, and the limit it stays within."""

    attribute: str
    difference: float
    limit: float | None  # None: the spec bounds no such difference
    spec_line: int | None
    pair: tuple[str, str]


class Violation(_Record):
    """One threshold the nearest candidate of an unmatched object violates."""

    attribute: str
    spec_line: int | None
    difference: float | None = None
    limit: float | None = None
    excess: float | None = None
    values: dict[str, str] | None = None  # class: {source: class} of both objects (frozen)
    value: float | None = None  # iou: the boxes' IoU (limit: the least IoU, excess: how far below it)


class Nearest(_Record):
    """The nearest candidate partner of an unmatched object, and what rules it out."""

    id: str
    difference: Differences
    violations: tuple[Violation, ...]


class Unmatched(_Record):
    """An object inside the ROI without a partner, and why."""

    source: str
    id: str
    class_: str = msgspec.field(name="class")
    x: float
    y: float
    zone: str
    nearest: Nearest | None  # None: the other list has no object to match
    reason: str
    box: tuple[float, float, float, float] | None = None  # a 2.5D detection's image box: left, top, width, height (px)
    depth: float | None = None  # and its depth (m); x and y above are derived from both


class Comparison(_Record):
    """One pair of sources compared inside the ROI."""

    sources: tuple[str, str]
    inside: tuple[int, int]  # objects inside the ROI, per source
    pairs: tuple[Pair, ...]
    largest: tuple[Largest, ...]
    unmatched: tuple[Unmatched, ...]


class Alignment(_Record):
    """How a list was moved to the evaluation time: the gap, and the vehicle's motion over it."""

    gap: float  # seconds
    dx: float  # metres, in the vehicle frame at the list's stamp
    dy: float
    dyaw: float  # rad


class InputList(_Record):
    """A fresh object list a verdict was computed from."""

    source: str
    stamp: float
    seq: int | None
    line: int | None
    age: float
    objects: int
    aligned: Alignment | None = None  # with time alignment on (docs/semantics.md)


class EgoInput(_Record):
    """The ego state a verdict was computed from."""

    stamp: float
    line: int | None
    age: float
    speed: float
    steering_angle: float


class StaleInput(_Record):
    """An input too old to be evidence, with the spec line that says how old is too old."""

    source: str
    stamp: float
    line: int | None
    age: float
    stale_after: float
    spec_line: int | None
    seq: int | None = None
    objects: int | None = None
    speed: float | None = None
    steering_angle: float | None = None


class ZoneExtent(_Record):
    length: float
    half_width: float


class RoiSummary(_Record):
    """A compact, exact description of the ROI (it determines the zones)."""

    direction: str
    stopping_distance: float
    path_start_x: float
    curvature: float
    clear: ZoneExtent
    focus: ZoneExtent


class Ignored(_Record):
    """A detection below the confidence floor: not compared."""

    source: str
    id: str
    confidence: float
    floor: float | None
    spec_line: int | None


class CheckedTrace(_Record):
    """The trace of a consistent or inconsistent verdict: inputs, ROI, comparisons."""

    inputs: tuple[InputList, ...]
    ego: EgoInput
    roi: RoiSummary
    ignored: tuple[Ignored, ...]
    comparisons: tuple[Comparison, ...]


class NoDataTrace(_Record):
    """The trace of a no-data verdict: what was missing, stale or could not be evaluated."""

    inputs: tuple[InputList, ...]
    ego: EgoInput | None
    missing: tuple[str, ...]
    stale: tuple[StaleInput, ...]
    error: str | None = None  # the ego state has no ROI, or the evaluation failed: never evidence
    note: str | None = None


class TemporalTrace(_Record):
    """The trace of a temporal requirement's verdict."""

    formula: str
    spec_line: int
    semantics: str | None = None  # only when not the default points semantics
    missing: tuple[str, ...] | None = None
    error: str | None = None
    witness: str | None = None
    explanation: Any = None  # the formula's sub-formula values (formula requirements only)


Trace = CheckedTrace | NoDataTrace | TemporalTrace


def to_builtins(record: msgspec.Struct | tuple) -> Any:
    """A trace record as plain dicts and lists, exactly as it is written to JSON."""
    return msgspec.json.decode(msgspec.json.encode(record))
