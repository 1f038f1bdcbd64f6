"""Temporal requirements in the spec, and Mode Control, end to end."""

from __future__ import annotations

import json

import pytest
from hypothesis import HealthCheck, given, settings

import rvmon
import rvmon.temporal
from rvmon.monitor.records import ModeChange

from .conftest import SPECS, ego, obj, objects
from .helpers import examples
from .test_back_to_back import drives

MODES_SPEC = SPECS / "model_car_modes.rv"
SCENARIO = SPECS / "scenarios" / "degrade_and_recover.jsonl"


def records(spec=MODES_SPEC, log=SCENARIO):
    return list(rvmon.compile(rvmon.load_spec(spec)).run(rvmon.read_events(log)))


def test_degrades_and_recovers_at_the_exact_times():
    out = records()
    core = [(r.t, r.verdict.value) for r in out if isinstance(r, rvmon.Verdict) and r.requirement == "SR-1"]
    # Independently of the automata: where the inconsistent run first lasts > 200 ms,
    # and where the consistent run after it first lasts >= 2 s.
    start = next(t for t, v in core if v == "inconsistent")
    degrade = next(t for t, v in core if t > start and t - start > 0.2)
    assert all(v == "inconsistent" for t, v in core if start <= t <= degrade)
    again = next(t for t, v in core if t > degrade and v == "consistent")
    recover = next(t for t, v in core if t - again >= 2.0)
    assert all(v == "consistent" for t, v in core if again <= t <= recover)

    changes = [r for r in out if isinstance(r, ModeChange)]
    assert [(c.t, c.source, c.target) for c in changes] == [(degrade, "nominal", "degraded"), (recover, "degraded", "nominal")]
    assert (degrade, recover) == (2.2125, 4.6455)  # the shipped log, for the record
    assert changes[0].because["requirement"] == "SR-2"
    assert changes[0].because["witness"].startswith(f"inconsistent continuously from {start:.4f} s to {degrade:.4f} s")
    assert changes[1].because["requirement"] == "SR-1" and changes[1].because["spec_line"] == 39


def test_temporal_verdicts_are_in_the_same_stream():
    out = records()
    sr2 = [r for r in out if isinstance(r, rvmon.Verdict) and r.requirement == "SR-2"]
    assert {r.verdict.value for r in sr2} == {"no_data", "satisfied", "violated"}
    assert sr2[0].verdict.value == "no_data" and sr2[0].trace.missing == ("SR-1",)  # before SR-1's first evaluation
    violated = next(r for r in sr2 if r.verdict.value == "violated")
    assert violated.trace.formula == "not (inconsistent(SR-1) since(200 ms, inf) inconsistent(SR-1))"
    assert violated.trace.witness.endswith("> 200 ms, spec line 27")
    record = json.loads(rvmon.to_json(next(r for r in out if isinstance(r, ModeChange))))
    assert list(record) == ["kind", "t", "from", "to", "because"]


def test_mode_is_exposed_and_a_silent_lidar_means_minimal_risk():
    monitor = rvmon.compile(rvmon.load_spec(MODES_SPEC))
    assert monitor.mode == "nominal"
    monitor.feed(ego(0.0))
    monitor.feed(objects("lidar", 0.0))
    t = 0.0
    changes = []
    while t < 1.0:
        t = round(t + 0.033, 3)
        monitor.feed(ego(t))
        changes += [r for r in monitor.feed(objects("camera", t)) if isinstance(r, ModeChange)]
    (change,) = changes
    assert change.target == "minimal risk" and monitor.mode == "minimal risk"
    assert change.t == 0.33  # the first instant at which the lidar list is older than 300 ms
    assert "no lidar list for 330.0 ms" in change.because["witness"]


def test_an_ego_signal_without_a_fresh_ego_state_is_no_data(model_car_text):
    text = model_car_text + 'requirement SR-9 "Fast only":\n  formula "speed < 5"\n'
    monitor = rvmon.compile(rvmon.parse_spec(text, "x.rv"))
    out = monitor.feed(objects("camera", 0.0, obj("c1", 1.2, 0.0)))
    (sr9,) = [r for r in out if r.requirement == "SR-9"]
    assert sr9.verdict.value == "no_data" and sr9.trace.missing == ("ego",)


BASE = MODES_SPEC.read_text()


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ("to degraded when SR-2", "to degradd when SR-2", "undeclared mode 'degradd'"),
        ("when SR-2 is violated", "when SR-7 is violated", "undeclared requirement 'SR-7'"),
        ("when SR-2 is violated", "when SR-2 is consistent", "SR-2 is a temporal requirement: it is never 'consistent'"),
        ("SR-1 has been consistent", "SR-1 has been satisfied", "SR-1 is a consistency requirement"),
        (" with priority 2", "", "can fire at once"),
        ("  from any mode to minimal risk when SR-3 is violated\n", "", "mode 'minimal risk' can never be reached"),
        ("initially nominal", "initially cruise", "undeclared mode 'cruise'"),
        ("SR-1 may be inconsistent for", "SR-9 may be inconsistent for", "undeclared requirement 'SR-9'"),
        ("the lidar must never", "the radar must never", "undeclared source 'radar'"),
        ("for at most 200 ms", "for at most 200 m", "wrong unit 'm'"),
        ("at most 3 times", "at most 2.5 times", "whole number"),
        ("above 0.5 m/s", "above 0.5 m", "wrong unit 'm'"),
    ],
)
def test_mode_and_temporal_errors_are_located(old, new, needle):
    assert old in BASE
    with pytest.raises(rvmon.SpecError) as info:
        rvmon.parse_spec(BASE.replace(old, new, 1), "modes.rv")
    assert needle in str(info.value)
    assert str(info.value).startswith("modes.rv:")


@pytest.mark.parametrize(
    ("formula", "token", "needle"),
    [
        ("historically[0 s, 1 s] not inconsistnt(SR-1)", "inconsistnt", "did you mean 'inconsistent(SR-1)'"),
        ("speed", "speed", "'speed' is a number"),
        ("once[0 s, 1 s) silent(lidar) > 1", "silent", "true or false, not a number"),
        ("once[1 s, 0 s] consistent(SR-1)", "0 s]", "inverted interval"),
    ],
)
def test_formula_escape_errors_point_into_the_string(model_car_text, formula, token, needle):
    text = model_car_text + f'requirement SR-9 "x":\n  formula "{formula}"\n'
    column = len('  formula "') + formula.index(token) + 1
    with pytest.raises(rvmon.SpecError) as info:
        rvmon.parse_spec(text, "x.rv")
    line = len(model_car_text.splitlines()) + 2
    assert str(info.value).startswith(f"x.rv:{line}:{column}:"), str(info.value)
    assert needle in str(info.value)


def test_compile_writes_dot_and_json(tmp_path, capsys):
    from rvmon.cli.commands import main

    assert main(["compile", str(MODES_SPEC), "--json", "-o", str(tmp_path / "a.json")]) == 0
    data = json.loads((tmp_path / "a.json").read_text())
    assert [r["id"] for r in data["requirements"]] == ["SR-2", "SR-3", "SR-4"]
    assert data["requirements"][0]["nodes"][2]["operator"] == "since"
    assert data["mode_control"]["initial"] == "nominal"
    assert main(["compile", str(MODES_SPEC)]) == 0
    dot = capsys.readouterr().out
    assert dot.startswith("digraph") and dot.count("{") == dot.count("}")
    assert '"m:degraded" -> "m:nominal" [label="SR-1 consistent for 2 s"]' in dot


def test_check_prints_the_formula_of_each_sentence(capsys):
    from rvmon.cli.commands import main

    assert main(["check", str(MODES_SPEC)]) == 0
    out = capsys.readouterr().out
    assert "requirement SR-2 (line 27): not (inconsistent(SR-1) since(200 ms, inf) inconsistent(SR-1))" in out
    assert "requirement SR-3 (line 29): age(lidar) <= 0.3" in out


SENTENCES = {
    "SR-1 may be {verdict} for at most 250 ms": "not ({p} since(250 ms, inf) {p})",
    "SR-1 may be {verdict} at most 2 times within 1500 ms": "count[0 s, 1500 ms] ({p} and not prev {p}) <= 2",
}
VERDICTS = {"inconsistent": "inconsistent(SR-1)", "without data": "no_data(SR-1)", "not consistent": "(not consistent(SR-1))"}
SCOPES = {"": None, "while speed is above 18 km/h, ": "speed > 5", "while acceleration is below -1 m/s^2, ": "acceleration < -1"}


@pytest.mark.parametrize("scope", sorted(SCOPES))
@pytest.mark.parametrize("verdict", sorted(VERDICTS))
@pytest.mark.parametrize("sentence", sorted(SENTENCES))
def test_every_combination_of_a_sentence_compiles_to_its_template(model_car_text, scope, verdict, sentence):
    text = model_car_text + f'requirement SR-9 "x":\n  {scope}{sentence.format(verdict=verdict)}\n'
    (temporal,) = rvmon.parse_spec(text, "x.rv").temporal
    p = VERDICTS[verdict] if SCOPES[scope] is None else f"({VERDICTS[verdict]} and {SCOPES[scope]})"
    assert temporal.formula == SENTENCES[sentence].format(p=p)
    rvmon.temporal.compile_formula(temporal.formula)  # and the formula compiles


@pytest.mark.parametrize("scope", sorted(SCOPES))
def test_never_silent_with_every_scope(model_car_text, scope):
    text = model_car_text + f'requirement SR-9 "x":\n  {scope}the camera must never be silent for more than 150 ms\n'
    (temporal,) = rvmon.parse_spec(text, "x.rv").temporal
    core = "age(camera) <= 0.15"
    assert temporal.formula == (core if SCOPES[scope] is None else f"{SCOPES[scope]} -> {core}")


ISSUE_EXAMPLE = """
requirement SR-2 "Tolerated" mitigates H-01:
  SR-1 may be inconsistent for at most 200 ms
requirement SR-3 "Alive":
  the lidar must never be silent for more than 300 ms
mode control:
  initially nominal
  from nominal to degraded when SR-2 is violated
  from any mode to minimal risk when SR-3 is violated
  from degraded to nominal when SR-1 has been consistent for 2 s
"""


def test_modes_may_be_left_implicit_as_in_the_issue(model_car_text):
    spec = rvmon.parse_spec(model_car_text + ISSUE_EXAMPLE, "issue.rv")
    assert spec.modes.modes == ("nominal", "degraded", "minimal risk")
    out = list(rvmon.compile(spec).run(rvmon.read_events(SCENARIO)))
    assert [(c.t, c.target) for c in out if isinstance(c, ModeChange)] == [(2.2125, "degraded"), (4.6455, "nominal")]


def test_semantics_chosen_per_requirement(model_car_text):
    text = model_car_text + (
        'requirement SR-8 "Dense":\n  formula: "once[0 s, 50 ms] inconsistent(SR-1)" with piecewise semantics\n'
        'requirement SR-9 "Points":\n  formula "once[0 s, 50 ms] inconsistent(SR-1)", with points semantics\n'
    )
    spec = rvmon.parse_spec(text, "x.rv")
    assert [(t.id, t.semantics) for t in spec.temporal] == [("SR-8", "piecewise"), ("SR-9", "points")]
    monitor = rvmon.compile(spec)
    assert [t.monitor.semantics for t in monitor.temporal] == ["piecewise", "points"]
    out = list(monitor.run(rvmon.read_events(SCENARIO)))
    dense = [r.verdict.value for r in out if isinstance(r, rvmon.Verdict) and r.requirement == "SR-8"]
    points = [r.verdict.value for r in out if isinstance(r, rvmon.Verdict) and r.requirement == "SR-9"]
    assert "satisfied" in dense and "violated" in dense and len(dense) == len(points)
    bad = model_car_text + 'requirement SR-8 "x":\n  SR-1 may be inconsistent at most 3 times within 1 s with piecewise semantics\n'
    with pytest.raises(rvmon.SpecError, match="no meaning in the piecewise semantics"):
        rvmon.parse_spec(bad, "x.rv")


def _requirement(sentence: str) -> str:
    return (SPECS / "model_car.rv").read_text() + f'requirement SR-9 "x" mitigates H-01:\n  {sentence}\n'


@pytest.mark.parametrize(
    ("sentence", "while_no_data"),
    [
        ("SR-1 may be inconsistent for at most 200 ms", "no_data"),  # inconsistent(SR-1) alone: no evidence either way
        ("while speed is above 0.1 m/s, SR-1 may be inconsistent at most 3 times within 1 s", "no_data"),
        ("SR-1 may be without data for at most 200 ms", "violated"),  # reads no_data(SR-1) itself: evaluated (270 ms)
        ("SR-1 may be not consistent for at most 50 ms", "violated"),  # counts no data as not consistent: evaluated
        ('formula "not inconsistent(SR-1) or no_data(SR-1)"', "satisfied"),
    ],
)
def test_a_temporal_requirement_is_never_satisfied_for_want_of_evidence(tmp_path, sentence, while_no_data):
    """While SR-1 has no data (the lidar never delivers), a formula over inconsistent(SR-1) alone is no_data,
    never satisfied; one that says what missing data means is evaluated as written."""
    spec = rvmon.parse_spec(_requirement(sentence), "m.rv")
    monitor = rvmon.compile(spec)
    out = []
    for k in range(10):
        out += monitor.feed({"kind": "ego", "t": k * 0.03, "speed": 0.5, "steering_angle": 0.0})
        out += monitor.feed({"kind": "objects", "source": "camera", "t": k * 0.03 + 0.01, "objects": []})
    sr1 = {r.verdict.value for r in out if r.requirement == "SR-1"}
    sr9 = [r for r in out if r.requirement == "SR-9"]
    assert sr1 == {"no_data"} and sr9
    assert sr9[-1].verdict.value == while_no_data, [r.verdict.value for r in sr9]
    if while_no_data == "no_data":
        assert {r.verdict.value for r in sr9} == {"no_data"} and sr9[0].trace.missing == ("SR-1",)


@settings(max_examples=examples(40), deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(lines=drives())
def test_the_evidence_rule_only_turns_satisfied_into_no_data(lines):
    """The automata step at every instant whatever R's data: against the same monitor without the rule, every
    verdict is the same except satisfied -> no_data, and every violation and mode change is kept."""
    from rvmon.io.jsonl import parse_lines
    from rvmon.monitor.stream import Summary, drive
    from rvmon.monitor.temporal_verdicts import CompiledTemporal

    def records(rule: bool) -> list:
        with pytest.MonkeyPatch.context() as patch:
            if not rule:
                patch.setattr(CompiledTemporal, "needs_verdicts", property(lambda self: ()))
            return list(drive(rvmon.compile(rvmon.load_spec(MODES_SPEC)), parse_lines(lines), Summary()))

    with_rule, without = records(True), records(False)
    assert len(with_rule) == len(without)
    for new, old in zip(with_rule, without, strict=True):
        if isinstance(old, rvmon.Verdict) and old.verdict.value == "satisfied" and new.verdict.value == "no_data":
            assert new.trace.missing and new.requirement == old.requirement and new.t_ns == old.t_ns
            continue
        assert rvmon.to_json(new) == rvmon.to_json(old)


def _gappy_drive(plan: list[tuple[float, float, str]], end: float = 3.0) -> list[dict]:
    """Ego at 50 Hz at 1 m/s; the camera sees a pedestrian every 20 ms; the lidar agrees ('ok'), sees a car
    ('bad': inconsistent) or says nothing ('none': SR-1 black once it is stale) where ``plan`` says."""
    events, seq = [], {"camera": 0, "lidar": 0}
    ped = {"id": "x", "x": 1.2, "y": 0.04, "width": 0.3, "height": 0.9, "confidence": 0.8}
    for i in range(int(end / 0.02)):
        t = round(i * 0.02, 4)
        events.append({"kind": "ego", "t": t, "speed": 1.0, "steering_angle": 0.0, "acceleration": 0.0})
        state = next((s for a, b, s in plan if a <= t < b), "ok")
        if state != "none":
            cls = "pedestrian" if state == "ok" else "car"
            lidar = [ped | {"id": "l1", "class": cls}]
            events.append({"kind": "objects", "source": "lidar", "t": round(t + 0.002, 4), "seq": seq["lidar"], "objects": lidar})
            seq["lidar"] += 1
        camera = [ped | {"id": "c1", "class": "pedestrian"}]
        events.append({"kind": "objects", "source": "camera", "t": round(t + 0.004, 4), "seq": seq["camera"], "objects": camera})
        seq["camera"] += 1
    return events


def _gappy_spec():
    text = MODES_SPEC.read_text().replace("stale after 250 ms", "stale after 60 ms").replace("for at most 200 ms", "for at most 400 ms")
    text = text.replace("3 times within 1 s", "3 times within 2 s")
    return rvmon.compile(rvmon.parse_spec(text, "m.rv"))


def test_no_data_between_inconsistencies_neither_merges_nor_hides_them():
    """Four one-list inconsistencies, each followed by ~100 ms without lidar, within 2 s: SR-4 ('at most 3
    times within 2 s') is violated and Mode Control degrades; 200 ms inconsistent, 120 ms black, 200 ms
    inconsistent is not one 400 ms run for SR-2 (a review found both when no-data instants were skipped)."""
    starts = [1.0 + k * 0.12 for k in range(4)]
    plan = [p for a in starts for p in ((a - 0.001, a + 0.001, "bad"), (a + 0.001, a + 0.119, "none"))]
    monitor = _gappy_spec()
    out = [r for e in _gappy_drive(plan[:-1]) for r in monitor.feed(e)]
    sr4 = [r for r in out if isinstance(r, rvmon.Verdict) and r.requirement == "SR-4"]
    assert any(r.verdict.value == "violated" for r in sr4)
    assert [c.target for c in out if isinstance(c, ModeChange)][:1] == ["degraded"]
    monitor = _gappy_spec()
    out = [r for e in _gappy_drive([(1.0, 1.2, "bad"), (1.2, 1.35, "none"), (1.35, 1.55, "bad")]) for r in monitor.feed(e)]
    assert not any(isinstance(r, rvmon.Verdict) and r.requirement == "SR-2" and r.verdict.value == "violated" for r in out)


def test_reading_consistent_too_does_not_reopen_green_without_evidence():
    both = 'formula "historically (inconsistent(SR-1) -> speed < 0.5) and historically (consistent(SR-1) -> speed < 3)"'
    monitor = rvmon.compile(rvmon.parse_spec(_requirement(both), "m.rv"))
    out = []
    for k in range(10):
        out += monitor.feed({"kind": "ego", "t": k * 0.03, "speed": 1.0, "steering_angle": 0.0})
        out += monitor.feed({"kind": "objects", "source": "camera", "t": k * 0.03 + 0.01, "objects": []})
    assert {r.verdict.value for r in out if r.requirement == "SR-9"} == {"no_data"}
