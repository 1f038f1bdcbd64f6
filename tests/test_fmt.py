"""rvmon fmt: one canonical layout, idempotent, meaning and comments kept."""

from __future__ import annotations

import itertools
import json
import random
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rvmon
from rvmon.dsl import ir
from rvmon.dsl.fmt import format_spec

from .conftest import SPECS
from .helpers import rvmon_cli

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


# ---- wrapping: between clauses, never inside a keyword phrase or a quoted text ----------------------

ROOT = SPECS.parent
GRAMMAR = (ROOT / "src" / "rvmon" / "dsl" / "grammar.lark").read_text()
WIDTH = 100


def keyword_phrases() -> set[tuple[str, str]]:
    """Keywords that follow each other inside one phrase, read off the grammar: a run of quoted keywords in one rule
    (a comma or colon ends a phrase; the grammar's _phrase_ rules are phrases of their own)."""
    pairs = set()
    for run in re.findall(r'(?:"[^"\n]+"[ \t]+)+"[^"\n]+"', GRAMMAR):
        words = re.findall(r'"([^"\n]+)"', run)
        pairs.update((a, b) for a, b in itertools.pairwise(words) if a not in ",:" and b not in ",:")
    return pairs


PHRASES = keyword_phrases()
STRING = re.compile(r'"(?:[^"\\\n]|\\.)*"')


def broken_phrases(formatted: str) -> list[str]:
    """Every place where a line ends inside a keyword phrase: 'region of' / 'interest'."""
    lines = [STRING.sub('"…"', line).split("#")[0].split() for line in formatted.splitlines()]
    return [f"{a[-1]} / {b[0]}" for a, b in itertools.pairwise(lines) if a and b and (a[-1], b[0]) in PHRASES]


def test_the_grammar_names_its_keyword_phrases():
    assert {("region", "of"), ("of", "interest"), ("stale", "after"), ("at", "most"), ("front", "bumper")} <= PHRASES
    assert ("objects", "located") not in PHRASES  # two phrases, as the grammar's _phrase_ rules mark them


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_a_long_sentence_is_wrapped_between_its_phrases(path):
    formatted = format_spec(path.read_text())
    assert broken_phrases(formatted) == []
    assert "  the perception system must always consistently detect the objects\n" in formatted
    assert "\n    located inside the region of interest using camera and lidar\n" in formatted


def test_a_long_title_is_wrapped_before_its_clause_never_inside_it():
    title = '"' + "A title that goes on and on about what the requirement is for " * 2 + '"'
    text = (SPECS / "model_car.rv").read_text().replace('"Consistent perception in the ROI"', title)
    formatted = format_spec(text)
    assert f"requirement SR-1 {title}\n  mitigates H-01:\n" in formatted
    camera = format_spec((SPECS / "passenger_car.rv").read_text())
    assert "  camera front: focal lengths 1400 px and 1400 px, principal point 960 px and 540 px,\n    image 1920 px by 1080 px," in camera


WORDS = ["perception", "environment", "and", "self-perception", "system", "sensor", "fusion", "stack"]
SOURCES = ["radar", "sonar", "thermal", "front_radar", "rear_lidar", "stereo_camera", "ultrasound", "event_camera"]


@st.composite
def long_specs(draw) -> str:
    """The shipped modes spec with long titles, subjects, source lists, hazard lists, mode lists and synonyms."""
    text = (SPECS / "model_car_modes.rv").read_text()
    letters = st.text(st.sampled_from("abcdefghij klmnopqrstuvwxyz,:'"), min_size=1, max_size=150)
    text = text.replace('"Consistent perception in the ROI"', json.dumps(draw(letters)))
    text = text.replace('"Undetected or misclassified obstacle in the driving path"', json.dumps(draw(letters)))
    subject = draw(st.lists(st.sampled_from(WORDS), min_size=1, max_size=12))
    text = text.replace("the perception system", "the " + " ".join(subject), 1)
    extra = draw(st.lists(st.sampled_from(SOURCES), max_size=8, unique=True))
    text = text.replace("  ego state,", "".join(f"  {name} object list, stale after 100 ms\n" for name in extra) + "  ego state,")
    names = ["camera", "lidar", *extra]
    joins = draw(st.lists(st.sampled_from([", ", " and "]), min_size=len(names) - 1, max_size=len(names) - 1))
    text = text.replace("using camera and lidar", "using " + "".join(n + j for n, j in zip(names, [*joins, ""], strict=True)))
    hazards = [f"H-{k:02d}" for k in range(2, 2 + draw(st.integers(0, 12)))]
    declared = "".join(f'hazard {h} "x" ASIL A:\n  class must be equal\n' for h in hazards)
    text = text.replace("requirement SR-1", declared + "requirement SR-1")
    mitigated = " mitigates " + ", ".join(["H-01", *hazards]) + ":"
    text = re.sub(r"(requirement SR-1 .*) mitigates H-01:", lambda m: m.group(1) + mitigated, text)
    modes = draw(st.lists(st.sampled_from(["cautious", "very slow", "limp home", "parked", "handover"]), max_size=5, unique=True))
    text = text.replace("modes nominal, degraded and", "modes " + ", ".join(["nominal", "degraded", *modes]) + " and")
    reach = "".join(f"  from nominal to {mode} when SR-4 is violated with priority {k + 3}\n" for k, mode in enumerate(modes))
    text = text.replace("  initially nominal\n", "  initially nominal\n" + reach)
    classes = st.from_regex(r"[a-h]{1,8}( [a-h]{1,8}){0,2}", fullmatch=True)
    groups = draw(st.lists(st.lists(classes, min_size=2, max_size=9), max_size=3))
    if groups:
        clauses = "".join("  treat " + ", ".join(map(json.dumps, g[:-1])) + f" and {json.dumps(g[-1])} as the same class\n" for g in groups)
        text = text.replace("hazard H-01", "classes:\n" + clauses + "hazard H-01", 1)
    return text


@settings(max_examples=80, deadline=None)
@given(long_specs(), st.integers(0, 10_000))
def test_long_sentences_wrap_between_clauses_and_keep_their_meaning(text, seed):
    messy = scrambled(text, seed)
    formatted = format_spec(messy)
    assert meaning(formatted) == meaning(text)
    assert format_spec(formatted) == formatted
    assert broken_phrases(formatted) == []
    lines = formatted.splitlines()
    assert all(any(s in line for line in lines) for s in STRING.findall(text))  # a quoted text is never broken


def test_every_shipped_spec_is_in_the_canonical_layout():
    result = rvmon_cli("fmt", "--check", *map(str, SHIPPED))
    assert result.returncode == 0, result.stdout + result.stderr


# ---- the spec text of the docs ------------------------------------------------------------------------

DOCUMENTS = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<info>[^\n`]*)\n(?P<body>.*?)^(?P=indent)```[ \t]*$", re.S | re.M)


def fenced_blocks() -> list[tuple[str, str, str]]:
    """(where, info string, text) of every fenced block of the README and the docs."""
    out = []
    for path in DOCUMENTS:
        if not path.is_file():
            continue
        text = path.read_text(encoding="utf-8")
        for match in FENCE.finditer(text):
            indent = len(match["indent"])
            body = "".join(line[indent:] for line in match["body"].splitlines(keepends=True))
            out.append((f"{path.name}:{text[: match.start()].count(chr(10)) + 1}", match["info"].strip(), body))
    return out


def formatted_as_spec_text(body: str) -> str:
    """rvmon fmt's layout of a block of spec text: a whole spec, or whole sections without the header
    (formatted under a header of one line, which is taken off again)."""
    first = next((line for line in body.splitlines() if line.strip() and not line.lstrip().startswith("#")), "")
    if first.startswith("spec "):
        return format_spec(body)
    return format_spec('spec "fragment" version 0\n' + body, "<doc block, a line below its header>").split("\n", 1)[1].lstrip("\n")


SPEC_BLOCKS = [(where, body) for where, info, body in fenced_blocks() if info.split()[:1] == ["rvmon"]]


def test_the_docs_mark_their_spec_text():
    assert len(SPEC_BLOCKS) >= 4 and any(body.startswith("spec ") for _, body in SPEC_BLOCKS)


@pytest.mark.parametrize(("where", "body"), SPEC_BLOCKS, ids=[where for where, _ in SPEC_BLOCKS])
def test_every_spec_block_of_the_docs_is_in_the_canonical_layout(where, body):
    """A block fenced as ```rvmon is spec text: a whole spec (from its 'spec' header) is exactly what rvmon fmt writes,
    and so are whole sections shown without the header (formatted under one, compared without it)."""
    assert formatted_as_spec_text(body) == body, where


def test_spec_text_is_never_left_unmarked():
    """Spec text that rvmon fmt can format is fenced as ```rvmon, so the test above sees it. Unmarked stay what is
    not: sentence templates with placeholders (LENGTH, NAME), single clauses without their section, excerpts ('...')."""
    unmarked = []
    for where, info, body in fenced_blocks():
        if info:
            continue
        try:
            formatted_as_spec_text(body)
        except rvmon.SpecError:
            continue
        unmarked.append(where)
    assert unmarked == []


def test_fmt_reads_a_spec_as_check_does(tmp_path):
    """A missing file or one that is not UTF-8 is a located spec error (exit 2), never an internal error;
    Windows line ends are read as line ends, so a canonical spec with them is already formatted."""
    bad = tmp_path / "bad.rv"
    bad.write_bytes(b'spec "x" version 1\n\xff\n')
    result = rvmon_cli("fmt", str(bad))
    assert result.returncode == 2 and f"{bad}:2:1: error: the spec is not valid UTF-8 text" in result.stderr, result.stderr
    missing = rvmon_cli("fmt", str(tmp_path / "nothere.rv"))
    assert missing.returncode == 2 and "cannot read the spec" in missing.stderr
    crlf = tmp_path / "crlf.rv"
    crlf.write_bytes((SPECS / "model_car.rv").read_bytes().replace(b"\n", b"\r\n"))
    assert rvmon_cli("fmt", "--check", str(crlf)).returncode == 0


def _comments_of(text: str) -> list[str]:
    """Every comment of a spec text, as written (outside strings; the multiset fmt must keep)."""
    from rvmon.dsl.fmt import _comments

    alone, after = _comments(text)
    return sorted([*alone.values(), *after.values()])


def test_a_trailing_comment_on_a_line_that_is_split_is_kept_once():
    """Issue 34: the vehicle's properties on one line with a comment became four lines each ending with it."""
    text = (SPECS / "model_car.rv").read_text()
    vehicle = re.search(r"(?m)^vehicle[^\n]*\n((?:  [^\n]*\n)+)", text)
    properties = " ".join(line.strip() for line in vehicle.group(1).splitlines())
    squeezed = text.replace(vehicle.group(1), "  " + properties + "  # HARA rev 3\n")
    formatted = format_spec(squeezed)
    assert formatted.count("# HARA rev 3") == 1
    assert meaning(formatted) == meaning(text)
    assert format_spec(formatted) == formatted


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(SHIPPED), st.integers(0, 10_000), st.data())
def test_fmt_keeps_every_comment_exactly_once(path, seed, data):
    """Comments after any line, on lines of their own, in a scrambled layout: the same multiset comes out, and fmt is idempotent."""
    rng = random.Random(seed)
    lines = path.read_text().splitlines()
    out = []
    for n, line in enumerate(lines):
        if rng.random() < 0.15:
            out.append(" " * rng.choice([0, 2, 4]) + f"# alone {n}")
        if line.strip() and "#" not in line and rng.random() < 0.3:
            line += f"  # after {n}"
        out.append(line)
    text = scrambled("\n".join(out) + "\n", seed) if data.draw(st.booleans()) else "\n".join(out) + "\n"
    formatted = format_spec(text)
    assert _comments_of(formatted) == _comments_of(text)
    assert format_spec(formatted) == formatted
    assert meaning(formatted) == meaning(text)


def test_an_escaped_quote_in_a_title_is_no_end_of_the_text_and_no_comment():
    """From a review: '\\"' closed the string for the comment scanner, so '#1\\" check...' became a comment that grew each run."""
    text = (SPECS / "model_car.rv").read_text().replace('"Consistent perception in the ROI"', '"the \\"#1\\" check"')
    formatted = format_spec(text)
    assert _comments_of(formatted) == _comments_of(text) and format_spec(formatted) == formatted
    assert 'requirement SR-1 "the \\"#1\\" check" mitigates H-01:' in formatted.split("\n")
