"""Live topics over Zenoh: keys as rmw_zenoh has them, online = offline, a silent stack goes black.

The end-to-end test publishes a shipped recording from a second process
(``rvmon publish``) on loopback, with multicast scouting off, and bounds every
process in time; the live monitor's records must equal the offline run's.
"""

from __future__ import annotations

import json
import socket
import subprocess

import pytest

from rvmon.dsl import SpecError, load_spec
from rvmon.io.ros.binding import load_binding
from rvmon.io.ros.live import LiveClock, LiveSession, demangle, mangle, parse_key, publication_key, topic_key
from rvmon.io.ros.recording import open_recording
from rvmon.io.ros.types import build_typestore
from rvmon.monitor.engine import compile_spec
from rvmon.monitor.records import Rejection, Verdict

from .conftest import MODEL_CAR
from .helpers import rvmon_cli, rvmon_exe
from .ros_helpers import BINDING, RECORDINGS, json_lines

DRIVE = RECORDINGS / "ts3_traffic_light_inside_roi.mcap"


def test_keys_follow_rmw_zenoh():
    assert mangle("autoware_perception_msgs/msg/DetectedObjects") == "autoware_perception_msgs::msg::dds_::DetectedObjects_"
    assert demangle("vision_msgs::msg::dds_::Detection3DArray_") == "vision_msgs/msg/Detection3DArray"
    key = publication_key(0, "/perception/lidar/objects", "autoware_perception_msgs/msg/DetectedObjects", "RIHS01_ab12")
    assert key == "0/perception/lidar/objects/autoware_perception_msgs::msg::dds_::DetectedObjects_/RIHS01_ab12"
    assert parse_key(key) == (0, "/perception/lidar/objects", "autoware_perception_msgs/msg/DetectedObjects")
    assert topic_key(3, "/perception/lidar/objects", None) == "3/perception/lidar/objects/*/**"
    assert parse_key("@ros2_lv/0/whatever") is None


def _session() -> LiveSession:
    spec = load_spec(MODEL_CAR)
    return LiveSession(compile_spec(spec), spec, load_binding(BINDING))


def _samples(path=DRIVE):
    """(key, payload, log time) of a recording, keyed as a publisher under rmw_zenoh would."""
    recording = open_recording(path)
    store = build_typestore(recording.definitions)
    for raw in recording.messages(set(recording.topics)):
        msgtype = recording.topics[raw.topic]
        yield publication_key(0, raw.topic, msgtype, store.hash_rihs01(msgtype)), bytes(raw.data), raw.log_ns


def _in_arrival_order(session: LiveSession, samples) -> list:
    """Deterministic: each sample arrives at its log time, a timer tick every 10 ms of log time, no network."""
    records, next_tick = [], None
    for key, payload, log_ns in samples:
        while next_tick is not None and next_tick < log_ns:
            records += session.on_timer(next_tick)
            next_tick += 10_000_000
        records += session.on_sample(key, payload, log_ns)
        next_tick = next_tick or log_ns
    return records + session.close()


def test_a_session_fed_in_arrival_order_with_timer_ticks_agrees_with_the_offline_run(tmp_path):
    session = _session()
    records = _in_arrival_order(session, _samples())
    offline = tmp_path / "offline.jsonl"
    assert rvmon_cli("run", str(MODEL_CAR), str(DRIVE), "-o", str(offline)).returncode == 0
    online = [r.to_dict() for r in records if not r.trigger.get("timer")]
    assert online == json_lines(offline)
    assert session.summary.rejected == 0 and session.summary.lines == 700


def test_silence_is_noticed_by_the_timer_even_with_nothing_arriving():
    session = _session()
    samples = list(_samples())
    cut = next(k for k, (_, _, log_ns) in enumerate(samples) if log_ns > 2_000_000_000)
    last_log = 0
    for key, payload, log_ns in samples[:cut]:
        session.on_sample(key, payload, log_ns)
        last_log = log_ns
    # the stack falls silent: only the timer runs, every 10 ms of wall time
    black = []
    for k in range(1, 40):
        black += [r for r in session.on_timer(last_log + k * 10_000_000) if isinstance(r, Verdict) and r.trigger.get("timer")]
        if black:
            break
    [verdict] = black
    assert verdict.verdict.value == "no_data" and verdict.trigger == {"timer": True}
    assert [s.source for s in verdict.trace.stale] == ["camera"]  # the camera is the first to go stale (100 ms)
    # wall-clock delay after the last arrival: within staleness limit + reorder window + one timer period (+ latencies)
    assert k * 10 <= 100 + 50 + 10


def test_before_anything_arrives_the_monitor_ticks_from_the_start_of_monitoring():
    """System clock: sensing time is the wall clock until a message says otherwise; the first
    tick whose commit point (clock - reorder window) reaches the start says no_data, once."""
    session = _session()
    session.start(1_000_000_000)
    assert session.on_timer(1_040_000_000) == []  # the 50 ms window still covers the start
    [first] = session.on_timer(1_050_000_000)
    assert first.verdict.value == "no_data" and first.trigger == {"timer": True} and first.t == 1.0
    assert first.trace.missing == ("camera", "lidar", "ego")
    assert session.on_timer(1_060_000_000) == []


def test_with_a_publisher_clock_nothing_is_said_before_the_first_message():
    spec = load_spec(MODEL_CAR)
    session = LiveSession(compile_spec(spec), spec, load_binding(BINDING), clock="publisher")
    assert session.on_timer(1_000_000_000) == [] and session.on_timer(9_000_000_000) == []
    records = _in_arrival_order(session, (sample for sample in _samples()))
    assert session.start_ns is not None and session.summary.rejected == 0
    assert records and records[0].t * 1e9 >= session.start_ns - 50_000_000


def _modes_session(**options) -> LiveSession:
    spec = load_spec(MODEL_CAR.parent / "model_car_modes.rv")
    return LiveSession(compile_spec(spec), spec, load_binding(BINDING), **options)


def _restamped(samples, k: int, seconds: int):
    """The samples with the k-th lidar list's header.stamp.sec moved by ``seconds`` (CDR little endian, after the 4-byte header)."""
    out, seen = [], 0
    for key, payload, log_ns in samples:
        if "/perception/lidar/objects/" in key:
            if seen == k:
                sec = int.from_bytes(payload[4:8], "little", signed=True) + seconds
                payload = payload[:4] + sec.to_bytes(4, "little", signed=True) + payload[8:]
            seen += 1
        out.append((key, payload, log_ns))
    return out


def test_a_stamp_far_ahead_is_rejected_and_moves_nothing(tmp_path):
    """One lidar list stamped +1000 s: rejected with its reason, the clock does not move, every other
    message is evaluated as without it and Mode Control stays nominal."""
    clean = [r.to_dict() for r in _in_arrival_order(_modes_session(), _samples())]
    session = _modes_session()
    records = [r.to_dict() for r in _in_arrival_order(session, _restamped(list(_samples()), 20, 1000))]
    [rejection] = [r for r in records if r["kind"] == "rejected"]
    assert "s ahead of the live clock (more than the bound of 1.05 s, --stamp-bound)" in rejection["reason"]
    assert "the clock does not move" in rejection["reason"] and rejection["at"]["topic"] == "/perception/lidar/objects"
    assert session.summary.rejected == 1 and session.summary.accepted == 699
    assert session.monitor.mode == "nominal" and not [r for r in records if r["kind"] == "mode"]

    # the verdicts are those of the clean run without the four that list triggered
    def brief(rs):
        return [(r["kind"], r["t"], r.get("requirement"), r.get("verdict"), r.get("to")) for r in rs if r["kind"] != "rejected"]

    index = records.index(rejection)
    t_list = clean[index]["t"]
    assert brief(records) == brief(clean[:index] + [r for r in clean[index:] if r["t"] != t_list])


def test_the_stamp_bound_can_be_set():
    session = _modes_session(stamp_bound_ns=5_000_000)  # 5 ms: the model car's delivery delays exceed it
    rejections = [r for r in _in_arrival_order(session, _samples()) if isinstance(r, Rejection)]
    assert rejections and session.summary.rejected == len(rejections)
    assert "behind the live clock (more than the bound of 0.005 s, --stamp-bound)" in rejections[0].reason
    assert "was delayed that long" in rejections[0].reason


def test_a_publisher_that_restarts_from_stamp_0_is_named_and_the_clock_holds():
    session = _modes_session(clock="publisher")
    samples = list(_samples())
    records = _in_arrival_order(session, samples)
    again = [(key, payload, log_ns + samples[-1][2] + 1_000_000_000) for key, payload, log_ns in samples]
    later = [r for r in _in_arrival_order(session, again) if isinstance(r, Rejection)]
    assert len(later) == 700 and session.summary.accepted == 700
    assert all("behind the live clock" in r.reason and "the publisher restarted" in r.reason for r in later)
    assert "restart rvmon live to follow it" in later[0].reason
    assert not [r for r in records if isinstance(r, Rejection)]


def test_a_replay_on_the_system_clock_points_at_the_publisher_clock():
    session = _session()
    session.start(100_000_000_000)  # monitoring started at 100 s of wall time; the recording's stamps start at 0
    shifted = [(key, payload, log_ns + 100_000_000_000) for key, payload, log_ns in _samples()]
    rejections = [r for r in _in_arrival_order(session, shifted) if isinstance(r, Rejection)]
    assert len(rejections) == 700 and "use --clock publisher" in rejections[0].reason


def test_the_live_clock_follows_the_smallest_delay_of_the_last_second():
    clock = LiveClock("system")
    assert clock.now(5) == 5  # before any message: the wall clock
    clock.observe(1_000, 1_100)  # delay 100 ns
    clock.observe(2_000, 2_300)
    assert clock.offset_ns == -100
    clock.observe(2_000_000_000, 2_000_000_500)  # a second later the 100 ns delay has left the span
    assert clock.offset_ns == -500
    assert LiveClock("publisher").now(5) is None


def test_samples_on_other_keys_are_ignored_and_counted():
    session = _session()
    assert session.on_sample("0/rosout/rcl_interfaces::msg::dds_::Log_/RIHS01_x", b"", 1) == []
    assert session.on_sample("@ros2_lv/0/liveliness", b"", 2) == []
    assert session.ignored == 2 and session.received == 0


def _without_lines(node):
    if isinstance(node, dict):
        return {k: _without_lines(v) for k, v in node.items() if k != "line"}
    if isinstance(node, list):
        return [_without_lines(v) for v in node]
    return node


def _wide(tmp_path, text: str | None = None):
    """The binding with a 500 ms reorder window: live tests run on loaded machines, where delivery
    jitter exceeds the model car's 50 ms; the window changes nothing when nothing is late."""
    path = tmp_path / "wide.binding.yaml"
    path.write_text((text or BINDING.read_text()).replace("reorder window: 50 ms", "reorder window: 500 ms"))
    return path


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_end_to_end_over_zenoh_on_loopback(tmp_path):
    import zenoh

    from rvmon.io.ros.live import zenoh_config

    endpoint, verdict_endpoint = f"tcp/127.0.0.1:{_free_port()}", f"tcp/127.0.0.1:{_free_port()}"
    received: list[tuple[str, dict]] = []
    observer = zenoh.open(zenoh_config([], [verdict_endpoint]))  # where rvmon's verdicts are watched
    observer.declare_subscriber("rvmon/**", lambda sample: received.append((str(sample.key_expr), json.loads(sample.payload.to_bytes()))))
    publisher = subprocess.Popen(
        [rvmon_exe(), "publish", str(MODEL_CAR), str(DRIVE), "--listen", endpoint, "--wait", "20"], stderr=subprocess.PIPE, text=True
    )
    try:
        live_out = tmp_path / "live.jsonl"
        live = rvmon_cli(
            "live", str(MODEL_CAR), "--connect", endpoint, "--connect", verdict_endpoint, "-b", str(_wide(tmp_path)),
            "-o", str(live_out), "--stop-after-silence", "1.5", "--duration", "40", "--clock", "publisher",
        )  # fmt: skip
        _, published = publisher.communicate(timeout=30)
    finally:
        publisher.kill()
        observer.close()
    assert publisher.returncode == 0 and "published 700 messages" in published, published
    assert live.returncode == 0, live.stderr
    assert "700 messages: 700 accepted" in live.stderr
    offline = tmp_path / "offline.jsonl"
    assert rvmon_cli("run", str(MODEL_CAR), str(DRIVE), "-o", str(offline)).returncode == 0
    records = json_lines(live_out)
    # equal but for arrival positions: samples of different topics published within microseconds
    # of each other may arrive in either order (Zenoh orders per publisher, not across them)
    online = [_without_lines(r) for r in records if not r["trigger"].get("timer")]
    assert online == [_without_lines(r) for r in json_lines(offline)]
    # the publisher stopped: the timer said no_data, stamped after the last list
    timer = [r for r in records if r["trigger"].get("timer") and r["t"] > 4.9]
    assert timer and timer[-1]["verdict"] == "no_data" and timer[-1]["trace"]["stale"]
    assert timer[-1]["t"] < 5.3
    # every record was also published on its own key, as JSON (the one said before anything
    # arrived may precede the observer's link: Zenoh keeps no history)
    published = [record for _, record in received]
    assert {key for key, _ in received} == {"rvmon/verdicts/SR-1"}
    assert len(published) >= len(records) - 1 and published == records[len(records) - len(published) :]


def test_bridge_keys_are_topic_names_and_need_typed_bindings(tmp_path):
    spec = load_spec(MODEL_CAR)
    text = BINDING.read_text().replace(
        "    source: lidar                 #", "    source: lidar\n    type: autoware_perception_msgs/msg/DetectedObjects  #"
    )
    typed = tmp_path / "typed.yaml"
    typed.write_text(text)
    session = LiveSession(compile_spec(spec), spec, load_binding(typed), key_style="bridge", key_prefix="car1")
    assert "car1/perception/lidar/objects" in session.subscriptions()
    samples = list(_samples(RECORDINGS / "ts2_pedestrian_inside_roi.mcap"))
    records = []
    for key, payload, log_ns in samples:
        records += session.on_sample("car1/" + parse_key(key)[1].strip("/"), payload, log_ns)
    records += session.close()
    assert session.summary.lines == 700 and session.summary.rejected == 0
    assert {r.verdict.value for r in records if isinstance(r, Verdict)} == {"inconsistent", "no_data"}
    with pytest.raises(SpecError, match="needs 'type:' with bridge keys"):
        LiveSession(compile_spec(spec), spec, load_binding(BINDING), key_style="bridge")


def test_an_unknown_live_type_is_named_before_any_work(tmp_path):
    spec = load_spec(MODEL_CAR)
    path = tmp_path / "b.yaml"
    path.write_text(BINDING.read_text().replace("type: vision_msgs/msg/Detection3DArray", "type: my_msgs/msg/Blobs"))
    with pytest.raises(SpecError) as caught:
        LiveSession(compile_spec(spec), spec, load_binding(path))
    assert "b.yaml:7:3: error: unknown message type my_msgs/msg/Blobs on /perception/camera/detections" in caught.value.render()


def test_live_with_nothing_arriving_says_no_data_and_stops_on_time(tmp_path):
    out = tmp_path / "live.jsonl"
    result = rvmon_cli("live", str(MODEL_CAR), "--listen", f"tcp/127.0.0.1:{_free_port()}", "--duration", "0.5", "-o", str(out))
    assert result.returncode == 0, result.stderr
    [record] = json_lines(out)
    assert record["verdict"] == "no_data" and record["trigger"] == {"timer": True}
    assert record["trace"]["missing"] == ["camera", "lidar", "ego"]
    assert "0 messages" in result.stderr


def test_live_with_no_publisher_at_all_escalates_from_the_first_instant(tmp_path):
    """No publisher: every requirement reports on the first tick, SR-3 is violated 300 ms later and Mode
    Control reaches minimal risk within 300 ms + one tick + the reorder window of the start, in sensing
    time (t, the wall clock here) and as seen by a Zenoh subscriber on rvmon/modes."""
    import time

    import zenoh

    from rvmon.io.ros.live import zenoh_config

    verdict_endpoint = f"tcp/127.0.0.1:{_free_port()}"
    arrivals: list[tuple[int, dict]] = []
    observer = zenoh.open(zenoh_config([], [verdict_endpoint]))
    observer.declare_subscriber("rvmon/modes", lambda sample: arrivals.append((time.time_ns(), json.loads(sample.payload.to_bytes()))))
    try:
        out = tmp_path / "live.jsonl"
        result = rvmon_cli(
            "live", str(MODEL_CAR.parent / "model_car_modes.rv"), "-b", str(BINDING), "--connect", verdict_endpoint,
            "--period", "0.01", "--duration", "1.5", "-o", str(out),
        )  # fmt: skip
    finally:
        observer.close()
    assert result.returncode == 0, result.stderr
    records = json_lines(out)
    first = records[0]["t"]
    assert {r["requirement"] for r in records if r["kind"] == "verdict" and r["t"] == first} == {"SR-1", "SR-2", "SR-3", "SR-4"}
    [violated] = [r for r in records if r.get("requirement") == "SR-3" and r["verdict"] == "violated"]
    [mode] = [r for r in records if r["kind"] == "mode"]
    assert mode["to"] == "minimal risk" and mode["because"]["requirement"] == "SR-3" and mode["t"] == violated["t"]
    # the first tick is at most one period after the start (its commit point reached the start)
    assert 0.3 < mode["t"] - first <= 0.3 + 0.01 + 0.005
    # seen on the wire at most the reorder window (50 ms) after its sensing time (plus scheduling slack)
    [(seen_ns, published)] = arrivals
    assert published == mode and 0.05 <= seen_ns / 1e9 - mode["t"] < 0.05 + 0.1
    assert "final mode: minimal risk" in result.stderr


def _started(args, *, ready: str = "nothing has arrived"):
    """A live rvmon process, once it says (on stderr) that its loop runs."""
    process = subprocess.Popen([rvmon_exe(), *args], stderr=subprocess.PIPE, text=True)
    line = process.stderr.readline()
    assert ready in line, line
    return process


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_is_the_normal_stop_with_the_summary(tmp_path, name):
    import signal

    out = tmp_path / "live.jsonl"
    live = _started(["live", str(MODEL_CAR), "--listen", f"tcp/127.0.0.1:{_free_port()}", "--warn-after", "0.05", "-o", str(out)])
    try:
        live.send_signal(getattr(signal, name))
        rest = live.communicate(timeout=20)[1]
    finally:
        live.kill()
    assert live.returncode == 0, rest
    assert "0 messages: 0 accepted" in rest and f"stopped by {name}" in rest and "Traceback" not in rest
    assert json_lines(out)[0]["verdict"] == "no_data"  # the output was completed, not dropped


def test_a_port_in_use_or_a_bad_endpoint_is_one_line_and_exit_1():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        for where in (["--listen", f"tcp/127.0.0.1:{port}"], ["--connect", "nonsense/127.0.0.1:1"]):
            result = rvmon_cli("live", str(MODEL_CAR), *where, "--duration", "0.5")
            assert result.returncode == 1, result.stderr
            [line] = result.stderr.splitlines()
            assert line.startswith("rvmon: cannot open the Zenoh session: ") and "ZError" not in line and ".rs:" not in line
            assert "Address already in use" in line if "--listen" in where else "nonsense" in line


def test_live_needs_an_endpoint():
    result = rvmon_cli("live", str(MODEL_CAR))
    assert result.returncode == 2 and "--connect" in result.stderr


def test_end_to_end_with_bridge_keys(tmp_path):
    """A DDS stack behind zenoh-bridge-ros2dds: keys are topic names under a namespace, types from the binding."""
    binding = _wide(
        tmp_path,
        BINDING.read_text().replace(
            "    source: lidar                 #", "    source: lidar\n    type: autoware_perception_msgs/msg/DetectedObjects  #"
        ),
    )
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    drive = RECORDINGS / "ts2_pedestrian_inside_roi.mcap"
    publisher = subprocess.Popen(
        [rvmon_exe(), "publish", str(MODEL_CAR), str(drive), "-b", str(binding), "--listen", endpoint, "--wait", "20",
         "--key-style", "bridge", "--key-prefix", "car1"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        out = tmp_path / "live.jsonl"
        live = rvmon_cli(
            "live", str(MODEL_CAR), "-b", str(binding), "--connect", endpoint, "--key-style", "bridge", "--key-prefix", "car1",
            "-o", str(out), "--stop-after-silence", "1.5", "--duration", "40", "--clock", "publisher",
        )  # fmt: skip
        publisher.communicate(timeout=30)
    finally:
        publisher.kill()
    assert live.returncode == 0, live.stderr
    assert "700 messages: 700 accepted" in live.stderr
    offline = tmp_path / "offline.jsonl"
    assert rvmon_cli("run", str(MODEL_CAR), str(drive), "-o", str(offline)).returncode == 0
    online = [_without_lines(r) for r in json_lines(out) if not r["trigger"].get("timer")]
    assert online == [_without_lines(r) for r in json_lines(offline)]


def test_live_mode_control_reacts_to_a_stopped_publisher_on_timer_ticks(tmp_path):
    """The publisher stops: with ticks every 20 ms, SR-3 (lidar silent > 300 ms) takes the
    vehicle to minimal risk within 300 ms + one tick of the last lidar list (plus scheduling slack)."""
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    publisher = subprocess.Popen(
        [rvmon_exe(), "publish", str(MODEL_CAR), str(DRIVE), "--listen", endpoint, "--wait", "20"], stderr=subprocess.PIPE, text=True
    )
    try:
        live_out = tmp_path / "live.jsonl"
        live = rvmon_cli(
            "live", str(MODEL_CAR.parent / "model_car_modes.rv"), "--binding", str(_wide(tmp_path)), "--connect", endpoint,
            "-o", str(live_out), "--period", "0.02", "--stop-after-silence", "2.0", "--duration", "40", "--clock", "publisher",
        )  # fmt: skip
        publisher.communicate(timeout=30)
    finally:
        publisher.kill()
    assert live.returncode == 0, live.stderr
    records = json_lines(live_out)
    last_lidar = max(r["t"] for r in records if r["kind"] == "verdict" and r["trigger"].get("source") == "lidar")
    changes = [r for r in records if r["kind"] == "mode"]
    assert [c["to"] for c in changes] == ["minimal risk"], changes
    assert changes[0]["because"]["requirement"] == "SR-3"
    assert 0.3 < changes[0]["t"] - last_lidar <= 0.3 + 0.02 + 0.03


def test_live_with_nothing_reachable_warns_and_require_data_fails():
    result = rvmon_cli(
        "live", str(MODEL_CAR), "--connect", f"tcp/127.0.0.1:{_free_port()}", "--duration", "1.0", "--warn-after", "0.3", "--require-data"
    )
    assert result.returncode == 1, result.stderr
    assert "warning: nothing has arrived after 0.3 s" in result.stderr
    assert "--require-data" in result.stderr


def test_publish_says_when_no_subscriber_matched():
    result = rvmon_cli("publish", str(MODEL_CAR), str(DRIVE), "--listen", f"tcp/127.0.0.1:{_free_port()}", "--wait", "0.3", "--rate", "50")
    assert result.returncode == 0, result.stderr
    assert "warning: no subscriber matched" in result.stderr and "published 700 messages" in result.stderr


def test_a_wide_reorder_window_is_not_taken_for_silence_at_start_up(tmp_path):
    """The window holds the first messages for 500 ms: the monitor starts with the first released
    input, so SR-3 (lidar silent > 300 ms) does not fire while the window fills."""
    spec = load_spec(MODEL_CAR.parent / "model_car_modes.rv")
    session = LiveSession(compile_spec(spec), spec, load_binding(_wide(tmp_path)))
    records = _in_arrival_order(session, _samples())
    assert not [r for r in records if r.__class__.__name__ == "ModeChange"]
    assert session.monitor.mode == "nominal"
