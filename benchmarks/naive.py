"""A straightforward pure-Python implementation of the same check, as a baseline.

Per event: ``json.loads``, dict look-ups, one shapely ``Point`` test per object,
nested loops for the pairwise thresholds and Kuhn's augmenting-path matching.
It uses the same ROI polygons as rvmon so that only the checking differs.
"""

from __future__ import annotations

import json
import math

import shapely

from rvmon.dsl import ir
from rvmon.monitor.safe_zone import SafeZone

EPS = 1e-9


class NaiveMonitor:
    def __init__(self, spec: ir.Spec):
        self.spec = spec
        self.zone = SafeZone(spec.vehicle, spec.safe_zone)
        self.stale = {s.name: s.stale_after for s in spec.sources}
        (self.req,) = spec.requirements
        (hazard,) = [spec.hazard(h) for h in self.req.mitigates]
        self.limits = {t.attribute: t.limit for t in hazard.thresholds}
        self.floor = hazard.confidence_floor or 0.0
        self.latest: dict[str, dict] = {}
        self.areas: dict[tuple[float, float], shapely.Geometry] = {}

    def feed_line(self, line: str) -> str | None:
        event = json.loads(line)
        if event["kind"] == "ego":
            self.latest["ego"] = event
            return None
        self.latest[event["source"]] = event
        return self.evaluate(event["t"])

    def evaluate(self, t: float) -> str:
        for name in ("camera", "lidar", "ego"):
            e = self.latest.get(name)
            if e is None or t - e["t"] >= self.stale[name] - EPS:
                return "no_data"
        ego = self.latest["ego"]
        key = (ego["speed"], ego["steering_angle"])
        if key not in self.areas:
            roi = self.zone.region(*key)
            self.areas = {key: shapely.union(roi.clear, roi.focus).buffer(EPS, join_style="mitre")}
        area = self.areas[key]
        a = [o for o in self.latest["camera"]["objects"] if o["confidence"] >= self.floor]
        b = [o for o in self.latest["lidar"]["objects"] if o["confidence"] >= self.floor]
        in_a = [area.intersects(shapely.Point(o["x"], o["y"])) for o in a]
        in_b = [area.intersects(shapely.Point(o["x"], o["y"])) for o in b]
        edges = {i: [j for j in range(len(b)) if (in_a[i] or in_b[j]) and self.ok(a[i], b[j])] for i in range(len(a))}
        # A matching that covers every inside object of both lists exists exactly when one covers
        # the inside objects of a and one covers those of b (Mendelsohn-Dulmage): two Kuhn passes.
        if not _covers([i for i in range(len(a)) if in_a[i]], edges):
            return "inconsistent"
        reverse = {j: [i for i in range(len(a)) if j in edges[i]] for j in range(len(b))}
        if not _covers([j for j in range(len(b)) if in_b[j]], reverse):
            return "inconsistent"
        return "consistent"

    def ok(self, p: dict, q: dict) -> bool:
        if p["class"] != q["class"]:
            return False
        dp = p.get("distance", math.hypot(p["x"], p["y"]))
        dq = q.get("distance", math.hypot(q["x"], q["y"]))
        diffs = {
            "distance": abs(dp - dq),
            "position": math.hypot(p["x"] - q["x"], p["y"] - q["y"]),
            "width": abs(p["width"] - q["width"]),
            "height": abs(p["height"] - q["height"]),
        }
        return all(diffs[k] <= v + EPS for k, v in self.limits.items())


def _covers(rows: list[int], edges: dict[int, list[int]]) -> bool:
    """Kuhn's augmenting paths: can every row in ``rows`` get a distinct partner?"""
    match: dict[int, int] = {}

    def augment(i: int, seen: set[int]) -> bool:
        for j in edges[i]:
            if j not in seen:
                seen.add(j)
                if j not in match or augment(match[j], seen):
                    match[j] = i
                    return True
        return False

    return all(augment(i, set()) for i in rows)
