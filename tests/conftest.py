from __future__ import annotations

from pathlib import Path

import pytest

import rvmon

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
MODEL_CAR = SPECS / "model_car.rv"


def passenger_car_birds_eye() -> str:
    """specs/passenger_car.rv with two bird's-eye object lists and no camera or IoU bound (its 2.5D parts removed)."""
    text = (SPECS / "passenger_car.rv").read_text()
    birds_eye = (
        text[: text.index("cameras:")]
        + "sources:\n  camera object list, stale after 100 ms\n  lidar object list, stale after 200 ms\n"
        + text[text.index("  ego state,") :]
    )
    return birds_eye.replace("  boxes must overlap with an IoU of at least 0.5\n", "")


def ego(t: float, speed: float = 0.0, steering: float = 0.0, **extra) -> dict:
    return {"kind": "ego", "t": t, "speed": speed, "steering_angle": steering, **extra}


def obj(
    oid: str, x: float, y: float, cls: str = "pedestrian", width: float = 0.3, height: float = 0.9, confidence: float = 0.8, **extra
) -> dict:
    return {"id": oid, "class": cls, "x": x, "y": y, "width": width, "height": height, "confidence": confidence, **extra}


def objects(source: str, t: float, *items: dict, seq: int | None = None) -> dict:
    event = {"kind": "objects", "source": source, "t": t, "objects": list(items)}
    if seq is not None:
        event["seq"] = seq
    return event


def verdicts_of(records) -> list[str]:
    return [r.verdict.value for r in records if isinstance(r, rvmon.Verdict)]


@pytest.fixture(scope="session")
def model_car_text() -> str:
    return MODEL_CAR.read_text()


@pytest.fixture(scope="session")
def model_car_spec():
    return rvmon.load_spec(MODEL_CAR)


@pytest.fixture
def monitor(model_car_spec):
    return rvmon.compile(model_car_spec)


def verdict_after(monitor, camera: list[dict], lidar: list[dict], speed: float = 0.0, steering: float = 0.0) -> rvmon.Verdict:
    """Feed one ego state and one list per source; return the verdict of the second list."""
    monitor.reset()
    monitor.feed(ego(0.0, speed, steering))
    monitor.feed(objects("camera", 0.01, *camera))
    (verdict,) = monitor.feed(objects("lidar", 0.02, *lidar))
    return verdict
