"""One verdict of a 2.5D comparison as a picture: the camera's image with both sources' boxes beside the
bird's-eye ROI with both lists, as a self-contained SVG document.

Built from the verdict's own inputs (``verdict.evaluated``) and its scene
(:mod:`rvmon.views.scene`), so the picture shows exactly what was compared:
the camera source's boxes as delivered, the projected source's boxes as
rvmon computed them, and in the bird's-eye view the clear and focus zones
with every object where the camera model placed it. Deterministic: the same
verdict gives the same bytes.
"""

from __future__ import annotations

from html import escape

from rvmon.dsl import ir
from rvmon.monitor.records import Verdict
from rvmon.views.scene import MATCHED, UNMATCHED, Scene, build_scene

#: Stroke colour per source position (first, second) and fill per match status.
SOURCE_COLOURS = ("#1f6fd1", "#e07b00")
STATUS_FILL = {MATCHED: "none", UNMATCHED: "#d62728"}
IMAGE_WIDTH = 960  # px of the drawing for the camera image
BEV_WIDTH, BEV_HEIGHT = 220, 540  # px of the bird's-eye panel
SOURCE_DASHES = ("none", "5 3")  # the second source dashed, so coinciding boxes show both


def _n(value: float) -> str:
    return f"{value:.1f}".rstrip("0").rstrip(".") if value != int(value) else str(int(value))


def camera_picture(verdict: Verdict, spec: ir.Spec, camera_name: str, forward_m: float = 100.0, side_m: float = 10.0) -> str:
    """The SVG document of ``verdict`` (a consistency verdict with ``evaluated`` inputs)."""
    camera = spec.camera(camera_name)
    sources = tuple(s.name for s in spec.object_sources)
    scene = build_scene(verdict, spec.vehicle, sources)
    scale = IMAGE_WIDTH / camera.width
    image_height = camera.height * scale
    height = max(image_height, BEV_HEIGHT) + 60
    width = IMAGE_WIDTH + BEV_WIDTH + 30
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{_n(height)}" viewBox="0 0 {width} {_n(height)}" '
        'font-family="Helvetica, Arial, sans-serif" font-size="12">',
        f'<rect width="{width}" height="{_n(height)}" fill="white"/>',
        f'<text x="10" y="18" font-size="14">{escape(verdict.requirement)} at t = {verdict.t:.3f} s: '
        f'<tspan fill="{scene.colour}" font-weight="bold">{escape(scene.verdict)}</tspan></text>',
    ]
    parts += _image_panel(verdict, scene, camera, sources, scale, image_height)
    parts += _bev_panel(scene, sources, IMAGE_WIDTH + 20, forward_m, side_m)
    parts += _legend(sources, 10, height - 14)
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def _status(scene: Scene, source: str, object_id: str) -> str:
    return next((o.status for o in scene.objects if o.source == source and o.id == object_id), "outside")


def _image_panel(verdict: Verdict, scene: Scene, camera: ir.Camera, sources, scale: float, image_height: float) -> list[str]:
    top = 30
    out = [
        f'<g transform="translate(10 {top})">',
        f'<rect width="{IMAGE_WIDTH}" height="{_n(image_height)}" fill="#f4f4f4" stroke="#555"/>',
        f'<text x="4" y="14" fill="#555">camera {escape(camera.name)}: {camera.width:g} x {camera.height:g} px</text>',
    ]
    evaluated = verdict.evaluated
    for k, source in enumerate(sources):
        objects = evaluated.lists.get(source) if evaluated is not None else None
        if objects is None or objects.boxes is None or objects.camera != camera.name:
            continue
        for index, detection in enumerate(objects.boxes):
            box = detection.box
            if box is None:
                continue
            status = _status(scene, source, objects.ids[index])
            fill = STATUS_FILL.get(status, "none")
            out.append(
                f'<rect x="{_n(box.left * scale)}" y="{_n(box.top * scale)}" width="{_n(box.width * scale)}" '
                f'height="{_n(box.height * scale)}" fill="{fill}" fill-opacity="0.25" stroke="{SOURCE_COLOURS[k % 2]}" '
                f'stroke-width="2" stroke-dasharray="{SOURCE_DASHES[k % 2]}">'
                f"<title>{escape(source)} {escape(objects.ids[index])}: {status}</title></rect>"
            )
    out.append("</g>")
    return out


def _bev_panel(scene: Scene, sources, left: float, forward_m: float, side_m: float) -> list[str]:
    """Vehicle frame, x up the page, y to the left; the rear axle near the bottom."""
    top = 30
    px_per_m = min(BEV_HEIGHT / (forward_m + 10), BEV_WIDTH / (2 * side_m))
    origin_x, origin_y = BEV_WIDTH / 2, BEV_HEIGHT - 10 * px_per_m

    def point(x: float, y: float) -> str:
        return f"{_n(origin_x - y * px_per_m)},{_n(origin_y - x * px_per_m)}"

    out = [
        f'<g transform="translate({_n(left)} {top})">',
        f'<clipPath id="bev"><rect width="{BEV_WIDTH}" height="{BEV_HEIGHT}"/></clipPath>',
        f'<rect width="{BEV_WIDTH}" height="{BEV_HEIGHT}" fill="#fbfbfb" stroke="#555"/>',
        '<g clip-path="url(#bev)">',
    ]
    for rings, fill in ((scene.focus, "#fff3b0"), (scene.clear, "#ffc9c9")):
        for ring in rings:
            out.append(f'<polygon points="{" ".join(point(x, y) for x, y in ring)}" fill="{fill}" stroke="#999"/>')
    rear, front, vehicle_width = scene.vehicle
    corners = [(rear, vehicle_width / 2), (front, vehicle_width / 2), (front, -vehicle_width / 2), (rear, -vehicle_width / 2)]
    out.append(f'<polygon points="{" ".join(point(x, y) for x, y in corners)}" fill="#444"/>')
    for obj in scene.objects:
        k = sources.index(obj.source)
        half = obj.width / 2  # a width x width square: the lists give no length
        ring = [(obj.x - half, obj.y + half), (obj.x + half, obj.y + half), (obj.x + half, obj.y - half), (obj.x - half, obj.y - half)]
        fill = STATUS_FILL.get(obj.status, "none")
        out.append(
            f'<polygon points="{" ".join(point(x, y) for x, y in ring)}" fill="{fill}" fill-opacity="0.35" '
            f'stroke="{SOURCE_COLOURS[k % 2]}" stroke-width="1.2" stroke-dasharray="{SOURCE_DASHES[k % 2]}">'
            f"<title>{escape(obj.source)} {escape(obj.id)}: {obj.status}</title></polygon>"
        )
    out.append("</g>")
    for metres in range(0, int(forward_m) + 1, 20):
        out.append(f'<text x="4" y="{_n(origin_y - metres * px_per_m + 4)}" fill="#777" font-size="10">{metres} m</text>')
    out.append(f'<text x="{BEV_WIDTH - 4}" y="14" fill="#555" text-anchor="end">bird\'s-eye, vehicle frame</text>')
    out.append("</g>")
    return out


def _legend(sources, left: float, baseline: float) -> list[str]:
    out, x = [], left
    for k, source in enumerate(sources):
        out.append(
            f'<rect x="{_n(x)}" y="{_n(baseline - 10)}" width="14" height="10" fill="none" stroke="{SOURCE_COLOURS[k % 2]}" '
            f'stroke-width="2" stroke-dasharray="{SOURCE_DASHES[k % 2]}"/>'
        )
        out.append(f'<text x="{_n(x + 20)}" y="{_n(baseline)}">{escape(source)}</text>')
        x += 30 + 8 * len(source)
    out.append(f'<rect x="{_n(x)}" y="{_n(baseline - 10)}" width="14" height="10" fill="{STATUS_FILL[UNMATCHED]}" fill-opacity="0.35"/>')
    out.append(f'<text x="{_n(x + 20)}" y="{_n(baseline)}">unmatched inside the ROI</text>')
    x += 190
    for label, fill in (("clear zone", "#ffc9c9"), ("focus zone", "#fff3b0")):
        out.append(f'<rect x="{_n(x)}" y="{_n(baseline - 10)}" width="14" height="10" fill="{fill}" stroke="#999"/>')
        out.append(f'<text x="{_n(x + 20)}" y="{_n(baseline)}">{label}</text>')
        x += 100
    return out
