"""Write specs/drives/: small nominal drives of the model car for the documented `rvmon fleet` and
`rvmon calibrate` examples (and the tutorial's next steps).

Each drive is 16 s of the model car driving at walking pace (0.4-0.6 m/s, slight steering) behind
seven objects that keep their place in the vehicle frame inside the ROI; ego 50 Hz, lidar 10 Hz
(1 cm position noise), camera 30 Hz (2.5 cm position noise, a few centimetres of size noise). Nothing is
missed: every verdict is green, and the five drives together give over 10 000 associated pairs per
attribute, the least `rvmon calibrate` needs at its default 0.999 quantile (also with 30 % held out).
Seeded: the output is byte-identical on every run. `--check` compares instead of writing.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "specs" / "drives"
DRIVES = 5
SECONDS = 16
OBJECTS = (  # class, x, y, width, height: inside the model car's focus zone at 0.4-0.6 m/s
    ("pedestrian", 1.00, 0.00, 0.30, 0.90),
    ("pedestrian", 1.20, 0.30, 0.30, 0.85),
    ("bicycle", 1.30, -0.30, 0.40, 0.60),
    ("pedestrian", 1.45, 0.10, 0.28, 0.95),
    ("vehicle", 1.55, -0.10, 0.45, 0.50),
    ("pedestrian", 1.10, -0.20, 0.30, 0.90),
    ("bicycle", 1.60, 0.25, 0.40, 0.60),
)
NOISE = {"lidar": (0.01, 0.01), "camera": (0.025, 0.02)}  # m: position sigma per axis, size sigma


def _events(seed: int) -> list[tuple[int, int, dict]]:
    rng = random.Random(seed)
    events: list[tuple[int, int, dict]] = []
    for k in range(SECONDS * 50):
        t = k * 20_000_000
        speed = 0.5 + 0.1 * rng.uniform(-1, 1)
        steering = round(rng.gauss(0, 0.01), 4)
        events.append((t, 0, {"kind": "ego", "t_ns": t, "speed": round(speed, 3), "steering_angle": steering}))
    for source, period, offset, order in (("lidar", 100_000_000, 4_000_000, 1), ("camera", 33_333_333, 12_000_000, 2)):
        position, size = NOISE[source]
        for k in range(int(SECONDS * 1e9 // period)):
            t = k * period + offset + rng.randrange(0, 2_000_000)
            objects = [
                {
                    "id": f"{source[0]}{i + 1}", "class": cls,
                    "x": round(x + rng.gauss(0, position), 3), "y": round(y + rng.gauss(0, position), 3),
                    "width": round(w + abs(rng.gauss(0, size)), 3), "height": round(h + abs(rng.gauss(0, size)), 3),
                    "confidence": round(rng.uniform(0.6, 0.99), 2),
                }
                for i, (cls, x, y, w, h) in enumerate(OBJECTS)
            ]
            events.append((t, order, {"kind": "objects", "source": source, "t_ns": t, "seq": k, "objects": objects}))
    events.sort(key=lambda e: (e[0], e[1]))
    return events


def drive_text(seed: int) -> str:
    return "".join(json.dumps(e[2], separators=(",", ":")) + "\n" for e in _events(seed))


MANIFEST = """\
# The shipped drives as a fleet manifest (docs/fleet.md#inputs): metadata for the report's breakdowns,
# km for the per-km rates. Written by tools/make_drives.py.
drives:
""" + "".join(
    f"  - path: d{n:02d}.jsonl\n    vehicle: model-car-{1 + n % 2}\n    date: 2026-12-{n:02d}\n    km: 0.008\n"
    for n in range(1, DRIVES + 1)
)


def expected() -> dict[Path, str]:
    files = {OUT / f"d{n:02d}.jsonl": drive_text(seed=n) for n in range(1, DRIVES + 1)}
    return {**files, OUT / "fleet.yaml": MANIFEST}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a shipped drive differs from what this writes")
    args = parser.parse_args()
    files = expected()
    if args.check:
        stale = [path for path, text in files.items() if not path.is_file() or path.read_text() != text]
        for path in stale:
            print(f"stale: {path.relative_to(ROOT)} (run python tools/make_drives.py)", file=sys.stderr)
        if not stale:
            print(f"make_drives: {len(files)} files fresh")
        return 1 if stale else 0
    OUT.mkdir(parents=True, exist_ok=True)
    for path, text in files.items():
        path.write_text(text)
    print(f"written: {', '.join(str(p.relative_to(ROOT)) for p in files)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
