"""Every bad spec is a located diagnostic (exit 2), never an internal error, at bounded cost;
after ``check`` says ok, ``compile`` cannot fail."""

from __future__ import annotations

import re
import time

import pytest

import rvmon
from rvmon.dsl.parser import _all_keywords

from .conftest import SPECS
from .helpers import rvmon_cli

MODES = (SPECS / "model_car_modes.rv").read_text()
BASE = (SPECS / "model_car.rv").read_text()


def _outcome(text: str) -> rvmon.SpecError | None:
    """None when the spec compiles; else its SpecError, which must be located and not internal."""
    try:
        spec = rvmon.parse_spec(text, "m.rv")
    except rvmon.SpecError as error:
        assert error.diagnostics, text
        for d in error.diagnostics:
            assert d.line >= 1 and d.column >= 1, error.render()
            assert "internal" not in d.message, error.render()
        error.render()
        return error
    rvmon.compile(spec)  # after check says ok, compile cannot fail
    return None


def _error(text: str) -> str:
    error = _outcome(text)
    assert error is not None, "the spec was accepted"
    return error.render()


def _with_formula(formula: str) -> str:
    return MODES + f'requirement SR-9 "x" mitigates H-01:\n  formula "{formula}"\n'


@pytest.mark.parametrize("depth", [150, 900, 3000])
def test_deep_nesting_is_a_located_error(depth):
    message = _error(_with_formula("not " * depth + "consistent(SR-1)"))
    assert "nests more than 100 operators deep" in message


def test_nesting_within_the_limit_compiles():
    assert _outcome(_with_formula("not " * 90 + "consistent(SR-1)")) is None


@pytest.mark.parametrize(
    ("formula", "needle"),
    [
        ("once[0 s, 1e999 s] consistent(SR-1)", "1e999 is not a finite number"),
        ("once[0 s, 1e300 s] consistent(SR-1)", "longer than the largest interval bound"),
        ("speed > 1e999", "not a finite number"),
        ("count[0 s, 1 s] inconsistent(SR-1) <= 1e999", "not a finite number"),
    ],
)
def test_huge_numbers_in_formulas_are_located(formula, needle):
    message = _error(_with_formula(formula))
    assert needle in message and message.startswith(f"m.rv:{MODES.count(chr(10)) + 2}:"), message


@pytest.mark.parametrize(
    ("title", "needle", "column"),
    [
        (r'"Model\qcar"', "invalid escape in a text", 12),
        (r'"\x41"', "invalid escape in a text", 7),
        (r'"\u00"', "invalid escape in a text", 8),
        ('"a\x01b"', "control character", 8),
        ('"a\tb"', "control character", 8),
        (r'"\ud800"', "lone surrogate", 6),
    ],
)
def test_bad_texts_are_located_at_the_character(title, needle, column):
    message = _error(MODES.replace('"Model car perception consistency"', title, 1))
    assert needle in message and message.startswith(f"m.rv:2:{column}: error:"), message


@pytest.mark.parametrize("newline", ["\r", "\r\n"])
def test_every_line_break_counts_the_same(newline):
    text = MODES.replace("\n", newline)
    assert _outcome(text) is None
    message = _error(text.replace("stale after 250 ms", "stale after 250 furlongs"))
    assert message.startswith("m.rv:12:"), message
    assert message.splitlines()[1].strip() == "lidar object list, stale after 250 furlongs"
    message = _error(text[: text.index("width 0.30 m")])
    assert "ends too early" in message and message.startswith("m.rv:5:"), message


@pytest.mark.parametrize("character", ["\x1c", "\x1e", "\x85", "\u2028", "\u2029", "\x0c", "\x7f"])
def test_a_character_that_an_editor_does_not_break_lines_at_is_a_located_error_at_its_own_place(character):
    """Issue 34: lines end at \\n, \\r\\n or \\r only (the protocol's definition); U+001C, NEL, the Unicode separators
    and other control characters are errors where they stand, in a comment too, and every later line keeps its number."""
    lines = MODES.split("\n")
    at = next(n for n, line in enumerate(lines) if "stale after 250 ms" in line)
    lines[at] += "  # a stray" + character + "here"
    message = _error("\n".join(lines))
    column = len(lines[at].split(character)[0]) + 1
    assert message.startswith(f"m.rv:{at + 1}:{column}: error: control character U+{ord(character):04X}"), message
    shown = message.splitlines()[1]
    assert "stale after 250 ms" in shown and character not in shown  # the line as an editor shows it, the character made visible
    assert len(MODES.split("\n")) == len(lines)


def test_a_byte_order_mark_is_ignored(tmp_path):
    path = tmp_path / "bom.rv"
    path.write_bytes(b"\xef\xbb\xbf" + MODES.encode())
    assert rvmon_cli("check", str(path)).returncode == 0


@pytest.mark.parametrize(
    ("old", "new", "line", "suggestion"),
    [
        ("stale after 250 ms", "stale after 250", 12, "250 ms"),
        ("maximum deceleration 2.0 m/s^2", "maximum deceleration 2.0", 9, "2.0 m/s^2"),
        ("position may differ by at most 0.25 m", "position may differ by at most 0.25", 20, "0.25 m"),
        ("for at most 200 ms", "for at most 200", 28, "200 ms"),
        ("consistent for 2 s", "consistent for 2", 39, "2 s"),
        ("speed is above 0.5 m/s", "speed is above 0.5", 32, "0.5 m/s"),
    ],
)
def test_a_missing_unit_is_reported_at_its_number(old, new, line, suggestion):
    message = _error(MODES.replace(old, new, 1))
    assert f"missing unit: {new.split()[-1]} needs its unit, e.g. {suggestion}" in message, message
    row = MODES.replace(old, new, 1).splitlines()[line - 1]
    assert message.startswith(f"m.rv:{line}:{row.rindex(new.split()[-1]) + 1}:"), message


def test_structure_is_named():
    assert "a threshold belongs inside a hazard section" in _error(
        BASE.replace("hazard H-01", "position may differ by at most 0.25 m\nhazard H-01")
    )
    no_clauses = re.sub(r"(hazard H-01 [^\n]*\n)(?:  [^\n]*\n)+", r"\1", BASE)
    assert "the hazard section ends before its first clause" in _error(no_clauses)


@pytest.mark.parametrize(
    ("clause", "shown"),
    [
        ("height may differ by at most 0.2 m", "'height may differ by at most 0.2 m' in a hazard section"),
        ("width may differ by at most 0.1", "'width may differ by at most 0.10 m' in a hazard section"),
        ("class must be equal", "'class must be equal' in a hazard section"),
    ],
)
def test_a_threshold_outside_a_hazard_names_its_own_attribute_and_the_hazards(clause, shown):
    two_hazards = MODES + '\nhazard H-07 "Ghosts" ASIL A:\n  class must be equal\n'
    message = _error(two_hazards.replace("hazard H-01", f"{clause}\nhazard H-01", 1))
    assert "move it into hazard H-01 or H-07" in message, message
    assert f"expected: {shown}" in message, message
    assert "position may differ" not in message or clause.startswith("position"), message


def test_check_lists_the_class_synonyms(tmp_path):
    spec = tmp_path / "s.rv"
    groups = '  treat "car" and "vehicle" as the same class\n  treat "truck", "lorry" and "vehicle" as the same class\n'
    spec.write_text(BASE + "classes:\n" + groups)
    result = rvmon_cli("check", str(spec))
    assert result.returncode == 0, result.stderr
    assert 'with synonyms: "car" = "lorry" = "truck" = "vehicle" (one class, called "car")' in result.stdout, result.stdout
    plain = rvmon_cli("check", str(SPECS / "model_car.rv"))
    assert "classes: compared by name (case-insensitively); no synonyms declared" in plain.stdout


def test_priorities_and_counts_are_whole_and_bounded():
    assert "priority 1e999 must be a whole number" in _error(MODES.replace("with priority 1", "with priority 1e999"))
    assert "whole number" in _error(MODES.replace("at most 3 times", "at most 1e999 times"))


def test_repeated_transitions_are_checked_in_linear_time():
    end = MODES.index("# What an assessor signs off")  # the end of the mode control section (acceptance: follows it)
    text = MODES[:end] + "  from any mode to minimal risk when SR-3 is violated\n" * 2001 + MODES[end:]
    start = time.perf_counter()
    error = _outcome(text)
    elapsed = time.perf_counter() - start
    assert error is not None and len(error.diagnostics) == 2001  # one per repeated transition, not one per pair
    assert elapsed < 20  # quadratic was 391 s; linear is about 0.5 s here


def test_a_ten_thousand_line_spec_is_checked_in_seconds():
    clauses = "".join(
        f'hazard H-{k} "h" ASIL A:\n  class must be equal\nrequirement SR-{k + 10} "r" mitigates H-{k}:\n'
        "  the perception system must always consistently detect the objects located inside the region of interest using camera and lidar\n"
        for k in range(2500)
    )
    text = BASE + clauses
    assert text.count("\n") > 10_000
    start = time.perf_counter()
    assert _outcome(text) is None
    assert time.perf_counter() - start < 30  # about 1 s here: a bound against super-linear checks, not a speed target


def _mutants():
    """Every keyword of the grammar, in each place it occurs in model_car_modes.rv: deleted, misspelt, doubled."""
    keywords = sorted(k for k in _all_keywords() if re.fullmatch(r"[a-z]+", k))
    for keyword in keywords:
        for match in re.finditer(rf"\b{re.escape(keyword)}\b", MODES):
            start, end = match.span()
            for kind, replacement in (
                ("deleted", ""),
                ("misspelt", keyword[:-1] + "x" + keyword[-1:]),
                ("doubled", f"{keyword} {keyword}"),
            ):
                yield f"{keyword}@{start}:{kind}", MODES[:start] + replacement + MODES[end:]


MUTANTS = list(_mutants())


def test_the_corpus_covers_every_keyword():
    used = {name.split("@")[0] for name, _ in MUTANTS}
    assert len(MUTANTS) > 300 and {"stale", "hazard", "mitigates", "from", "priority", "silent"} <= used


@pytest.mark.parametrize(("name", "text"), MUTANTS[::7], ids=[n for n, _ in MUTANTS[::7]])
def test_every_keyword_mutant_is_located_or_compiles(name, text):
    _outcome(text)


def test_all_keyword_mutants_at_once():
    errors = sum(_outcome(text) is not None for _, text in MUTANTS)
    assert errors > len(MUTANTS) * 0.8
