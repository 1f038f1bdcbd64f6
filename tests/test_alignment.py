"""Time alignment: lists moved from their stamps to the evaluation time by the ego motion."""

from __future__ import annotations

import math

import pytest

import rvmon
from rvmon.monitor.alignment import EgoHistory, Mover, Shift
from rvmon.monitor.events import EgoEvent

from .conftest import SPECS, passenger_car_birds_eye

CAR_TEXT = passenger_car_birds_eye()
ALIGNED = rvmon.parse_spec(CAR_TEXT, "passenger_car.rv")
UNALIGNED = rvmon.parse_spec(CAR_TEXT.replace("  lists are aligned to the evaluation time by the ego motion\n", ""), "unaligned.rv")


def history(states: list[tuple[float, float, float]], wheelbase: float = 2.9) -> EgoHistory:
    h = EgoHistory(10**9, wheelbase)
    for t, speed, steering in states:
        h.add(EgoEvent(round(t * 1e9), speed, steering))
    return h


def test_a_straight_drive_shifts_by_speed_times_gap():
    shift = history([(0.0, 20.0, 0.0)]).shift(0, 100_000_000)
    assert (shift.gap_ns, shift.dx, shift.dy, shift.dyaw) == (100_000_000, pytest.approx(2.0), 0.0, 0.0)


def test_a_turn_follows_the_bicycle_model_and_composes_over_ego_states():
    steering = 0.05
    w = 15.0 * math.tan(steering) / 2.9
    one = history([(0.0, 15.0, steering)]).shift(0, 200_000_000)
    many = history([(k * 0.02, 15.0, steering) for k in range(10)]).shift(0, 200_000_000)
    turn = w * 0.2
    assert one.dyaw == pytest.approx(turn) and many.dyaw == pytest.approx(turn)
    assert (many.dx, many.dy) == (pytest.approx(15 / w * math.sin(turn)), pytest.approx(15 / w * (1 - math.cos(turn))))
    assert (one.dx, one.dy) == (pytest.approx(many.dx), pytest.approx(many.dy))


def test_a_measured_yaw_rate_wins_over_the_steering_angle():
    h = EgoHistory(10**9, 2.9)
    h.add(EgoEvent(0, 10.0, 0.3, 0.0, 0.0))
    assert h.shift(0, 10**8).dyaw == 0.0


def test_a_static_object_is_seen_where_the_moved_vehicle_sees_it():
    row = (30.0, 30.0, 1.0, 0.5, 1.7, 0.9)
    distance, x, y, *_ = Mover(Shift(100_000_000, 2.0, 0.0, 0.0)).move(row, None, None, False)
    assert (x, y, distance) == (pytest.approx(28.0), pytest.approx(1.0), pytest.approx(math.hypot(28.0, 1.0)))
    distance, x, *_ = Mover(Shift(100_000_000, 2.0, 0.0, 0.0)).move(row, 15.0, None, True)  # moving at 15 m/s
    assert x == pytest.approx(29.5) and distance == pytest.approx(30.0 + math.hypot(29.5, 1.0) - math.hypot(30.0, 1.0))


def drive(*, vx: float | None = None, include_velocity: bool = True, seconds: float = 2.0) -> list[dict]:
    """The ego at 20 m/s; one road user starting 30 m ahead, static or moving at ``vx``; camera 30 Hz, lidar 10 Hz
    stamped 80 ms after the camera frames (so lists up to 100 ms apart are compared)."""
    speed = 20.0
    events: list[tuple[int, int, dict]] = []
    for k in range(int(seconds * 100)):  # ego 100 Hz
        t_ns = k * 10_000_000
        events.append((t_ns, 0, {"kind": "ego", "t_ns": t_ns, "speed": speed, "steering_angle": 0.0}))
    for source, period_ns, phase_ns in (("camera", 33_333_333, 0), ("lidar", 100_000_000, 80_000_000)):
        for k in range(int(seconds * 1e9 // period_ns)):
            t_ns = k * period_ns + phase_ns
            t = t_ns / 1e9
            x = 30.0 + ((vx or 0.0) - speed) * t  # relative to the moving vehicle
            obj = {"id": f"{source[0]}1", "class": "pedestrian" if vx is None else "car", "x": round(x, 6), "y": 0.3}
            obj |= {"width": 0.6 if vx is None else 1.8, "height": 1.7 if vx is None else 1.5, "confidence": 0.9}
            if vx is not None and include_velocity:
                obj |= {"vx": vx, "vy": 0.0}
            events.append((t_ns, 1, {"kind": "objects", "source": source, "t_ns": t_ns, "objects": [obj]}))
    events.sort(key=lambda e: (e[0], e[1]))
    return [e[2] for e in events]


def verdicts(spec, events) -> list[str]:
    monitor = rvmon.compile(spec)
    return [r.verdict.value for e in events for r in monitor.feed(e) if r.requirement == "SR-1"]


def test_a_static_pedestrian_ahead_at_20_m_s_is_red_unaligned_and_green_aligned():
    events = drive()
    unaligned, aligned = verdicts(UNALIGNED, events), verdicts(ALIGNED, events)
    assert "inconsistent" in unaligned
    assert set(aligned[3:]) == {"consistent"}, aligned  # after the start-up (no_data until both lists arrived)


def test_an_object_with_a_velocity_is_predicted_over_the_gap():
    assert set(verdicts(ALIGNED, drive(vx=15.0))[3:]) == {"consistent"}
    assert "inconsistent" in verdicts(ALIGNED, drive(vx=15.0, include_velocity=False))


def test_the_trace_states_the_gap_and_the_shift_and_staleness_stays_on_the_stamp():
    monitor = rvmon.compile(ALIGNED)
    records = [r for e in drive() for r in monitor.feed(e)]
    camera_triggered = [r for r in records if r.trigger["source"] == "camera" and r.verdict.value == "consistent"]
    lidar_input = next(i for i in camera_triggered[-1].trace.inputs if i.source == "lidar")
    assert lidar_input.aligned is not None
    assert lidar_input.aligned.dx == pytest.approx(20.0 * lidar_input.aligned.gap, abs=1e-6)
    assert lidar_input.aligned.gap == pytest.approx(lidar_input.age)
    camera_input = next(i for i in camera_triggered[-1].trace.inputs if i.source == "camera")
    assert camera_input.aligned is None  # the trigger is at the evaluation time
    # staleness: a lidar list 200 ms old is stale however it is moved
    monitor = rvmon.compile(ALIGNED)
    monitor.feed({"kind": "ego", "t": 0.0, "speed": 20.0, "steering_angle": 0.0})
    monitor.feed({"kind": "objects", "source": "lidar", "t": 0.0, "objects": []})
    monitor.feed({"kind": "ego", "t": 0.15, "speed": 20.0, "steering_angle": 0.0})
    (v,) = monitor.feed({"kind": "objects", "source": "camera", "t": 0.2, "objects": []})
    assert v.verdict.value == "no_data" and v.trace.stale[0].source == "lidar"


def test_the_clause_is_checked_and_described():
    text = CAR_TEXT.replace("ego motion\n", "ego motion\n  lists are aligned to the evaluation time by the ego motion\n")
    with pytest.raises(rvmon.SpecError, match="time alignment is declared twice"):
        rvmon.parse_spec(text, "twice.rv")
    from rvmon.views.describe import describe_spec

    assert "time alignment (line 14)" in describe_spec(ALIGNED)
    assert "time alignment" not in describe_spec(rvmon.load_spec(SPECS / "model_car.rv"))


def test_ego_and_object_velocities_are_validated():
    with pytest.raises(rvmon.EventError, match="yaw_rate"):
        rvmon.parse_event({"kind": "ego", "t": 0, "speed": 1.0, "steering_angle": 0.0, "yaw_rate": 50.0})
    obj = {"class": "car", "x": 1.0, "y": 0.0, "width": 1.0, "height": 1.0, "confidence": 0.9, "vx": "fast"}
    with pytest.raises(rvmon.EventError, match=r"objects\.0\.vx"):
        rvmon.parse_event({"kind": "objects", "source": "camera", "t": 0, "objects": [obj]})


def test_a_ros_yaw_rate_joins_the_ego_state_while_it_is_fresh():
    from rvmon.io.ros.convert import EgoPart
    from rvmon.io.ros.ego_state import EgoAssembler, EgoPending

    assembler = EgoAssembler(100_000_000)
    with pytest.raises(EgoPending):
        assembler.add(EgoPart(0, {"speed": 20.0, "yaw_rate": 0.1}))
    assert assembler.add(EgoPart(10_000_000, {"steering_angle": 0.02})).yaw_rate == 0.1
    assembler.add(EgoPart(90_000_000, {"speed": 20.0}))
    assert assembler.add(EgoPart(150_000_000, {"steering_angle": 0.02})).yaw_rate is None  # 150 ms old: not used
    with pytest.raises(rvmon.EventError, match="yaw_rate"):
        assembler.add(EgoPart(160_000_000, {"speed": 20.0, "yaw_rate": 99.0}))


def test_an_autoware_twist_is_turned_into_the_vehicle_frame():
    """Autoware's kinematics twist is in the object's own frame: an object heading left (yaw 90 deg) at
    10 m/s moves along +y."""
    from rvmon.io.ros.cdr_fast import object_velocity

    vx, vy = object_velocity(10.0, 0.0, 0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))
    assert (vx, vy) == (pytest.approx(0.0, abs=1e-12), pytest.approx(10.0))
