"""The temporal layer: grammar, errors, online vs offline vs the definitions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rvmon.temporal import FormulaError, SignalError, compile_formula, parse_formula, peers
from rvmon.temporal import ast as fast

# ---------------------------------------------------------------- brute force
# The definitions of point-based past-time MTL, written as directly as possible.


def holds(node: fast.Node, i: int, t: list[int], trace: dict[str, list]) -> bool:
    match node:
        case fast.Const(value=v):
            return v
        case fast.Atom(name=n):
            return trace[n][i]
        case fast.Compare(signal=s, op=op, value=v):
            return _compare(trace[s][i], op, v)
        case fast.Not(operand=o):
            return not holds(o, i, t, trace)
        case fast.And(left=a, right=b):
            return holds(a, i, t, trace) and holds(b, i, t, trace)
        case fast.Or(left=a, right=b):
            return holds(a, i, t, trace) or holds(b, i, t, trace)
        case fast.Implies(left=a, right=b):
            return (not holds(a, i, t, trace)) or holds(b, i, t, trace)
        case fast.Prev(operand=o):
            return i > 0 and holds(o, i - 1, t, trace)
        case fast.Once(interval=iv, operand=o):
            return any(_in(iv, t[i] - t[j]) and holds(o, j, t, trace) for j in range(i + 1))
        case fast.Historically(interval=iv, operand=o):
            return all(holds(o, j, t, trace) for j in range(i + 1) if _in(iv, t[i] - t[j]))
        case fast.Count(interval=iv, operand=o, op=op, value=v):
            return _compare(sum(1 for j in range(i + 1) if _in(iv, t[i] - t[j]) and holds(o, j, t, trace)), op, v)
        case fast.Since(interval=iv, left=a, right=b):
            return any(
                _in(iv, t[i] - t[j]) and holds(b, j, t, trace) and all(holds(a, k, t, trace) for k in range(j + 1, i + 1))
                for j in range(i + 1)
            )
    raise TypeError(node)


def _compare(x, op: str, v) -> bool:
    return {"<": x < v, "<=": x <= v, ">": x > v, ">=": x >= v, "==": x == v, "!=": x != v}[op]


def _in(interval, ns: int) -> bool:
    return True if interval is None else interval.contains(ns)


# ---------------------------------------------------------------- generators

ATOMS = ["p", "q", "r"]


def intervals():
    ms = st.sampled_from([0, 10, 20, 30, 50, 100])
    return st.one_of(
        st.none(),
        st.tuples(ms, st.one_of(ms, st.none()), st.booleans(), st.booleans()).map(_interval_text).filter(bool),
    )


def _interval_text(parts):
    low, high, low_open, high_open = parts
    if high is not None and (high < low or (high == low and (low_open or high_open))):
        return ""
    opening = "(" if low_open else "["
    closing = ")" if high_open or high is None else "]"
    return f"{opening}{low} ms, {'inf' if high is None else f'{high} ms'}{closing}"


def formulas(windows=None, leaves=("x > 0.5", "x <= 0.2", "true", "false"), counting: bool = True, max_leaves: int = 6, prev: bool = True):
    """Random formulas in our syntax over ATOMS and x, with windows drawn from ``windows``."""
    windows = windows or intervals
    leaf = st.one_of(st.sampled_from(ATOMS), st.sampled_from(list(leaves)))

    def extend(inner):
        options = [
            inner.map(lambda f: f"not ({f})"),
            *([inner.map(lambda f: f"prev ({f})")] if prev else []),
            st.tuples(windows(), inner).map(lambda x: f"once{x[0] or ''} ({x[1]})"),
            st.tuples(windows(), inner).map(lambda x: f"historically{x[0] or ''} ({x[1]})"),
            st.tuples(inner, windows(), inner).map(lambda x: f"({x[0]}) since{x[1] or ''} ({x[2]})"),
            st.tuples(inner, st.sampled_from(["and", "or", "->"]), inner).map(lambda x: f"({x[0]}) {x[1]} ({x[2]})"),
        ]
        if counting:
            options.append(
                st.tuples(windows().filter(bool), inner, st.sampled_from(["<=", ">", "=="]), st.integers(0, 3)).map(
                    lambda x: f"count{x[0]} ({x[1]}) {x[2]} {x[3]}"
                )
            )
        return st.one_of(*options)

    return st.recursive(leaf, extend, max_leaves=max_leaves)


@st.composite
def traces(draw, max_len: int = 25):
    n = draw(st.integers(1, max_len))
    gaps = draw(st.lists(st.sampled_from([0, 5, 10, 10, 20, 33, 50]), min_size=n, max_size=n))
    t_ms = np.cumsum(gaps)
    signals = {a: np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n))) for a in ATOMS}
    signals["x"] = np.array(draw(st.lists(st.sampled_from([0.0, 0.2, 0.5, 0.7, 1.0]), min_size=n, max_size=n)))
    return t_ms / 1000.0, signals


@settings(max_examples=1500, deadline=None)
@given(formulas(), traces())
def test_online_offline_and_definitions_agree(text, trace):
    times, signals = trace
    monitor = compile_formula(text)
    t_ns = [round(x * 1e9) for x in times]
    plain = {k: v.tolist() for k, v in signals.items()}
    expected = [holds(monitor.formula, i, t_ns, plain) for i in range(len(times))]
    online = [monitor.update(times[i], {k: v[i] for k, v in plain.items()}) for i in range(len(times))]
    offline = monitor.evaluate(times, signals).tolist()
    assert online == expected, text
    assert offline == expected, text


@settings(max_examples=300, deadline=None)
@given(formulas(), traces(), intervals())
def test_historically_is_not_once_not(text, trace, interval):
    times, signals = trace
    i = interval or ""
    a = compile_formula(f"historically{i} ({text})").evaluate(times, signals)
    b = compile_formula(f"not once{i} not ({text})").evaluate(times, signals)
    assert (a == b).all()


@settings(max_examples=300, deadline=None)
@given(formulas(), traces(), st.integers(0, 24))
def test_a_verdict_never_depends_on_later_input(text, trace, cut):
    times, signals = trace
    cut = min(cut, len(times))
    full = compile_formula(text).evaluate(times, signals)
    prefix = compile_formula(text).evaluate(times[:cut], {k: v[:cut] for k, v in signals.items()})
    assert (full[:cut] == prefix).all()


def test_memory_stays_flat_over_a_million_updates():
    monitor = compile_formula("historically[0 s, 200 ms] (x > 0.5 -> once[10 ms, 50 ms] p) and (p since[20 ms, 1 s] q)")
    rng = np.random.default_rng(1)
    xs, ps, qs = rng.random(1_000_000), rng.random(1_000_000) > 0.4, rng.random(1_000_000) > 0.7
    peak = 0
    for k in range(1_000_000):
        monitor.update(k * 0.01, {"x": xs[k], "p": bool(ps[k]), "q": bool(qs[k])})
        if k % 1000 == 0:
            peak = max(peak, monitor.memory())
    # bounded by the windows (20 samples of 10 ms in 200 ms, ...), not by the trace length
    assert peak < 80


# ---------------------------------------------------------------- API and errors


def test_update_rejects_missing_or_mistyped_signals_and_time_going_back():
    m = compile_formula("p and x > 1")
    with pytest.raises(SignalError, match="no signal 'x'"):
        m.update(0.0, {"p": True})
    with pytest.raises(SignalError, match="must be a number"):
        m.update(0.0, {"p": True, "x": True})
    with pytest.raises(SignalError, match="must be a boolean"):
        m.update(0.0, {"p": 1.0, "x": 2.0})
    assert m.update(1.0, {"p": True, "x": 2.0}) is True
    with pytest.raises(ValueError, match="time goes backwards"):
        m.update(0.5, {"p": True, "x": 2.0})
    with pytest.raises(SignalError, match="no signal"):
        m.evaluate([0.0], {"p": np.array([True])})


@pytest.mark.parametrize(
    ("text", "column", "needle"),
    [
        ("once[0, 1 s] p", 6, "needs a time unit"),
        ("once[2 s, 1 s] p", 11, "inverted interval"),
        ("once[-1 s, 1 s] p", 6, "must not be negative"),
        ("once[0 s, 1 m] p", 13, "wrong unit 'm'"),
        ("p since[1 s, 1 s) q", 8, "empty interval"),
        ("p and", 6, "ends too early"),
        ("p q", 3, "unexpected 'q'"),
    ],
)
def test_formula_errors_have_columns(text, column, needle):
    with pytest.raises(FormulaError) as info:
        parse_formula(text)
    assert info.value.column == column, str(info.value)
    assert needle in str(info.value)


def test_precedence_and_rendering():
    assert fast.render(parse_formula("a -> b -> c")) == "a -> (b -> c)"
    assert fast.render(parse_formula("not a and b or c")) == "((not a) and b) or c".replace("(not a)", "not a")
    assert fast.render(parse_formula("a implies b")) == "a -> b"
    assert fast.render(parse_formula("a since[0 s, 200 ms] b and c")) == "(a since[0 s, 200 ms] b) and c"


def test_explain_names_the_witnesses():
    m = compile_formula("once[0 s, 100 ms] p")
    m.update(0.00, {"p": True})
    m.update(0.05, {"p": False})
    explanation = m.explain()
    assert explanation["value"] is True
    assert explanation["witness"] == {"instant": 0.0}
    m.update(0.2, {"p": False})
    assert m.explain()["value"] is False and "witness" not in m.explain()


def test_network_is_described_as_dot_and_json():
    m = compile_formula("historically[0 s, 200 ms] (a > 0.5 -> once[0 s, 50 ms] b)")
    dot = m.to_dot("SR-2")
    assert dot.startswith('digraph "SR-2"') and "once[0 s, 50 ms]" in dot and "->" in dot
    description = m.describe()
    assert [n["operator"] for n in description["nodes"]] == ["compare", "atom", "once", "implies", "historically"]
    assert description["output"] == 4


# ---------------------------------------------------------------- against Reelay

reelay = pytest.importorskip("reelay")
STEP_MS = 10


def to_reelay(node: fast.Node) -> str:
    return peers.to_reelay(node, step_ns=STEP_MS * 1_000_000)


def closed_intervals():
    ms = st.sampled_from([0, 10, 20, 30, 50])
    # Zero-width windows [a, a] are left out: Reelay 25.0.0 departs from the definition there
    # (historically[0:0]{p} over p = F, T, F gives F, F, F); see test_reelay_zero_width_windows.
    return st.one_of(
        st.none(),
        st.tuples(ms, st.one_of(ms, st.none()))
        .filter(lambda b: b[1] is None or b[1] > b[0])
        .map(lambda b: f"[{b[0]} ms, {'inf' if b[1] is None else f'{b[1]} ms'}]"),
    )


def reelay_formulas():
    # Reelay has no constants and no counting.
    return formulas(windows=closed_intervals, leaves=("x > 0.5", "x <= 0.2"), counting=False)


@st.composite
def uniform_traces(draw):
    n = draw(st.integers(1, 30))
    signals = {a: draw(st.lists(st.booleans(), min_size=n, max_size=n)) for a in ATOMS}
    signals["x"] = draw(st.lists(st.sampled_from([0.0, 0.2, 0.5, 0.7, 1.0]), min_size=n, max_size=n))
    return n, signals


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(reelay_formulas(), uniform_traces())
def test_agrees_with_reelay_discrete_time_on_uniform_traces(text, trace):
    n, signals = trace
    ours = compile_formula(text)
    theirs = reelay.discrete_timed_monitor(pattern=to_reelay(ours.formula), condense=False)
    for i in range(n):
        values = {k: v[i] for k, v in signals.items()}
        expected = theirs.update(dict(values))["value"]
        assert ours.update(i * STEP_MS / 1000, values) == expected, (text, i)


def test_reelay_zero_width_windows():
    """Documents the one disagreement found: ours follows the definition."""
    ours = compile_formula("historically[0 ms, 0 ms] p")
    assert [ours.update(i / 100, {"p": p}) for i, p in enumerate([False, True, False])] == [False, True, False]
    theirs = reelay.discrete_timed_monitor(pattern="historically[0:0]({p})", condense=False)
    assert [theirs.update({"p": p})["value"] for p in [False, True, False]] == [False, False, False]


def test_unknown_semantics_is_a_clear_error():
    with pytest.raises(FormulaError, match="unknown time semantics 'dense'"):
        compile_formula("once p", semantics="dense")


# ---------------------------------------------------------------- against RTAMT

rtamt = pytest.importorskip("rtamt")


def to_rtamt(node: fast.Node) -> str:
    return peers.to_rtamt(node, STEP_MS, always_true="(x>-1)")


def bounded_intervals():
    ms = st.sampled_from([0, 10, 20, 30, 50])
    return st.one_of(st.none(), st.tuples(ms, ms).filter(lambda b: b[1] > b[0]).map(lambda b: f"[{b[0]} ms, {b[1]} ms]"))


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas(windows=bounded_intervals, leaves=("x > 0.5", "x <= 0.2"), counting=False, max_leaves=5), uniform_traces())
def test_agrees_with_rtamt_discrete_time_offline(text, trace):
    n, signals = trace
    if n < 2:  # RTAMT 0.4.10 fails on a one-sample trace
        return
    ours = compile_formula(text)
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in [*ATOMS, "x"]:
        spec.declare_var(name, "float")
    spec.declare_var("out", "float")
    spec.set_sampling_period(STEP_MS, "ms", 0.1)
    spec.spec = f"out = {to_rtamt(ours.formula)}"
    spec.parse()
    times = [k * STEP_MS / 1000 for k in range(n)]
    # x never sits on a threshold, so RTAMT's robustness is never 0 and its sign is the verdict
    xs = [{0.0: 0.1, 0.2: 0.15, 0.5: 0.55, 0.7: 0.7, 1.0: 0.95}[v] for v in signals["x"]]
    data = {"time": times, "x": xs, **{a: [1.0 if v else 0.0 for v in signals[a]] for a in ATOMS}}
    expected = [robustness > 0 for _, robustness in spec.evaluate(data)]
    got = ours.evaluate(np.array(times), {"x": np.array(xs), **{a: np.array(signals[a]) for a in ATOMS}}).tolist()
    assert got == expected, (text, to_rtamt(ours.formula))


# ---------------------------------------------------------------- piecewise (dense) semantics


def dense_holds(node: fast.Node, g: int, grid: dict, t0: int) -> bool:
    """The dense-time definitions on a 1 ms grid (samples and bounds are multiples of 10 ms,
    so every stretch of constant truth contains grid points)."""
    match node:
        case fast.Const(value=v):
            return v
        case fast.Atom(name=n):
            return grid[n](g)
        case fast.Compare(signal=s, op=op, value=v):
            return _compare(grid[s](g), op, v)
        case fast.Not(operand=o):
            return not dense_holds(o, g, grid, t0)
        case fast.And(left=a, right=b):
            return dense_holds(a, g, grid, t0) and dense_holds(b, g, grid, t0)
        case fast.Or(left=a, right=b):
            return dense_holds(a, g, grid, t0) or dense_holds(b, g, grid, t0)
        case fast.Implies(left=a, right=b):
            return (not dense_holds(a, g, grid, t0)) or dense_holds(b, g, grid, t0)
        case fast.Prev(operand=o):  # the value just before
            return g > t0 and dense_holds(o, g - 1, grid, t0)
        case fast.Once(interval=iv, operand=o):
            return any(_in_ms(iv, g - h) and dense_holds(o, h, grid, t0) for h in range(t0, g + 1))
        case fast.Historically(interval=iv, operand=o):
            return all(dense_holds(o, h, grid, t0) for h in range(t0, g + 1) if _in_ms(iv, g - h))
        case fast.Since(interval=iv, left=a, right=b):
            return any(
                _in_ms(iv, g - h) and dense_holds(b, h, grid, t0) and all(dense_holds(a, k, grid, t0) for k in range(h + 1, g + 1))
                for h in range(t0, g + 1)
            )
    raise TypeError(node)


def _in_ms(interval, ms: int) -> bool:
    return True if interval is None else interval.contains(ms * 1_000_000)


def ten_ms_intervals():
    ms = st.sampled_from([0, 10, 20, 30, 50])
    return st.one_of(
        st.none(),
        st.tuples(ms, st.one_of(ms, st.none()), st.booleans(), st.booleans()).map(_interval_text).filter(bool),
    )


@st.composite
def coarse_traces(draw):
    n = draw(st.integers(1, 8))
    gaps = [0, *draw(st.lists(st.sampled_from([0, 10, 20, 30]), min_size=n - 1, max_size=n - 1))]
    t_ms = np.cumsum(gaps)
    signals = {a: np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n))) for a in ATOMS}
    signals["x"] = np.array(draw(st.lists(st.sampled_from([0.0, 0.2, 0.5, 0.7, 1.0]), min_size=n, max_size=n)))
    return t_ms, signals


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas(windows=ten_ms_intervals, counting=False, max_leaves=4), coarse_traces())
def test_piecewise_semantics_agrees_with_the_dense_definitions(text, trace):
    t_ms, signals = trace
    monitor = compile_formula(text, semantics="piecewise")
    plain = {k: v.tolist() for k, v in signals.items()}

    # a signal holds its last sample's value until the next sample (the last one at a repeated time wins)
    def value_at(name):
        return lambda g: plain[name][max(k for k in range(len(t_ms)) if t_ms[k] <= g)]

    grid = {name: value_at(name) for name in plain}
    t0 = int(t_ms[0])
    expected = [dense_holds(monitor.formula, int(t_ms[i]), grid, t0) for i in range(len(t_ms))]
    offline = monitor.evaluate(t_ms / 1000.0, signals).tolist()
    assert offline == expected, text
    online = [monitor.update(t_ms[i] / 1000.0, {k: v[i] for k, v in plain.items()}) for i in range(len(t_ms))]
    last_of_instant = [i == len(t_ms) - 1 or t_ms[i + 1] != t_ms[i] for i in range(len(t_ms))]
    assert [o for o, keep in zip(online, last_of_instant, strict=True) if keep] == [
        e for e, keep in zip(expected, last_of_instant, strict=True) if keep
    ], text


def test_piecewise_sees_between_the_samples():
    points = compile_formula("once[0 s, 50 ms] p")
    dense = compile_formula("once[0 s, 50 ms] p", semantics="piecewise")
    trace = [(0.0, False), (0.1, True), (0.2, False), (0.24, False), (0.26, False)]
    assert [points.update(t, {"p": v}) for t, v in trace] == [False, True, False, False, False]
    # p held from 0.1 s until 0.2 s, so at 0.24 s it held 40 ms ago
    assert [dense.update(t, {"p": v}) for t, v in trace] == [False, True, True, True, False]


def test_piecewise_rejects_count():
    with pytest.raises(FormulaError, match="count is not defined in the piecewise semantics"):
        compile_formula("count[0 s, 1 s] p > 2", semantics="piecewise")


def test_count_counts_its_operand_not_the_comparison():
    m = compile_formula("count[0 s, 1 s] p > 1")
    assert fast.render(m.formula) == "count[0 s, 1 s] p > 1"
    assert [m.update(k / 10, {"p": True}) for k in range(3)] == [False, True, True]
    text = "count[0 s, 1 s] (x > 0.5) >= 2"
    assert fast.render(parse_formula(text)) == text
    assert fast.render(parse_formula(fast.render(parse_formula(text)))) == text  # rendering re-parses


@settings(max_examples=300, deadline=None)
@given(formulas())
def test_rendering_re_parses_to_the_same_formula(text):
    rendered = fast.render(parse_formula(text))
    assert fast.render(parse_formula(rendered)) == rendered


def test_piecewise_memory_stays_flat():
    monitor = compile_formula("historically[0 s, 200 ms] (x > 0.5 -> once[10 ms, 50 ms] p) and (p since[20 ms, 1 s] q)", "piecewise")
    rng = np.random.default_rng(2)
    peak = 0
    for k in range(50_000):
        monitor.update(k * 0.01, {"x": float(rng.random()), "p": bool(rng.random() > 0.4), "q": bool(rng.random() > 0.7)})
        if k % 500 == 0:
            peak = max(peak, monitor.memory())
    assert peak < 80


def to_reelay_dense(node: fast.Node) -> str:
    return peers.to_reelay(node)


@st.composite
def seven_ms_traces(draw):
    """Samples at multiples of 7 ms: window ends (multiples of 10 ms, < 70 ms) never meet a sample."""
    n = draw(st.integers(2, 12))
    gaps = draw(st.lists(st.sampled_from([7, 14, 21]), min_size=n - 1, max_size=n - 1))
    t_ms = np.cumsum([0, *gaps])
    signals = {a: draw(st.lists(st.booleans(), min_size=n, max_size=n)) for a in ATOMS}
    signals["x"] = draw(st.lists(st.sampled_from([0.0, 0.2, 0.5, 0.7, 1.0]), min_size=n, max_size=n))
    return t_ms, signals


def single_temporal_formulas():
    """One temporal operator over a boolean combination of atoms. Beyond that, Reelay 25.0.0's
    dense monitors depart from the definitions (see test_reelay_dense_defects)."""
    leaf = st.one_of(st.sampled_from(ATOMS), st.sampled_from(["x > 0.5", "x <= 0.2"]))
    boolean = st.recursive(
        leaf,
        lambda inner: st.one_of(
            inner.map(lambda f: f"not ({f})"),
            st.tuples(inner, st.sampled_from(["and", "or", "->"]), inner).map(lambda x: f"({x[0]}) {x[1]} ({x[2]})"),
        ),
        max_leaves=3,
    )
    return st.one_of(
        st.tuples(closed_intervals(), boolean).map(lambda x: f"once{x[0] or ''} ({x[1]})"),
        st.tuples(closed_intervals(), boolean).map(lambda x: f"historically{x[0] or ''} ({x[1]})"),
        st.tuples(boolean, closed_intervals(), boolean).map(lambda x: f"({x[0]}) since{x[1] or ''} ({x[2]})"),
    )


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(single_temporal_formulas(), seven_ms_traces())
def test_piecewise_agrees_with_reelay_dense_time(text, trace):
    t_ms, signals = trace
    ours = compile_formula(text, semantics="piecewise")
    theirs = reelay.dense_timed_monitor(pattern=to_reelay_dense(ours.formula))
    changes: list[tuple[float, bool]] = []
    values = []
    for i, t in enumerate(t_ms.tolist()):
        sample = {k: v[i] for k, v in signals.items()}
        values.append(ours.update(t / 1000, sample))
        changes += [(c["time"], c["value"]) for c in theirs.update({"time": t / 1000, **sample})]
    # Reelay reports each segment when the next sample arrives: the last sample stays open.
    for i, t in enumerate(t_ms.tolist()[:-1]):
        expected = [v for time, v in changes if time <= t / 1000 + 1e-6][-1]
        assert values[i] == expected, (text, i)


def test_reelay_dense_defects():
    """Disagreements found with Reelay 25.0.0's dense monitors; ours follow the definitions.

    p held on [7, 14) ms, so `p or once[10 ms, inf) p` is false on [14, 17) ms and true
    from 17 ms; Reelay reports it true from 7 ms without the false gap. Likewise, with q
    held on [14, 21) ms, `(once[0 ms, 10 ms] q) since q` holds at 28 ms (the left side
    holds on [14, 31) ms); Reelay says it does not.
    """
    trace = [(0.0, False), (0.007, True), (0.014, False), (0.021, False), (0.028, False)]
    ours = compile_formula("p or once[10 ms, inf] p", semantics="piecewise")
    assert [ours.update(t, {"p": v}) for t, v in trace] == [False, True, False, True, True]
    theirs = reelay.dense_timed_monitor(pattern="({p}) or (once[0.01:]({p}))")
    changes = [c for t, v in trace for c in theirs.update({"time": t, "p": v})]
    assert [(round(c["time"], 3), c["value"]) for c in changes] == [(0.0, False), (0.007, True)]
    nested = [(0.0, False), (0.007, False), (0.014, True), (0.021, False), (0.028, False), (0.035, False)]
    ours = compile_formula("(once[0 ms, 10 ms] q) since q", semantics="piecewise")
    assert [ours.update(t, {"q": v}) for t, v in nested][4] is True
    theirs = reelay.dense_timed_monitor(pattern="({q}) or ((once[0:0.01]({q})) since ({q}))")
    changes = [c for t, v in nested for c in theirs.update({"time": t, "q": v})]
    assert [v for time, v in ((c["time"], c["value"]) for c in changes) if time <= 0.028 + 1e-6][-1] is False


@settings(max_examples=500, deadline=None)
@given(formulas(counting=False), traces())
def test_piecewise_update_and_evaluate_agree(text, trace):
    times, signals = trace
    monitor = compile_formula(text, semantics="piecewise")
    offline = monitor.evaluate(times, signals).tolist()
    online = [monitor.update(times[i], {k: v[i].item() for k, v in signals.items()}) for i in range(len(times))]
    # online answers each sample as it comes; a later sample at the same instant has the last word
    for i in range(len(times)):
        if i == len(times) - 1 or times[i + 1] != times[i]:
            assert online[i] == offline[i], (text, i)


def test_piecewise_explain_gives_every_sub_formula_value():
    m = compile_formula("once[0 s, 50 ms] p and not q", semantics="piecewise")
    m.update(0.0, {"p": True, "q": False})
    m.update(0.04, {"p": False, "q": False})
    explanation = m.explain()
    assert explanation["value"] is True and explanation["t"] == 0.04
    once, not_q = explanation["children"]
    assert (once["formula"], once["value"]) == ("once[0 s, 50 ms] p", True)
    assert once["children"][0]["value"] is False and not_q["value"] is True


def test_piecewise_explain_names_witnessing_instants():
    m = compile_formula("once[0 s, 50 ms] p", semantics="piecewise")
    m.update(0.0, {"p": False})
    m.update(0.01, {"p": True})
    m.update(0.02, {"p": False})
    m.update(0.05, {"p": False})
    # p held on [10 ms, 20 ms): at 50 ms some instant in [10 ms, 20 ms) witnesses it
    between = m.explain()["witness"]["between"]
    assert between[0] == pytest.approx(0.01) and between[1] == pytest.approx(0.02 - 1e-9)
    h = compile_formula("historically[0 s, 50 ms] p", semantics="piecewise")
    h.update(0.0, {"p": True})
    h.update(0.01, {"p": False})
    h.update(0.03, {"p": True})
    assert h.explain()["value"] is False
    assert h.explain()["witness"]["failed"]["between"] == pytest.approx([0.01, 0.03 - 1e-9])


@settings(max_examples=500, deadline=None)
@given(formulas(), traces())
def test_specialised_kernels_follow_the_reference_transitions(text, trace):
    from rvmon.temporal.automata import build_network, step_network

    times, signals = trace
    fast_monitor = compile_formula(text)
    reference = build_network(fast_monitor.formula)
    for i in range(len(times)):
        values = {k: v[i].item() for k, v in signals.items()}
        expected = step_network(reference, round(times[i] * 1e9), values)
        assert fast_monitor.update(times[i], values) == expected, (text, i)
        assert [op.value for op in fast_monitor.network] == [op.value for op in reference], (text, i)


def test_piecewise_update_rejects_bad_valuations_without_changing_state():
    m = compile_formula("once[0 s, 50 ms] p and x > 1", semantics="piecewise")
    assert m.update(0.0, {"p": True, "x": 2.0}) is True
    with pytest.raises(SignalError, match="no signal 'x'"):
        m.update(0.01, {"p": False})
    with pytest.raises(SignalError, match="must be a boolean"):
        m.update(0.01, {"p": 1, "x": 2.0})
    assert m.update(0.02, {"p": False, "x": 2.0}) is True  # p held until 20 ms: still within 50 ms
    reused = {"p": False, "x": 2.0}
    assert m.update(0.1, reused) is False
    reused["p"] = True  # a caller reusing its mapping does not rewrite the past
    assert m.update(0.2, {"p": False, "x": 2.0}) is False
