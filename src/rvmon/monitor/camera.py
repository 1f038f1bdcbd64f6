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
"""

from __future__ import annotations

import math

from rvmon.dsl import ir
from rvmon.monitor.events import DetectedObject, ImageDetection

#: A box may reach this far (pixels) past the image border: its edges are rounded pixels.
BORDER_TOLERANCE = 0.5


class CameraModel:
    """One declared camera, with its rotation precomputed."""

    __slots__ = ("camera", "rotation")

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
