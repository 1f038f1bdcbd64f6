"""Cameras: 2.5D detections (an image box and a depth) placed in the vehicle frame.

A pinhole camera (docs/semantics.md) with focal lengths ``fx, fy`` and
principal point ``cx, cy`` in pixels. Image coordinates ``(u, v)``: pixels
from the image's top-left corner, u to the right, v down. The optical frame:
x right, y down, z forward along the optical axis. The camera body frame: x
forward, y left, z up, mounted at ``(x, y, z)`` in the vehicle frame (ISO
8855, rear-axle centre) and turned by ``yaw``, ``pitch``, ``roll``
(intrinsic z-y'-x'' rotations, right-handed: a positive pitch tilts the
camera down).

A detection with box ``(left, top, width, height)`` and depth ``d`` (metres
along the optical axis) is placed at the box centre's ray scaled to ``d``::

    u, v = left + width / 2, top + height / 2
    optical = ((u - cx) / fx * d, (v - cy) / fy * d, d)
    body = (optical.z, -optical.x, -optical.y)
    vehicle = R(yaw, pitch, roll) @ body + (x, y, z)

and its width and height are the box's at that depth: ``width * d / fx``,
``height * d / fy``. The monitor uses the vehicle frame's x and y.

The inverse, :meth:`CameraModel.project`, puts a bird's-eye object into the
image, so that image-plane thresholds apply across sensors: the object
stands on the road (z = 0 in the vehicle frame) as the upright rectangle
``x``, ``y +- width / 2``, ``0 .. height``; its box is the bounding box of
the four projected corners, clipped to the image, and its depth that of the
rectangle's centre. An object with a corner less than
:data:`MIN_PROJECTION_DEPTH` in front of the camera, or whose box lies
outside the image, has no box (an IoU of 0 with any box).
"""

from __future__ import annotations

import math

from rvmon import kernel
from rvmon.dsl import ir
from rvmon.monitor.events import DetectedObject, ImageBox, ImageDetection

#: A box may reach this far (pixels) past the image border: its edges are rounded pixels.
BORDER_TOLERANCE = 0.5
#: Corners nearer than this to the camera plane (m) are not projected: the box would be unbounded.
MIN_PROJECTION_DEPTH = 0.1


class CameraModel:
    """One declared camera, with its rotation precomputed."""

    __slots__ = ("_placement", "camera", "rotation")

    def __init__(self, camera: ir.Camera):
        self.camera = camera
        cy_, sy_ = math.cos(camera.yaw), math.sin(camera.yaw)
        cp, sp = math.cos(camera.pitch), math.sin(camera.pitch)
        cr, sr = math.cos(camera.roll), math.sin(camera.roll)
        self.rotation = (  # Rz(yaw) @ Ry(pitch) @ Rx(roll)
            (cy_ * cp, cy_ * sp * sr - sy_ * cr, cy_ * sp * cr + sy_ * sr),
            (sy_ * cp, sy_ * sp * sr + cy_ * cr, sy_ * sp * cr - cy_ * sr),
            (-sp, cp * sr, cp * cr),
        )
        (r00, r01, r02), (r10, r11, r12), _ = self.rotation
        tol = BORDER_TOLERANCE  # place_all's parameters, which depend on the camera alone
        c = camera
        self._placement = (c.width + tol, c.height + tol, tol, c.fx, c.fy, c.cx, c.cy, c.x, c.y, r00, r01, r02, r10, r11, r12)

    def problem(self, detection: ImageDetection) -> str | None:
        """Why a detection cannot be placed (its box leaves the image), or None."""
        box, cam, tol = detection.box, self.camera, BORDER_TOLERANCE
        if box.left < -tol or box.top < -tol or box.left + box.width > cam.width + tol or box.top + box.height > cam.height + tol:
            return (
                f"the box (left {box.left:g}, top {box.top:g}, width {box.width:g}, height {box.height:g} px) "
                f"leaves the {cam.width:g} x {cam.height:g} px image of camera {cam.name}"
            )
        return None

    def place(self, detection: ImageDetection) -> DetectedObject:
        """The detection in the vehicle frame (see the module docstring; the rotation applied to the ray
        ``(1, -a, -b) * d`` with ``a = (u - cx) / fx``, ``b = (v - cy) / fy``)."""
        box, cam, d = detection.box, self.camera, detection.depth
        a = (box.left + box.width / 2 - cam.cx) / cam.fx
        b = (box.top + box.height / 2 - cam.cy) / cam.fy
        (r00, r01, r02), (r10, r11, r12), _ = self.rotation
        x = cam.x + d * (r00 - r01 * a - r02 * b)
        y = cam.y + d * (r10 - r11 * a - r12 * b)
        return DetectedObject(detection.class_, x, y, box.width * d / cam.fx, box.height * d / cam.fy, detection.confidence, detection.id)

    def place_all(self, detections: list[ImageDetection]) -> tuple[list[tuple], int | None]:
        """Every detection placed (:meth:`place`) as an object row ``(range, x, y, width, height,
        confidence)``, the range ``sqrt(x*x + y*y)`` as for a bird's-eye object, in one pass; or
        ([], k) for the first detection k that :meth:`problem` refuses."""
        return kernel.impl.place_boxes(detections, self._placement)

    def optical(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """A vehicle-frame point in the optical frame (x right, y down, z forward)."""
        cam, r = self.camera, self.rotation
        px, py, pz = x - cam.x, y - cam.y, z - cam.z
        forward = r[0][0] * px + r[1][0] * py + r[2][0] * pz  # R^T (p - t): the body frame
        left = r[0][1] * px + r[1][1] * py + r[2][1] * pz
        up = r[0][2] * px + r[1][2] * py + r[2][2] * pz
        return -left, -up, forward

    def project(self, obj: DetectedObject) -> ImageDetection:
        """A bird's-eye object as an image detection of this camera (see the module docstring);
        its ``box`` is None when no part of it is in front of the camera and inside the image."""
        cam = self.camera
        us, vs = [], []
        for side in (obj.y - obj.width / 2, obj.y + obj.width / 2):
            for up in (0.0, obj.height):
                ox, oy, oz = self.optical(obj.x, side, up)
                if oz < MIN_PROJECTION_DEPTH:
                    return ImageDetection(obj.class_, None, max(oz, 0.0), obj.confidence, obj.id)  # type: ignore[arg-type]
                us.append(cam.cx + cam.fx * ox / oz)
                vs.append(cam.cy + cam.fy * oy / oz)
        depth = self.optical(obj.x, obj.y, obj.height / 2)[2]
        left, right = max(min(us), 0.0), min(max(us), cam.width)
        top, bottom = max(min(vs), 0.0), min(max(vs), cam.height)
        box = ImageBox(left, top, right - left, bottom - top) if right > left and bottom > top else None
        return ImageDetection(obj.class_, box, depth, obj.confidence, obj.id)  # type: ignore[arg-type]
