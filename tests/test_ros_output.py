"""Verdicts out as MCAP: read back with the mcap reader and Foxglove's own protobuf schemas."""

from __future__ import annotations

import json

from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader

from .conftest import MODEL_CAR, SPECS
from .helpers import rvmon_cli
from .ros_helpers import RECORDINGS, json_lines


def _read(path) -> tuple[dict, dict[str, list]]:
    with open(path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        channels = {
            c.topic: (c.message_encoding, summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding)
            for c in summary.channels.values()
        }
        messages: dict[str, list] = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            messages.setdefault(channel.topic, []).append(message)
    return channels, messages


def _run(tmp_path, spec, drive, name):
    out = tmp_path / name
    result = rvmon_cli("run", str(spec), str(drive), "-o", str(out))
    assert result.returncode in (0, 3), result.stderr
    return out


def test_verdicts_and_scenes_round_trip(tmp_path):
    drive = RECORDINGS / "ts2_pedestrian_inside_roi.mcap"
    out = _run(tmp_path, MODEL_CAR, drive, "out.mcap")
    log = json_lines(_run(tmp_path, MODEL_CAR, drive, "out.jsonl"))
    channels, messages = _read(out)
    assert channels["/rvmon/verdicts"] == ("json", "rvmon.Verdict", "jsonschema")
    assert channels["/rvmon/scene"] == ("protobuf", "foxglove.SceneUpdate", "protobuf")
    assert {"/rvmon/modes", "/rvmon/rejections"} <= set(channels)
    # the verdict channel carries exactly the JSON Lines records, stamped with sensing time
    assert [json.loads(m.data) for m in messages["/rvmon/verdicts"]] == log
    assert [m.log_time for m in messages["/rvmon/verdicts"]] == [round(r["t"] * 1e9) for r in log]
    scenes = [SceneUpdate.FromString(m.data) for m in messages["/rvmon/scene"]]
    assert len(scenes) == len(log) == 200


def test_a_scene_shows_the_zones_the_objects_by_status_and_the_flag(tmp_path):
    out = _run(tmp_path, MODEL_CAR, RECORDINGS / "ts2_pedestrian_inside_roi.mcap", "out.mcap")
    _, messages = _read(out)
    scene = SceneUpdate.FromString(messages["/rvmon/scene"][50].data)
    entities = {e.id: e for e in scene.entities}
    assert set(entities) == {"SR-1/clear zone", "SR-1/focus zone", "SR-1/vehicle", "SR-1/camera objects", "SR-1/lidar objects", "SR-1/flag"}
    assert all(e.frame_id == "base_link" for e in scene.entities)
    [clear] = entities["SR-1/clear zone"].lines
    [focus] = entities["SR-1/focus zone"].lines
    xs = [p.x for p in focus.points]
    assert len(clear.points) >= 4 and clear.points[0] == clear.points[-1]  # a closed ring
    assert 0.47 < min(xs) and max(xs) < 1.69  # the focus zone ends 1.68 m ahead (stationary car)
    # TS 2: the camera sees nothing, the lidar's pedestrian in the focus zone is unmatched: red
    assert len(entities["SR-1/camera objects"].cubes) == 0
    [pedestrian] = entities["SR-1/lidar objects"].cubes
    assert pedestrian.color.r > 0.8 and pedestrian.color.g < 0.2
    assert "(unmatched)" in entities["SR-1/lidar objects"].texts[0].text
    assert entities["SR-1/flag"].texts[0].text == "SR-1: inconsistent (red)"
    assert entities["SR-1/flag"].cubes[0].color.r > 0.8


def test_matched_objects_are_green(tmp_path):
    out = _run(tmp_path, MODEL_CAR, RECORDINGS / "ts3_traffic_light_inside_roi.mcap", "out.mcap")
    _, messages = _read(out)
    scene = SceneUpdate.FromString(messages["/rvmon/scene"][100].data)
    entities = {e.id: e for e in scene.entities}
    light = [t.text for t in entities["SR-1/lidar objects"].texts]
    assert any("traffic_light" in text and "(matched)" in text for text in light)
    assert entities["SR-1/flag"].texts[0].text == "SR-1: consistent (green)"


def test_mcap_output_is_byte_identical_across_runs(tmp_path):
    drive = RECORDINGS / "moving_vehicle.mcap"
    assert _run(tmp_path, MODEL_CAR, drive, "a.mcap").read_bytes() == _run(tmp_path, MODEL_CAR, drive, "b.mcap").read_bytes()


def test_mode_changes_and_rejections_get_their_channels(tmp_path):
    drive = tmp_path / "drive.jsonl"
    lines = (SPECS / "scenarios" / "degrade_and_recover.jsonl").read_text().splitlines()
    drive.write_text("\n".join([*lines[:100], "{not json", *lines[100:]]) + "\n")
    out = _run(tmp_path, SPECS / "model_car_modes.rv", drive, "out.mcap")
    _, messages = _read(out)
    modes = [json.loads(m.data) for m in messages["/rvmon/modes"]]
    assert [(m["from"], m["to"]) for m in modes][:2] == [("nominal", "degraded"), ("degraded", "nominal")]
    [rejected] = [json.loads(m.data) for m in messages["/rvmon/rejections"]]
    assert rejected["line"] == 101 and "invalid JSON" in rejected["reason"]


def test_a_buffered_mcap_sink_draws_each_verdicts_own_lists(tmp_path):
    """Records collected first and written after the whole run: every scene still shows
    the lists its verdict was computed from, not the monitor's final state."""
    import rvmon
    from rvmon.io.jsonl import read_events
    from rvmon.io.mcap_out import write_mcap
    from rvmon.io.replay import Summary, replay

    monitor = rvmon.compile(rvmon.load_spec(MODEL_CAR))
    records = list(replay(monitor, read_events(SPECS / "scenarios" / "ts3_traffic_light_inside_roi.jsonl"), Summary()))
    out = tmp_path / "buffered.mcap"
    write_mcap(records, out, monitor)
    _, messages = _read(out)
    scenes = [SceneUpdate.FromString(m.data) for m in messages["/rvmon/scene"]]
    verdicts = [r for r in records if isinstance(r, rvmon.Verdict)]
    assert len(scenes) == len(verdicts)
    for scene, verdict in zip(scenes[1:], verdicts[1:], strict=True):
        lidar = {e.id: e for e in scene.entities}["SR-1/lidar objects"]
        [stamp] = [i.stamp for i in verdict.trace.inputs if i.source == "lidar"]
        [cube] = lidar.cubes
        assert abs(cube.pose.position.x - verdict.evaluated.lists["lidar"].rows[0][1]) < 1e-9
        assert verdict.evaluated.lists["lidar"].t == stamp
