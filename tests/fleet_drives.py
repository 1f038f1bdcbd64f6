"""Random long drives for the fleet tests and benchmark: the model car with episodes that move its modes."""

from __future__ import annotations

import json
import random
from pathlib import Path


def random_drive(path: Path, seconds: float, seed: int) -> Path:
    """Ego 50 Hz, camera 30 Hz, lidar 10 Hz; one pedestrian ahead that the camera sometimes misses (red
    bursts, some held long enough to degrade), the lidar sometimes silent (minimal risk), a few bad lines."""
    rng = random.Random(seed)
    events: list[tuple[int, int, dict]] = []
    misses = sorted((rng.uniform(1, seconds - 1), rng.choice([0.05, 0.15, 0.35])) for _ in range(int(seconds / 6)))
    silences = sorted((rng.uniform(1, seconds - 1), rng.choice([0.1, 0.5])) for _ in range(int(seconds / 40)))
    for k in range(int(seconds * 50)):
        t = k * 20_000_000
        events.append((t, 0, {"kind": "ego", "t_ns": t, "speed": 0.8 if (t // 10**9) % 20 < 15 else 0.0, "steering_angle": 0.0}))
    for source, period, order in (("camera", 33_333_333, 2), ("lidar", 100_000_000, 1)):
        for k in range(int(seconds * 1e9 // period)):
            t = k * period + (4_000_000 if source == "lidar" else 12_000_000)
            s = t / 1e9
            if source == "lidar" and any(a <= s < a + d for a, d in silences):
                continue
            objects = []
            if not (source == "camera" and any(a <= s < a + d for a, d in misses)):
                jitter = rng.gauss(0, 0.01)
                objects.append({"id": source[0] + "1", "class": "pedestrian", "x": round(1.2 + jitter, 4), "y": 0.05, "width": 0.3,
                                "height": 0.9, "confidence": 0.8})  # fmt: skip
            events.append((t, order, {"kind": "objects", "source": source, "t_ns": t, "seq": k, "objects": objects}))
    events.sort(key=lambda e: (e[0], e[1]))
    lines = [json.dumps(e[2], separators=(",", ":")) for e in events]
    for k in sorted(rng.sample(range(len(lines)), 3)):
        lines[k] = lines[k][: len(lines[k]) // 2]  # a cut line: rejected, never stops the run
    path.write_text("\n".join(lines) + "\n")
    return path
