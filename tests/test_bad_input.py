"""Bad input lines: a clear reason with the line number, never a crash, never green."""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess

import pytest

from rvmon.cli.commands import main

from .conftest import MODEL_CAR, ego, obj, objects

GOOD_HEAD = [ego(0.0), objects("lidar", 0.01, obj("l1", 1.2, 0.05))]

BAD_LINES = {
    "bad JSON": ('{"kind": "objects", "source": "camera", "t": 0.02,', "invalid JSON"),
    "not an object": ("[1, 2, 3]", "must be a JSON object"),
    "missing field": (json.dumps({"kind": "objects", "source": "camera", "t": 0.02}), "objects: field required"),
    "missing kind": (json.dumps({"t": 0.02}), "'kind' must be"),
    "wrong type": (json.dumps(objects("camera", "0.02")), "t: expected a number, got a string"),
    "bool as number": (json.dumps(ego(0.02, speed=True)), "speed: expected a number, got a boolean"),
    "NaN": (
        '{"kind":"objects","source":"camera","t":0.02,"objects":[{"id":"c1","class":"pedestrian","x":NaN,"y":0,"width":0.3,"height":0.9,"confidence":0.8}]}',
        "NaN and Infinity are not numbers in JSON",
    ),
    "infinite": ('{"kind":"ego","t":0.02,"speed":Infinity,"steering_angle":0}', "NaN and Infinity are not numbers in JSON"),
    "overflow": ('{"kind":"ego","t":1e999,"speed":0,"steering_angle":0}', "t: must be a finite number"),
    "negative size": (
        json.dumps(objects("camera", 0.02, obj("c1", 1.2, 0.05, width=-0.3))),
        "objects.0.width: expected a number >= 0.0 (got -0.3)",
    ),
    "negative distance": (json.dumps(objects("camera", 0.02, obj("c1", 1.2, 0.05, distance=-1.0))), "objects.0.distance"),
    "confidence above 1": (
        json.dumps(objects("camera", 0.02, obj("c1", 1.2, 0.05, confidence=1.2))),
        "objects.0.confidence: expected a number <= 1.0 (got 1.2)",
    ),
    "confidence below 0": (json.dumps(objects("camera", 0.02, obj("c1", 1.2, 0.05, confidence=-0.1))), "objects.0.confidence"),
    "empty class": (json.dumps(objects("camera", 0.02, obj("c1", 1.2, 0.05, cls=""))), "objects.0.class"),
    "duplicate object id": (json.dumps(objects("camera", 0.02, obj("c1", 1.2, 0.05), obj("c1", 1.3, 0.05))), "occurs twice"),
    "steering beyond 90 deg": (json.dumps(ego(0.02, steering=1.6)), "steering angle must lie strictly between"),
    "time going backwards": (json.dumps(objects("camera", 0.005, obj("c1", 1.2, 0.05))), "time goes backwards"),
    "unknown source": (json.dumps(objects("radar", 0.02, obj("r1", 1.2, 0.05))), "unknown source 'radar'"),
    "unknown kind": (json.dumps({"kind": "imu", "t": 0.02}), "'kind' must be"),
}


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """The CLI in this process (fast); ``test_cli`` covers the real console script."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


@pytest.mark.parametrize("case", sorted(BAD_LINES))
def test_bad_line_is_rejected_with_its_line_and_counted(tmp_path, case):
    line, reason = BAD_LINES[case]
    # The bad line would have completed the pair; the camera's good list follows it.
    events = tmp_path / "events.jsonl"
    events.write_text(
        "\n".join([*(json.dumps(e) for e in GOOD_HEAD), line, json.dumps(objects("camera", 0.03, obj("c1", 1.2, 0.05)))]) + "\n"
    )
    result = run_cli("run", str(MODEL_CAR), str(events))
    assert result.returncode == 3, result.stderr
    assert "Traceback" not in result.stderr
    assert f"{events}:3: rejected: " in result.stderr
    assert reason in result.stderr
    records = [json.loads(r) for r in result.stdout.splitlines()]
    rejected = [r for r in records if r["kind"] == "rejected"]
    assert rejected == [{"kind": "rejected", "line": 3, "reason": rejected[0]["reason"]}]
    assert reason in rejected[0]["reason"]
    # order: lidar verdict (line 2), rejection (line 3), camera verdict (line 4)
    assert [r.get("line") or r["trigger"]["line"] for r in records] == [2, 3, 4]
    assert "4 lines: 3 accepted (1 ego, 2 object lists), 1 rejected, 0 blank; 2 verdicts" in result.stderr


def test_rejected_lines_never_yield_consistent(tmp_path):
    # Only bad camera lines: the lidar list stays unmatched by anything valid -> never green.
    lines = [json.dumps(ego(0.0)), json.dumps(objects("lidar", 0.01))]
    lines += [line for line, _ in BAD_LINES.values()]
    events = tmp_path / "events.jsonl"
    events.write_text("\n".join(lines) + "\n")
    result = run_cli("run", str(MODEL_CAR), str(events), "--quiet")
    assert result.returncode == 3
    records = [json.loads(r) for r in result.stdout.splitlines()]
    verdicts = [r["verdict"] for r in records if r["kind"] == "verdict"]
    assert verdicts == ["no_data"]
    assert sum(r["kind"] == "rejected" for r in records) == len(BAD_LINES)
    assert "rejected:" not in result.stderr  # --quiet


def test_counts_add_up_with_blank_lines(tmp_path):
    events = tmp_path / "events.jsonl"
    events.write_text(json.dumps(ego(0.0)) + "\n\n   \n" + json.dumps(objects("camera", 0.0)) + "\nnot json\n")
    result = run_cli("run", str(MODEL_CAR), str(events), "-o", str(tmp_path / "out.jsonl"))
    assert result.returncode == 3
    assert (
        "5 lines: 2 accepted (1 ego, 1 object list), 1 rejected, 2 blank; 1 verdict: 0 consistent, 0 inconsistent, 1 no_data"
        in result.stderr
    )
    assert len((tmp_path / "out.jsonl").read_text().splitlines()) == 2


def test_missing_events_file_is_a_clear_error(tmp_path):
    result = run_cli("run", str(MODEL_CAR), str(tmp_path / "missing.jsonl"))
    assert result.returncode == 1
    assert "cannot read events" in result.stderr and "Traceback" not in result.stderr


def test_a_directory_that_is_no_recording_is_a_clear_error(tmp_path):
    result = run_cli("run", str(MODEL_CAR), str(tmp_path))
    assert result.returncode == 1
    assert f"cannot read events: {tmp_path} is a directory but not a rosbag2 recording (it has no metadata.yaml)" in result.stderr


def test_binary_garbage_is_rejected_not_fatal(tmp_path):
    events = tmp_path / "events.jsonl"
    events.write_bytes(b"\xff\xfe\x00garbage\n" + json.dumps(ego(0.0)).encode() + b"\n")
    result = run_cli("run", str(MODEL_CAR), str(events))
    assert result.returncode == 3
    assert ":1: rejected: the line is not valid UTF-8 (byte 1: b'\\xff')" in result.stderr
    events.write_bytes(b"garbage\x01\n" + json.dumps(ego(0.0)).encode() + b"\n")
    result = run_cli("run", str(MODEL_CAR), str(events))
    assert result.returncode == 3 and ":1: rejected: invalid JSON" in result.stderr


def test_malformed_json_names_its_byte_counted_from_one():
    from rvmon.monitor.events import EventError, parse_event_json

    with pytest.raises(EventError, match=r"^invalid JSON: invalid character \(byte 1\)$"):
        parse_event_json(b"x")
    with pytest.raises(EventError, match=r"^invalid JSON: expected ':' \(byte 9\)$"):
        parse_event_json(b'{"kind" "ego"}')  # byte 9 is the second quote, where the colon belongs


@pytest.mark.parametrize("line", [b"\xef\xbb\xbf", "\ufeff"])
def test_a_byte_order_mark_is_named_as_such(line):
    from rvmon.monitor.events import EventError, parse_event_json

    text = json.dumps(ego(0.0))
    with pytest.raises(EventError, match="starts with a byte-order mark"):
        parse_event_json(line + (text.encode() if isinstance(line, bytes) else text))


def test_an_output_that_would_overwrite_an_input_is_refused(tmp_path):
    drive = tmp_path / "drive.jsonl"
    drive.write_text(json.dumps(ego(0.0)) + "\n")
    spec = tmp_path / "spec.rv"
    spec.write_text(MODEL_CAR.read_text())
    for command in (
        ("run", str(spec), str(drive), "-o", str(drive)),
        ("run", str(spec), str(drive), "-o", str(spec)),
        ("compile", str(spec), "-o", str(spec)),
    ):
        result = run_cli(*command)
        assert result.returncode == 1 and "would overwrite the input" in result.stderr, result.stderr
    assert drive.read_text() == json.dumps(ego(0.0)) + "\n" and spec.read_text() == MODEL_CAR.read_text()


def test_a_file_of_a_recording_directory_counts_as_the_input(tmp_path):
    from rvmon.cli.outputs import overwritten_input, refusal

    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (bag / "bag_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    assert overwritten_input(bag / "bag_0.mcap", bag) == bag
    assert "a file of the recording" in refusal(bag / "bag_0.mcap", bag)
    assert overwritten_input(tmp_path / "verdicts.mcap", bag) is None  # a new file
    assert overwritten_input(None, bag) is None and overwritten_input("-", bag) is None


def _object(**fields) -> dict:
    return {"class": "car", "x": 1.0, "y": 0.0, "width": 0.2, "height": 0.5, "confidence": 0.9} | fields


@pytest.mark.parametrize("native_ids", [True, False])
def test_an_empty_id_is_no_id(native_ids, monkeypatch):
    from rvmon import kernel
    from rvmon.monitor.events import EventError, ids_of, parse_event_json

    if not native_ids:
        monkeypatch.setattr(kernel, "compiled", None)
        monkeypatch.setattr(kernel, "impl", kernel.reference)
    line = {"kind": "objects", "source": "lidar", "t": 0.1, "objects": [_object(id=""), _object(id=""), _object(id=7)]}
    event = parse_event_json(json.dumps(line))
    assert ids_of(event.objects) == ["#0", "#1", "7"]
    line["objects"][2] = _object(id="#0")
    with pytest.raises(EventError, match=re.escape("object id '#0' of objects.2 is the automatic id of objects.0")):
        parse_event_json(json.dumps(line))


def test_doubled_ids_of_image_boxes_are_a_rejection():
    from rvmon.monitor.events import EventError, parse_event_json

    box = {
        "id": "c1",
        "class": "car",
        "box": {"left": 900.0, "top": 500.0, "width": 80.0, "height": 60.0},
        "depth": 20.0,
        "confidence": 0.9,
    }
    cases = {("c1", "c1"): "object id 'c1' occurs twice", (None, "#0"): "object id '#0' of objects.1 is the automatic id of objects.0"}
    for (first, second), message in cases.items():
        line = {"kind": "objects", "source": "camera", "t": 0.1, "boxes": [box | {"id": first}, box | {"id": second}]}
        with pytest.raises(EventError, match=re.escape(message)):
            parse_event_json(json.dumps(line))
