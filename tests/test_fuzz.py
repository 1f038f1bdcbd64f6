"""Fuzzing in the suite: every reader meets mutated, truncated and random input and answers only
with its documented outcomes: a result, a located SpecError, a rejection record, RecordingDamaged.

Budgets are small so that the suite stays quick; ``tools/fuzz.py`` runs the same targets for hours.
"""

from __future__ import annotations

import json
import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvmon
from rvmon.evidence.campaign import parse_campaign
from rvmon.io.jsonl import parse_lines
from rvmon.io.replay import Summary, replay
from rvmon.io.ros.binding import parse_binding
from rvmon.monitor.records import Rejection, to_json_bytes

from .conftest import MODEL_CAR, SPECS

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SPEC_TEXT = (SPECS / "model_car_modes.rv").read_text()
BINDING_TEXT = (SPECS / "model_car.binding.yaml").read_text()
CAMPAIGN_TEXT = (SPECS / "campaigns" / "paper.yaml").read_text()
DRIVE_LINES = (SPECS / "scenarios" / "degrade_and_recover.jsonl").read_text().splitlines()[:60]
PIECES = [
    "\n",
    " ",
    ",",
    ":",
    '"',
    "\\",
    "#",
    "0",
    "1e999",
    "-",
    "ms",
    "m",
    "and",
    "\t",
    "\r",
    "\x85",
    "\ufeff",
    "\x00",
    "(",
    ")",
    "[",
    "]",
]


def mutate(text: str, seed: int, edits: int) -> str:
    """Deterministic edits: delete, duplicate, or insert a piece of syntax at random places."""
    rng = random.Random(seed)
    for _ in range(edits):
        if not text:
            return rng.choice(PIECES)
        k = rng.randrange(len(text))
        action = rng.randrange(4)
        if action == 0:
            text = text[:k] + text[k + rng.randint(1, 12) :]
        elif action == 1:
            text = text[:k] + text[k : k + rng.randint(1, 40)] + text[k:]
        elif action == 2:
            text = text[:k] + rng.choice(PIECES) + text[k:]
        else:
            text = text[:k] + chr(rng.randrange(0x20, 0x3000)) + text[k + 1 :]
    return text


def _spec_outcome(text: str) -> None:
    try:
        spec = rvmon.parse_spec(text, "fuzz.rv")
    except rvmon.SpecError as error:
        assert error.diagnostics and all(d.line >= 0 and d.column >= 0 for d in error.diagnostics)
        assert "internal" not in error.render()
        return
    rvmon.compile(spec)


@FUZZ
@given(st.integers(0, 2**32), st.integers(1, 8))
def test_spec_mutants_are_compiled_or_located(seed, edits):
    _spec_outcome(mutate(SPEC_TEXT, seed, edits))


@FUZZ
@given(st.text(max_size=400))
def test_random_text_is_a_located_spec_error(text):
    _spec_outcome(text)


def _account(lines: list, spec=None) -> None:
    monitor = rvmon.compile(spec if spec is not None else rvmon.load_spec(MODEL_CAR.parent / "model_car_modes.rv"))
    summary = Summary()
    records = list(replay(monitor, parse_lines(lines), summary))
    assert summary.lines == len(lines) == summary.accepted + summary.rejected + summary.blank
    for record in records:
        to_json_bytes(record)  # every record can be written
    assert not any(isinstance(r, rvmon.Verdict) and r.verdict.value == "consistent" and getattr(r.trace, "error", None) for r in records)


@FUZZ
@given(st.integers(0, 2**32), st.integers(1, 6))
def test_mutated_json_lines_are_each_accounted_for(seed, edits):
    rng = random.Random(seed)
    lines = list(DRIVE_LINES)
    for _ in range(edits):
        k = rng.randrange(len(lines))
        lines[k] = mutate(lines[k], rng.randrange(2**32), rng.randint(1, 3))
    _account([line.encode("utf-8", "surrogatepass") for line in lines])


@FUZZ
@given(st.lists(st.binary(max_size=120), min_size=1, max_size=12))
def test_random_bytes_are_each_accounted_for(lines):
    _account([line.replace(b"\n", b" ") for line in lines])


def _json_values():
    return st.recursive(
        st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats(allow_nan=False) | st.text(max_size=8),
        lambda children: (
            st.lists(children, max_size=4) | st.dictionaries(st.sampled_from(["t", "t_ns", "kind", "x", "id", "seq"]), children, max_size=4)
        ),
        max_leaves=12,
    )


@FUZZ
@given(
    st.integers(0, len(DRIVE_LINES) - 1),
    st.sampled_from(["t", "t_ns", "seq", "speed", "objects", "source", "kind", "steering_angle"]),
    _json_values(),
)
def test_any_json_value_in_any_field_is_accounted_for(k, field, value):
    event = json.loads(DRIVE_LINES[k])
    event[field] = value
    try:
        line = json.dumps(event)
    except (ValueError, TypeError):
        return
    _account([*DRIVE_LINES[:k], line, *DRIVE_LINES[k + 1 :]])


@FUZZ
@given(st.integers(0, len(DRIVE_LINES) - 1), st.integers(0, 30), st.booleans(), _json_values())
def test_a_key_given_twice_is_a_rejection_and_the_run_goes_on(k, which, in_an_object, value):
    event = json.loads(DRIVE_LINES[k])
    objects = event.get("objects") or []
    index = which % len(objects) if in_an_object and objects else None
    target = event if index is None else objects[index]
    key = sorted(target)[which % len(target)]
    written = json.dumps(event)

    def doubled(again: object) -> str:  # the line with that key once more, at the end of its object
        text = json.dumps(target)[:-1] + f", {json.dumps(key)}: {json.dumps(again, allow_nan=False)}}}"
        return text if index is None else written.replace(json.dumps(target), text, 1)

    same = doubled(target[key])  # the same value twice: refused for the key alone
    (rejection,) = parse_lines([same.encode()])
    assert isinstance(rejection, Rejection) and f"key {key!r} given twice in one object" in rejection.reason, rejection
    try:
        other = doubled(value)  # another value: refused, for the key or for that value
    except ValueError:
        return
    (rejection,) = parse_lines([other.encode()])
    assert isinstance(rejection, Rejection)
    _account([*DRIVE_LINES[:k], other, *DRIVE_LINES[k + 1 :]])


#: The passenger car with a camera of image boxes and time alignment: the 2.5D and alignment fields.
CAMERA_SPEC = rvmon.parse_spec(
    (SPECS / "passenger_car.rv")
    .read_text()
    .replace(
        "sources:\n  camera object list,",
        "cameras:\n  camera front: focal lengths 1000 px and 1000 px, principal point 960 px and 540 px, image 1920 px by 1080 px,\n"
        "    mounted at 1.5 m, 0 m, 1.4 m, yaw 0 deg, pitch 0 deg, roll 0 deg\n"
        "sources:\n  camera image boxes with depth from camera front,",
    ),
    "camera.rv",
)
_BOX = {"id": "c1", "class": "car", "box": {"left": 900.0, "top": 500.0, "width": 80.0, "height": 60.0}, "depth": 20.0, "confidence": 0.9}
_LIDAR = {"id": "l1", "class": "car", "x": 21.5, "y": 0.5, "width": 1.8, "height": 1.5, "confidence": 0.9, "vx": 20.0, "vy": 0.0}
BOX_EVENTS = [
    event
    for k in range(6)
    for event in (
        {"kind": "ego", "t": k * 0.03, "speed": 20.0, "steering_angle": 0.01, "yaw_rate": 0.05},
        {"kind": "objects", "source": "lidar", "t": k * 0.03 + 0.01, "objects": [_LIDAR]},
        {"kind": "objects", "source": "camera", "t": k * 0.03 + 0.02, "boxes": [_BOX]},
    )
]
_BOX_FIELDS = [
    ("yaw_rate",), ("boxes",), ("boxes", 0, "box"), ("boxes", 0, "box", "left"), ("boxes", 0, "box", "width"),
    ("boxes", 0, "depth"), ("boxes", 0, "class"), ("objects", 0, "vx"), ("objects", 0, "vy"), ("objects",),
]  # fmt: skip


@FUZZ
@given(st.integers(0, len(BOX_EVENTS) - 1), st.sampled_from(_BOX_FIELDS), _json_values())
def test_any_json_value_in_a_box_or_alignment_field_is_accounted_for(k, path, value):
    event = json.loads(json.dumps(BOX_EVENTS[k]))
    node = event
    for key in path[:-1]:
        if (
            not isinstance(node, (dict, list))
            or (isinstance(node, dict) and key not in node)
            or (isinstance(node, list) and key >= len(node))
        ):
            return
        node = node[key]
    if not isinstance(node, dict):
        return
    node[path[-1]] = value
    try:
        lines = [json.dumps(e) for e in BOX_EVENTS[:k]] + [json.dumps(event)] + [json.dumps(e) for e in BOX_EVENTS[k + 1 :]]
    except (ValueError, TypeError):
        return
    _account(lines, CAMERA_SPEC)


def _config_outcome(parse, text: str) -> None:
    try:
        parse(text, "fuzz.yaml")
    except rvmon.SpecError as error:
        assert error.diagnostics and "internal" not in error.render()


@FUZZ
@given(st.integers(0, 2**32), st.integers(1, 6))
def test_binding_mutants_are_loaded_or_located(seed, edits):
    _config_outcome(parse_binding, mutate(BINDING_TEXT, seed, edits))


@FUZZ
@given(st.integers(0, 2**32), st.integers(1, 6))
def test_campaign_mutants_are_loaded_or_located(seed, edits):
    def parse(text, path):
        return parse_campaign(text, SPECS / "campaigns" / path)

    _config_outcome(parse, mutate(CAMPAIGN_TEXT, seed, edits))


RECORDING = (SPECS / "recordings" / "ts2_pedestrian_inside_roi.mcap").read_bytes()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32), st.sampled_from(["flip", "truncate", "zero"]))
def test_damaged_recordings_give_records_or_a_damage_report(seed, damage):
    from . import fuzz_targets

    rng = random.Random(seed)
    data = bytearray(RECORDING)
    if damage == "flip":
        for _ in range(rng.randint(1, 20)):
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    elif damage == "truncate":
        del data[rng.randrange(len(data)) :]
    else:
        start = rng.randrange(len(data))
        data[start : start + rng.randint(1, 4096)] = bytes(min(4096, len(data) - start))
    fuzz_targets.recording(bytes(data))


CORPUS = sorted(p for p in (SPECS.parent / "tests" / "corpus").rglob("*") if p.is_file())


@pytest.mark.parametrize("path", CORPUS, ids=[f"{p.parent.name}/{p.name}" for p in CORPUS])
def test_the_fuzz_corpus_stays_fixed(path):
    from . import fuzz_targets

    fuzz_targets.TARGETS[path.parent.name](path.read_bytes())


@pytest.mark.parametrize("target", ["spec", "jsonl", "binding", "campaign", "recording"])
def test_each_fuzz_target_accepts_its_seeds(target):
    from . import fuzz_targets

    for seed in fuzz_targets.SEEDS[target]:
        fuzz_targets.TARGETS[target](seed.read_bytes())
