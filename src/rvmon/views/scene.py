"""The bird's-eye scene behind one verdict, as plain data for any display.

It is what the paper's control-centre panel shows: the ROI (clear and focus
zone), the vehicle, both object lists with each object's match status, and the
flag colour. Built from what the verdict was computed from (``verdict.evaluated``)
and the verdict's own trace, so the picture never disagrees with the verdict.
Displays (the Foxglove scene in an MCAP, HTML reports) only translate it.
"""

from __future__ import annotations

from dataclasses import dataclass

import shapely

from rvmon.dsl.ir import Vehicle
from rvmon.monitor.objects import CONFIDENCE, HEIGHT, WIDTH, X, Y
from rvmon.monitor.records import Evaluation, Verdict
from rvmon.monitor.trace import CheckedTrace

#: Match statuses, in drawing order.
MATCHED, UNMATCHED, IGNORED, OUTSIDE, UNEVALUATED = "matched", "unmatched", "ignored", "outside", "unevaluated"


@dataclass(frozen=True, slots=True)
class SceneObject:
    source: str
    id: str
    class_: str
    x: float
    y: float
    width: float
    height: float
    confidence: float
    status: str


@dataclass(frozen=True, slots=True)
class Scene:
    t: float
    requirement: str
    verdict: str
    colour: str
    clear: list[list[tuple[float, float]]]  # exterior rings of the clear zone
    focus: list[list[tuple[float, float]]]
    vehicle: tuple[float, float, float]  # rear bumper x, front bumper x, width
    sources: tuple[str, ...]
    objects: list[SceneObject]


def _rings(geometry: shapely.Geometry) -> list[list[tuple[float, float]]]:
    rings = []
    for part in shapely.get_parts(geometry):
        if part.geom_type == "Polygon" and not part.is_empty:
            rings.append([(round(x, 4), round(y, 4)) for x, y in part.exterior.coords])
    return rings


def _statuses(verdict: Verdict) -> dict[tuple[str, str], str]:
    """(source, id) -> status; unmatched in any comparison wins over matched in another."""
    status: dict[tuple[str, str], str] = {}
    trace = verdict.trace
    if not isinstance(trace, CheckedTrace):
        return status
    for comparison in trace.comparisons:
        for pair in comparison.pairs:
            for source, object_id in zip(comparison.sources, pair.ids, strict=True):
                status[source, object_id] = MATCHED
    for comparison in trace.comparisons:
        for lonely in comparison.unmatched:
            status[lonely.source, lonely.id] = UNMATCHED
    for ignored in trace.ignored:
        status[ignored.source, ignored.id] = IGNORED
    return status


def build_scene(verdict: Verdict, vehicle: Vehicle, sources: tuple[str, ...], snapshot: Evaluation | None = None) -> Scene:
    """The scene of a consistency verdict, from the inputs it was evaluated on."""
    snapshot = snapshot if snapshot is not None else verdict.evaluated
    if snapshot is None:
        raise ValueError("the verdict carries no evaluation: pass the inputs it was computed from")
    evaluated = isinstance(verdict.trace, CheckedTrace)
    status = _statuses(verdict)
    objects = []
    for source in sources:
        current = snapshot.lists.get(source)
        if current is None:
            continue
        for k, row in enumerate(current.rows):
            key = (source, current.ids[k])
            objects.append(
                SceneObject(
                    source,
                    current.ids[k],
                    current.classes[k],
                    row[X],
                    row[Y],
                    row[WIDTH],
                    row[HEIGHT],
                    row[CONFIDENCE],
                    status.get(key, OUTSIDE) if evaluated else UNEVALUATED,
                )
            )
    roi = snapshot.roi
    return Scene(
        t=verdict.t,
        requirement=verdict.requirement,
        verdict=verdict.verdict.value,
        colour=verdict.verdict.colour,
        clear=_rings(roi.clear) if roi is not None else [],
        focus=_rings(roi.focus) if roi is not None else [],
        vehicle=(vehicle.rear_bumper_x, vehicle.front_overhang, vehicle.width),
        sources=tuple(sources),
        objects=objects,
    )
