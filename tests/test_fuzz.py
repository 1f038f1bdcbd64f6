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
from rvmon.monitor.records import to_json_bytes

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


def _account(lines: list) -> None:
    monitor = rvmon.compile(rvmon.load_spec(MODEL_CAR.parent / "model_car_modes.rv"))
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
