"""Object lists as column arrays: the form the matching works on.

An :class:`ObjectList` is built once per accepted ``objects`` event; the
per-object attributes become numpy columns so that the zone test and the
pairwise comparison of two lists run without a Python loop per object.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rvmon.events import ObjectsEvent, to_ns
from rvmon.safe_zone import RegionOfInterest


class ClassTable:
    """Interns canonical class names as integers, honouring the spec's synonyms."""

    def __init__(self, synonyms: dict[str, str]):
        self._synonyms = synonyms
        self._codes: dict[str, int] = {}

    def canonical(self, name: str) -> str:
        folded = name.strip().casefold()
        return self._synonyms.get(folded, folded)

    def code(self, canonical: str) -> int:
        return self._codes.setdefault(canonical, len(self._codes))


@dataclass(slots=True, eq=False)
class ObjectList:
    source: str
    t: float
    t_ns: int
    seq: int | None
    line: int | None
    ids: tuple[str, ...]
    classes: tuple[str, ...]
    class_codes: np.ndarray
    x: np.ndarray
    y: np.ndarray
    distance: np.ndarray
    width: np.ndarray
    height: np.ndarray
    confidence: np.ndarray
    _zones: tuple[RegionOfInterest, np.ndarray] | None = field(default=None, repr=False)

    @classmethod
    def from_event(cls, event: ObjectsEvent, classes: ClassTable, line: int | None = None) -> ObjectList:
        objects = event.objects
        names = tuple(classes.canonical(o.class_) for o in objects)
        columns = np.array(
            [(o.x, o.y, o.width, o.height, o.confidence, np.nan if o.distance is None else o.distance) for o in objects],
            dtype=np.float64,
        ).reshape(len(objects), 6)
        x, y = columns[:, 0].copy(), columns[:, 1].copy()
        distance = columns[:, 5].copy()
        missing = np.isnan(distance)
        if missing.any():
            distance[missing] = np.hypot(x[missing], y[missing])
        return cls(
            source=event.source,
            t=float(event.t),
            t_ns=to_ns(event.t),
            seq=event.seq,
            line=line,
            ids=tuple(f"#{i}" if o.id is None else str(o.id) for i, o in enumerate(objects)),
            classes=names,
            class_codes=np.fromiter((classes.code(n) for n in names), dtype=np.int64, count=len(names)),
            x=x,
            y=y,
            distance=distance,
            width=columns[:, 2].copy(),
            height=columns[:, 3].copy(),
            confidence=columns[:, 4].copy(),
        )

    def __len__(self) -> int:
        return len(self.ids)

    def zones(self, roi: RegionOfInterest) -> np.ndarray:
        """Zone of every object for this ROI, computed once per (list, ROI)."""
        if self._zones is None or self._zones[0] is not roi:
            self._zones = (roi, roi.classify(self.x, self.y))
        return self._zones[1]
