"""Object lists in the two forms the check needs.

An :class:`ObjectList` is built once per accepted ``objects`` event. It keeps
the attributes both as one numpy matrix (for the vectorised ROI pre-test over
the whole list) and as Python rows (for the exact work on the few objects
near the vehicle), plus per-list indexes computed once and reused by every
requirement and every ROI: the detections above a confidence floor, sorted by
x for window queries.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from rvmon import kernel
from rvmon.monitor.events import DetectedObject, ImageDetection, ObjectsEvent, ids_of
from rvmon.monitor.safe_zone import RegionOfInterest

if TYPE_CHECKING:
    import numpy as np

#: Column order of :attr:`ObjectList.attributes` and of each row.
DISTANCE, X, Y, WIDTH, HEIGHT, CONFIDENCE = range(6)


class ClassTable:
    """Interns class names as integer codes, honouring the spec's synonyms.

    Names compare case-insensitively and without surrounding blanks; synonyms
    map to one canonical name and hence one code.
    """

    def __init__(self, synonyms: dict[str, str]):
        self._synonyms = synonyms
        self._codes: dict[str, int] = {}
        self._seen: dict[str, tuple[str, int]] = {}

    @property
    def seen(self) -> dict[str, tuple[str, int]]:
        """Class name as written -> (canonical name, code), for every name met so far (read-only)."""
        return self._seen

    def codes(self, names) -> list[int]:
        """Codes of many class names as written (the hot path: one dict look-up each)."""
        seen = self._seen
        return [seen[n][1] if n in seen else self.lookup(n)[1] for n in names]

    def lookup(self, name: str) -> tuple[str, int]:
        """(canonical name, code) of a class name as written in the input."""
        hit = self._seen.get(name)
        if hit is None:
            folded = name.strip().casefold()
            canonical = self._synonyms.get(folded, folded)
            hit = self._seen[name] = (canonical, self._codes.setdefault(canonical, len(self._codes)))
        return hit


class Kept:
    """The detections at or above one confidence floor, with x-sorted indexes: of all, and per class code.

    The indexes serve window queries (the numpy path of long lists); they are
    sorted on first use, since the compiled pair loop of short lists needs
    only ``index``.
    """

    __slots__ = ("_by_class", "_by_x", "_rows", "_xs", "codes", "index")

    def __init__(self, index: list[int], rows: list[tuple], codes: list[int]):
        self.index, self._rows, self.codes = index, rows, codes
        self._by_x: list[int] | None = None
        self._xs: list[float] | None = None
        self._by_class: dict[int, tuple[list[float], list[int]]] | None = None

    @property
    def by_x(self) -> list[int]:
        """Kept indices in increasing x."""
        if self._by_x is None:
            self._sort()
        return self._by_x

    @property
    def xs(self) -> list[float]:
        """Their x values, for bisection."""
        if self._xs is None:
            self._sort()
        return self._xs

    @property
    def by_class(self) -> dict[int, tuple[list[float], list[int]]]:
        """Class code -> (xs, indices) in increasing x."""
        if self._by_class is None:
            self._sort()
        return self._by_class

    def _sort(self) -> None:
        rows, codes = self._rows, self.codes
        ordered = sorted([(rows[k][X], k) for k in self.index])
        by_class: dict[int, tuple[list[float], list[int]]] = {}
        for x, k in ordered:
            xs, indices = by_class.setdefault(codes[k], ([], []))
            xs.append(x)
            indices.append(k)
        self._by_x, self._xs, self._by_class = [k for _, k in ordered], [x for x, _ in ordered], by_class

    def reordered(self, rows: list[tuple]) -> Kept:
        """The same kept objects, their x order taken from ``rows`` (the list moved by time alignment)."""
        return Kept(self.index, rows, self.codes)

    def near_x(self, x: float, reach: float) -> list[int]:
        """Kept indices whose x lies within ``reach`` of ``x`` (all of them for an infinite reach)."""
        if reach == math.inf:
            return self.index
        return self.by_x[bisect_left(self.xs, x - reach) : bisect_right(self.xs, x + reach)]

    def near_x_of_class(self, x: float, reach: float, code: int) -> list[int]:
        """:meth:`near_x` among the kept objects of one class code."""
        xs, indices = self.by_class.get(code, _NONE)
        if reach == math.inf:
            return indices
        return indices[bisect_left(xs, x - reach) : bisect_right(xs, x + reach)]


_NONE: tuple[list[float], list[int]] = ([], [])


_UNKNOWN = object()


@dataclass(slots=True, eq=False)
class ObjectList:
    source: str
    t: float
    t_ns: int
    seq: int | None
    line: int | None
    codes: list[int]  # class codes (synonyms resolved) for matching
    rows: list[tuple[float, float, float, float, float, float]]  # distance, x, y, width, height, confidence
    detections: list  # the validated objects (a 2.5D list's image detections), for ids and class names in traces
    class_table: ClassTable
    boxes: list | None = None  # a 2.5D source's image detections, by index (rvmon.monitor.camera)
    camera: str | None = None  # and the camera they come from
    _ids: tuple[str, ...] | None = field(default=None, repr=False)
    _classes: tuple[str, ...] | None = field(default=None, repr=False)
    _zones: tuple[RegionOfInterest, list[int]] | None = field(default=None, repr=False)
    _kept: dict[float | None, Kept] = field(default_factory=dict, repr=False)
    _attributes: np.ndarray | None = field(default=None, repr=False)
    _code_array: np.ndarray | None = field(default=None, repr=False)
    _columns: np.ndarray | None = field(default=None, repr=False)
    _motion: object = field(default=_UNKNOWN, repr=False)  # see motion
    _origin: ObjectList | None = field(default=None, repr=False)  # the list this one was moved from (moved())

    @classmethod
    def from_event(cls, event: ObjectsEvent, classes: ClassTable, line: int | None = None, placed: list | None = None) -> ObjectList:
        """The list of an event; ``placed``: the rows of a 2.5D list's image boxes placed in the vehicle
        frame (rvmon.monitor.camera.CameraModel.place_all), whose detections are then the boxes."""
        if placed is None:
            objects, kind = event.objects, DetectedObject
            rows = kernel.impl.rows_of(objects, DetectedObject)
            if rows is None:  # a value that is not a float: the definition's arithmetic decides
                rows = kernel.reference.rows_of(objects, DetectedObject)
        else:
            objects, kind, rows = event.boxes, ImageDetection, placed
        codes = kernel.impl.codes_of(objects, kind, classes.seen)
        if codes is None:  # a class name not seen yet: the class table interns it
            codes = classes.codes([o.class_ for o in objects])
        built = cls(
            source=event.source,
            t=event.t_ns / 1e9,
            t_ns=event.t_ns,
            seq=event.seq,
            line=line,
            codes=codes,
            rows=rows,
            detections=objects,
            class_table=classes,
            boxes=event.boxes,
        )
        if placed is not None:
            built._motion = None  # image boxes give no velocity, and their distance is the range
        return built

    def __len__(self) -> int:
        return len(self.rows)

    def moved(self, rows: list[tuple]) -> ObjectList:
        """This list with its objects at ``rows``: moved to the evaluation time by time alignment
        (rvmon.monitor.alignment.EgoHistory.moved); ids, classes and stamp stay."""
        moved_list = ObjectList(
            self.source,
            self.t,
            self.t_ns,
            self.seq,
            self.line,
            self.codes,
            rows,
            self.detections,
            self.class_table,
            self.boxes,
            self.camera,
        )
        moved_list._ids, moved_list._classes = self._ids, self._classes
        moved_list._origin = self  # its kept objects are the same: only their x order is sorted anew
        return moved_list

    @property
    def motion(self) -> list[tuple[float | None, float | None, bool]] | None:
        """Per object (vx, vy, whether it gives its distance) for alignment; None when every object is
        static and its distance is the range (computed once)."""
        if self._motion is _UNKNOWN:
            self._motion = kernel.impl.motion_of(self.detections, DetectedObject)
        return self._motion

    @property
    def ids(self) -> tuple[str, ...]:
        """Object ids as strings (``#index`` where the input gave none)."""
        if self._ids is None:
            self._ids = tuple(ids_of(self.detections))
        return self._ids

    @property
    def classes(self) -> tuple[str, ...]:
        """Canonical class names (after synonyms)."""
        if self._classes is None:
            seen, lookup = self.class_table.seen, self.class_table.lookup
            self._classes = tuple([seen[o.class_][0] if o.class_ in seen else lookup(o.class_)[0] for o in self.detections])
        return self._classes

    def class_of(self, k: int) -> str:
        """The canonical class name of object k: :attr:`classes` for one object, without building them all."""
        if self._classes is not None:
            return self._classes[k]
        return self.class_table.lookup(self.detections[k].class_)[0]

    @property
    def attributes(self) -> np.ndarray:
        """The rows as an (n, 6) matrix, for vectorised work on long lists (built once, read-only)."""
        if self._attributes is None:
            import numpy as np

            matrix = np.array(self.rows, dtype=np.float64).reshape(len(self.rows), 6)
            matrix.flags.writeable = False
            self._attributes = matrix
        return self._attributes

    @property
    def columns(self) -> np.ndarray:
        """Distance, x, y, width and height as a contiguous (5, n) matrix: the matching's broadcasts (built once, read-only)."""
        if self._columns is None:
            import numpy as np

            matrix = np.array(self.rows, dtype=np.float64).reshape(len(self.rows), 6)[:, :5].T.copy()
            matrix.flags.writeable = False
            self._columns = matrix
        return self._columns

    @property
    def code_array(self) -> np.ndarray:
        """The class codes as an integer array (built once, read-only)."""
        if self._code_array is None:
            import numpy as np

            codes = np.array(self.codes, dtype=np.int64)
            codes.flags.writeable = False
            self._code_array = codes
        return self._code_array

    def kept(self, floor: float | None) -> Kept:
        """Detections at or above a confidence floor (computed once per floor)."""
        kept = self._kept.get(floor)
        if kept is not None:
            return kept
        if self._origin is not None:
            kept = self._kept[floor] = self._origin.kept(floor).reordered(self.rows)
        else:
            rows = self.rows
            if floor is None:
                index = list(range(len(rows)))
            else:
                index = kernel.impl.kept_index(rows, floor)
            kept = self._kept[floor] = Kept(index, rows, self.codes)
        return kept

    def zones(self, roi: RegionOfInterest) -> list[int]:
        """Zone of every object for this ROI, computed once per (list, ROI)."""
        cached = self._zones
        if cached is not None and cached[0] is roi:
            return cached[1]
        zones = zones_of(roi, self)
        self._zones = (roi, zones)
        return zones


#: From this many objects on, the ROI pre-test runs vectorised (measured crossover).
VECTORISE_FROM = 64


def zones_of(roi: RegionOfInterest, objects: ObjectList) -> list[int]:
    """Zones of a list's objects; the two forms give identical results."""
    rows = objects.rows
    if len(rows) >= VECTORISE_FROM:
        return roi.classify(objects.attributes[:, X], objects.attributes[:, Y]).tolist()
    return roi.classify_rows(rows)
