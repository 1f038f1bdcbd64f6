"""One bad line never stops a run; every field has a documented range; one list has bounded cost."""

from __future__ import annotations

import json
import math
import time

import pytest

import rvmon
from rvmon.monitor import matching

from .conftest import MODEL_CAR, ego, obj, objects
from .helpers import rvmon_cli

GOOD_EGO = json.dumps(ego(0.0))
GOOD_LIST = json.dumps(objects("camera", 0.01, obj("c1", 1.2, 0.0)))


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        ('{"kind":"ego","t":1e300,"speed":0,"steering_angle":0}', "within 292 years"),
        ('{"kind":"ego","t":9300000000,"speed":0,"steering_angle":0}', "within 292 years"),
        ('{"kind":"ego","t_ns":9223372036854775808,"speed":0,"steering_angle":0}', "within 292 years"),
        ('{"kind":"objects","source":"camera","t":0.5,"seq":18446744073709551616,"objects":[]}', "seq: expected an integer <="),
        ('{"kind":"objects","source":"camera","t":0.5,"seq":-9223372036854775809,"objects":[]}', "seq: expected an integer >= 0"),
        (b'{"kind":"objects","source":"camera","n\xffote":1,"t":0.5,"objects":[]}', "not valid UTF-8"),
        (
            '{"kind":"objects","source":"camera","t":0.5,"objects":[' + json.dumps(obj("c", 1e5, 0)) + "]}",
            "objects.0.x: expected a number <= 10000",
        ),
        (
            '{"kind":"objects","source":"camera","t":0.5,"objects":[' + json.dumps(obj("c", 1, 0, width=2e3)) + "]}",
            "width: expected a number <= 1000",
        ),
        ('{"kind":"objects","source":"camera","t":0.5,"objects":[' + json.dumps(obj(2**70, 1, 0)) + "]}", "objects.0.id"),
    ],
)
def test_a_bad_line_is_rejected_and_the_run_goes_on(tmp_path, line, reason):
    drive = tmp_path / "drive.jsonl"
    after = json.dumps(objects("lidar", 0.6, obj("l1", 1.2, 0.0)))
    raw = line if isinstance(line, bytes) else line.encode()
    drive.write_bytes(b"\n".join([json.dumps(ego(0.5)).encode(), raw, GOOD_LIST.replace("0.01", "0.55").encode(), after.encode()]) + b"\n")
    out = tmp_path / "out.jsonl"
    result = rvmon_cli("run", str(MODEL_CAR), str(drive), "-o", str(out))
    assert result.returncode == 3, result.stderr
    records = [json.loads(r) for r in out.read_text().splitlines()]
    [rejected] = [r for r in records if r["kind"] == "rejected"]
    assert rejected["line"] == 2 and reason in rejected["reason"], rejected
    assert [r["verdict"] for r in records if r["kind"] == "verdict"] == ["no_data", "consistent"]  # the lines after it count
    assert "4 lines: 3 accepted" in result.stderr


def test_an_overlong_line_is_rejected_without_being_held(tmp_path, monkeypatch):
    from rvmon.io import jsonl

    drive = tmp_path / "drive.jsonl"
    drive.write_text(GOOD_EGO + "\n" + '{"kind":"objects","pad":"' + "x" * 5000 + '"}\n' + GOOD_LIST + "\n")
    lines = list(jsonl.parse_lines(jsonl.bounded_lines(drive.open("rb"), limit=1000)))
    assert isinstance(lines[1], rvmon.Rejection) and "more than the limit of 1000 bytes" in lines[1].reason
    assert isinstance(lines[2], rvmon.LocatedEvent)


def test_an_internal_error_on_one_event_is_contained(monitor, monkeypatch):
    from rvmon.io.jsonl import parse_lines
    from rvmon.io.replay import Summary, replay

    real = rvmon.monitor.objects.ObjectList.from_event

    def flaky(event, classes, line=None, placed=None):
        if event.t_ns == 10_000_000:
            raise ZeroDivisionError("boom")
        return real(event, classes, line, placed)

    monkeypatch.setattr(rvmon.monitor.objects.ObjectList, "from_event", staticmethod(flaky))
    lines = [GOOD_EGO, GOOD_LIST, json.dumps(objects("lidar", 0.02, obj("l1", 1.2, 0.0)))]
    summary = Summary()
    records = list(replay(monitor, parse_lines(lines), summary))
    assert isinstance(records[0], rvmon.Rejection) and "internal error on this line" in records[0].reason
    assert records[1].verdict.value == "no_data"  # the camera list never entered the state
    assert summary.lines == 3 and summary.rejected == 1


def test_a_list_longer_than_the_limit_is_rejected_with_its_size(monitor):
    monitor.feed(ego(0.0))
    many = [obj(f"c{k}", 5.0 + k * 0.01, 0.0) for k in range(1001)]
    with pytest.raises(rvmon.EventRejected, match="has 1001 objects, more than the limit of 1000"):
        monitor.feed(objects("camera", 0.01, *many))


def test_a_spec_can_raise_the_limit():
    text = MODEL_CAR.read_text().replace(
        "camera object list, stale after 100 ms", "camera object list, stale after 100 ms, at most 2000 objects"
    )
    monitor = rvmon.compile(rvmon.parse_spec(text))
    monitor.feed(ego(0.0))
    assert monitor.feed(objects("camera", 0.01, *[obj(f"c{k}", 5.0 + k * 0.01, 0.0) for k in range(1500)]))


def test_the_worst_list_at_the_limit_decides_quickly(monitor):
    """Everything compatible with everything: 1000 same-class objects 1 µm apart, against themselves."""
    crowd = [obj(f"o{k}", 1.0 + k * 1e-6, 0.0) for k in range(1000)]
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.01, *crowd))
    start = time.perf_counter()
    (v,) = monitor.feed(objects("lidar", 0.02, *crowd))
    assert v.verdict.value == "consistent" and len(v.trace.comparisons[0].pairs) == 1000
    assert time.perf_counter() - start < 10  # about 0.4 s here; the figure lives in benchmarks/bench_monitor.py


@pytest.mark.parametrize("seed", range(6))
def test_vectorised_and_per_pair_matching_agree(monkeypatch, seed):
    import random

    rng = random.Random(seed)
    spec = rvmon.load_spec(MODEL_CAR)

    def run(threshold: int) -> list[dict]:
        monkeypatch.setattr(matching, "VECTORISE_PAIRS", threshold)
        monitor = rvmon.compile(spec)
        monitor.feed(ego(0.0))
        out = []
        for t in range(5):
            for source, prefix in (("camera", "c"), ("lidar", "l")):
                items = [
                    obj(f"{prefix}{k}", rng.uniform(0.4, 2.0), rng.uniform(-0.6, 0.6), cls=rng.choice(["car", "pedestrian"]),
                        width=rng.choice([0.3, 0.35, 0.5]), confidence=rng.uniform(0.2, 1.0))
                    for k in range(rng.randint(0, 40))
                ]  # fmt: skip
                out += [v.to_dict() for v in monitor.feed(objects(source, 0.01 * (t * 2 + (prefix == "l")) + 0.001, *items))]
        return out

    state = rng.getstate()
    per_pair = run(10**9)
    rng.setstate(state)
    vectorised = run(0)
    assert [v["verdict"] for v in per_pair] == [v["verdict"] for v in vectorised]
    assert json.dumps(per_pair) == json.dumps(vectorised)


def test_the_two_matching_paths_agree_at_the_limits(monkeypatch):
    """This pair lies within a few ulp of the 0.25 m limit plus its 1e-9 m tolerance (math.hypot and
    numpy.hypot put it on different sides). The position difference is defined as sqrt(dx*dx + dy*dy),
    correctly rounded operation by operation, so the loop and the numpy block agree bit for bit: the
    same verdict, the one the definition gives, and the same bytes."""
    spec = rvmon.load_spec(MODEL_CAR)
    camera = [obj("c1", 0.806, -0.1253)]
    lidar = [obj("l1", 0.6797355957629752, 0.09047140849211047)]

    def run(threshold: int) -> list[dict]:
        monkeypatch.setattr(matching, "VECTORISE_PAIRS", threshold)
        monitor = rvmon.compile(spec)
        monitor.feed(ego(0.0))
        monitor.feed(objects("camera", 0.01, *camera))
        return [v.to_dict() for v in monitor.feed(objects("lidar", 0.02, *lidar))]

    per_pair, vectorised = run(10**9), run(0)
    dx, dy = camera[0]["x"] - lidar[0]["x"], camera[0]["y"] - lidar[0]["y"]
    expected = "consistent" if math.sqrt(dx * dx + dy * dy) <= 0.25 + 1e-9 else "inconsistent"
    assert [v["verdict"] for v in per_pair] == [expected]
    assert json.dumps(vectorised) == json.dumps(per_pair)
