"""Write (or with --check, verify) the road scenarios of specs/passenger_car.rv from a traffic simulation.

    pip install -e '.[sim]'            # highway-env
    python tools/make_highway.py [--check]

highway-env (headless, seeded) drives the ego vehicle among other vehicles:
``highway`` (three lanes, 30 vehicles, about 25 m/s, 20 s) and ``merge``
(a main road with vehicles merging from an on-ramp, 22-30 m/s, 10 s). Every
20 ms the ground truth (every vehicle's position, heading and speed) is
recorded. Two perception sources are derived from it, in the ego's vehicle
frame (ISO 8855, rear-axle centre, z = 0 on the road):

* lidar, 10 Hz, range 150 m: position noise sigma = 0.01 m + 0.001 * range per
  axis, size noise 0.03 m, velocity noise 0.1 m/s. Its lists are stamped at
  sensing time; the recording (specs/recordings/highway.mcap, written by
  tools/make_recordings.py) delivers them 80 ms later, the camera's 30 ms later.
* camera ``front`` of the spec, 30 Hz, range 120 m (ground truth interpolated
  to its stamps): 2.5D detections. Each vehicle's upright rectangle (its width,
  1.5 m high, standing on the road) is projected by the spec's pinhole camera
  and clipped to the image; each box edge gets a 0.5 px noise and is rounded to
  whole pixels (quantisation); the depth along the optical axis gets a noise of
  sigma = 0.02 m + 0.0015 * depth. A vehicle whose box is outside the image is
  not detected.

The lidar reports each vehicle's velocity over ground (vx, vy), so time
alignment predicts its lists over the gap to a camera list; a 2D detector
gives no velocity, but the 30 Hz camera lists are stamped with the 10 Hz
lidar's, so a lidar-triggered evaluation finds a camera list of the same
instant. Faults are injected at fixed
times, each on the nearest vehicle inside the ROI (computed with rvmon's Safe
Zone), and listed in ``specs/scenarios/<name>.faults.json``: the camera
misses a vehicle, the lidar calls a car a truck, the camera falls silent. The
generator is seeded: the same highway-env version gives the same bytes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import rvmon
from rvmon.monitor.camera import CameraModel

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "passenger_car.rv"
SCENARIOS = ROOT / "specs" / "scenarios"
STEP_NS = 20_000_000
REAR_AXLE_BEHIND_CENTRE = 1.4  # passenger_car.rv: 4.8 m long, front bumper 3.8 m ahead of the rear axle
HEIGHT = 1.5
LIDAR_RANGE, CAMERA_RANGE = 150.0, 120.0


@dataclass(frozen=True)
class Scenario:
    name: str
    environment: str
    seed: int
    seconds: float
    config: dict
    faults: list  # (kind, source, start s, duration s)


SCENARIOS_PLAN = [
    Scenario(
        "highway",
        "highway-v0",
        11,
        20.0,
        {"vehicles_count": 30, "lanes_count": 3},
        [("missed vehicle", "camera", 6.0, 0.5), ("misclassification", "lidar", 11.0, 0.3), ("silent sensor", "camera", 15.0, 0.5)],
    ),
    Scenario(
        "merge",
        "merge-v0",
        1,
        10.0,
        {},
        [("missed vehicle", "camera", 2.5, 0.5), ("misclassification", "lidar", 5.0, 0.3), ("silent sensor", "camera", 7.5, 0.5)],
    ),
]


def simulate(scenario: Scenario) -> list[dict]:
    """Ground truth every 20 ms: the ego's pose and speed and every other vehicle's, in ISO axes (y left)."""
    import warnings

    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the environments)

    warnings.filterwarnings("ignore", category=DeprecationWarning)
    config = {"simulation_frequency": 50, "policy_frequency": 50, "duration": scenario.seconds + 1, **scenario.config}
    env = gym.make(scenario.environment, render_mode=None, config=config)
    env.reset(seed=scenario.seed)
    road, ego = env.unwrapped.road, env.unwrapped.vehicle
    frames = []
    for k in range(int(scenario.seconds * 1e9 // STEP_NS)):
        others = [
            (id(v), float(v.position[0]), -float(v.position[1]), -float(v.heading), float(v.speed), float(v.WIDTH))
            for v in road.vehicles
            if v is not ego
        ]
        frames.append(
            {
                "t_ns": k * STEP_NS,
                "ego": (float(ego.position[0]), -float(ego.position[1]), -float(ego.heading), float(ego.speed)),
                "others": others,
            }
        )
        _, _, terminated, truncated, _ = env.step(_keep_distance(road, ego))
        if terminated or truncated:
            raise SystemExit(f"{scenario.name}: the simulation ended at {k * STEP_NS / 1e9:.2f} s (crash or timeout): choose another seed")
    env.close()
    return frames


def _keep_distance(road, ego) -> int:
    """A driver in the ego's lane: slower when the vehicle ahead is within 2 s, faster when free (meta actions)."""
    front, _ = road.neighbour_vehicles(ego, ego.lane_index)
    gap = float("inf") if front is None else float(front.position[0] - ego.position[0]) - ego.LENGTH
    if gap < 2.0 * ego.speed:
        return 4  # SLOWER
    if gap > 4.0 * ego.speed and ego.speed < 25.0:
        return 3  # FASTER
    return 1  # IDLE


def in_vehicle_frame(ego: tuple, other: tuple) -> tuple[float, float, float, float]:
    """(x, y, vx, vy) of another vehicle's centre in the ego's frame: rear-axle origin, x forward, y left."""
    ex, ey, eh, _ = ego
    rx, ry = ex - REAR_AXLE_BEHIND_CENTRE * math.cos(eh), ey - REAR_AXLE_BEHIND_CENTRE * math.sin(eh)
    dx, dy = other[1] - rx, other[2] - ry
    cos, sin = math.cos(eh), math.sin(eh)
    vx, vy = other[4] * math.cos(other[3]), other[4] * math.sin(other[3])
    return cos * dx + sin * dy, -sin * dx + cos * dy, cos * vx + sin * vy, -sin * vx + cos * vy


def interpolate(frames: list[dict], t_ns: int) -> tuple[tuple, dict[int, tuple]]:
    """The ego and the other vehicles at ``t_ns``, linearly between the 20 ms frames."""
    k = min(t_ns // STEP_NS, len(frames) - 2)
    a, b = frames[k], frames[k + 1]
    w = (t_ns - a["t_ns"]) / STEP_NS
    mix = [(1 - w) * p + w * q for p, q in zip(a["ego"], b["ego"], strict=True)]
    after = {o[0]: o for o in b["others"]}
    others = {
        o[0]: tuple(o[:1]) + tuple((1 - w) * p + w * q for p, q in zip(o[1:], after.get(o[0], o)[1:], strict=True)) for o in a["others"]
    }
    return tuple(mix), others


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="exit 1 when a shipped scenario differs from a fresh run")
    args = parser.parse_args()
    stale, checked = [], 0
    for scenario in SCENARIOS_PLAN:
        lines, faults = generate(scenario)
        out, fault_path = SCENARIOS / f"{scenario.name}.jsonl", SCENARIOS / f"{scenario.name}.faults.json"
        files = ((out, "".join(lines)), (fault_path, json.dumps(faults, indent=1) + "\n"))
        if args.check:
            stale += [p for p, t in files if not p.is_file() or p.read_text(encoding="utf-8") != t]
            checked += len(files)
            continue
        for path, text in files:
            path.write_text(text, encoding="utf-8")
        print(f"wrote {out.relative_to(ROOT)} ({len(lines)} lines) and {fault_path.relative_to(ROOT)}")
    for path in stale:
        print(f"stale: {path.relative_to(ROOT)} (run python tools/make_highway.py)", file=sys.stderr)
    if args.check and not stale:
        print(f"make_highway: {checked} files fresh")
    return 1 if stale else 0


def camera_detection(camera: CameraModel, x: float, y: float, width: float, rng: np.random.Generator) -> dict | None:
    """A vehicle as the camera's 2.5D detector reports it: the projected box with edge noise, in whole pixels."""
    projected = camera.project(rvmon.DetectedObject("car", x, y, width, HEIGHT, 0.9))
    if projected.box is None or projected.depth > CAMERA_RANGE:
        return None
    box, spec_camera = projected.box, camera.camera
    left = min(max(round(box.left + float(rng.normal(0, 0.5))), 0), spec_camera.width - 1)
    top = min(max(round(box.top + float(rng.normal(0, 0.5))), 0), spec_camera.height - 1)
    right = max(min(round(box.left + box.width + float(rng.normal(0, 0.5))), spec_camera.width), left + 1)
    bottom = max(min(round(box.top + box.height + float(rng.normal(0, 0.5))), spec_camera.height), top + 1)
    depth = projected.depth + float(rng.normal(0, 0.02 + 0.0015 * projected.depth))
    return {"box": {"left": left, "top": top, "width": right - left, "height": bottom - top}, "depth": round(depth, 3)}


def generate(scenario: Scenario) -> tuple[list[str], list[dict]]:
    frames = simulate(scenario)
    spec = rvmon.load_spec(SPEC)
    safe_zone = rvmon.compile(spec).safe_zone
    camera = CameraModel(spec.camera(next(s.camera for s in spec.object_sources if s.name == "camera")))
    rng = np.random.default_rng(scenario.seed)
    wheelbase = spec.vehicle.wheelbase
    events: list[tuple[int, int, dict]] = []
    for k, frame in enumerate(frames):  # ego state, 50 Hz
        _, _, heading, speed = frame["ego"]
        later = frames[min(k + 1, len(frames) - 1)]["ego"][2]
        yaw_rate = (later - heading) / (STEP_NS / 1e9) if k + 1 < len(frames) else 0.0
        steering = math.atan(yaw_rate * wheelbase / speed) if speed > 0 else 0.0
        ego = {
            "kind": "ego",
            "t_ns": frame["t_ns"],
            "speed": round(speed, 4),
            "steering_angle": round(steering, 6),
            "yaw_rate": round(yaw_rate, 6),
        }
        events.append((frame["t_ns"], 0, ego))
    targets = _fault_targets(scenario, frames, safe_zone)
    faults = []
    for (kind, source, start, duration), target in zip(scenario.faults, targets, strict=True):
        faults.append({"kind": kind, "source": source, "start": start, "end": round(start + duration, 3), "object": target})
    for source, period_ns, base, per_range, order in (("lidar", 100_000_000, 0.01, 0.001, 1), ("camera", 33_333_333, 0.02, 0.0015, 2)):
        for k in range(int(scenario.seconds * 1e9 // period_ns) - 1):
            t_ns = k * period_ns
            t = t_ns / 1e9
            active = [f for f in faults if f["source"] == source and f["start"] <= t < f["end"]]
            if any(f["kind"] == "silent sensor" for f in active):
                continue
            ego, others = interpolate(frames, t_ns)
            objects = []
            for key, other in sorted(others.items(), key=lambda item: item[1][1]):
                x, y, vx, vy = in_vehicle_frame(ego, other)
                distance = math.hypot(x, y)
                if distance > LIDAR_RANGE:
                    continue
                name = f"v{_stable_id(frames, key)}"
                if any(f["kind"] == "missed vehicle" and f["object"] == name for f in active):
                    continue
                cls = "truck" if any(f["kind"] == "misclassification" and f["object"] == name for f in active) else "car"
                if source == "camera":
                    detection = camera_detection(camera, x, y, other[5], rng)
                    if detection is not None:
                        objects.append({"id": f"c{name}", "class": cls, **detection, "confidence": 0.9})
                    continue
                sigma = base + per_range * distance
                objects.append(
                    {
                        "id": f"{source[0]}{name}",
                        "class": cls,
                        "x": round(x + float(rng.normal(0, sigma)), 3),
                        "y": round(y + float(rng.normal(0, sigma)), 3),
                        "width": round(other[5] + float(rng.normal(0, 0.03)), 3),
                        "height": round(HEIGHT + float(rng.normal(0, 0.03)), 3),
                        "confidence": 0.9,
                        "vx": round(vx + float(rng.normal(0, 0.1)), 3),
                        "vy": round(vy + float(rng.normal(0, 0.1)), 3),
                    }
                )
            field = "boxes" if source == "camera" else "objects"
            events.append((t_ns, order, {"kind": "objects", "source": source, "t_ns": t_ns, "seq": k, field: objects}))
    events.sort(key=lambda e: (e[0], e[1]))
    return [json.dumps(e[2], separators=(",", ":")) + "\n" for e in events], faults


def _stable_id(frames: list[dict], key: int) -> int:
    """A vehicle's index in the first frame: ids that do not depend on memory addresses."""
    order = {o[0]: k for k, o in enumerate(frames[0]["others"])}
    return order[key]


def _fault_targets(scenario: Scenario, frames: list[dict], safe_zone) -> list[str]:
    """For each planned fault, the vehicle inside the ROI nearest to the ego at its start."""
    names = []
    for _, _, start, _ in scenario.faults:
        ego, others = interpolate(frames, round(start * 1e9))
        roi = safe_zone.region(ego[3], 0.0)
        inside = []
        for key, other in others.items():
            x, y, _, _ = in_vehicle_frame(ego, other)
            if roi.zone_of(x, y):
                inside.append((math.hypot(x, y), f"v{_stable_id(frames, key)}"))
        if not inside:
            raise SystemExit(f"{scenario.name}: no vehicle inside the ROI at {start} s: choose another seed or time")
        names.append(min(inside)[1])
    return names


if __name__ == "__main__":
    sys.exit(main())
