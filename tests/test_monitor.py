"""Monitor state: staleness, missing inputs, time order, fail-safe evaluation."""

from __future__ import annotations

import json

import pytest

import rvmon
from rvmon.monitor import matching

from .conftest import ego, obj, objects
from .helpers import MODEL_CAR


def test_no_data_until_every_source_and_the_ego_state_arrived(monitor):
    (v,) = monitor.feed(objects("camera", 0.0))
    assert v.verdict.value == "no_data"
    assert set(v.trace.missing) == {"lidar", "ego"}
    monitor.feed(ego(0.01))
    (v,) = monitor.feed(objects("camera", 0.02))
    assert v.trace.missing == ("lidar",)
    (v,) = monitor.feed(objects("lidar", 0.03))
    assert v.verdict.value == "consistent"


def test_staleness_limit_is_exclusive(monitor):
    monitor.feed(ego(0.0))
    monitor.feed(objects("lidar", 0.0))
    monitor.feed(ego(0.1))
    (v,) = monitor.feed(objects("camera", 0.2499))
    assert v.verdict.value == "consistent"
    (v,) = monitor.feed(objects("camera", 0.25))  # lidar exactly 250 ms old: stale
    assert v.verdict.value == "no_data"
    (stale,) = v.trace.stale
    line = MODEL_CAR.read_text().splitlines().index("  lidar object list, stale after 250 ms") + 1
    assert (stale.source, stale.age, stale.stale_after, stale.spec_line) == ("lidar", 0.25, 0.25, line)


def test_stale_ego_state_gives_no_data(monitor):
    monitor.feed(ego(0.0))
    monitor.feed(objects("lidar", 0.15))
    (v,) = monitor.feed(objects("camera", 0.2))
    assert v.verdict.value == "no_data"
    assert v.trace.stale[0].source == "ego"


def test_a_silent_sensor_is_black_not_an_empty_list(monitor):
    """Stricter than the paper, which turns a silent sensor into an empty list."""
    monitor.feed(ego(0.0))
    monitor.feed(objects("lidar", 0.0, obj("l1", 2.5, 0.0)))
    for k in range(1, 10):
        monitor.feed(ego(0.05 * k))
    (v,) = monitor.feed(objects("camera", 0.45))
    assert v.verdict.value == "no_data"


def test_time_going_backwards_is_rejected_and_state_kept(monitor):
    monitor.feed(ego(1.0))
    with pytest.raises(rvmon.EventRejected, match="time goes backwards"):
        monitor.feed(objects("camera", 0.5))
    monitor.feed(objects("camera", 1.0))  # equal time is fine
    (v,) = monitor.feed(objects("lidar", 1.01))
    assert v.verdict.value == "consistent"


def test_unknown_source_is_rejected(monitor):
    with pytest.raises(rvmon.EventRejected, match="unknown source 'radar'"):
        monitor.feed(objects("radar", 0.0))


def test_internal_error_gives_no_data(monitor, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr("rvmon.monitor.engine.compare", broken)
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.0))
    (v,) = monitor.feed(objects("lidar", 0.01))
    assert v.verdict.value == "no_data"
    assert "boom" in v.trace.error
    assert matching.compare is not broken


def test_reset_forgets_everything(monitor):
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.0))
    monitor.reset()
    (v,) = monitor.feed(objects("lidar", 0.0))
    assert v.verdict.value == "no_data"
    assert set(v.trace.missing) == {"camera", "ego"}


def test_verdict_record_format(monitor):
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.0, seq=4))
    (v,) = monitor.feed(objects("lidar", 0.02, seq=7), line=12)
    record = v.to_dict()
    assert list(record) == ["kind", "t", "requirement", "verdict", "trigger", "trace"]
    assert record["trigger"] == {"source": "lidar", "seq": 7, "line": 12}
    assert [i["source"] for i in record["trace"]["inputs"]] == ["camera", "lidar"]
    assert record["trace"]["inputs"][0]["seq"] == 4
    assert record["trace"]["roi"]["clear"] == {"length": 0.2, "half_width": 0.2}
    assert rvmon.VerdictValue.NO_DATA.colour == "black"


def test_a_timer_tick_says_no_data_once_the_inputs_go_stale(monitor):
    monitor.feed(ego(0.0))
    monitor.feed(objects("lidar", 0.01, obj("l1", 5.0, 0.0)))
    [green] = monitor.feed(objects("camera", 0.02, obj("c1", 5.0, 0.0)))
    assert green.verdict.value == "consistent"
    assert monitor.tick(0.11) == []  # camera 90 ms old (stale after 100 ms): still fresh
    [black] = monitor.tick(0.12)  # exactly 100 ms: stale
    assert black.verdict.value == "no_data" and black.trigger == {"timer": True}
    assert [s.source for s in black.trace.stale] == ["camera"]
    assert monitor.tick(0.5) == []  # already black: no repetition
    with pytest.raises(rvmon.EventRejected, match="time goes backwards"):
        monitor.feed(objects("camera", 0.3, obj("c1", 5.0, 0.0)))  # the clock moved on with the tick


def test_a_tick_before_the_clock_changes_nothing(monitor):
    monitor.feed(ego(1.0))
    assert monitor.tick(0.5) == []
    [black] = monitor.tick(1.0)  # nothing from the sensors yet
    assert black.trace.missing == ("camera", "lidar")


def test_the_class_of_one_object_is_its_entry_of_the_classes():
    """class_of(k) names object k as the whole tuple does: folded, trimmed, synonyms resolved."""
    from rvmon.monitor.events import parse_event
    from rvmon.monitor.objects import ClassTable, ObjectList

    names = ["Pedestrian", " person ", "CAR", "person", "truck", "Car "]
    event = parse_event(objects("camera", 0.1, *[obj(f"o{k}", 1.0 + k, 0.0, name) for k, name in enumerate(names)]))
    table = ClassTable({"person": "pedestrian", "truck": "car"})
    one_by_one = ObjectList.from_event(event, table)
    expected = ["pedestrian", "pedestrian", "car", "pedestrian", "car", "car"]
    assert [one_by_one.class_of(k) for k in range(len(names))] == expected
    assert list(ObjectList.from_event(event, ClassTable({"person": "pedestrian", "truck": "car"})).classes) == expected


def test_the_python_api_and_replay_account_for_every_line_the_same_way(tmp_path):
    """Monitor.run (the README's example) drives the monitor as rvmon.replay does: a blank line is
    counted, not rejected, and every other record is the same, byte for byte."""
    drive = (MODEL_CAR.parent / "scenarios" / "ts2_pedestrian_inside_roi.jsonl").read_text().splitlines(keepends=True)
    path = tmp_path / "d.jsonl"
    path.write_text("".join(drive[:5]) + "\n   \n" + "not json\n" + '{"kind": "objects"}\n' + "".join(drive[5:20]))
    spec = rvmon.load_spec(MODEL_CAR)
    by_api = [rvmon.to_json(r) for r in rvmon.compile(spec).run(rvmon.read_events(path))]
    summary = rvmon.Summary()
    by_replay = [rvmon.to_json(r) for r in rvmon.replay(rvmon.compile(spec), rvmon.read_events(path), summary)]
    assert by_api == by_replay
    assert summary.blank == 2 and summary.rejected == 2
    rejected = [json.loads(r) for r in by_api if json.loads(r)["kind"] == "rejected"]
    assert [r["line"] for r in rejected] == [8, 9], rejected


def test_a_verdict_has_one_instant():
    """Verdict(t, ..., t_ns=...) with two instants that disagree is refused, not one of them kept silently."""
    from rvmon.monitor.records import Verdict, VerdictValue

    assert Verdict(None, "SR-1", VerdictValue.NO_DATA, {}, None, t_ns=1_500_000_001).t_ns == 1_500_000_001
    assert Verdict(1.5, "SR-1", VerdictValue.NO_DATA, {}, None).t_ns == 1_500_000_000
    assert Verdict(1_500_000_001 / 1e9, "SR-1", VerdictValue.NO_DATA, {}, None, t_ns=1_500_000_001).t_ns == 1_500_000_001
    with pytest.raises(ValueError, match="give one instant"):
        Verdict(1.0, "SR-1", VerdictValue.NO_DATA, {}, None, t_ns=2_000_000_000)
