"""The fail-safe rules of the core: silence escalates on timer ticks, silence counts from the
start, NaN geometry is never evidence, time is exact integer nanoseconds, records are what
was evaluated and cannot be changed."""

from __future__ import annotations

import pytest

import rvmon
from rvmon.monitor.engine import EventRejected
from rvmon.monitor.records import ModeChange, Verdict
from rvmon.views.scene import build_scene

from .conftest import SPECS, ego, obj, objects

MODES = SPECS / "model_car_modes.rv"
NS = 1_000_000_000


@pytest.fixture
def modes_monitor():
    return rvmon.compile(rvmon.load_spec(MODES))


def _consistent_second(monitor, start_ms: int = 0, period_ms: int = 20) -> list:
    out = []
    for ms in range(start_ms, start_ms + 1000, period_ms):
        t = ms / 1000
        out += monitor.feed(ego(t))
        out += monitor.feed(objects("lidar", t))
        out += monitor.feed(objects("camera", t))
    return out


def test_timer_ticks_step_temporal_requirements_and_mode_control(modes_monitor):
    """A silent stack: only the timer runs. SR-3 is violated and the mode is minimal risk
    no later than 300 ms + one tick after the last lidar list."""
    assert all(not isinstance(r, ModeChange) for r in _consistent_second(modes_monitor))
    last_lidar_ns = 980_000_000
    changes, sr3 = [], []
    for k in range(1, 101):
        for record in modes_monitor.tick_ns(last_lidar_ns + k * 20_000_000):
            if isinstance(record, ModeChange):
                changes.append(record)
            elif record.requirement == "SR-3":
                sr3.append(record)
    [change] = changes
    assert change.target == "minimal risk" and change.because["requirement"] == "SR-3"
    assert change.t_ns - last_lidar_ns <= 300_000_000 + 20_000_000
    assert change.t_ns - last_lidar_ns > 300_000_000  # "more than 300 ms": not at exactly 300 ms
    # a tick reports a temporal verdict when it changes, not at every tick
    assert [r.verdict.value for r in sr3] == ["violated"] and sr3[0].t_ns == change.t_ns
    assert "320.0 ms > 300 ms" in sr3[0].trace.witness
    assert modes_monitor.mode == "minimal risk"


def test_silence_counts_from_the_start_of_monitoring(modes_monitor):
    """The ego state arrives first, the lidar 100 ms later: the lidar was never silent for 300 ms."""
    out = modes_monitor.feed(ego(0.0))
    out += modes_monitor.feed(objects("camera", 0.02))
    out += modes_monitor.feed(objects("camera", 0.06))
    out += _consistent_second(modes_monitor, start_ms=100)
    assert not [r for r in out if isinstance(r, ModeChange)]
    assert modes_monitor.mode == "nominal"
    first_sr3 = next(r for r in out if isinstance(r, Verdict) and r.requirement == "SR-3")
    assert first_sr3.verdict.value == "satisfied"


def test_a_lidar_that_never_reports_goes_to_minimal_risk_after_the_limit(modes_monitor):
    changes = []
    for ms in range(0, 1000, 20):
        records = modes_monitor.feed(ego(ms / 1000)) + modes_monitor.feed(objects("camera", ms / 1000))
        changes += [(ms, r) for r in records if isinstance(r, ModeChange)]
    [(ms, change)] = changes
    assert ms == 320  # the first instant more than 300 ms after the first event
    assert "no lidar list received by 0.3200 s" in change.because["witness"]


def test_a_silent_start_with_ticks_only_escalates_too(modes_monitor):
    modes_monitor.tick(0.0)
    records = [r for k in range(1, 30) for r in modes_monitor.tick_ns(k * 20_000_000)]
    [change] = [r for r in records if isinstance(r, ModeChange)]
    assert change.t_ns == 320_000_000


@pytest.mark.parametrize("speed", [1e200, -1e200, 1.7e154])
def test_an_ego_state_without_a_finite_roi_is_no_data_with_the_reason(monitor, speed):
    """Without an operating domain the ROI itself refuses the speed; the model car's domain (3 m/s) refuses it first."""
    text = (SPECS / "model_car.rv").read_text()
    bare = rvmon.compile(rvmon.parse_spec(text[: text.index("operating domain:")], "bare.rv"))
    for each, reason in ((bare, "no ROI for this ego state"), (monitor, "outside the operating domain (speed")):
        each.feed(ego(0.0, speed))
        each.feed(objects("camera", 0.01, obj("c1", 1.0, 0.0)))
        (v,) = each.feed(objects("lidar", 0.02, obj("l1", 1.5, 0.4, cls="car")))
        assert v.verdict.value == "no_data"
        assert reason in v.trace.error


def test_the_safe_zone_itself_refuses_non_finite_geometry(monitor):
    with pytest.raises(rvmon.monitor.safe_zone.RoiError, match="stopping distance is inf"):
        monitor.safe_zone.region(1e200, 0.0)


# --- time -------------------------------------------------------------------------------
EPOCH = 1_714_000_000 * NS


def _boundary_lines(lidar_ns: int, camera_ns: int, exact_decimal: bool) -> list[dict]:
    def when(ns: int) -> dict:
        if exact_decimal:
            from decimal import Decimal

            return {"t": Decimal(ns) / NS}
        return {"t_ns": ns}

    def strip(event: dict) -> dict:
        event = dict(event)
        del event["t"]
        return event

    return [
        strip(ego(0.0)) | when(lidar_ns - 10_000_000),
        strip(objects("lidar", 0.0, obj("l1", 1.2, 0.0))) | when(lidar_ns),
        strip(ego(0.0)) | when(camera_ns - 10_000_000),
        strip(objects("camera", 0.0, obj("c1", 1.2, 0.0))) | when(camera_ns),
    ]


@pytest.mark.parametrize("exact_decimal", [True, False], ids=["t decimal", "t_ns"])
@pytest.mark.parametrize(("gap_ns", "expected"), [(250_000_000, "no_data"), (249_999_999, "consistent")])
def test_staleness_is_exact_at_epoch_scale(monitor, exact_decimal, gap_ns, expected):
    lidar = EPOCH + 107_000_000
    records = [r for e in _boundary_lines(lidar, lidar + gap_ns, exact_decimal) for r in monitor.feed(e)]
    assert [r.verdict.value for r in records][-1] == expected


def test_json_lines_t_is_read_by_its_digits(tmp_path):
    """1714000000.107 and .357 are exactly 250 ms apart: stale, as the same drive near t = 0."""
    lines = [
        '{"kind":"ego","t":1714000000.100,"speed":0,"steering_angle":0}',
        '{"kind":"objects","source":"lidar","t":1714000000.107,"objects":[]}',
        '{"kind":"ego","t":1714000000.350,"speed":0,"steering_angle":0}',
        '{"kind":"objects","source":"camera","t":1714000000.357,"objects":[]}',
        '{"kind":"objects","source":"camera","t_ns":1714000000356999999,"objects":[]}',
    ]
    events = [rvmon.monitor.events.parse_event_json(line) for line in lines]
    assert events[1].t_ns == 1_714_000_000_107_000_000 and events[3].t_ns - events[1].t_ns == 250_000_000
    monitor = rvmon.compile(rvmon.load_spec(SPECS / "model_car.rv"))
    verdicts = [r for e in events[:4] for r in monitor.feed(e)]
    assert verdicts[-1].verdict.value == "no_data" and verdicts[-1].trace.stale[0].source == "lidar"
    with pytest.raises(EventRejected, match="time goes backwards"):
        monitor.feed(events[4])


def test_t_and_t_ns_must_agree():
    with pytest.raises(rvmon.EventError, match="disagree"):
        rvmon.monitor.events.parse_event_json('{"kind":"ego","t":1.0,"t_ns":1000002000,"speed":0,"steering_angle":0}')
    both = rvmon.monitor.events.parse_event_json('{"kind":"ego","t":1.0,"t_ns":1000000999,"speed":0,"steering_angle":0}')
    assert both.t_ns == 1_000_000_999


# --- records ----------------------------------------------------------------------------
def test_records_are_immutable_all_the_way_down(monitor):
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.01, obj("c1", 1.2, 0.0)))
    (v,) = monitor.feed(objects("lidar", 0.02, obj("l1", 1.2, 0.0)))
    with pytest.raises(AttributeError):
        v.trace.roi.clear.length = 99.0  # typed trace records are frozen
    with pytest.raises(AttributeError):
        v.trace.comparisons.append(None)  # and hold tuples
    with pytest.raises(TypeError):
        v.trigger["source"] = "radar"
    with pytest.raises(AttributeError, match="immutable"):
        v.verdict = rvmon.VerdictValue.CONSISTENT
    plain = v.to_dict()  # a plain copy, as written to JSON: changing it changes nothing else
    plain["trace"]["roi"]["clear"]["length"] = 99.0
    assert v.trace.roi.clear.length == 0.2 and v.to_dict()["trace"]["comparisons"][0]["sources"] == ["camera", "lidar"]
    (w,) = monitor.feed(objects("camera", 0.03, obj("c1", 1.2, 0.0)))
    assert w.trace.roi == v.trace.roi


def test_a_buffered_consumer_draws_what_each_verdict_was_computed_from(monitor, model_car_spec):
    monitor.feed(ego(0.0))
    monitor.feed(objects("camera", 0.01, obj("c1", 1.2, 0.0)))
    first = monitor.feed(objects("lidar", 0.02, obj("l1", 1.2, 0.0)))[0]
    monitor.feed(ego(0.03, speed=0.8, steering=0.3))
    monitor.feed(objects("camera", 0.04, obj("c7", 0.7, 0.3)))
    # drawn only now, after the monitor moved on
    scene = build_scene(first, model_car_spec.vehicle, ("camera", "lidar"))
    assert {(o.source, o.id, o.x) for o in scene.objects} == {("camera", "c1", 1.2), ("lidar", "l1", 1.2)}
    assert first.evaluated.ego.speed == 0.0 and first.evaluated.roi.stopping_distance == 0.0
    assert monitor.snapshot().ego.speed == 0.8


def test_an_explicit_id_equal_to_an_automatic_one_is_rejected(monitor):
    unnamed = {k: v for k, v in obj("x", 1.2, 0.0).items() if k != "id"}
    with pytest.raises(EventRejected, match="automatic id"):
        monitor.feed(objects("camera", 0.01, unnamed, obj("#0", 1.3, 0.0)))


# --- time in ROS 2 recordings and live ------------------------------------------------------
def _epoch_events(gap_ns: int) -> list:
    """The boundary drive with an ego state every 20 ms (the ROS ego state is assembled from two topics)."""
    from rvmon.monitor.events import EgoEvent, parse_event

    lidar = EPOCH + 107_000_000
    lines = [parse_event(e) for e in _boundary_lines(lidar, lidar + gap_ns, exact_decimal=False)]
    egos = [EgoEvent(t, 0.0, 0.0) for t in range(lines[0].t_ns, lidar + gap_ns, 20_000_000)]
    return sorted([e for e in lines if e.kind == "objects"] + egos, key=lambda e: (e.t_ns, e.kind == "objects"))


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
@pytest.mark.parametrize(("gap_ns", "expected"), [(250_000_000, "no_data"), (249_999_999, "consistent")])
def test_ros_recordings_keep_stamps_in_integer_nanoseconds(tmp_path, storage, gap_ns, expected):
    from .ros_helpers import bag, outgoing, run_recording

    records, summary = run_recording(bag(tmp_path, outgoing("", events=_epoch_events(gap_ns)), storage))
    assert summary.rejected == 0
    last = [r for r in records if isinstance(r, Verdict)][-1]
    assert last.verdict.value == expected, last.trace
    assert last.t_ns == EPOCH + 107_000_000 + gap_ns


@pytest.mark.parametrize(("gap_ns", "expected"), [(250_000_000, "no_data"), (249_999_999, "consistent")])
def test_live_sessions_keep_stamps_in_integer_nanoseconds(tmp_path, gap_ns, expected):
    from rvmon.io.ros.binding import load_binding
    from rvmon.io.ros.live import LiveSession, publication_key
    from rvmon.io.ros.types import build_typestore

    from .conftest import MODEL_CAR
    from .ros_helpers import BINDING, outgoing

    spec = rvmon.load_spec(MODEL_CAR)
    session = LiveSession(rvmon.compile(spec), spec, load_binding(BINDING))
    store = build_typestore()
    records = []
    for message in outgoing("", events=_epoch_events(gap_ns)):
        key = publication_key(0, message.topic, message.msgtype, store.hash_rihs01(message.msgtype))
        records += session.on_sample(key, message.data, message.log_ns)
    records += session.close()
    last = [r for r in records if isinstance(r, Verdict)][-1]
    assert last.verdict.value == expected and last.t_ns == EPOCH + 107_000_000 + gap_ns
