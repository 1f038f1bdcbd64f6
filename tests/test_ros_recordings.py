"""ROS 2 recordings in: both message types, both storage formats, time and frames, bad recordings."""

from __future__ import annotations

import dataclasses
import math
import sqlite3

import msgspec
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from rvmon.dsl import SpecError
from rvmon.io.ros.binding import parse_binding
from rvmon.io.ros.convert import AUTOWARE_OBJECTS, VISION_DETECTIONS, decoder_for
from rvmon.io.ros.encode import Outgoing, autoware_objects, vision_detections
from rvmon.io.ros.types import build_typestore
from rvmon.monitor.events import DetectedObject, ObjectsEvent
from rvmon.monitor.records import Verdict

from .helpers import rvmon_cli
from .ros_helpers import (
    BINDING,
    CAMERA,
    LIDAR,
    RECORDINGS,
    SCENARIOS,
    bag,
    bag_with_stores,
    events_of,
    outgoing,
    rejections,
    run_jsonl,
    run_recording,
    verdicts,
    write_binding,
)

SHIPPED = ["ts1_pedestrian_outside_roi", "ts2_pedestrian_inside_roi", "ts3_traffic_light_inside_roi", "moving_vehicle"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_recording_gives_the_verdicts_of_its_json_lines_log(name):
    records, summary = run_recording(RECORDINGS / f"{name}.mcap")
    expected = verdicts(run_jsonl(SCENARIOS / f"{name}.jsonl"))
    assert verdicts(records) == expected
    assert summary.rejected == 0 and summary.lines == summary.accepted
    assert {v for _, _, v in expected} >= {"consistent"} or name.startswith("ts2")


def test_the_moving_drive_finds_the_lidar_miss():
    records, _ = run_recording(RECORDINGS / "moving_vehicle.mcap")
    red = [t for t, _, v in verdicts(records) if v == "inconsistent"]
    assert red and 1.2 <= min(red) < 1.25 and max(red) < 1.65  # the lidar misses the pedestrian 1.2-1.6 s


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
@pytest.mark.parametrize("lidar_type", ["autoware", "vision"])
def test_rosbag2_directories_of_both_storages_and_both_message_types(tmp_path, storage, lidar_type):
    lidar = LIDAR if lidar_type == "autoware" else dataclasses.replace(LIDAR, msgtype=VISION_DETECTIONS)
    path = bag(tmp_path, outgoing("ts2_pedestrian_inside_roi", lidar=lidar), storage)
    assert (path / "metadata.yaml").is_file()
    records, summary = run_recording(path)
    assert verdicts(records) == verdicts(run_jsonl(SCENARIOS / "ts2_pedestrian_inside_roi.jsonl"))
    assert summary.lines == 700 and summary.rejected == 0


def test_an_independent_cdr_decoder_reads_what_rvmon_reads():
    """mcap-ros2-support decodes the shipped recording; its fields are the scenario's."""
    truth = [e for e in events_of("ts2_pedestrian_inside_roi") if isinstance(e, ObjectsEvent) and e.source == "lidar"]
    decoded = []
    with open(RECORDINGS / "ts2_pedestrian_inside_roi.mcap", "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=["/perception/lidar/objects"]):
            assert channel.topic == "/perception/lidar/objects"
            decoded.append(msg)
    assert len(decoded) == len(truth)
    for msg, event in zip(decoded, truth, strict=True):
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == event.t_ns
        for o, want in zip(msg.objects, event.objects, strict=True):
            assert o.kinematics.pose_with_covariance.pose.position.x == want.x
            assert o.shape.dimensions.y == want.width and o.shape.dimensions.z == want.height
            assert o.classification[0].label == 7  # PEDESTRIAN
            assert math.isclose(o.classification[0].probability, want.confidence, rel_tol=1e-6)  # float32


# time ------------------------------------------------------------------------------------------


def _shuffled_log_times(messages: list[Outgoing], late: dict[int, int]) -> list[Outgoing]:
    """Delay some messages' delivery (index -> extra ns) and re-sort by log time, as a recorder would."""
    moved = [dataclasses.replace(m, log_ns=m.log_ns + late.get(k, 0)) for k, m in enumerate(messages)]
    return sorted(moved, key=lambda m: m.log_ns)


def test_sensing_time_is_the_stamp_not_the_log_time(tmp_path):
    # every message delivered a further 0-8 ms late (latency spread 46 ms): the 50 ms window restores stamp order
    messages = outgoing("ts1_pedestrian_outside_roi")
    jitter = {k: (k * 7919 % 9) * 1_000_000 for k in range(len(messages))}
    records, summary = run_recording(bag(tmp_path, _shuffled_log_times(messages, jitter)))
    assert summary.rejected == 0
    assert verdicts(records) == verdicts(run_jsonl(SCENARIOS / "ts1_pedestrian_outside_roi.jsonl"))


def test_a_message_later_than_the_reorder_window_is_rejected_and_counted(tmp_path):
    messages = outgoing("ts1_pedestrian_outside_roi")
    lidar = [k for k, m in enumerate(messages) if m.topic == LIDAR.topic]
    late = {lidar[10]: 300_000_000}  # delivered 300 ms late: far outside the 50 ms window
    records, summary = run_recording(bag(tmp_path, _shuffled_log_times(messages, late)))
    [rejected] = rejections(records)
    assert rejected.reason.startswith("out of order:") and "reorder window 50 ms" in rejected.reason
    assert rejected.at["topic"] == LIDAR.topic and "stamp" in rejected.at
    assert summary.rejected == 1 and summary.lines == summary.accepted + summary.rejected == 700


def test_a_zero_reorder_window_rejects_every_overtaken_message(tmp_path):
    text = BINDING.read_text().replace("reorder window: 50 ms", "reorder window: 0 ms")
    records, summary = run_recording(bag(tmp_path, outgoing("ts1_pedestrian_outside_roi")), write_binding(tmp_path, text))
    assert summary.rejected > 0 and all(r.reason.startswith("out of order") for r in rejections(records))
    assert summary.lines == summary.accepted + summary.rejected


# frames ----------------------------------------------------------------------------------------


def test_objects_in_a_frame_without_transform_are_rejected_and_never_consistent(tmp_path):
    text = BINDING.read_text().split("transforms:")[0]
    records, summary = run_recording(bag(tmp_path, outgoing("ts1_pedestrian_outside_roi")), write_binding(tmp_path, text))
    camera = [r for r in rejections(records) if r.at["topic"] == CAMERA.topic]
    assert len(camera) == 150 == summary.rejected
    assert "frame 'camera_link', not the vehicle frame 'base_link'" in camera[0].reason
    assert "transforms:" in camera[0].reason
    assert {v for _, _, v in verdicts(records)} == {"no_data"}


def test_a_static_transform_moves_objects_into_the_vehicle_frame():
    # a camera 0.25 m ahead of the rear axle, turned 90 degrees left: 1 m along its x is 1 m to the left
    event = ObjectsEvent("camera", 500_000_000, [DetectedObject("pedestrian", 1.0, 0.0, 0.3, 0.9, 0.8)], 0)
    store = build_typestore()
    data = store.serialize_cdr(vision_detections(store, event, "camera_link"), VISION_DETECTIONS)
    loaded = parse_binding("topics: {/c: {source: camera}}\ntransforms:\n  camera_link: {x: 0.25 m, y: 0 m, yaw: 90 deg}\n")
    part = decoder_for(loaded.binding.topics["/c"], VISION_DETECTIONS, loaded.binding, store)(data, 0)
    [o] = part.event.objects
    assert math.isclose(o.x, 0.25, abs_tol=1e-12) and math.isclose(o.y, 1.0)


# bindings --------------------------------------------------------------------------------------


def _binding_error(tmp_path, text: str, recording=None) -> str:
    path = write_binding(tmp_path, text)
    with pytest.raises(SpecError) as caught:
        run_recording(recording or RECORDINGS / "ts1_pedestrian_outside_roi.mcap", path)
    return caught.value.render()


def test_a_topic_missing_from_the_recording_is_named_before_any_work(tmp_path):
    text = BINDING.read_text().replace("/perception/lidar/objects:", "/perception/lidar/objekts:")
    message = _binding_error(tmp_path, text)
    assert "binding.yaml:10:3: error: topic /perception/lidar/objekts is not in the recording" in message
    assert "expected: one of its topics: /localization/kinematic_state, /perception/camera/detections" in message


def test_a_wrong_type_is_named(tmp_path):
    text = BINDING.read_text().replace("type: nav_msgs/msg/Odometry", "type: geometry_msgs/msg/TwistStamped")
    message = _binding_error(tmp_path, text)
    assert "topic /localization/kinematic_state carries nav_msgs/msg/Odometry, not geometry_msgs/msg/TwistStamped" in message
    assert ":14:11:" in message  # the 'type:' value


def test_a_missing_field_is_named(tmp_path):
    text = BINDING.read_text().replace(
        "    type: nav_msgs/msg/Odometry", "    type: nav_msgs/msg/Odometry\n    fields: {speed: twist.twist.linear.u}"
    )
    assert "nav_msgs/msg/Odometry has no field speed (twist.twist.linear.u)" in _binding_error(tmp_path, text)


def test_an_object_topic_of_a_type_rvmon_cannot_read_is_named(tmp_path):
    text = BINDING.read_text().replace("source: ego\n    type: nav_msgs/msg/Odometry", "source: camera\n    type: nav_msgs/msg/Odometry")
    message = _binding_error(tmp_path, text)
    assert "nav_msgs/msg/Odometry on /localization/kinematic_state is not an object list rvmon reads" in message


def test_binding_structure_errors_are_located(tmp_path):
    cases = {
        "reorder window: 50\ntopics: {/a: {source: camera}}\n": ("1:17", "a time needs its unit: write '50 ms'"),
        "reorder window: 50 km\ntopics: {/a: {source: camera}}\n": ("1:17", "wrong unit 'km'"),
        "topics: {/a: {source: camera, colour: red}}\n": ("1:31", "unknown key 'colour'"),
        "vehicle frame: base_link\n": ("1:1", "'topics' is missing"),
        "topics: [1, 2\n": ("2:1", "not valid YAML"),
        "topics:\n  /a: {source: camera}\n  /a: {source: lidar}\n": ("3:3", "duplicate key '/a' (first given on line 2)"),
        "topics: {/a: {source: camera, source: lidar}}\n": ("1:31", "duplicate key 'source' (first given on line 1)"),
    }
    for text, (position, message) in cases.items():
        with pytest.raises(SpecError) as caught:
            parse_binding(text, "b.yaml")
        rendered = caught.value.render()
        assert f"b.yaml:{position}:" in rendered and message in rendered, rendered


def test_the_binding_must_feed_every_spec_source(tmp_path):
    text = "topics:\n  /c: {source: camera}\n  /x: {source: radar}\n"
    message = _binding_error(tmp_path, text)
    assert "topic /x feeds 'radar', which the spec does not declare" in message
    assert "no topic feeds the spec's source 'lidar'" in message and "no topic feeds the spec's source 'ego'" in message


def test_yaml_is_data_never_code(tmp_path):
    with pytest.raises(SpecError) as caught:
        parse_binding("topics: !!python/object/apply:os.system ['echo pwned']\n", "b.yaml")
    assert "b.yaml:1:9" in caught.value.render()


# bad recordings --------------------------------------------------------------------------------


def test_a_truncated_mcap_is_evaluated_up_to_the_damage(tmp_path):
    data = (RECORDINGS / "ts2_pedestrian_inside_roi.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    records, summary = run_recording(cut)
    damage = rejections(records)[-1]
    assert damage.reason.startswith("recording damaged after message") and "byte" in damage.at["damage"]
    assert 300 < damage.at["after_message"] < 700
    assert summary.accepted == damage.at["after_message"] and summary.rejected == 1
    seen = verdicts(records)
    # before the last 50 ms (the reorder window: later stamps may sit beyond the cut) all is as in the full drive
    settled = [v for v in seen if v[0] < seen[-1][0] - 0.05]
    assert len(settled) > 100 and settled == verdicts(run_jsonl(SCENARIOS / "ts2_pedestrian_inside_roi.jsonl"))[: len(settled)]


def test_a_truncated_recording_exits_3_on_the_command_line(tmp_path):
    data = (RECORDINGS / "ts1_pedestrian_outside_roi.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    result = rvmon_cli("run", "specs/model_car.rv", str(cut), "-b", str(BINDING), "-o", str(tmp_path / "v.jsonl"))
    assert result.returncode == 3, result.stderr
    assert "recording damaged after message" in result.stderr and "Traceback" not in result.stderr


def test_a_recording_cut_before_its_bound_topics_is_damaged_not_a_binding_error(tmp_path):
    """The first 5000 bytes of an MCAP hold the ego channels only: the lidar and camera topics are lost
    with the damage, which is what is said (exit 1, cannot read), not 'topic ... is not in the recording'."""
    cut = tmp_path / "cut.mcap"
    cut.write_bytes((RECORDINGS / "moving_vehicle.mcap").read_bytes()[:5000])
    result = rvmon_cli("run", str(RECORDINGS.parent / "model_car.rv"), str(cut), "-b", str(BINDING), "-o", str(tmp_path / "v.jsonl"))
    assert result.returncode == 1, result.stderr
    assert "recording damaged after message 0" in result.stderr and "before the damage there is no channel of" in result.stderr
    assert "is not in the recording" not in result.stderr and "binding.yaml" not in result.stderr


def test_a_corrupt_sqlite_recording_is_reported(tmp_path):
    path = bag(tmp_path, outgoing("ts1_pedestrian_outside_roi"), "sqlite3")
    db = next(path.glob("*.db3"))
    with sqlite3.connect(db) as con:
        con.execute("DROP TABLE messages")
    result = rvmon_cli("run", "specs/model_car.rv", str(path), "-b", str(BINDING))
    assert result.returncode in (1, 3) and "recording" in result.stderr and "Traceback" not in result.stderr


def _with_objects(name: str, source: str, change) -> list[Outgoing]:
    """The scenario with one list of ``source`` altered by ``change(event) -> event``."""
    events = events_of(name)
    k = next(i for i, e in enumerate(events) if isinstance(e, ObjectsEvent) and e.source == source and e.objects)
    events[k] = change(events[k])
    return outgoing(name, events=events)


@pytest.mark.parametrize("source", ["lidar", "camera"])  # Autoware and vision_msgs lists
@pytest.mark.parametrize(
    ("field", "value", "reason"), [("width", math.nan, "finite"), ("height", -0.2, "negative"), ("x", math.inf, "finite")]
)
def test_nan_or_negative_sizes_are_rejected_never_consistent(tmp_path, field, value, reason, source):
    def spoil(event: ObjectsEvent) -> ObjectsEvent:
        first = msgspec.structs.replace(event.objects[0], **{field: value})
        return msgspec.structs.replace(event, objects=[first, *event.objects[1:]])

    records, summary = run_recording(bag(tmp_path, _with_objects("ts3_traffic_light_inside_roi", source, spoil)))
    [rejected] = rejections(records)
    assert reason in rejected.reason and rejected.at["topic"] == (LIDAR if source == "lidar" else CAMERA).topic
    assert rejected.reason.startswith("objects.0." if source == "lidar" else "detections.0.")
    assert summary.rejected == 1 and summary.lines == summary.accepted + 1
    assert all(not (isinstance(r, Verdict) and r.trigger["line"] == rejected.line) for r in records)


def test_a_payload_that_does_not_decode_is_rejected(tmp_path):
    messages = outgoing("ts1_pedestrian_outside_roi")
    k = next(i for i, m in enumerate(messages) if m.topic == LIDAR.topic)
    messages[k] = dataclasses.replace(messages[k], data=messages[k].data[:9])
    records, summary = run_recording(bag(tmp_path, messages))
    [rejected] = rejections(records)
    assert rejected.reason.startswith("cannot decode autoware_perception_msgs/msg/DetectedObjects")
    assert summary.rejected == 1


def test_a_dead_steering_topic_makes_the_ego_state_stale(tmp_path):
    messages = [m for m in outgoing("ts1_pedestrian_outside_roi") if not (m.topic.endswith("steering_status") and m.log_ns > 2_000_000_000)]
    records, _ = run_recording(bag(tmp_path, messages))
    # the last steering report is stamped about 2.0 s; ego events go on until it is 200 ms old
    # (about 2.2 s) and the ego state is stale 200 ms after that
    late = [r for r in records if isinstance(r, Verdict) and r.t > 2.45]
    assert late and {r.verdict.value for r in late} == {"no_data"}
    assert any("latest steering angle is" in r.reason for r in rejections(records))


def test_autoware_label_maps():
    store = build_typestore()
    event = ObjectsEvent("lidar", 1_000_000_000, [DetectedObject("bicycle", 1.0, 0.0, 0.3, 0.9, 0.8)], 0)
    data = store.serialize_cdr(autoware_objects(store, event, "base_link"), AUTOWARE_OBJECTS)
    loaded = parse_binding("topics: {/l: {source: lidar, labels: {BICYCLE: cyclist}}}\n")
    [o] = decoder_for(loaded.binding.topics["/l"], AUTOWARE_OBJECTS, loaded.binding, store)(data, 0).event.objects
    assert o.class_ == "cyclist" and o.width == 0.3 and o.height == 0.9


def test_the_command_line_needs_a_binding_for_recordings(tmp_path):
    spec = tmp_path / "car.rv"
    spec.write_text((RECORDINGS.parent / "model_car.rv").read_text())
    result = rvmon_cli("run", str(spec), str(RECORDINGS / "ts1_pedestrian_outside_roi.mcap"))
    assert result.returncode == 2 and "needs a topic binding" in result.stderr and "car.binding.yaml" in result.stderr


def test_the_command_line_finds_the_binding_beside_the_spec(tmp_path):
    out = tmp_path / "v.jsonl"
    result = rvmon_cli("run", "specs/model_car.rv", str(RECORDINGS / "ts2_pedestrian_inside_roi.mcap"), "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert "700 messages: 700 accepted (500 ego, 200 object lists)" in result.stderr


def _zstd_mcap(path, messages: list[Outgoing], chunk_size: int = 16_000) -> None:
    """The drive as an MCAP written by the mcap library (zstd chunks), like ros2 bag's own writer."""
    from mcap.writer import CompressionType, Writer

    store = build_typestore()
    with open(path, "wb") as handle:
        writer = Writer(handle, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="test")
        channels = {}
        for m in messages:
            if m.topic not in channels:
                definition, _ = store.generate_msgdef(m.msgtype, ros_version=2)
                schema = writer.register_schema(m.msgtype, "ros2msg", definition.encode())
                channels[m.topic] = writer.register_channel(m.topic, "cdr", schema)
            writer.add_message(channels[m.topic], log_time=m.log_ns, data=m.data, publish_time=m.log_ns)
        writer.finish()


def test_an_mcap_with_zstd_chunks_reads_like_the_log(tmp_path):
    path = tmp_path / "zstd.mcap"
    _zstd_mcap(path, outgoing("ts2_pedestrian_inside_roi"))
    records, summary = run_recording(path)
    assert summary.rejected == 0
    assert verdicts(records) == verdicts(run_jsonl(SCENARIOS / "ts2_pedestrian_inside_roi.jsonl"))


def test_a_cut_inside_a_zstd_chunk_keeps_the_whole_messages_before_it(tmp_path):
    full = tmp_path / "zstd.mcap"
    _zstd_mcap(full, outgoing("ts2_pedestrian_inside_roi"), chunk_size=1_000_000)  # one chunk: the cut is inside it
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    records, summary = run_recording(cut)
    damage = rejections(records)[-1]
    assert "the file ends inside a record" in damage.reason
    assert damage.at["after_message"] > 200 and summary.accepted == damage.at["after_message"]


def test_speed_from_twist_stamped_and_fields_a_binding_maps(tmp_path):
    """TwistStamped for the speed, and a steering angle read from a field the binding names."""
    store = build_typestore()
    t = store.types
    messages = [m for m in outgoing("ts1_pedestrian_outside_roi") if not m.topic.startswith(("/localization", "/vehicle"))]
    for event in events_of("ts1_pedestrian_outside_roi"):
        if isinstance(event, ObjectsEvent):
            continue
        t_ns = event.t_ns
        header = t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="base_link"
        )
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/TwistStamped"](
            header=header,
            twist=t["geometry_msgs/msg/Twist"](linear=vec(x=event.speed, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=event.steering_angle)),
        )
        data = bytes(store.serialize_cdr(twist, "geometry_msgs/msg/TwistStamped"))
        messages.append(Outgoing("/ego/twist", "geometry_msgs/msg/TwistStamped", t_ns + 1_000_000, data))
    messages.sort(key=lambda m: m.log_ns)
    binding = write_binding(
        tmp_path,
        "topics:\n"
        "  /perception/camera/detections: {source: camera}\n"
        "  /perception/lidar/objects: {source: lidar}\n"
        "  /ego/twist:\n"
        "    source: ego\n"
        "    fields: {steering_angle: twist.angular.z}   # a stack that puts its steering angle there\n"
        "transforms:\n  camera_link: {x: 0.25 m}\n",
    )
    records, summary = run_recording(bag(tmp_path, messages), binding)
    assert summary.rejected == 0
    assert verdicts(records) == verdicts(run_jsonl(SCENARIOS / "ts1_pedestrian_outside_roi.jsonl"))


def test_speed_from_autowares_velocity_report(tmp_path):
    store = build_typestore()
    t = store.types
    messages = [m for m in outgoing("ts2_pedestrian_inside_roi") if not m.topic.startswith("/localization")]
    for event in events_of("ts2_pedestrian_inside_roi"):
        if isinstance(event, ObjectsEvent):
            continue
        t_ns = event.t_ns
        header = t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="base_link"
        )
        report = t["autoware_vehicle_msgs/msg/VelocityReport"](
            header=header, longitudinal_velocity=event.speed, lateral_velocity=0.0, heading_rate=0.0
        )
        data = bytes(store.serialize_cdr(report, "autoware_vehicle_msgs/msg/VelocityReport"))
        messages.append(Outgoing("/vehicle/status/velocity_status", "autoware_vehicle_msgs/msg/VelocityReport", t_ns + 2_000_000, data))
    messages.sort(key=lambda m: m.log_ns)
    text = BINDING.read_text().replace(
        "/localization/kinematic_state:\n    source: ego\n    type: nav_msgs/msg/Odometry",
        "/vehicle/status/velocity_status:\n    source: ego",
    )
    records, summary = run_recording(bag(tmp_path, messages), write_binding(tmp_path, text))
    assert summary.rejected == 0
    assert verdicts(records) == verdicts(run_jsonl(SCENARIOS / "ts2_pedestrian_inside_roi.jsonl"))


def _store_with(definitions: dict[str, str]):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict = {}
    for name, text in definitions.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def test_autoware_auto_object_lists_are_read_from_their_recorded_definition(tmp_path):
    """Autoware.Auto's autoware_auto_perception_msgs has the same fields under another package name."""
    from rvmon.io.ros.types import shipped_definitions

    auto = {
        name.replace("autoware_perception_msgs", "autoware_auto_perception_msgs"): text
        for name, text in shipped_definitions().items()
        if name.startswith("autoware_perception_msgs")
    }
    store = _store_with(auto)
    ours = build_typestore()
    messages = []
    for m in outgoing("ts2_pedestrian_inside_roi"):
        if m.topic == LIDAR.topic:  # re-encode the lidar lists as Autoware.Auto messages
            msg = ours.deserialize_cdr(m.data, AUTOWARE_OBJECTS)
            objects = [
                store.types["autoware_auto_perception_msgs/msg/DetectedObject"](
                    existence_probability=o.existence_probability,
                    classification=[
                        store.types["autoware_auto_perception_msgs/msg/ObjectClassification"](label=c.label, probability=c.probability)
                        for c in o.classification
                    ],
                    kinematics=store.types["autoware_auto_perception_msgs/msg/DetectedObjectKinematics"](**_fields_of(o.kinematics)),
                    shape=store.types["autoware_auto_perception_msgs/msg/Shape"](**_fields_of(o.shape)),
                )
                for o in msg.objects
            ]
            auto_msg = store.types["autoware_auto_perception_msgs/msg/DetectedObjects"](header=msg.header, objects=objects)
            data = bytes(store.serialize_cdr(auto_msg, "autoware_auto_perception_msgs/msg/DetectedObjects"))
            m = Outgoing(m.topic, "autoware_auto_perception_msgs/msg/DetectedObjects", m.log_ns, data)
        messages.append(m)
    path = bag_with_stores(tmp_path, messages, lambda m: store if m.msgtype.startswith("autoware_auto") else ours, "auto")
    records, summary = run_recording(path)
    assert summary.rejected == 0
    assert verdicts(records) == verdicts(run_jsonl(SCENARIOS / "ts2_pedestrian_inside_roi.jsonl"))


def _fields_of(msg) -> dict:
    return {name: getattr(msg, name) for name in msg.__dataclass_fields__}


def test_an_older_vision_msgs_layout_is_read_from_its_recorded_definition(tmp_path):
    """vision_msgs 3.x: ObjectHypothesisWithPose carried id and score itself (no nested hypothesis)."""
    old = {
        "vision_msgs/msg/ObjectHypothesisWithPose": "string id\nfloat64 score\ngeometry_msgs/PoseWithCovariance pose\n",
        "vision_msgs/msg/BoundingBox3D": "geometry_msgs/Pose center\ngeometry_msgs/Vector3 size\n",
        "vision_msgs/msg/Detection3D": "std_msgs/Header header\nObjectHypothesisWithPose[] results\nBoundingBox3D bbox\n",
        "vision_msgs/msg/Detection3DArray": "std_msgs/Header header\nDetection3D[] detections\n",
    }
    store = _store_with(old)
    t = store.types
    ours = build_typestore()
    messages = []
    for m in outgoing("moving_vehicle"):
        if m.topic == CAMERA.topic:
            msg = ours.deserialize_cdr(m.data, VISION_DETECTIONS)
            detections = [
                t["vision_msgs/msg/Detection3D"](
                    header=d.header,
                    results=[
                        t["vision_msgs/msg/ObjectHypothesisWithPose"](id=r.hypothesis.class_id, score=r.hypothesis.score, pose=r.pose)
                        for r in d.results
                    ],
                    bbox=d.bbox,
                )
                for d in msg.detections
            ]
            data = bytes(store.serialize_cdr(t[VISION_DETECTIONS](header=msg.header, detections=detections), VISION_DETECTIONS))
            m = Outgoing(m.topic, m.msgtype, m.log_ns, data)
        messages.append(m)
    path = bag_with_stores(tmp_path, messages, lambda m: store if m.topic == CAMERA.topic else ours, "old")
    records, summary = run_recording(path)
    assert summary.rejected == 0
    assert verdicts(records) == verdicts(run_jsonl(SCENARIOS / "moving_vehicle.jsonl"))


def test_a_recorded_layout_without_the_fields_rvmon_reads_is_rejected_not_fatal():
    from rvmon.io.ros.convert import DecodeError

    store = _store_with(
        {
            "vision_msgs/msg/Detection3D": "std_msgs/Header header\nstring label\n",
            "vision_msgs/msg/Detection3DArray": "std_msgs/Header header\nDetection3D[] detections\n",
        }
    )
    t = store.types
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="base_link")
    msg = t[VISION_DETECTIONS](header=header, detections=[t["vision_msgs/msg/Detection3D"](header=header, label="car")])
    loaded = parse_binding("topics: {/c: {source: camera}}\n")
    decode = decoder_for(loaded.binding.topics["/c"], VISION_DETECTIONS, loaded.binding, store, fast=False)
    with pytest.raises(DecodeError, match="does not have the fields rvmon reads"):
        decode(bytes(store.serialize_cdr(msg, VISION_DETECTIONS)), 0)


@pytest.mark.parametrize("mode", ["message", "file"])
def test_compressed_rosbag2_directories(tmp_path, mode):
    """rosbag2's zstd compression (ros2 bag record --compression-mode message|file)."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    path = tmp_path / f"compressed_{mode}"
    store = build_typestore()
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
    writer.set_compression(getattr(CompressionMode, mode.upper()), CompressionFormat.ZSTD)
    with writer:
        connections = {}
        for m in outgoing("ts2_pedestrian_inside_roi"):
            if m.topic not in connections:
                connections[m.topic] = writer.add_connection(m.topic, m.msgtype, typestore=store)
            writer.write(connections[m.topic], m.log_ns, m.data)
    records, summary = run_recording(path)
    assert summary.rejected == 0
    assert verdicts(records) == verdicts(run_jsonl(SCENARIOS / "ts2_pedestrian_inside_roi.jsonl"))


def test_the_summary_says_which_reorder_window_would_have_kept_late_messages(tmp_path):
    import re

    from .helpers import rvmon_cli

    messages = outgoing("ts1_pedestrian_outside_roi")
    lidar = [k for k, m in enumerate(messages) if m.topic == LIDAR.topic]
    path = bag(tmp_path, _shuffled_log_times(messages, {lidar[10]: 300_000_000}))
    from .conftest import MODEL_CAR

    result = rvmon_cli("run", str(MODEL_CAR), str(path), "-o", str(tmp_path / "out.jsonl"))
    assert result.returncode == 3
    match = re.search(
        r"1 message arrived too late for the reorder window \(50 ms\); a window of ([\d.]+) ms would have kept it", result.stderr
    )
    assert match, result.stderr
    wider = write_binding(tmp_path, BINDING.read_text().replace("reorder window: 50 ms", f"reorder window: {float(match[1]) + 0.001} ms"))
    again = rvmon_cli("run", str(MODEL_CAR), str(path), "--binding", str(wider), "-o", str(tmp_path / "out2.jsonl"))
    assert again.returncode == 0 and "too late" not in again.stderr, again.stderr
