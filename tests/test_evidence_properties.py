"""Invariants of the evidence layer, over generated inputs."""

from __future__ import annotations

import io
import tempfile
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from rvmon.evidence.chain import ChainWriter, verify_chain
from rvmon.evidence.hypotheses import RunView, evaluate, parse_hypothesis
from rvmon.evidence.report import _bins

VERDICTS = ["consistent", "inconsistent", "no_data"]
runs = st.lists(st.tuples(st.floats(0.001, 1.0), st.sampled_from(VERDICTS)), min_size=1, max_size=200)


def _view(steps) -> RunView:
    t, verdicts = 0.0, []
    for dt, v in steps:
        t += dt
        verdicts.append((t, "SR-1", v))
    return RunView(verdicts, [], {}, {"SR-1": "consistency"})


@given(runs, st.sampled_from(VERDICTS), st.floats(0, 50))
def test_claims_are_consistent_with_each_other(steps, v, after):
    view = _view(steps)
    scope = f" after {after:.3f} s"
    never = evaluate(parse_hypothesis(f"never {v}{scope}"), view).holds
    once = evaluate(parse_hypothesis(f"{v} at least once{scope}"), view).holds
    throughout = evaluate(parse_hypothesis(f"{v} throughout{scope}"), view).holds
    assert never == (not once)
    assert not throughout or once
    in_scope = [x for t, _, x in view.verdicts if t >= round(after, 3)]
    assert throughout == (bool(in_scope) and set(in_scope) == {v})


@given(runs, st.integers(2, 50))
def test_binning_never_hides_a_red_verdict(steps, bins):
    t, starts, values = 0.0, [], []
    for dt, v in steps:
        starts.append(t)
        values.append(v)
        t += dt
    out_starts, out_values = _bins(starts, values, t, bins)
    assert ("inconsistent" in out_values) == ("inconsistent" in values)
    assert out_starts == sorted(out_starts)


@settings(max_examples=60)
@given(st.lists(st.dictionaries(st.sampled_from("abc"), st.integers(-5, 5), min_size=1), min_size=2, max_size=20), st.data())
def test_any_change_to_one_chained_line_is_detected(records, data):
    out = io.BytesIO()
    writer = ChainWriter(out, "0" * 64)
    for k, record in enumerate(records):
        writer.write({"kind": "verdict", "n": k, **record}, 0)
    lines = out.getvalue().splitlines(keepends=True)
    k = data.draw(st.integers(0, len(lines) - 1))
    line = lines[k]
    position = data.draw(st.integers(0, len(line) - 2))
    replacement = data.draw(st.sampled_from([b"0", b"1", b"x", b"}"]))
    changed = line[:position] + replacement + line[position + 1 :]
    if changed == line:
        return
    lines[k] = changed
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "v.jsonl"
        path.write_bytes(b"".join(lines))
        check = verify_chain(path, "0" * 64)
    assert not check.ok and f"line {k + 1}" in check.problem
