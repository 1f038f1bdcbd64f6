"""Acceptance criteria: the DSL section (checked, formatted, diffed) and their exact statistics."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import beta, binom, chi2, poisson

import rvmon
from rvmon.dsl import ir
from rvmon.dsl.diff import diff
from rvmon.dsl.fmt import format_spec
from rvmon.evidence import acceptance as acc
from rvmon.evidence.acceptance import DriveResult, Exposure, RequirementResult, Results, evaluate

from .conftest import SPECS
from .test_spec_language import _error, _located

MODES = (SPECS / "model_car_modes.rv").read_text()
BASE = MODES[: MODES.index("# What an assessor signs off")]


def _spec(*criteria: str) -> ir.Spec:
    return rvmon.parse_spec(BASE + "acceptance:\n" + "".join(f"  {c}\n" for c in criteria), "x.rv")


def _bad(criterion: str) -> tuple[str, str]:
    text = BASE + "acceptance:\n  " + criterion + "\n"
    return _error(text), text


# --- the language ---------------------------------------------------------------------------
def test_the_shipped_example_section():
    spec = rvmon.load_spec(SPECS / "model_car_modes.rv")
    keys = [c.key for c in spec.acceptance]
    assert keys == ["SR-1 inconsistent per h", "SR-1 no_data of the driving time", "SR-2 violated per km", "every drive complete"]
    first = spec.acceptance[0]
    assert (first.count, first.per, first.exposure, first.confidence) == (1, 1000.0, "h", 0.95)
    assert MODES.splitlines()[first.line - 1].strip() == first.text


def test_every_form_of_sentence():
    spec = _spec(
        "SR-1 may be inconsistent at most twice per 2000000 lists, at 99.9 % confidence",
        "SR-1 may be without data at most 4 times per 100 km of driving, at 90 % confidence",
        "SR-2 may be violated for at most 2 % of its verdicts, at 95 % confidence",
        "SR-3 may have no data for at most 0 % of the driving time",
        "every drive must be complete",
    )
    rate, black, share, time, complete = spec.acceptance
    assert (rate.count, rate.exposure, rate.confidence) == (2, "lists", 0.999)
    assert (black.verdict, black.count, black.per, black.exposure) == ("no_data", 4, 100.0, "km")
    assert (share.kind, share.of, share.fraction, share.verdict) == ("fraction", "verdicts", 0.02, "violated")
    assert (time.of, time.fraction, time.confidence) == ("time", 0.0, None)
    assert (complete.kind, complete.without_rejections) == ("complete", False)


def test_the_section_is_optional_and_absent_from_the_dump():
    assert "acceptance" not in ir.dump(rvmon.parse_spec(BASE, "x.rv"))
    assert len(ir.dump(rvmon.load_spec(SPECS / "model_car_modes.rv"))["acceptance"]) == 4


@pytest.mark.parametrize(
    ("criterion", "needle", "where"),
    [
        ("SR-9 may be inconsistent at most once per 1000 h, at 95 % confidence", "undeclared requirement 'SR-9'; did you mean", "SR-9"),
        ("SR-2 may be inconsistent at most once per 1000 h, at 95 % confidence", "SR-2 is a temporal requirement: it is never", "SR-2"),
        ("SR-1 may be violated at most once per 1000 h, at 95 % confidence", "SR-1 is a consistency requirement: it is never", "SR-1"),
        ("SR-1 may be inconsistent at most 0 times per 1000 h, at 95 % confidence", "can never be shown by driving", "0"),
        ("SR-1 may be inconsistent at most 2.5 times per 1000 h, at 95 % confidence", "a whole number from 1 to", "2.5"),
        ("SR-1 may be inconsistent at most once per 1000 s, at 95 % confidence", "unknown unit 's' for an exposure", "s,"),
        ("SR-1 may be inconsistent at most once per 1e13 h, at 95 % confidence", "an exposure of 1e13 h is outside", "1e13 h"),
        ("SR-1 may be inconsistent at most once per 1000 h", "this criterion needs its confidence", "SR-1 may"),
        ("SR-1 may be inconsistent at most once per 1000 h, at 95 m confidence", "a confidence is written in %, not 'm'", "m confidence"),
        (
            "SR-1 may be inconsistent at most once per 1000 h, at 100 % confidence",
            "a confidence of 100 % is outside [50 %, 100 %)",
            "100 %",
        ),
        ("SR-1 may be inconsistent at most once per 1000 h, at 40 % confidence", "a confidence of 40 % is outside", "40 %"),
        ("SR-1 may have no data for at most 100 % of the driving time", "a share of 100 % is outside [0 %, 100 %)", "100 %"),
        ("SR-1 may have no data for at most 0.1 % of the driving time, at 95 % confidence", "is measured, not estimated", "95 %"),
        ("SR-1 may have no data for at most 0 % of its verdicts, at 95 % confidence", "a share of 0 % is outside (0 %, 100 %)", "0 %"),
        ("SR-1 may have no data for at most 1 % of its verdicts", "this criterion needs its confidence", "SR-1 may"),
        ("SR-1 may have no data for at most 1 h of its verdicts, at 95 % confidence", "a share is written in %, not 'h'", "h of"),
    ],
)
def test_located_errors(criterion, needle, where):
    message, text = _bad(criterion)
    assert needle in message, message
    line = len(text.splitlines())
    _located(message, line, text.splitlines()[-1].index(where) + 1)


@pytest.mark.parametrize(
    ("criterion", "needle", "column"),
    [
        ("SR-1 may be inconsistent at most once per 1000 of driving, at 95 % confidence", "1000 needs its unit, e.g. 1000 h", 45),
        ("SR-1 may be inconsistent at most once per 1000 h, at 95 confidence", "95 needs its unit, e.g. 95 %", 56),
        ("SR-1 may have no data for at most 0.1 of the driving time", "0.1 needs its unit, e.g. 0.1 %", 37),
        (
            "SR-1 may be inconsistent at most once per 1000 h, at 95 % confidance",
            "unknown keyword 'confidance'; did you mean 'confidence'?",
            61,
        ),
        ("every drive must be complet", "unknown keyword 'complet'; did you mean 'complete'?", 23),
        ("SR-1 may be inconsistant at most once per 1000 h, at 95 % confidence", "did you mean 'inconsistent'?", 15),
    ],
)
def test_syntax_errors_say_what_fits(criterion, needle, column):
    message, text = _bad(criterion)
    assert needle in message, message
    _located(message, len(text.splitlines()), column)


def test_a_criterion_given_twice_and_a_second_section():
    same = "SR-1 may be inconsistent at most once per 1000 h, at 95 % confidence"
    message, text = _bad(same + "\n  SR-1 may be inconsistent at most 3 times per 5000 h, at 99 % confidence")
    assert "an acceptance criterion on SR-1 inconsistent per h is given twice (first on line" in message
    _located(message, len(text.splitlines()), 3)
    message = _error(BASE + "acceptance:\n  every drive must be complete\nacceptance:\n  every drive must be complete\n")
    assert "duplicate 'acceptance' section" in message


def test_fmt_round_trips_and_keeps_the_sentence():
    sentences = "  SR-1 may be inconsistent at most once per 1000h\n    of driving ,at 95% confidence\n  every drive must be complete\n"
    text = BASE + "acceptance:\n" + sentences
    formatted = format_spec(text)
    assert "  SR-1 may be inconsistent at most once per 1000 h of driving, at 95 % confidence\n" in formatted
    assert format_spec(formatted) == formatted
    before, after = rvmon.parse_spec(text, "a.rv").acceptance, rvmon.parse_spec(formatted, "b.rv").acceptance
    assert [c.text for c in before] == [c.text for c in after] and before[0].text.endswith("at 95 % confidence")


def test_diff_matches_criteria_by_what_they_bound():
    old = _spec("SR-1 may be inconsistent at most once per 1000 h, at 95 % confidence")
    new = _spec("SR-1 may be inconsistent at most once per 1000 h, at 99 % confidence", "every drive must be complete")
    rendered = [c.render() for c in diff(old, new)]
    assert rendered == [
        f"acceptance criterion SR-1 inconsistent per h: confidence 95 % -> 99 % (line {old.acceptance[0].line})",
        f"acceptance criterion every drive complete: added (line {new.acceptance[1].line})",
    ]
    assert [c.render() for c in diff(rvmon.parse_spec(BASE, "a.rv"), old)] == [
        f"acceptance criteria: added (line {old.acceptance[0].line})"
    ]


# --- the exact bounds -------------------------------------------------------------------------
def test_known_table_values():
    assert acc.poisson_upper(0, 0.95) == pytest.approx(2.9957, abs=1e-4)
    assert acc.poisson_upper(1, 0.95) == pytest.approx(4.7439, abs=1e-4)
    assert acc.poisson_upper(0, 0.95) * 1000 == pytest.approx(-math.log(0.05) * 1000)
    assert acc.binomial_upper(0, 100, 0.95) == pytest.approx(1 - 0.05 ** (1 / 100))
    assert acc.trials_needed(0, 0, 0.95, 0.01) == math.ceil(math.log(0.05) / math.log(0.99))  # 299, the rule of three's


confidences = st.sampled_from([0.5, 0.8, 0.9, 0.95, 0.99, 0.999])


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 500), confidences)
def test_the_poisson_bounds_are_exact(events, c):
    upper, lower = acc.poisson_upper(events, c), acc.poisson_lower(events, c)
    assert poisson.cdf(events, upper) == pytest.approx(1 - c, rel=1e-6)  # P(X <= n | upper) = 1 - c
    if events:
        assert poisson.sf(events - 1, lower) == pytest.approx(1 - c, rel=1e-6)  # P(X >= n | lower) = 1 - c
    assert lower <= events <= upper or events == 0


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 5000), st.data(), confidences)
def test_the_binomial_bounds_are_clopper_pearson(trials, data, c):
    hits = data.draw(st.integers(0, trials))
    upper, lower = acc.binomial_upper(hits, trials, c), acc.binomial_lower(hits, trials, c)
    if hits < trials:
        assert upper == pytest.approx(beta.ppf(c, hits + 1, trials - hits))
        assert binom.cdf(hits, trials, upper) == pytest.approx(1 - c, rel=1e-5, abs=1e-12)
    if hits:
        assert binom.sf(hits - 1, trials, lower) == pytest.approx(1 - c, rel=1e-5, abs=1e-12)
    assert lower <= hits / trials <= upper


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 20), st.integers(0, 3000), st.sampled_from([0.001, 0.01, 0.05, 0.2]), confidences)
def test_trials_needed_is_the_least_that_shows_the_share(hits, trials, share, c):
    needed = acc.trials_needed(hits, trials, c, share)
    assert needed >= trials and acc.binomial_upper(hits, needed, c) <= share
    if needed > max(trials, hits + 1):
        assert acc.binomial_upper(hits, needed - 1, c) > share


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 50), st.floats(1e-3, 1e6), st.integers(1, 10), st.sampled_from([1.0, 1000.0, 1e4]), confidences)
def test_a_rate_is_met_exactly_when_the_upper_bound_allows_it(events, hours, count, per, c):
    spec = _spec(f"SR-1 may be inconsistent at most {count} times per {per:g} h, at {c * 100:g} % confidence")
    (result,) = evaluate(spec, Exposure(hours=hours), Results({"SR-1": RequirementResult(red_episodes=events)}))
    upper = chi2.ppf(c, 2 * events + 2) / 2 / hours * per
    assert result.bound == pytest.approx(upper)
    assert (result.status == "met") == (upper <= count)
    if result.status == "not met":
        assert chi2.ppf(1 - c, 2 * events) / 2 / hours * per > count
    if result.status == "not enough exposure":
        assert result.needed > hours and acc.poisson_upper(events, c) / result.needed * per == pytest.approx(count)


# --- evaluate ---------------------------------------------------------------------------------
SHIPPED = rvmon.load_spec(SPECS / "model_car_modes.rv")


def _results(**counts) -> Results:
    return Results(
        {"SR-1": RequirementResult(**counts), "SR-2": RequirementResult(red_episodes=counts.get("red_episodes", 0))},
        {"ts1": DriveResult(), "ts2": DriveResult()},
    )


def test_zero_episodes_over_too_little_driving_is_not_enough_exposure_with_what_would_do():
    first = evaluate(SHIPPED, Exposure(hours=10, km=300), _results())[0]
    assert (first.status, first.observed, first.allowed, first.unit) == ("not enough exposure", 0.0, 1.0, "per 1000 h")
    assert first.needed == pytest.approx(2995.73, abs=0.01) and "2996 h would show it" in first.reason
    assert first.to_dict()["needed"] == first.needed and first.to_dict()["line"] == SHIPPED.acceptance[0].line


def test_statuses_over_enough_driving():
    results = evaluate(SHIPPED, Exposure(hours=4000, km=2e5), _results(black_seconds=3.0))
    assert [r.status for r in results] == ["met", "met", "met", "met"]
    results = evaluate(SHIPPED, Exposure(hours=4000, km=2e5), _results(red_episodes=40, black_seconds=1e5))
    assert [r.status for r in results] == ["not met", "not met", "not met", "met"]
    assert results[1].observed == pytest.approx(1e5 / (4000 * 3600) * 100) and results[1].bound is None


def test_unknown_distance_and_no_driving_are_never_met():
    results = evaluate(SHIPPED, Exposure(hours=0.0), Results({"SR-1": RequirementResult(), "SR-2": RequirementResult()}))
    assert [r.status for r in results] == ["not enough exposure"] * 4
    assert results[2].reason == "the distance driven is not known" and results[3].reason == "no drive"


def test_a_drive_with_rejected_input_fails_the_completeness_criterion():
    results = Results({"SR-1": RequirementResult(), "SR-2": RequirementResult()},
                      {"hw": DriveResult(rejected=584), "ts1": DriveResult(), "x": DriveResult(complete=False)})  # fmt: skip
    complete = evaluate(SHIPPED, Exposure(hours=1), results)[3]
    assert complete.status == "not met" and complete.observed == 2.0
    assert complete.reason == "2 of 3 drives: hw (584 rejected lines), x (incomplete)"
    lenient = _spec("every drive must be complete")
    assert evaluate(lenient, Exposure(hours=1), results)[0].reason == "1 of 3 drives: x (incomplete)"


def test_a_share_of_the_verdicts_uses_clopper_pearson():
    spec = _spec("SR-1 may have no data for at most 1 % of its verdicts, at 95 % confidence")
    (few,) = evaluate(spec, Exposure(hours=1), Results({"SR-1": RequirementResult(verdicts=100)}))
    assert few.status == "not enough exposure" and few.needed == 299.0 and few.bound == pytest.approx(2.9513, abs=1e-4)
    (many,) = evaluate(spec, Exposure(hours=1), Results({"SR-1": RequirementResult(verdicts=10_000, black_verdicts=50)}))
    assert many.status == "met" and many.observed == pytest.approx(0.5)
    (bad,) = evaluate(spec, Exposure(hours=1), Results({"SR-1": RequirementResult(verdicts=10_000, black_verdicts=300)}))
    assert bad.status == "not met"


def test_missing_counts_are_an_error_never_zero():
    with pytest.raises(ValueError, match="no counts for requirement SR-1"):
        evaluate(SHIPPED, Exposure(hours=1), Results({}, {}))


def test_a_spec_without_criteria_has_none():
    assert evaluate(rvmon.parse_spec(BASE, "x.rv"), Exposure(hours=1), Results()) == []


@pytest.mark.parametrize("name", ["drive", "once", "per", "operating", "acceptance", "every", "confidence"])
def test_the_new_words_stay_free_as_names(name):
    text = BASE.replace("camera object list", f"{name} object list").replace("using camera and", f"using {name} and")
    assert rvmon.parse_spec(text, "x.rv").requirements[0].sources == (name, "lidar")
