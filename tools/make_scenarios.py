"""Generate the paper's test-scenario logs in specs/scenarios/ (deterministic).

The model car stands still (the paper's TS 1-3). Camera lists arrive at 30 Hz,
lidar lists at 10 Hz, ego states at 50 Hz, each with a few milliseconds of
timestamp jitter; positions and sizes carry sensor noise (stereo depth noisier
than lidar), truncated at 2.5 sigma so that the scenario's ground truth holds.

    python tools/make_scenarios.py            # rewrite the files
    python tools/make_scenarios.py --check    # fail if the files differ
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "specs" / "scenarios"
DURATION = 5.0  # seconds
RATES = {"camera": 30.0, "lidar": 10.0, "ego": 50.0}
NOISE = {"camera": {"pos": 0.02, "size": 0.02}, "lidar": {"pos": 0.01, "size": 0.015}}


def _noise(rng: np.random.Generator, sigma: float) -> float:
    return float(np.clip(rng.normal(0.0, sigma), -2.5 * sigma, 2.5 * sigma))


def _times(rng: np.random.Generator, rate: float, offset: float, duration: float) -> list[float]:
    n = int(duration * rate)
    return [round(offset + k / rate + float(rng.uniform(-0.003, 0.003)) * (k > 0), 4) for k in range(n)]


def _detect(rng, source: str, truth: dict, idx: int) -> dict:
    noise = NOISE[source]
    return {
        "id": f"{source[0]}{idx}",
        "class": truth["class"],
        "x": round(truth["x"] + _noise(rng, noise["pos"]), 4),
        "y": round(truth["y"] + _noise(rng, noise["pos"]), 4),
        "width": round(max(0.0, truth["width"] + _noise(rng, noise["size"])), 4),
        "height": round(max(0.0, truth["height"] + _noise(rng, noise["size"])), 4),
        "confidence": round(float(np.clip(rng.normal(truth["confidence"][source], 0.04), 0.31, 0.99)), 3),
    }


def scenario(seed: int, objects: list[dict], ghosts: bool = False, misses: dict | None = None, duration: float = DURATION) -> list[dict]:
    """Events of one stationary scenario; ``objects`` say which sensor sees what, and
    ``misses`` when a sensor fails to detect them ({source: (from, to)} in seconds)."""
    rng = np.random.default_rng(seed)
    events: list[tuple[float, int, dict]] = []
    for t in _times(rng, RATES["ego"], 0.0, duration):
        events.append((t, 0, {"kind": "ego", "t": t, "speed": 0.0, "steering_angle": 0.0, "acceleration": 0.0}))
    for order, (source, offset) in enumerate((("lidar", 0.004), ("camera", 0.012)), start=1):
        for seq, t in enumerate(_times(rng, RATES[source], offset, duration)):
            missed = misses is not None and source in misses and misses[source][0] <= t < misses[source][1]
            detections = [
                _detect(rng, source, truth, i + 1) for i, truth in enumerate(objects) if source in truth["seen_by"] and not missed
            ]
            if ghosts and source == "camera" and seq % 7 == 3:
                # A low-confidence false positive of the camera, below the spec's floor.
                detections.append({"id": "c9", "class": "pedestrian", "x": 0.9, "y": 0.2, "width": 0.25, "height": 0.6, "confidence": 0.18})
            events.append((t, order, {"kind": "objects", "source": source, "t": t, "seq": seq, "objects": detections}))
    events.sort(key=lambda e: (e[0], e[1]))
    return [e[2] for e in events]


def _ego_track(duration: float, wheelbase: float = 0.36, step: float = 0.001) -> list[tuple[float, float, float, float, float, float]]:
    """(t, x, y, heading, speed, steering) of the moving vehicle on a 1 ms grid (kinematic bicycle)."""
    track, x, y, heading = [], 0.0, 0.0, 0.0
    for k in range(int(duration / step) + 1):
        t = k * step
        speed = min(1.0, t / 1.0) * 1.2  # accelerate to 1.2 m/s in 1 s, then cruise
        steering = 0.05 * float(np.sin(2 * np.pi * t / 4.0))  # a gentle slalom
        track.append((t, x, y, heading, speed, steering))
        x += speed * np.cos(heading) * step
        y += speed * np.sin(heading) * step
        heading += speed / wheelbase * np.tan(steering) * step
    return track


def moving_scenario(seed: int, world: list[dict], duration: float, misses: dict) -> list[dict]:
    """A driving scenario: world-fixed objects seen from the moving vehicle (vehicle frame, rear axle)."""
    rng = np.random.default_rng(seed)
    track = _ego_track(duration)

    def state(t: float):
        return track[min(len(track) - 1, round(t / 0.001))]

    events: list[tuple[float, int, dict]] = []
    for t in _times(rng, RATES["ego"], 0.0, duration):
        _, _, _, _, speed, steering = state(t)
        events.append((t, 0, {"kind": "ego", "t": t, "speed": round(speed, 4), "steering_angle": round(steering, 4), "acceleration": 0.0}))
    for order, (source, offset) in enumerate((("lidar", 0.004), ("camera", 0.012)), start=1):
        for seq, t in enumerate(_times(rng, RATES[source], offset, duration)):
            _, ex, ey, heading, _, _ = state(t)
            c, s_ = np.cos(heading), np.sin(heading)
            detections = []
            for i, truth in enumerate(world):
                dx, dy = truth["x"] - ex, truth["y"] - ey
                local = {**truth, "x": float(c * dx + s_ * dy), "y": float(-s_ * dx + c * dy)}
                missed = (
                    source in misses.get(truth["class"], {}) and misses[truth["class"]][source][0] <= t < misses[truth["class"]][source][1]
                )
                if -1.0 < local["x"] < 6.0 and not missed:
                    detections.append(_detect(rng, source, local, i + 1))
            events.append((t, order, {"kind": "objects", "source": source, "t": t, "seq": seq, "objects": detections}))
    events.sort(key=lambda e: (e[0], e[1]))
    return [e[2] for e in events]


PEDESTRIAN = {"class": "pedestrian", "width": 0.30, "height": 0.90, "confidence": {"camera": 0.8, "lidar": 0.75}}
SCENARIOS = {
    # TS 1: the dummy stands 2.10 m ahead, beyond the ROI (which ends at x = 1.68 m).
    "ts1_pedestrian_outside_roi.jsonl": scenario(1, [PEDESTRIAN | {"x": 2.10, "y": 0.05, "seen_by": ("lidar",)}]),
    # TS 2: the dummy stands 1.20 m ahead, inside the focus zone; the camera misses it.
    "ts2_pedestrian_inside_roi.jsonl": scenario(2, [PEDESTRIAN | {"x": 1.20, "y": 0.05, "seen_by": ("lidar",)}]),
    # TS 3: a traffic light 1.10 m ahead inside the ROI, seen by both sensors.
    "ts3_traffic_light_inside_roi.jsonl": scenario(
        3,
        [
            {
                "class": "traffic_light",
                "x": 1.10,
                "y": -0.10,
                "width": 0.12,
                "height": 0.45,
                "confidence": {"camera": 0.85, "lidar": 0.7},
                "seen_by": ("camera", "lidar"),
            }
        ],
        ghosts=True,
    ),
    # Mode Control (specs/model_car_modes.rv): a pedestrian seen by both sensors; the camera
    # misses it from 2.0 s to 2.6 s (the vehicle degrades), then sees it again (it recovers).
    "degrade_and_recover.jsonl": scenario(
        4,
        [PEDESTRIAN | {"x": 1.20, "y": 0.05, "seen_by": ("camera", "lidar")}],
        misses={"camera": (2.0, 2.6)},
        duration=6.0,
    ),
    # A moving vehicle (up to 1.2 m/s, slalom steering) passes a pedestrian and a parked car;
    # the lidar misses the pedestrian from 1.2 s to 1.6 s, while it is in the ROI.
    "moving_vehicle.jsonl": moving_scenario(
        5,
        [
            PEDESTRIAN | {"x": 2.4, "y": 0.1},
            {"class": "car", "x": 3.6, "y": -0.5, "width": 0.35, "height": 0.25, "confidence": {"camera": 0.85, "lidar": 0.8}},
        ],
        duration=5.0,
        misses={"pedestrian": {"lidar": (1.2, 1.6)}},
    ),
}


def render(events: list[dict]) -> str:
    return "".join(json.dumps(e, separators=(",", ":")) + "\n" for e in events)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only compare with the files on disk")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    stale = []
    for name, events in SCENARIOS.items():
        text = render(events)
        path = OUT / name
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(name)
        else:
            path.write_text(text)
    if stale:
        print("out of date: " + ", ".join(stale), file=sys.stderr)
        return 1
    if args.check:
        print(f"make_scenarios: {len(SCENARIOS)} files fresh")
    return 0


if __name__ == "__main__":
    sys.exit(main())
