"""A count witness is a number of instants, not an instant: "at most N times within D" prints N as a count."""

from __future__ import annotations

import rvmon
from rvmon.temporal import compile_formula

from .conftest import SPECS, ego, obj, objects


def test_explain_keeps_a_count_as_a_whole_number():
    monitor = compile_formula("count[0 s, 1 s] p <= 2")
    for k in range(4):
        monitor.update(0.1 * k, {"p": True})
    witness = monitor.explain()["witness"]
    assert witness == {"count": 4} and isinstance(witness["count"], int)


def test_sr4_witness_says_how_many_times():
    """SR-1 inconsistent every other list at speed: SR-4 (at most 3 times within 1 s) is violated by the fourth."""
    monitor = rvmon.compile(rvmon.load_spec(SPECS / "model_car_modes.rv"))
    out = []
    for k in range(8):
        t = round(0.1 * k, 3)
        monitor.feed(ego(t, speed=1.0))
        monitor.feed(objects("camera", round(t + 0.01, 3), obj("c1", 1.2, 0.0)))
        out += monitor.feed(objects("lidar", round(t + 0.02, 3), *([obj("l1", 1.2, 0.0)] if k % 2 else [])))
    violated = next(r for r in out if isinstance(r, rvmon.Verdict) and r.requirement == "SR-4" and r.verdict.value == "violated")
    assert violated.t == 0.62
    assert violated.trace.witness == "inconsistent 4 times within 1000 ms up to 0.6200 s, more than 3, spec line 31"
