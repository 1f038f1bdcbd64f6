"""A JSON Lines event nests at most 64 levels and gives each key once (rvmon.monitor.json_structure)."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rvmon import kernel
from rvmon.monitor.events import EventError, parse_event_json
from rvmon.monitor.json_structure import MAX_DEPTH, structure_problem, too_deep

from .conftest import MODEL_CAR
from .test_bad_input import run_cli

EGO = '{"kind":"ego","t":0.5,"speed":0.5,"steering_angle":0.0'


def ego_with(extra: str) -> str:
    return EGO + extra + "}"


def test_a_key_given_twice_is_named_with_both_places():
    line = ego_with(',"speed":9.0')
    with pytest.raises(EventError) as caught:
        parse_event_json(line.encode())
    first, second = line.index('"speed"') + 1, line.rindex('"speed"') + 1
    assert str(caught.value) == f"invalid JSON: key 'speed' given twice in one object (bytes {first} and {second}); give each key once"


def test_keys_are_compared_as_decoded_text():
    line = ego_with(r',"sp\u0065ed":9.0')
    with pytest.raises(EventError, match="key 'speed' given twice"):
        parse_event_json(line)


def test_a_key_twice_inside_an_object_of_the_list_is_refused():
    obj = '{"id":"a","class":"car","x":1.0,"y":0.0,"width":0.2,"height":0.5,"confidence":0.9,"x":1.5}'
    line = '{"kind":"objects","source":"lidar","t":0.5,"objects":[' + obj + "]}"
    with pytest.raises(EventError, match="key 'x' given twice"):
        parse_event_json(line.encode())


def test_one_key_in_different_objects_or_levels_is_fine():
    line = ego_with(',"meta":{"speed":1,"a":{"speed":2},"b":[{"a":1},{"a":1}]}')
    assert parse_event_json(line.encode()).speed == 0.5
    assert structure_problem(line) is None


def test_nesting_is_refused_past_64_levels_at_the_bracket_that_passes_them():
    assert structure_problem("[" * MAX_DEPTH + "]" * MAX_DEPTH) is None
    text = "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)
    assert structure_problem(text) == "invalid JSON: nested more than 64 levels deep (byte 65 opens level 65)"
    line = ego_with(',"x":' + "[" * 63 + "]" * 63)  # the event object is level 1: 64 in all
    assert parse_event_json(line).speed == 0.5
    with pytest.raises(EventError, match=r"nested more than 64 levels deep \(byte \d+ opens level 65\)"):
        parse_event_json(ego_with(',"x":' + "[" * 64 + "]" * 64))


def test_brackets_inside_strings_do_not_count():
    line = ego_with(',"note":"' + "[{" * 200 + '"')
    assert parse_event_json(line.encode()).speed == 0.5


@pytest.mark.parametrize("depth", [1_000, 100_000])
def test_a_line_nested_beyond_the_stack_is_a_rejection_not_a_crash(depth):
    for line in (ego_with(',"x":' + "[" * depth + "]" * depth), ego_with(',"x":' + "[" * depth)):
        with pytest.raises(EventError, match="nested more than 64 levels deep"):
            parse_event_json(line.encode())


def test_the_walk_to_the_level_too_many_stops_there():
    # a valid start, then a text that goes wrong: only the start is walked
    assert too_deep(b"[" * 65 + b'"\\' * 100_000).endswith("(byte 65 opens level 65)")


def test_a_deep_and_a_doubled_line_do_not_end_the_run(tmp_path):
    events = tmp_path / "drive.jsonl"
    lines = [
        ego_with(',"x":' + "[" * 50_000 + "]" * 50_000),
        ego_with(',"speed":1.0'),
        ego_with(""),
        '{"kind":"objects","source":"camera","t":0.6,"objects":[]}',
        '{"kind":"objects","source":"lidar","t":0.6,"objects":[]}',
    ]
    events.write_text("\n".join(lines) + "\n")
    outputs = []
    for jobs in ("1", "2"):  # one process, and the file in pieces
        result = run_cli("run", "--jobs", jobs, str(MODEL_CAR), str(events), "-o", str(tmp_path / f"{jobs}.jsonl"))
        assert result.returncode == 3, result.stderr
        assert ":1: rejected: invalid JSON: nested more than 64 levels deep" in result.stderr
        assert ":2: rejected: invalid JSON: key 'speed' given twice in one object" in result.stderr
        assert "2 rejected" in result.stderr and "1 consistent" in result.stderr
        outputs.append((tmp_path / f"{jobs}.jsonl").read_bytes())
    assert outputs[0] == outputs[1]


# the compiled filter against the definition ------------------------------------------------------

#: Key texts as written: two of them are escapes of others ("b", "é"), so they are equal keys.
KEYS = st.sampled_from(["a", "b", "x", "id", "é", r"\u0062", r"\u00e9"])


def _value(depth: int):
    texts = ['"s"', '"[{"', '"a,b"', '"k: v"', '"}:"', '""', '"a long string that crosses a block"', "true", "null", "1.5e3"]
    scalars = st.one_of(st.integers(-5, 5).map(str), st.sampled_from(texts))
    if depth == 0:
        return scalars
    inner = _value(depth - 1)
    arrays = st.lists(inner, max_size=4).map(lambda items: "[" + ",".join(items) + "]")
    members = st.tuples(KEYS, st.sampled_from(["", " ", "\t ", "\r\n"]), inner).map(lambda m: f'"{m[0]}"{m[1]}:{m[1]}{m[2]}')
    objects = st.lists(members, max_size=5).map(lambda items: "{" + ",".join(items) + "}")
    return st.one_of(scalars, arrays, objects)


def _has_duplicates(text: str) -> bool:
    found = []

    def pairs(items):
        keys = [key for key, _ in items]
        if len(set(keys)) < len(keys):
            found.append(True)

    json.loads(text, object_pairs_hook=pairs)
    return bool(found)


class _Members(tuple):
    """An object's values, every one kept (a dict would keep one of a doubled key's)."""


def _depth(text: str) -> int:
    def walk(value) -> int:
        if isinstance(value, (_Members, list)):
            return 1 + max(map(walk, value), default=0)
        return 0

    return walk(json.loads(text, object_pairs_hook=lambda pairs: _Members(v for _, v in pairs)))


@settings(max_examples=500, deadline=None)
@given(_value(4), st.integers(0, 70), st.booleans())
def test_the_definition_finds_exactly_the_doubled_keys_and_the_deep_lines(value, wrap, as_bytes):
    text = "[" * wrap + value + "]" * wrap
    problem = structure_problem(text.encode() if as_bytes else text)
    if _depth(text) > MAX_DEPTH:
        assert problem is not None and "nested more than 64 levels" in problem
    elif _has_duplicates(text):
        assert problem is not None and "given twice in one object" in problem
    else:
        assert problem is None


@pytest.mark.skipif(kernel.compiled is None, reason="rvmon.kernel._kernel is not built")
@settings(max_examples=500, deadline=None)
@given(_value(4), st.integers(0, 70), st.booleans())
def test_the_compiled_filter_passes_only_lines_the_definition_passes(value, wrap, as_bytes):
    text = "[" * wrap + value + "]" * wrap
    line = text.encode() if as_bytes else text
    if kernel.compiled.plain_structure(line):
        assert structure_problem(line) is None
    elif "\\" not in text:  # without escapes it decides every line of at most 512 open keys exactly
        assert structure_problem(line) is not None


@pytest.mark.skipif(kernel.compiled is None, reason="rvmon.kernel._kernel is not built")
@settings(max_examples=1000, deadline=None)
@given(st.binary(max_size=80) | st.text(alphabet='{}[]:,"ab \\', max_size=80))
def test_the_compiled_filter_reads_any_text_without_fault(line):
    # only decoded lines reach it; anything else must still be read within its bounds (the sanitizer run checks that)
    assert kernel.compiled.plain_structure(line) in (True, False)
    assert kernel.compiled.plain_structure(b":") is False and kernel.compiled.plain_structure(b'":') is False
