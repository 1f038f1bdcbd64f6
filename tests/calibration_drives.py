"""Drives with known noise for the calibration tests: the model car at standstill, one pedestrian inside the ROI."""

from __future__ import annotations

import json
import random
from pathlib import Path

SIGMA = 0.05  # m: the camera's position noise per axis (the lidar is exact): position differences are Rayleigh(SIGMA)
WIDTH_SPREAD = 0.04  # m: the camera's width is the truth + uniform(0, WIDTH_SPREAD)


def noisy_drive(path: Path, seconds: float, seed: int) -> Path:
    rng = random.Random(seed)
    events = []
    for k in range(int(seconds * 50)):
        t = k * 20_000_000
        events.append((t, 0, {"kind": "ego", "t_ns": t, "speed": 0.0, "steering_angle": 0.0}))
    for source, period, offset, order in (("lidar", 33_333_333, 1_000_000, 1), ("camera", 33_333_333, 2_000_000, 2)):
        for k in range(int(seconds * 1e9 // period)):
            t = k * period + offset
            x, y, width = 1.0, 0.0, 0.3
            if source == "camera":
                x, y, width = x + rng.gauss(0, SIGMA), y + rng.gauss(0, SIGMA), width + rng.uniform(0, WIDTH_SPREAD)
            obj = {"id": f"{source[0]}1", "class": "pedestrian", "x": round(x, 5), "y": round(y, 5), "width": round(width, 5),
                   "height": 0.9, "confidence": 0.8}  # fmt: skip
            events.append((t, order, {"kind": "objects", "source": source, "t_ns": t, "seq": k, "objects": [obj]}))
    events.sort(key=lambda e: (e[0], e[1]))
    path.write_text("".join(json.dumps(e[2], separators=(",", ":")) + "\n" for e in events))
    return path
