from __future__ import annotations

import pytest
from hypothesis import settings

import rvmon

from .helpers import MODEL_CAR, PROFILE, ROOT, SPECS, examples  # noqa: F401 - ROOT: still imported from here

# The test profile (tests/helpers.py), one knob: HYPOTHESIS_PROFILE=ci gives the full counts (100 examples
# a property, Hypothesis's default), dev, the default, examples(100). An explicit @settings(max_examples=...)
# overrides a profile, so those say max_examples=examples(n).
settings.register_profile("ci", max_examples=100, print_blob=True)
settings.register_profile("dev", max_examples=examples(100, full=False))
settings.load_profile(PROFILE)


def pytest_report_header(config) -> str:
    return f"test profile: {PROFILE} (HYPOTHESIS_PROFILE; ci: the full counts and sizes)"


@pytest.fixture(scope="session")
def scheduler():
    """One local Dask cluster a session (a test worker) for the fleet's runs; each would otherwise start its own."""
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40) as cluster:
        yield cluster.scheduler_address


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
