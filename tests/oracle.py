"""An independent brute-force evaluator of specs/model_car.rv, written from docs/semantics.md.

It shares no code with rvmon: its own JSON decoding (exact decimals), its own
staleness rule, the ROI of a straight path as two rectangles, and an
exhaustive search over one-to-one matchings. It answers, for every input line,
what the documented semantics require:

``c`` consistent, ``i`` inconsistent, ``n`` no_data, ``r`` rejected, ``-`` accepted without a verdict (ego).

It covers what the fault campaign needs (a straight path: steering angle 0);
anything else raises, rather than guess.
"""

from __future__ import annotations

import json
import math
from decimal import Decimal

# specs/model_car.rv, by hand (tests/test_fault_injection.py checks them against the compiled spec)
STALE_NS = {"camera": 100_000_000, "lidar": 250_000_000, "ego": 200_000_000}
LENGTH, WIDTH, FRONT = 0.60, 0.30, 0.48
REACTION, DECELERATION = 0.10, 2.0
CLEAR_LENGTH, CLEAR_MARGIN, FOCUS_LENGTH, FOCUS_MARGIN = 0.20, 0.05, 1.00, 0.30
LIMITS = {"distance": 0.15, "position": 0.25, "width": 0.10, "height": 0.15}
FLOOR = 0.30
TOLERANCE = 1e-9


def _inside(obj: dict, speed: float) -> bool:
    """Inside the clear or focus zone of a straight path (forward from the front bumper, reverse from the rear one)."""
    v = abs(speed)
    stop = v * REACTION + v * v / (2 * DECELERATION)
    clear_end = stop + CLEAR_LENGTH
    focus_end = clear_end + FOCUS_LENGTH
    s = obj["x"] - FRONT if speed >= 0 else (FRONT - LENGTH) - obj["x"]
    y = abs(obj["y"])
    if -TOLERANCE <= s <= clear_end + TOLERANCE and y <= WIDTH / 2 + CLEAR_MARGIN + TOLERANCE:
        return True
    return clear_end - TOLERANCE <= s <= focus_end + TOLERANCE and y <= WIDTH / 2 + FOCUS_MARGIN + TOLERANCE


def _compatible(p: dict, q: dict) -> bool:
    dp = math.sqrt(p["x"] * p["x"] + p["y"] * p["y"]) if p.get("distance") is None else p["distance"]
    dq = math.sqrt(q["x"] * q["x"] + q["y"] * q["y"]) if q.get("distance") is None else q["distance"]
    return (
        p["class"].strip().casefold() == q["class"].strip().casefold()
        and abs(dp - dq) <= LIMITS["distance"] + TOLERANCE
        and math.sqrt((p["x"] - q["x"]) ** 2 + (p["y"] - q["y"]) ** 2) <= LIMITS["position"] + TOLERANCE
        and abs(p["width"] - q["width"]) <= LIMITS["width"] + TOLERANCE
        and abs(p["height"] - q["height"]) <= LIMITS["height"] + TOLERANCE
    )


def _covering_matching_exists(a: list[dict], b: list[dict], speed: float) -> bool:
    inside_a = {k for k, o in enumerate(a) if _inside(o, speed)}
    inside_b = {k for k, o in enumerate(b) if _inside(o, speed)}

    def search(i: int, used: frozenset[int]) -> bool:
        if i == len(a):
            return inside_b <= used
        if any(search(i + 1, used | {j}) for j in range(len(b)) if j not in used and _compatible(a[i], b[j])):
            return True
        return i not in inside_a and search(i + 1, used)

    return search(0, frozenset())


def _to_float(node):
    if isinstance(node, dict):
        return {k: _to_float(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_to_float(v) for v in node]
    return float(node) if isinstance(node, Decimal) else node


def outcomes(lines: list[str]) -> str:
    """The required outcome of every line, one character each."""
    latest: dict[str, tuple[int, list[dict]]] = {}
    ego: tuple[int, float, float] | None = None
    clock: int | None = None
    out = []
    for line in lines:
        event = json.loads(line, parse_float=Decimal)
        t_ns = int((Decimal(event["t"]) * 1_000_000_000).to_integral_value())
        event = _to_float(event)
        if abs(t_ns) > 2**63 - 1 or (clock is not None and t_ns < clock):  # beyond 64-bit ns, or back in time
            out.append("r")
            continue
        clock = t_ns
        if event["kind"] == "ego":
            if event["steering_angle"] != 0:
                raise NotImplementedError("the oracle knows straight paths only")
            ego = (t_ns, event["speed"], event["steering_angle"])
            out.append("-")
            continue
        if event["source"] not in ("camera", "lidar"):
            out.append("r")
            continue
        latest[event["source"]] = (t_ns, [o for o in event["objects"] if o["confidence"] >= FLOOR])
        fresh = all(s in latest and t_ns - latest[s][0] < STALE_NS[s] for s in ("camera", "lidar"))
        if not fresh or ego is None or t_ns - ego[0] >= STALE_NS["ego"]:
            out.append("n")
            continue
        speed = ego[1]
        v = abs(speed)
        if not math.isfinite(v * REACTION + v * v / (2 * DECELERATION)):
            out.append("n")
            continue
        out.append("c" if _covering_matching_exists(latest["camera"][1], latest["lidar"][1], speed) else "i")
    return "".join(out)
