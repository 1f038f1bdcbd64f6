"""2.5D camera detections: image boxes with depth placed in the vehicle frame by a pinhole camera."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rvmon
from rvmon.dsl import ir
from rvmon.monitor.camera import CameraModel
from rvmon.monitor.events import ImageBox, ImageDetection

from .conftest import passenger_car_birds_eye

BIRDS_EYE = passenger_car_birds_eye()  # each test adds the camera parts it checks
CAMERA_SPEC = BIRDS_EYE.replace(
    "sources:\n  camera object list, stale after 100 ms\n",
    "cameras:\n"
    "  camera front: focal lengths 1000 px and 1000 px, principal point 960 px and 540 px, image 1920 px by 1080 px,\n"
    "    mounted at 1.50 m, 0.00 m, 1.40 m, yaw 0 deg, pitch 0 deg, roll 0 deg\n"
    "sources:\n  camera image boxes with depth from camera front, stale after 100 ms\n",
)
SPEC = rvmon.parse_spec(CAMERA_SPEC, "camera.rv")


def project(camera, x: float, y: float, z: float) -> tuple[float, float, float]:
    """The forward pinhole projection, written independently: (u, v, depth) of a vehicle-frame point."""
    cy_, sy_, cp, sp, cr, sr = (f(a) for a in (camera.yaw, camera.pitch, camera.roll) for f in (math.cos, math.sin))
    rz = np.array([[cy_, -sy_, 0], [sy_, cy_, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    body = (rz @ ry @ rx).T @ (np.array([x, y, z]) - np.array([camera.x, camera.y, camera.z]))
    depth, right, down = body[0], -body[1], -body[2]
    return camera.cx + camera.fx * right / depth, camera.cy + camera.fy * down / depth, depth


def detection(u: float, v: float, depth: float, width_px: float = 30.0, height_px: float = 80.0) -> ImageDetection:
    box = ImageBox(u - width_px / 2, v - height_px / 2, width_px, height_px)
    return ImageDetection("pedestrian", box, depth, 0.9, "c1")


def test_the_principal_point_at_a_depth_is_straight_ahead_of_the_camera():
    model = CameraModel(SPEC.camera("front"))
    placed = model.place(detection(960, 540, 20.0, 30.0, 85.0))
    assert (placed.x, placed.y) == (pytest.approx(21.5), pytest.approx(0.0))
    assert (placed.width, placed.height) == (pytest.approx(0.6), pytest.approx(1.7))


@settings(max_examples=200, deadline=None)
@given(
    st.floats(5, 80), st.floats(-10, 10), st.floats(0, 2.5),
    st.floats(-0.6, 0.6), st.floats(-0.2, 0.2), st.floats(-0.1, 0.1), st.floats(-1.0, 1.0),
)  # fmt: skip
def test_placing_inverts_the_projection(x, y, z, yaw, pitch, roll, mount_y):
    camera = ir.replace(SPEC.camera("front"), yaw=yaw, pitch=pitch, roll=roll, y=mount_y)
    u, v, depth = project(camera, x, y, z)
    if depth <= 0.5:
        return
    placed = CameraModel(camera).place(detection(u, v, depth))
    assert (placed.x, placed.y) == (pytest.approx(x, abs=1e-6), pytest.approx(y, abs=1e-6))


def feed_pair(camera_boxes: list[dict], lidar_objects: list[dict]):
    monitor = rvmon.compile(SPEC)
    monitor.feed({"kind": "ego", "t": 0.0, "speed": 0.0, "steering_angle": 0.0})
    monitor.feed({"kind": "objects", "source": "lidar", "t": 0.01, "objects": lidar_objects})
    return monitor.feed({"kind": "objects", "source": "camera", "t": 0.02, "boxes": camera_boxes})


def box_for(x: float, y: float, width: float = 0.6, height: float = 1.7) -> dict:
    camera = SPEC.camera("front")
    u, v, depth = (float(value) for value in project(camera, x, y, camera.z))
    w, h = width * camera.fx / depth, height * camera.fy / depth
    return {
        "id": "c1",
        "class": "pedestrian",
        "box": {"left": u - w / 2, "top": v - h / 2, "width": w, "height": h},
        "depth": depth,
        "confidence": 0.9,
    }


LIDAR = {"id": "l1", "class": "pedestrian", "x": 20.0, "y": 0.5, "width": 0.6, "height": 1.7, "confidence": 0.9}


def test_a_camera_box_and_a_lidar_object_of_the_same_pedestrian_agree():
    (v,) = feed_pair([box_for(20.1, 0.45)], [LIDAR])
    assert v.verdict.value == "consistent"


def test_an_unmatched_box_is_traced_with_the_box_and_what_it_became():
    (v,) = feed_pair([box_for(20.1, 0.45)], [])
    assert v.verdict.value == "inconsistent"
    (lonely,) = v.trace.comparisons[0].unmatched
    assert lonely.id == "c1" and lonely.depth == pytest.approx(18.6, abs=0.01)
    assert lonely.box is not None and (lonely.x, lonely.y) == (pytest.approx(20.1, abs=1e-6), pytest.approx(0.45, abs=1e-6))


@pytest.mark.parametrize(
    ("boxes", "objects", "reason"),
    [
        (
            [{"class": "car", "box": {"left": 1900, "top": 500, "width": 60, "height": 40}, "depth": 10.0, "confidence": 0.9}],
            None,
            "leaves the",
        ),
        ([{"class": "car", "box": {"left": 100, "top": 500, "width": 60, "height": 40}, "depth": 0.0, "confidence": 0.9}], None, "depth"),
        ([{"class": "car", "box": {"left": 100, "top": 500, "width": 0, "height": 40}, "depth": 5.0, "confidence": 0.9}], None, "width"),
        (None, [LIDAR], "gives image boxes with depth from camera front"),
    ],
)
def test_bad_boxes_are_rejected_with_the_reason(boxes, objects, reason):
    monitor = rvmon.compile(SPEC)
    event = {"kind": "objects", "source": "camera", "t": 0.0}
    event |= {"boxes": boxes} if boxes is not None else {"objects": objects}
    with pytest.raises((rvmon.EventRejected, rvmon.EventError), match=reason):
        monitor.feed(event)


def test_a_birds_eye_source_refuses_boxes():
    monitor = rvmon.compile(SPEC)
    with pytest.raises(rvmon.EventRejected, match="bird's-eye list"):
        monitor.feed({"kind": "objects", "source": "lidar", "t": 0.0, "boxes": [box_for(20.0, 0.0)]})


def test_an_undeclared_camera_is_a_located_error():
    with pytest.raises(rvmon.SpecError, match="no camera 'rear' is declared"):
        rvmon.parse_spec(CAMERA_SPEC.replace("from camera front", "from camera rear"), "rear.rv")


TWO_DETECTORS = CAMERA_SPEC.replace(
    "  camera image boxes with depth from camera front, stale after 100 ms\n  lidar object list, stale after 200 ms\n",
    "  day image boxes with depth from camera front, stale after 100 ms\n"
    "  night image boxes with depth from camera front, stale after 100 ms\n",
).replace(
    "  ignore detections with confidence below 0.30\n",
    "  ignore detections with confidence below 0.30\n  boxes must overlap with an IoU of at least 0.5\n",
)
TWO_DETECTORS = TWO_DETECTORS.replace("using camera and lidar", "using day and night")


def two_detectors(day_box: dict, night_box: dict):
    monitor = rvmon.compile(rvmon.parse_spec(TWO_DETECTORS, "two.rv"))
    monitor.feed({"kind": "ego", "t": 0.0, "speed": 0.0, "steering_angle": 0.0})
    monitor.feed({"kind": "objects", "source": "day", "t": 0.01, "boxes": [day_box]})
    (v,) = monitor.feed({"kind": "objects", "source": "night", "t": 0.02, "boxes": [night_box]})
    return v


def shifted(box: dict, pixels: float) -> dict:
    return box | {"box": box["box"] | {"left": box["box"]["left"] + pixels}}


def test_two_detectors_on_one_image_must_overlap_in_the_image():
    day = box_for(20.0, 0.45)
    assert two_detectors(day, shifted(day, 3.0)).verdict.value == "consistent"  # IoU about 0.9
    v = two_detectors(day, shifted(day, 20.0))  # 20 px is 0.37 m at 18.5 m: within 1 m, but an IoU of about 0.24
    assert v.verdict.value == "inconsistent"
    violations = [x for u in v.trace.comparisons[0].unmatched for x in u.nearest.violations]
    assert len(violations) == 2  # each box's nearest partner fails on the overlap alone
    violation = violations[0]
    iou_line = 1 + TWO_DETECTORS.splitlines().index("  boxes must overlap with an IoU of at least 0.5")
    assert (violation.attribute, violation.limit, violation.spec_line) == ("iou", 0.5, iou_line)
    assert violation.value == pytest.approx(0.24, abs=0.03)
    from rvmon.views.explain import explain

    assert "IoU of 0.2" in explain(v)


def test_the_iou_bound_is_checked_in_the_spec():
    bad = TWO_DETECTORS.replace("an IoU of at least 0.5", "an IoU of at least 1.5")
    with pytest.raises(rvmon.SpecError, match=r"an IoU of 1.5 is outside \(0, 1\]"):
        rvmon.parse_spec(bad, "bad.rv")


# ---- a lidar list projected into the camera ---------------------------------------------------------

PROJECTED_SPEC = CAMERA_SPEC.replace(
    "  lidar object list, stale after 200 ms\n", "  lidar object list projected into camera front, stale after 200 ms\n"
).replace("  ignore detections with confidence", "  boxes must overlap with an IoU of at least 0.5\n  ignore detections with confidence")
PROJECTED = rvmon.parse_spec(PROJECTED_SPEC, "projected.rv")


def upright_box(camera, x: float, y: float, width: float, height: float) -> tuple[float, float, float, float]:
    """The oracle: the bounding box of the upright rectangle's four corners, by the matrix projection above
    (no box, as zero sizes, when a corner is less than 0.1 m in front of the camera: docs/semantics.md)."""
    us, vs = [], []
    for side in (y - width / 2, y + width / 2):
        for up in (0.0, height):
            u, v, depth = project(camera, x, side, up)
            if depth < 0.1:
                return 0.0, 0.0, 0.0, 0.0
            us.append(u)
            vs.append(v)
    left, top = float(max(min(us), 0.0)), float(max(min(vs), 0.0))
    return left, top, float(min(max(us), camera.width)) - left, float(min(max(vs), camera.height)) - top


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(3, 80),
    y=st.floats(-6, 6),
    width=st.floats(0.3, 3),
    height=st.floats(0.3, 4),
    yaw=st.floats(-0.3, 0.3),
    pitch=st.floats(-0.2, 0.2),
    roll=st.floats(-0.1, 0.1),
)
def test_projection_puts_the_upright_rectangle_where_the_matrix_model_does(x, y, width, height, yaw, pitch, roll):
    camera = ir.replace(PROJECTED.camera("front"), yaw=yaw, pitch=pitch, roll=roll)
    obj = rvmon.DetectedObject("car", x, y, width, height, 0.9)
    projected = CameraModel(camera).project(obj)
    left, top, w, h = upright_box(camera, x, y, width, height)
    if w <= 0 or h <= 0:
        assert projected.box is None
        return
    box = projected.box
    assert (box.left, box.top, box.width, box.height) == tuple(pytest.approx(value, abs=1e-6) for value in (left, top, w, h))
    assert projected.depth == pytest.approx(project(camera, x, y, height / 2)[2], abs=1e-9)


def test_an_object_behind_the_camera_has_no_box():
    model = CameraModel(PROJECTED.camera("front"))
    assert model.project(rvmon.DetectedObject("car", -5.0, 0.0, 1.8, 1.5, 0.9)).box is None
    assert model.project(rvmon.DetectedObject("car", 20.0, 60.0, 1.8, 1.5, 0.9)).box is None  # far to the left of the image


def lidar_of(x: float, y: float, **extra) -> dict:
    return {"id": "l1", "class": "pedestrian", "x": x, "y": y, "width": 0.6, "height": 1.7, "confidence": 0.9} | extra


def feed_projected(camera_box: dict, lidar: dict):
    monitor = rvmon.compile(PROJECTED)
    monitor.feed({"kind": "ego", "t": 0.0, "speed": 0.0, "steering_angle": 0.0})
    monitor.feed({"kind": "objects", "source": "lidar", "t": 0.01, "objects": [lidar]})
    return monitor.feed({"kind": "objects", "source": "camera", "t": 0.02, "boxes": [camera_box]})


def camera_box_of(x: float, y: float, width: float = 0.6, height: float = 1.7) -> dict:
    """The camera's box of an upright pedestrian: the same rectangle the projection uses."""
    left, top, w, h = upright_box(PROJECTED.camera("front"), x, y, width, height)
    depth = float(project(PROJECTED.camera("front"), x, y, height / 2)[2])
    box = {"left": left, "top": top, "width": w, "height": h}
    return {"id": "c1", "class": "pedestrian", "box": box, "depth": depth, "confidence": 0.9}


def test_a_projected_lidar_object_overlapping_the_camera_box_is_consistent():
    (v,) = feed_projected(camera_box_of(20.0, 0.5), lidar_of(20.05, 0.5))
    assert v.verdict.value == "consistent"


def test_a_projected_lidar_object_that_overlaps_too_little_is_a_violated_iou_threshold():
    # 0.45 m apart sideways at 20 m: within the 1 m position limit, but the 0.6 m wide boxes overlap by a quarter
    (v,) = feed_projected(camera_box_of(20.0, 0.5), lidar_of(20.0, 0.05))
    assert v.verdict.value == "inconsistent"
    (lonely,) = [u for u in v.trace.comparisons[0].unmatched if u.source == "camera"]
    (violation,) = lonely.nearest.violations
    assert violation.attribute == "iou" and violation.limit == 0.5 and violation.value < 0.5
    assert violation.spec_line == PROJECTED.hazards[0].iou_floor_line


def test_a_projected_source_needs_a_declared_camera():
    with pytest.raises(rvmon.SpecError, match="no camera 'rear' is declared"):
        rvmon.parse_spec(PROJECTED_SPEC.replace("projected into camera front", "projected into camera rear"), "rear.rv")
