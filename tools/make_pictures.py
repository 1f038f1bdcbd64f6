"""Write (or with --check, verify) the README's pictures of the 2.5D path from a shipped scenario.

    python tools/make_pictures.py [--check]

The passenger car on the simulated highway (specs/scenarios/highway.jsonl):
the first verdict after 5 s (nominal, green) and the first red one after the
camera misses the vehicle ahead at 6 s, each as the camera's image with the
camera's boxes and the lidar's projected boxes beside the bird's-eye ROI.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import rvmon
from rvmon.views.camera_picture import camera_picture

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "passenger_car.rv"
SCENARIO = ROOT / "specs" / "scenarios" / "highway.jsonl"
PICTURES = {  # file -> (after t, verdict)
    ROOT / "docs" / "images" / "highway-2.5d-green.svg": (5.0, "consistent"),
    ROOT / "docs" / "images" / "highway-2.5d-red.svg": (6.0, "inconsistent"),
}


def pictures() -> dict[Path, str]:
    spec = rvmon.load_spec(SPEC)
    verdicts = [r for r in rvmon.compile(spec).run(rvmon.read_events(SCENARIO)) if isinstance(r, rvmon.Verdict)]
    out = {}
    for path, (after, value) in PICTURES.items():
        verdict = next(v for v in verdicts if v.t > after and v.verdict.value == value and v.trigger["source"] == "camera")
        out[path] = camera_picture(verdict, spec, "front")
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="exit 1 when a picture differs from a fresh drawing")
    args = parser.parse_args()
    stale, drawn = [], pictures()
    for path, text in drawn.items():
        if args.check:
            if not path.is_file() or path.read_text(encoding="utf-8") != text:
                stale.append(path)
            continue
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path.relative_to(ROOT)}")
    for path in stale:
        print(f"stale: {path.relative_to(ROOT)} (run python tools/make_pictures.py)", file=sys.stderr)
    if args.check and not stale:
        print(f"make_pictures: {len(drawn)} files fresh")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
