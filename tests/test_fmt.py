"""rvmon fmt: one canonical layout, idempotent, meaning and comments kept."""

from __future__ import annotations

import random
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rvmon
from rvmon.dsl import ir
from rvmon.dsl.fmt import format_spec

from .conftest import SPECS
from .test_cli import rvmon_cli

SHIPPED = sorted(SPECS.glob("*.rv"))


def meaning(text: str) -> dict:
    """The checked spec without positions: what a reformatting must not change."""

    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if not (k == "line" or k.endswith("_line") or k == "path")}
        if isinstance(value, list | tuple):
            return [strip(v) for v in value]
        return value

    return strip(ir.dump(rvmon.parse_spec(text, "x.rv")))


def scrambled(text: str, seed: int) -> str:
    """The same tokens laid out differently: random spaces and line breaks between tokens, quantities glued."""
    rng = random.Random(seed)
    out = []
    for line in text.splitlines():
        code, hash_, comment = line.partition("#")
        words = re.findall(r'"[^"]*"[:,]?|\S+', code)  # a quoted text is one word
        pieces = []
        for word in words:
            if pieces and re.fullmatch(r"[+-]?[\d.]+", pieces[-1]) and re.fullmatch(r"[A-Za-z%][A-Za-z0-9/^]*[,:]?", word):
                pieces[-1] += rng.choice(["", " "]) + word  # a quantity stays on one line: 0.25 m or 0.25m
            else:
                pieces.append(word)
        sep = [rng.choice([" ", "  ", "\t", "\n    ", " "]) for _ in pieces]
        body = "".join(p + s for p, s in zip(pieces, sep, strict=True)).rstrip()
        out.append(rng.choice(["", " ", "   "]) + body + (("  " + hash_ + comment) if hash_ else ""))
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_formatting_keeps_the_meaning_and_is_idempotent(path):
    text = path.read_text()
    formatted = format_spec(text)
    assert meaning(formatted) == meaning(text)
    assert format_spec(formatted) == formatted


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(SHIPPED), st.integers(0, 10_000))
def test_any_layout_of_the_same_tokens_formats_to_one_text(path, seed):
    text = path.read_text()
    messy = scrambled(text, seed)
    assert meaning(messy) == meaning(text)
    assert format_spec(messy) == format_spec(format_spec(messy))
    assert meaning(format_spec(messy)) == meaning(text)


def test_comments_stay_where_they_were():
    text = (
        (SPECS / "model_car.rv")
        .read_text()
        .replace("  class must be equal\n", "  # why: the HARA says so\n  class must be equal   # exact\n")
    )
    formatted = format_spec(text)
    lines = formatted.splitlines()
    k = lines.index("  # why: the HARA says so")
    assert lines[k + 1] == "  class must be equal  # exact"


def test_check_exits_1_with_a_diff_and_writes_nothing(tmp_path):
    spec = tmp_path / "car.rv"
    spec.write_text((SPECS / "model_car.rv").read_text().replace("0.25 m", "0.25m"))
    before = spec.read_text()
    result = rvmon_cli("fmt", "--check", str(spec))
    assert result.returncode == 1 and "-  position may differ by at most 0.25m" in result.stdout and "+  position" in result.stdout
    assert spec.read_text() == before
    assert rvmon_cli("fmt", str(spec)).returncode == 0
    assert rvmon_cli("fmt", "--check", str(spec)).returncode == 0


def test_a_spec_that_does_not_parse_is_a_located_error(tmp_path):
    spec = tmp_path / "bad.rv"
    spec.write_text('spec "x" version 1\nvehicle "v":\n  length m\n')
    result = rvmon_cli("fmt", str(spec))
    assert result.returncode == 2 and f"{spec}:3:" in result.stderr and "Traceback" not in result.stderr


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(SHIPPED), st.data())
def test_a_half_typed_spec_formats_or_is_a_located_error(path, data):
    text = path.read_text()
    cut = text[: data.draw(st.integers(0, len(text)))]
    try:
        formatted = format_spec(cut)
    except rvmon.SpecError as error:
        assert error.diagnostics and error.diagnostics[0].line >= 0
        return
    assert format_spec(formatted) == formatted
