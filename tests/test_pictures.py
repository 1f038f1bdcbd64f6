"""The README's pictures of the 2.5D path: drawn from a real run, and showing exactly what was compared."""

from __future__ import annotations

import re
import subprocess
import sys

import rvmon
from rvmon.views.camera_picture import BEV_HEIGHT, BEV_WIDTH, IMAGE_WIDTH, camera_picture

from .conftest import ROOT, SPECS

SPEC = rvmon.load_spec(SPECS / "passenger_car.rv")


def first_red():
    records = rvmon.compile(SPEC).run(rvmon.read_events(SPECS / "scenarios" / "highway.jsonl"))
    return next(r for r in records if isinstance(r, rvmon.Verdict) and r.t > 6.0 and r.verdict.value == "inconsistent")


def test_the_shipped_pictures_are_what_the_scenario_gives():
    result = subprocess.run([sys.executable, str(ROOT / "tools" / "make_pictures.py"), "--check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_every_box_of_both_sources_is_drawn_at_its_pixels_and_the_unmatched_one_is_filled():
    verdict = first_red()
    svg = camera_picture(verdict, SPEC, "front")
    scale = IMAGE_WIDTH / SPEC.camera("front").width
    drawn = re.findall(
        r'<rect x="([\d.]+)" y="([\d.]+)" width="([\d.]+)" height="([\d.]+)" fill="([^"]+)"[^>]*><title>(\w+) (\w+): (\w+)', svg
    )
    expected = {
        (source, objects.ids[k])
        for source, objects in verdict.evaluated.lists.items()
        for k, d in enumerate(objects.boxes)
        if d.box is not None
    }
    assert {(source, oid) for *_, source, oid, _ in drawn} == expected
    for x, y, w, h, _, source, oid, _ in drawn:
        objects = verdict.evaluated.lists[source]
        box = objects.boxes[objects.ids.index(oid)].box
        assert abs(float(x) - box.left * scale) <= 0.05 and abs(float(w) - box.width * scale) <= 0.05
        assert abs(float(y) - box.top * scale) <= 0.05 and abs(float(h) - box.height * scale) <= 0.05
    unmatched = {(u.source, u.id) for c in verdict.trace.comparisons for u in c.unmatched}
    assert unmatched and {(s, o) for *_, fill, s, o, _ in drawn if fill != "none"} == unmatched & expected


def test_the_zones_are_the_exact_roi_in_the_birds_eye_panel():
    verdict = first_red()
    svg = camera_picture(verdict, SPEC, "front")
    clear = re.search(r'<polygon points="([^"]+)" fill="#ffc9c9"', svg).group(1)
    points = [tuple(map(float, p.split(","))) for p in clear.split()]
    px_per_m = min(BEV_HEIGHT / 110.0, BEV_WIDTH / 20.0)
    ring = list(verdict.evaluated.roi.clear.exterior.coords)
    assert len(points) == len(ring)
    for (u, v), (x, y) in zip(points, ring, strict=True):  # x up the page, y to the left, 10 m behind the axle shown
        assert abs(u - (BEV_WIDTH / 2 - y * px_per_m)) <= 0.06 and abs(v - (BEV_HEIGHT - 10 * px_per_m - x * px_per_m)) <= 0.06
