"""The compiled hot loops (rvmon.kernel._kernel) against their Python definitions.

Each compiled function must give exactly what the Python reference gives:
the same pairs with the same bits, zones that are zone_of's or "undecided"
(never a wrong zone), the same trace records. CI builds the module and sets
RVMON_REQUIRE_NATIVE, so there these tests cannot be skipped.
"""

from __future__ import annotations

import io
import math
import os
from contextlib import nullcontext

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvmon
from rvmon import kernel
from rvmon.dsl import ir
from rvmon.monitor import matching
from rvmon.monitor import trace as tr
from rvmon.monitor.events import DetectedObject
from rvmon.monitor.objects import ClassTable
from rvmon.monitor.plan import THRESHOLD_TOLERANCE

from .conftest import MODEL_CAR, SPECS
from .test_temporal import formulas, traces

if kernel.compiled is None and os.environ.get("RVMON_REQUIRE_NATIVE") == "1":
    raise RuntimeError("RVMON_REQUIRE_NATIVE is set but rvmon.kernel._kernel is not built (pip install -e . compiles it)")
pytestmark = pytest.mark.skipif(kernel.compiled is None, reason="rvmon.kernel._kernel is not built")

SPEC = rvmon.load_spec(MODEL_CAR)
STEP = 0.05  # metres: differences land on the limits and just beyond
LIMITS = tuple(limit + THRESHOLD_TOLERANCE for limit in (0.15, 0.25, 0.10, 0.15))  # model_car.rv's, widened
CLASSES = ClassTable({})
CLASSES.codes(["pedestrian", "car"])  # codes 0 and 1


python_definitions = kernel.python_definitions


def compiled_pairs(case):
    rows_a, codes_a, rows_b, codes_b, mine, theirs, same_class = case
    return kernel.compiled.pairs(rows_a, codes_a, rows_b, codes_b, ((mine, theirs),), LIMITS, same_class)


def zone_states():
    """Ego states: straight, gentle and tight turns (tighter than the half-width), reversing, fast."""
    return st.tuples(st.sampled_from([0.0, 0.3, 1.0, -0.8, 4.0, 12.0]), st.sampled_from([0.0, 0.05, -0.4, 1.2, -1.5, 1e-10]))


@settings(max_examples=300, deadline=None)
@given(state=zone_states(), points=st.lists(st.tuples(st.integers(-150, 400), st.integers(-300, 300), st.integers(-2, 2)), max_size=60))
def test_compiled_zones_are_zone_of_or_undecided(state, points):
    """Points on a centimetre grid, and one ulp either side of it, land on the zone boundaries."""
    roi = rvmon.compile(SPEC).safe_zone.region(*state)
    rows = []
    for px, py, nudge in points:
        x, y = px / 100, py / 100
        for _ in range(abs(nudge)):
            x = math.nextafter(x, math.copysign(math.inf, nudge))
        rows.append((0.0, x, y, 0.3, 0.9, 0.9))
    raw = kernel.compiled.zones(rows, roi._kernel_roi)
    exact = [roi.zone_of(r[1], r[2]) for r in rows]
    assert all(z == -1 or z == e for z, e in zip(raw, exact, strict=True))
    assert roi.classify_rows(rows) == exact


def test_curves_that_wrap_or_sweep_a_disc_are_left_to_zone_of():
    """A turn tighter than the half-width: every point near the path is undecided, and classify_rows is zone_of."""
    roi = rvmon.compile(SPEC).safe_zone.region(0.3, 1.5)
    rows = [(0.0, x / 20, y / 20, 0.3, 0.9, 0.9) for x in range(-10, 20) for y in range(-10, 20)]
    raw = kernel.compiled.zones(rows, roi._kernel_roi)
    assert roi._kernel_roi[-1][-1] is True
    assert set(raw) <= {-1, 0}
    assert roi.classify_rows(rows) == [roi.zone_of(r[1], r[2]) for r in rows]


@st.composite
def blocks(draw):
    crowded = draw(st.booleans())
    span = 6 if crowded else 40

    def row():
        x, y = 0.9 + STEP * draw(st.integers(0, span)), STEP * draw(st.integers(-span // 2, span // 2))
        distance = draw(st.one_of(st.just(math.sqrt(x * x + y * y)), st.floats(0, 5)))
        return (distance, x, y, draw(st.sampled_from([0.3, 0.4, 0.41])), draw(st.sampled_from([0.9, 1.05, 1.06])), 0.9)

    rows_a = [row() for _ in range(draw(st.integers(0, 25)))]
    rows_b = [row() for _ in range(draw(st.integers(0, 25)))]
    codes_a = [draw(st.integers(0, 1)) for _ in rows_a]
    codes_b = [draw(st.integers(0, 1)) for _ in rows_b]
    mine = sorted(draw(st.sets(st.integers(0, len(rows_a) - 1)))) if rows_a else []
    theirs = sorted(draw(st.sets(st.integers(0, len(rows_b) - 1)))) if rows_b else []
    return rows_a, codes_a, rows_b, codes_b, mine, theirs, draw(st.booleans())


def reference_pairs(rows_a, codes_a, rows_b, codes_b, mine, theirs, same_class, limits):
    """The documented pair test, written out: |a - b| and sqrt(dx*dx + dy*dy) against limit + tolerance."""
    found = []
    for i in mine:
        p = rows_a[i]
        for j in theirs:
            q = rows_b[j]
            if same_class and codes_a[i] != codes_b[j]:
                continue
            dx, dy = p[1] - q[1], p[2] - q[2]
            diff = (abs(p[0] - q[0]), math.sqrt(dx * dx + dy * dy), abs(p[3] - q[3]), abs(p[4] - q[4]))
            if all(d <= limit for d, limit in zip(diff, limits, strict=True)):
                found.append((i, j, diff))
    return sorted(found)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(blocks())
def test_compiled_pairs_are_the_reference_pairs_bit_for_bit(case):
    rows, cols, diffs, disjoint = compiled_pairs(case)
    expected = reference_pairs(*case, LIMITS)
    assert list(zip(rows, cols, diffs, strict=True)) == expected  # == on floats: the same bits (no NaN here)
    assert disjoint == (len({i for i, _, _ in expected}) == len({j for _, j, _ in expected}) == len(expected))


def test_two_blocks_come_out_merged_in_row_order():
    def row(x):
        return (x, x, 0.0, 0.3, 0.9, 0.9)

    rows_a, rows_b = [row(1.0), row(5.0), row(9.0)], [row(1.0), row(1.5), row(9.0), row(5.0)]
    blocks_ = (([0, 2], [0, 1, 2, 3]), ([1], [3]))
    rows, cols, _, disjoint = kernel.compiled.pairs(rows_a, [0, 0, 0], rows_b, [0, 0, 0, 0], blocks_, (1.0, 1.0, 1.0, 1.0), True)
    assert (rows, cols, disjoint) == ([0, 0, 1, 2], [0, 1, 3, 2], False)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(*[st.sampled_from([0.0, 0.1, 0.25, 0.3, 1e-9]) for _ in range(4)]), min_size=1, max_size=30))
def test_compiled_largest_is_the_first_maximum(diffs):
    expected = [(top := max(values), values.index(top)) for values in zip(*diffs, strict=True)]
    assert list(kernel.compiled.largest(diffs)) == expected


def test_compiled_records_and_ids_are_the_python_ones():
    objects = [DetectedObject("car", 1.0, 0.0, 0.3, 0.9, 0.9, id=7), DetectedObject("car", 1.0, 0.0, 0.3, 0.9, 0.9)]
    objects.append(DetectedObject("car", 1.0, 0.0, 0.3, 0.9, 0.9, id="x"))
    assert kernel.compiled.ids_of(objects) == ["7", "#1", "x"]
    labels = ("outside", "clear", "focus")
    records = kernel.compiled.pair_records(tr.Pair, [0, 2], [1, 0], ("a", "b", "c"), ("p", "q"), [1, 0, 2], [0, 2], labels)
    assert records == (tr.Pair(("a", "q"), ("clear", "focus")), tr.Pair(("c", "p"), ("focus", "outside")))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(blocks())
def test_compiled_conflicts_choose_the_python_matching(case):
    """The forced pairs and the score matrix for the assignment, against _best_positions_lists' Python form."""
    mine, theirs = case[4], case[5]
    rows, cols, diffs, _ = compiled_pairs(case)
    rule = rvmon.compile(SPEC).plan.requirements[0].rule
    pairs = matching.Pairs(rows, cols, diffs)
    inside_a, inside_b = mine[::2], theirs[::3]
    compiled = matching._best_positions_lists(rule, pairs, inside_a, inside_b)
    with python_definitions():
        reference = matching._best_positions_lists(rule, pairs, inside_a, inside_b)
    assert compiled == reference


def score_matrices():
    """Score matrices wide, tall and square: whole numbers full of ties, decimals, sparse ones with
    empty cells (score 0, never chosen), and pair scores 10^6 apart with small closeness steps."""
    cells = st.one_of(
        st.integers(0, 2).map(float),
        st.integers(-10, 50).map(lambda k: k / 10),
        st.sampled_from([0.0, 0.0, 1e6 - 0.25, 1e6 - 0.5, 2e6 - 0.25, 2e6 - 1.0]),
        st.floats(0, 10, allow_nan=False),
    )
    shape = st.tuples(st.integers(1, 9), st.integers(1, 9))
    return shape.flatmap(lambda s: st.lists(cells, min_size=s[0] * s[1], max_size=s[0] * s[1]).map(lambda v: (s, v)))


@settings(max_examples=1500, deadline=None)
@given(score_matrices())
def test_the_compiled_assignment_is_scipys_even_among_equally_good_matchings(case):
    import numpy as np

    (n_rows, n_cols), values = case
    score = np.array(values, dtype=np.float64).reshape(n_rows, n_cols)
    assert kernel.compiled.assignment(score.tobytes(), n_rows, n_cols) == kernel.reference.assignment(score.tobytes(), n_rows, n_cols)


def test_the_compiled_assignment_refuses_what_it_cannot_solve():
    import numpy as np

    assert kernel.compiled.assignment(b"", 0, 3) == []
    with pytest.raises(ValueError, match="n_rows x n_cols"):
        kernel.compiled.assignment(np.zeros(5).tobytes(), 2, 3)
    with pytest.raises(ValueError, match="n_rows x n_cols"):
        kernel.compiled.assignment(b"", -1, 0)
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError, match="NaN or infinite"):
            kernel.compiled.assignment(np.array([[1.0, bad]]).tobytes(), 1, 2)


def object_list(source, rows, codes, confidences):
    """An object list of these rows; code 1 is a car, 0 a pedestrian (one class table for all lists)."""
    from rvmon.monitor.events import ObjectsEvent
    from rvmon.monitor.objects import ObjectList

    objects = [
        DetectedObject("car" if code else "pedestrian", r[1], r[2], r[3], r[4], confidence, distance=r[0])
        for r, code, confidence in zip(rows, codes, confidences, strict=True)
    ]
    return ObjectList.from_event(ObjectsEvent(source, 0, objects), CLASSES)


@st.composite
def seen_twice(draw):
    """A scene seen by both sensors: lidar rows are the camera's, nudged by steps of 0.05 m (on the
    limits and beyond), in another order, with some objects missing or added; often consistent."""
    rows_a, codes_a, rows_b, codes_b, _, _, same_class = draw(blocks())
    if draw(st.booleans()):  # a sparse scene: objects 0.6 m apart, one partner each
        cells = draw(st.lists(st.tuples(st.integers(0, 8), st.integers(-4, 4)), unique=True, min_size=2, max_size=20))
        rows_a = [(1.0 + 0.6 * x, 0.9 + 0.6 * x, 0.6 * y, 0.3, 0.9, 0.9) for x, y in cells]
        codes_a = [draw(st.integers(0, 1)) for _ in rows_a]
    faults = draw(st.booleans())  # objects missing from, or added to, the lidar list
    copied = []
    for row, code in zip(rows_a, codes_a, strict=True):
        if not faults or draw(st.integers(0, 9)):
            nudge = [STEP * draw(st.integers(-1, 1)) * draw(st.sampled_from([0, 0, 1, 2])) for _ in range(5)]
            copied.append(((*(max(0.0, v + d) for v, d in zip(row[:5], nudge, strict=True)), 0.9), code))
    added = draw(st.integers(0, min(3, len(rows_b)))) if faults else 0
    extra = list(zip(rows_b[:added], codes_b[:added], strict=True))
    order = draw(st.permutations(range(len(copied) + added)))
    shuffled = [(copied + extra)[k] for k in order]
    return rows_a, codes_a, [r for r, _ in shuffled], [c for _, c in shuffled], same_class


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(case=st.one_of(seen_twice(), blocks().map(lambda c: (c[0], c[1], c[2], c[3], c[6]))), data=st.data())
def test_a_compiled_comparison_is_the_python_one(case, data):
    """Whole comparisons, lean and full: inside objects from random zones, kept ones from random
    confidences; the records (and so the bytes) must be the Python definition's."""
    rows_a, codes_a, rows_b, codes_b, same_class = case
    rule = rvmon.compile(SPEC).plan.requirements[0].rule  # floor 0.3; same class
    if not same_class:
        rule = dataclass_replace(rule, class_equal_line=None)
    sides = []
    for source, rows, codes in (("camera", rows_a, codes_a), ("lidar", rows_b, codes_b)):
        some_ignored = data.draw(st.booleans())
        confidences = [data.draw(st.sampled_from([0.2, 0.9])) if some_ignored else 0.9 for _ in rows]
        listed = object_list(source, rows, codes, confidences)
        zones = [data.draw(st.sampled_from([0, 1, 1, 2])) for _ in rows]
        sides.append(matching.Side(listed, listed.kept(rule.confidence_floor), zones))
    for full in (False, True):
        compiled = matching.compare(rule, *sides, full)
        with python_definitions():
            reference = matching.compare(rule, *sides, full)
        assert compiled == reference


def test_a_green_forced_comparison_is_one_compiled_call():
    """The usual case comes back from the kernel as the finished lean record: camera #0 (clear zone)
    matches lidar #1 (focus zone); camera #1 and lidar #0 are outside and take no part."""
    rule = rvmon.compile(SPEC).plan.requirements[0].rule
    a = object_list("camera", [(1.0, 1.0, 0.0, 0.3, 0.9, 0.9), (1.0, 1.0, 0.5, 0.3, 0.9, 0.9)], [0, 1], [0.9, 0.9])
    b = object_list("lidar", [(1.0, 1.0, 0.49, 0.3, 0.9, 0.9), (1.05, 1.1, 0.0, 0.3, 0.9, 0.9)], [1, 0], [0.9, 0.9])
    head, tail = matching._green_meta(rule)
    green = (*head, ("camera", "lidar"), a.ids, b.ids, *tail)
    lists = (a.rows, a.codes, [1, 0], [0, 1], b.rows, b.codes, [0, 2], [0, 1], LIMITS, True)
    assert kernel.compiled.comparison(*lists, 100, green) == tr.Comparison(
        ("camera", "lidar"),
        (1, 1),
        (tr.Pair(("#0", "#1"), ("clear", "focus")),),
        (
            tr.Largest("distance", 0.05, 0.15, rule.limit_lines[0], ("#0", "#1")),
            tr.Largest("position", 0.1, 0.25, rule.limit_lines[1], ("#0", "#1")),
            tr.Largest("width", 0.0, 0.1, rule.limit_lines[2], ("#0", "#1")),
            tr.Largest("height", 0.0, 0.15, rule.limit_lines[3], ("#0", "#1")),
        ),
        (),
    )
    assert kernel.compiled.comparison(*lists, 2, green) is None  # 1 x 2 + 1 x 1 candidates: more than 2
    differences = [(0.050000000000000044, 0.10000000000000009, 0.0, 0.0)]
    assert kernel.compiled.comparison(*lists, 100, None)[:5] == ([0], [1], [0], [1], differences)


def test_a_green_comparison_that_needs_an_assignment_is_one_compiled_call():
    """Two pedestrians 0.1 m apart, each compatible with both lidar ones: the kernel finds the best
    matching (the nearer partners, camera #0 with lidar #1 and #1 with #0) and writes the record,
    the one decide() writes from the pairs."""
    rule = rvmon.compile(SPEC).plan.requirements[0].rule
    a = object_list("camera", [(1.0, 1.0, 0.0, 0.3, 0.9, 0.9), (1.0, 1.0, 0.1, 0.3, 0.9, 0.9)], [0, 0], [0.9, 0.9])
    b = object_list("lidar", [(1.0, 1.0, 0.09, 0.3, 0.9, 0.9), (1.0, 1.0, 0.02, 0.3, 0.9, 0.9)], [0, 0], [0.9, 0.9])
    head, tail = matching._green_meta(rule)
    green = (*head, ("camera", "lidar"), a.ids, b.ids, *tail)
    zones_a, zones_b = [2, 2], [2, 2]
    lists = (a.rows, a.codes, zones_a, [0, 1], b.rows, b.codes, zones_b, [0, 1], LIMITS, True)
    record = kernel.compiled.comparison(*lists, 100, green)
    assert record.__class__ is tr.Comparison
    assert [pair.ids for pair in record.pairs] == [("#0", "#1"), ("#1", "#0")]
    assert kernel.compiled.comparison(*lists, 100, None)[5] is False  # four pairs: not a forced matching
    sides = [matching.Side(x, x.kept(rule.confidence_floor), zones) for x, zones in ((a, zones_a), (b, zones_b))]
    with python_definitions():
        assert matching.compare(rule, *sides) == (True, record)


def test_a_red_comparison_brings_back_the_best_matching_it_computed():
    """The same crowd with a third camera pedestrian that no lidar object matches: not green, so the
    pairs go back to decide() with the best matching the kernel chose, which is the Python one."""
    rule = rvmon.compile(SPEC).plan.requirements[0].rule
    rows_a = [(1.0, 1.0, 0.0, 0.3, 0.9, 0.9), (1.0, 1.0, 0.1, 0.3, 0.9, 0.9), (1.0, 1.4, 0.0, 0.3, 0.9, 0.9)]
    a = object_list("camera", rows_a, [0, 0, 0], [0.9, 0.9, 0.9])
    b = object_list("lidar", [(1.0, 1.0, 0.09, 0.3, 0.9, 0.9), (1.0, 1.0, 0.02, 0.3, 0.9, 0.9)], [0, 0], [0.9, 0.9])
    head, tail = matching._green_meta(rule)
    green = (*head, ("camera", "lidar"), a.ids, b.ids, *tail)
    zones_a, zones_b = [2, 2, 2], [2, 2]
    found = kernel.compiled.comparison(a.rows, a.codes, zones_a, [0, 1, 2], b.rows, b.codes, zones_b, [0, 1], LIMITS, True, 100, green)
    inside_a, inside_b, rows, cols, diffs, disjoint, matched = found
    assert (inside_a, inside_b, disjoint) == ([0, 1, 2], [0, 1], False)
    pairs = matching.Pairs(rows, cols, diffs)
    with python_definitions():
        assert matched == sorted(matching._best_positions_lists(rule, pairs, inside_a, inside_b), key=rows.__getitem__)
    assert [(rows[k], cols[k]) for k in matched] == [(0, 1), (1, 0)]
    sides = [matching.Side(x, x.kept(rule.confidence_floor), zones) for x, zones in ((a, zones_a), (b, zones_b))]
    compiled = matching.compare(rule, *sides)
    with python_definitions():
        assert compiled == matching.compare(rule, *sides)
    assert compiled[0] is False


def dataclass_replace(rule, **changes):
    import dataclasses

    return dataclasses.replace(rule, **changes)


@settings(max_examples=300, deadline=None)
@given(
    states=st.lists(
        st.tuples(st.integers(0, 400_000_000), st.floats(-30, 30), st.floats(-0.6, 0.6), st.none() | st.floats(-2, 2)),
        min_size=1,
        max_size=20,
    ),
    t0=st.integers(-50_000_000, 450_000_000),
    gap=st.integers(1, 300_000_000),
)
def test_compiled_shift_is_the_ego_history_shift_bit_for_bit(states, t0, gap):
    from rvmon.monitor.alignment import EgoHistory
    from rvmon.monitor.events import EgoEvent

    history = EgoHistory(10**9, 2.9)
    for t_ns, speed, steering, yaw_rate in sorted(states, key=lambda state: state[0]):
        history.add(EgoEvent(t_ns, speed, steering, 0.0, yaw_rate))
    compiled = history.shift(t0, t0 + gap)
    with python_definitions():
        reference = history.shift(t0, t0 + gap)
    assert compiled == reference


@settings(max_examples=200, deadline=None)
@given(
    states=st.lists(st.tuples(st.integers(0, 400_000_000), st.floats(-30, 30), st.floats(-0.6, 0.6)), min_size=1, max_size=20),
    t0=st.integers(-50_000_000, 450_000_000),
    gap=st.integers(1, 300_000_000),
    rows=st.lists(st.tuples(*[st.floats(-80, 80)] * 3, st.floats(0, 5), st.floats(0, 5), st.floats(0, 1)), max_size=20),
    velocities=st.data(),
)
def test_compiled_alignment_is_shift_then_move_bit_for_bit(states, t0, gap, rows, velocities):
    """One compiled call for the shift over a gap and the moved rows: the Python definitions' values."""
    from rvmon.monitor.alignment import EgoHistory
    from rvmon.monitor.events import EgoEvent

    history = EgoHistory(10**9, 2.9)
    for t_ns, speed, steering in sorted(states, key=lambda state: state[0]):
        history.add(EgoEvent(t_ns, speed, steering, 0.0, None))
    entry = st.tuples(st.none() | st.floats(-40, 40), st.none() | st.floats(-40, 40), st.booleans())
    motion = velocities.draw(st.none() | st.lists(entry, min_size=len(rows), max_size=len(rows)))
    compiled = history.moved(rows, motion, t0, t0 + gap)
    with python_definitions():
        reference = history.moved(rows, motion, t0, t0 + gap)
    assert compiled == reference
    assert compiled[0] == history.shift(t0, t0 + gap)


def test_compiled_alignment_refuses_what_it_cannot_move():
    states = [(0, 10.0, 0.0)]
    with pytest.raises(ValueError, match="needs an ego state"):
        kernel.compiled.align([], 0, 10, 1e-9, [], None)
    with pytest.raises(TypeError, match="an ego state is"):
        kernel.compiled.align([(0, 10.0)], 0, 10, 1e-9, [], None)
    with pytest.raises(TypeError, match="one entry per row"):
        kernel.compiled.align(states, 0, 10, 1e-9, [(1.0,) * 6], [])


def near_ties():
    """Decimals with six places and a half more: the ties and near-ties of rounding to the micrometre."""
    nudges = st.sampled_from([0.0, 5e-324, 1e-12, -1e-12])
    return st.builds(lambda k, nudge: (k + 0.5) / 1e6 + nudge, st.integers(-(10**12), 10**12), nudges)


@settings(max_examples=2000, deadline=None)
@given(st.floats(allow_nan=False) | st.floats(-1e-5, 1e-5) | near_ties())
def test_compiled_rounding_to_six_places_is_pythons_round(value):
    """The same double, its sign of zero included: traces hold these numbers as written."""
    compiled = kernel.compiled.round6(value)
    expected = round(value, 6)
    assert compiled == expected and math.copysign(1.0, compiled) == math.copysign(1.0, expected)


def test_rounding_keeps_pythons_round_for_what_is_not_a_float():
    """An int stays an int (JSON 10, not 10.0): a box given in whole pixels keeps its bytes."""
    assert kernel.round6(10) == 10 and kernel.round6(10).__class__ is int
    assert kernel.round6(0.1234565) == round(0.1234565, 6)


def test_compiled_rounding_of_what_is_not_a_finite_number():
    assert math.isnan(kernel.compiled.round6(math.nan))
    assert kernel.compiled.round6(-math.inf) == -math.inf
    with pytest.raises(TypeError):
        kernel.compiled.round6("0.5")


CAMERA_SPEC = rvmon.load_spec(SPECS / "passenger_car.rv")


@settings(max_examples=200, deadline=None)
@given(
    boxes=st.lists(
        st.tuples(st.floats(-2, 1900), st.floats(-2, 1060), st.floats(0.5, 400), st.floats(0.5, 300), st.floats(0.5, 90)), max_size=20
    ),
    mounting=st.tuples(st.floats(-0.6, 0.6), st.floats(-0.2, 0.2), st.floats(-0.1, 0.1)),
)
def test_compiled_placement_is_place_all_bit_for_bit(boxes, mounting):
    """Boxes inside the image and leaving it, any mounting: the same objects, or the same refused box."""
    from rvmon.monitor.camera import CameraModel
    from rvmon.monitor.events import ImageBox, ImageDetection

    yaw, pitch, roll = mounting
    camera = CameraModel(ir.replace(CAMERA_SPEC.cameras[0], yaw=yaw, pitch=pitch, roll=roll))
    detections = [ImageDetection("car", ImageBox(*box[:4]), box[4], 0.8, f"c{k}") for k, box in enumerate(boxes)]
    compiled = camera.place_all(detections)
    with python_definitions():
        reference = camera.place_all(detections)
    assert compiled == reference


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-100, 100), st.floats(-100, 100), st.floats(0, 5), st.floats(0, 5), st.floats(0, 1), st.none() | st.floats(0, 200)
        ),
        max_size=30,
    )
)
def test_compiled_rows_and_columns_are_the_python_ones(values):
    names = ("car", "Car ", "vehicle", "pedestrian")
    objects = [DetectedObject(names[k % 4], x, y, w, h, c, id=f"o{k}", distance=d) for k, (x, y, w, h, c, d) in enumerate(values)]
    expected = [
        (math.sqrt(o.x * o.x + o.y * o.y) if o.distance is None else o.distance, o.x, o.y, o.width, o.height, o.confidence) for o in objects
    ]
    assert kernel.compiled.rows_of(objects, DetectedObject) == expected
    table = ClassTable({"car": "vehicle"})
    if objects:
        assert kernel.compiled.codes_of(objects, DetectedObject, table.seen) is None  # names not met yet: the table interns them
    expected_codes = table.codes([o.class_ for o in objects])
    assert kernel.compiled.codes_of(objects, DetectedObject, table.seen) == expected_codes
    for floor in (0.0, 0.5, 1, 2.0):
        rows = kernel.compiled.rows_of(objects, DetectedObject)
        assert kernel.compiled.kept_index(rows, floor) == [k for k, row in enumerate(rows) if row[5] >= floor]
    assert kernel.compiled.ids_of(objects) == [o.id for o in objects]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.none() | st.floats(-50, 50), st.none() | st.floats(-50, 50), st.none() | st.floats(0, 200)), max_size=20))
def test_compiled_motion_is_the_python_one(values):
    """Per object (vx, vy, whether it gives its distance), or None when every object is static."""
    from rvmon.monitor.objects import ClassTable, ObjectList

    objects = [DetectedObject("car", 1.0, 2.0, 0.3, 0.9, 0.9, id=f"o{k}", distance=d, vx=vx, vy=vy) for k, (vx, vy, d) in enumerate(values)]
    event = msgspec_replace(rvmon.parse_event({"kind": "objects", "source": "camera", "t": 0.0, "objects": []}), objects=objects)
    compiled = ObjectList.from_event(event, ClassTable({})).motion
    with python_definitions():
        reference = ObjectList.from_event(event, ClassTable({})).motion
    assert compiled == reference
    assert (compiled is None) == all(vx is None and vy is None and d is None for vx, vy, d in values)


def test_rows_of_a_value_that_is_not_a_float_are_left_to_python():
    """Python's int arithmetic is the definition there: None, and from_event computes the rows itself."""
    objects = [DetectedObject("car", 3, 4, 0.3, 0.9, 0.9)]
    assert kernel.compiled.rows_of(objects, DetectedObject) is None
    event = rvmon.parse_event({"kind": "objects", "source": "camera", "t": 0.0, "objects": []})
    from rvmon.monitor.objects import ClassTable, ObjectList

    listed = ObjectList.from_event(msgspec_replace(event, objects=objects), ClassTable({}))
    assert listed.rows == [(5.0, 3, 4, 0.3, 0.9, 0.9)]


def msgspec_replace(struct, **changes):
    import msgspec

    return msgspec.structs.replace(struct, **changes)


@pytest.mark.parametrize(
    ("function", "args"),
    [
        ("pairs", ([(1.0,)], [0], [], [], (([0], []),), (1.0, 1.0, 1.0, 1.0), True)),  # a short row
        ("pairs", ([(1.0, 1.0, 1.0, 1.0, 1.0, 1.0)], [0], [], [], (([5], []),), (1.0, 1.0, 1.0, 1.0), True)),  # index out of range
        ("pairs", ([("x", 1.0, 1.0, 1.0, 1.0, 1.0)], [0], [], [], (([0], []),), (1.0, 1.0, 1.0, 1.0), True)),  # not a number
        ("pairs", ([], [], [], [], ([[], []],), (1.0, 1.0, 1.0, 1.0), True)),  # a block not a tuple
        ("zones", ([None], (0.0, 1.0, False, 1.0, 1.0, 2.0, 0.3, 0.5, None))),
        ("zones", ([], (0.0, 1.0))),
        ("largest", ([],)),
        ("largest", ([(1.0, 2.0)],)),
        ("pair_records", (tr.Pair, [0], [0], ("a",), (), [1], [1], ("outside", "clear"))),
        ("ids_of", ((),)),
        ("codes_of", ([DetectedObject("car", 1.0, 1.0, 1.0, 1.0, 1.0)], DetectedObject, {"car": 0})),  # not (name, code)
        ("kept_index", ([(1.0, 2.0)], 0.5)),  # a short row
        ("motion_of", ((), DetectedObject)),  # not a list
        ("temporal_kernel", ((),)),  # no node
        ("temporal_kernel", (([0, -1, -1, "p", 0, None, 0, None],),)),  # a node not a tuple
        ("temporal_kernel", (((3, 0, -1, "", 0, None, 0, None),),)),  # an input that is not an earlier node
        ("temporal_kernel", (((99, -1, -1, "", 0, None, 0, None),),)),  # no such kind
        ("temporal_kernel", (((0, -1, -1, "p", 0, None, 0, None), (10, 0, -1, "", 0, None, 50, 20)),)),  # high < low
        ("temporal_kernel", (((0, -1, -1, 7, 0, None, 0, None),),)),  # a signal name not a string
        ("comparison", ([(1.0,) * 6], [0], [1], [3], [], [], [], [], (1.0,) * 4, True, 10, None)),  # kept index out of range
        ("comparison", ([(1.0,) * 6], [0], [], [0], [], [], [], [], (1.0,) * 4, True, 10, None)),  # no zone per row
        ("comparison", ([(1.0,) * 6], [0], [1], [0], [(1.0,) * 6], [0], [1], [0], (1.0,) * 4, True, 10, (tr.Comparison,))),
    ],
)
def test_bad_arguments_raise_instead_of_crashing(function, args):
    with pytest.raises((TypeError, ValueError, IndexError)):
        getattr(kernel.compiled, function)(*args)


@pytest.mark.parametrize(
    ("spec", "scenario"),
    [
        ("model_car.rv", "ts2_pedestrian_inside_roi.jsonl"),
        ("model_car.rv", "moving_vehicle.jsonl"),
        ("model_car_modes.rv", "degrade_and_recover.jsonl"),
        ("passenger_car.rv", "highway.jsonl"),
        ("passenger_car.rv", "merge.jsonl"),
    ],
)
def test_a_drive_gives_the_same_bytes_with_and_without_the_kernel(monkeypatch, spec, scenario):
    from rvmon.io.jsonl import read_events, write_records
    from rvmon.io.replay import Summary, replay

    loaded = rvmon.load_spec(SPECS / spec)
    outputs = {}
    for name in ("compiled", "reference"):
        with python_definitions() if name == "reference" else nullcontext():
            sink = io.BytesIO()
            for trace in ("lean", "full"):
                write_records(replay(rvmon.compile(loaded, trace=trace), read_events(SPECS / "scenarios" / scenario), Summary()), sink)
        outputs[name] = sink.getvalue()
    assert outputs["compiled"] == outputs["reference"]
    assert len(outputs["compiled"]) > 1000


# ---------------------------------------------------------------- the temporal automata


def _temporal_pair(text):
    """The formula on the compiled automata and on the closures (rvmon.temporal.stepping)."""
    from rvmon.temporal import compile_formula

    compiled = compile_formula(text)
    with python_definitions():
        reference = compile_formula(text)
    return compiled, reference


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(formulas(counting=False), traces())
def test_compiled_temporal_automata_are_the_closures_step_by_step(text, trace):
    """Same value, same state (every window, timestamp and bit) and same explanation after every instant."""
    times, signals = trace
    compiled, reference = _temporal_pair(text)
    assert compiled._native is not None and reference._native is None
    plain = {k: v.tolist() for k, v in signals.items()}
    for i, t in enumerate(times):
        values = {k: v[i] for k, v in plain.items()}
        assert compiled.update(t, values) == reference.update(t, values), text
        assert compiled.state_key() == reference.state_key(), text
        assert compiled.explain() == reference.explain(), text
        assert compiled.memory() == reference.memory()
    compiled.reset()
    reference.reset()
    assert compiled.state_key() == reference.state_key()


def test_compiled_temporal_automata_refuse_what_the_check_refuses_and_change_nothing():
    from rvmon.temporal import SignalError

    compiled, reference = _temporal_pair("once[0 ms, 50 ms] (x > 0.5 and p)")
    for monitor in (compiled, reference):
        monitor.update_ns(0, {"x": 0.7, "p": True})
        before = monitor.state_key()
        for bad in ({"p": True}, {"x": float("nan"), "p": True}, {"x": True, "p": True}, {"x": 0.7, "p": 1}, {"x": "1", "p": True}):
            with pytest.raises(SignalError):
                monitor.update_ns(10_000_000, bad)
            assert monitor.state_key() == before
    assert compiled._native is not None


def test_compiled_temporal_comparisons_are_pythons_exact_ones():
    """An int signal or an int constant beyond 2^53 compares exactly, as Python compares int and float."""
    big = 2**53 + 1
    for text, values in ((f"x > {float(2**53)}", {"x": big}), (f"x == {big}", {"x": float(2**53)}), ("x >= 0.5", {"x": 1})):
        compiled, reference = _temporal_pair(text)
        assert compiled.update_ns(0, values) == reference.update_ns(0, values), text


def test_a_time_beyond_64_bits_goes_on_with_the_closures():
    compiled, reference = _temporal_pair("historically[0 ms, 20 ms] (x > 0.5)")
    for ns, x in ((0, 0.7), (10_000_000, 0.2), (2**63 + 5, 0.7), (2**64, 0.9)):
        assert compiled.update_ns(ns, {"x": x}) == reference.update_ns(ns, {"x": x})
        assert compiled.state_key() == reference.state_key()
    assert compiled._native is None  # it handed over at the first such instant


# ---------------------------------------------------------------- each entry of the boundary, directly
#
# kernel.compiled.f against kernel.reference.f on the same random arguments: the same values, bit for bit,
# or the documented hand-back (None / -1: the definition decides; plain_structure may only say True where
# the definition finds nothing). tests/test_layout.py holds the two to the same names and parameters.

_size = st.floats(0.0, 3.0, allow_nan=False).map(lambda v: round(v / STEP) * STEP)
_near = st.integers(-20, 20).map(lambda k: k * STEP)  # a metre either side: many pairs within the limits, many just beyond
_row = st.tuples(_size, _near, _near, _size, _size, st.floats(0, 1))
_rows = st.lists(_row, max_size=9)


def _same(compiled, reference):
    """Equal values, floats compared bit for bit (the sign of a zero included)."""
    if isinstance(compiled, float) and isinstance(reference, float):
        return (compiled == reference and math.copysign(1.0, compiled) == math.copysign(1.0, reference)) or (
            math.isnan(compiled) and math.isnan(reference)
        )
    if isinstance(compiled, (tuple, list)) and isinstance(reference, (tuple, list)):
        return type(compiled) is type(reference) and len(compiled) == len(reference) and all(map(_same, compiled, reference))
    return compiled == reference


def _both(name, *args):
    return getattr(kernel.compiled, name)(*args), getattr(kernel.reference, name)(*args)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_rows, _rows, st.booleans(), st.data())
def test_entry_pairs_comparison_conflicts_assignment_largest_pair_records(rows_a, rows_b, same_class, data):
    codes_a = data.draw(st.lists(st.integers(0, 1), min_size=len(rows_a), max_size=len(rows_a)))
    codes_b = data.draw(st.lists(st.integers(0, 1), min_size=len(rows_b), max_size=len(rows_b)))
    zones_a = data.draw(st.lists(st.integers(0, 2), min_size=len(rows_a), max_size=len(rows_a)))
    zones_b = data.draw(st.lists(st.integers(0, 2), min_size=len(rows_b), max_size=len(rows_b)))
    kept_a = sorted(data.draw(st.sets(st.sampled_from(range(len(rows_a))))) if rows_a else set())
    kept_b = sorted(data.draw(st.sets(st.sampled_from(range(len(rows_b))))) if rows_b else set())
    blocks = ((kept_a, kept_b),)
    compiled, reference = _both("pairs", rows_a, codes_a, rows_b, codes_b, blocks, LIMITS, same_class)
    assert _same(compiled, reference)
    rows, cols, diffs, _ = reference
    if rows:
        assert _same(*_both("largest", diffs))
        ids_a, ids_b = tuple(f"a{k}" for k in range(len(rows_a))), tuple(f"b{k}" for k in range(len(rows_b)))
        labels = ("outside", "clear", "focus")
        for extra in ((), (tr.Differences, diffs)):
            assert _same(*_both("pair_records", tr.Pair, rows, cols, ids_a, ids_b, zones_a, zones_b, labels, *extra))
        inside_a, inside_b = [i for i in kept_a if zones_a[i]], [j for j in kept_b if zones_b[j]]
        scale = tuple(1 / limit for limit in LIMITS)
        forced, n_rows, n_cols, scores, cells = kernel.compiled.conflicts(rows, cols, diffs, inside_a, inside_b, scale, 1e6)
        assert (forced, n_rows, n_cols, scores, cells) == kernel.reference.conflicts(rows, cols, diffs, inside_a, inside_b, scale, 1e6)
        assert _same(*_both("assignment", scores, n_rows, n_cols))
    ids_a, ids_b = tuple(f"a{k}" for k in range(len(rows_a))), tuple(f"b{k}" for k in range(len(rows_b)))
    rule_meta = (("distance", "position", "width", "height"), (0.15, 0.25, 0.1, 0.15), (1, 2, 3, 4))
    green = (tr.Comparison, tr.Pair, tr.Largest, ("camera", "lidar"), ids_a, ids_b, ("outside", "clear", "focus"), *rule_meta,
             tuple(1 / limit for limit in LIMITS), 1e6)
    for candidates, meta in ((10**6, green), (10**6, None), (3, green)):
        args = (rows_a, codes_a, zones_a, kept_a, rows_b, codes_b, zones_b, kept_b, LIMITS, same_class, candidates, meta)
        assert _same(*_both("comparison", *args))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 3), st.floats(0, 30), st.floats(-0.6, 0.6)), min_size=1, max_size=6),
       st.integers(-10**8, 10**9), st.integers(1, 10**9), _rows, st.data())
def test_entry_shift_and_align(steps, t0, gap, rows, data):
    states, t = [], 0
    for dt, speed, rate in steps:
        t += dt * 50_000_000
        states.append((t, speed, rate))
    assert _same(*_both("shift", states, t0, t0 + gap, 1e-9))
    motion = data.draw(st.none() | st.lists(st.tuples(st.none() | st.floats(-20, 20), st.none() | st.floats(-20, 20), st.booleans()),
                                            min_size=len(rows), max_size=len(rows)))
    assert _same(*_both("align", states, t0, t0 + gap, 1e-9, rows, motion))


@settings(max_examples=200, deadline=None)
@given(_rows, st.floats(0, 1), st.tuples(st.floats(0, 14), st.floats(-0.5, 0.5)))
def test_entry_kept_index_zones_round6(rows, floor, state):
    assert _same(*_both("kept_index", rows, floor))
    for value in (row[1] * 1.0000001 for row in rows):
        assert _same(*_both("round6", value))
    roi = rvmon.compile(SPEC).safe_zone.region(*state)
    compiled, reference = _both("zones", rows, roi._kernel_roi)
    # the reference hands every point inside the reach circle to zone_of; outside it both say 0
    assert all(r == -1 or z == r == 0 for z, r in zip(compiled, reference, strict=True))


def test_entry_rows_codes_motion_ids_place_boxes_plain_structure():
    from rvmon.monitor.events import ImageBox, ImageDetection

    objects = [DetectedObject("car", 1.5, -2.0, 1.8, 1.5, 0.9, "7", vx=1.0), DetectedObject("pedestrian", 3.0, 1.0, 0.5, 1.7, 0.4)]
    for name in ("rows_of", "motion_of"):
        assert _same(*_both(name, objects, DetectedObject))
    assert _same(*_both("codes_of", objects, DetectedObject, CLASSES.seen))
    assert _same(*_both("ids_of", objects))
    boxes = [ImageDetection("car", ImageBox(100.0, 200.0, 80.0, 60.0), 12.0, 0.8), ImageDetection("car", ImageBox(-5.0, 0, 1, 1), 3.0, 0.5)]
    camera = (1920.5, 1080.5, 0.5, 1000.0, 1000.0, 960.0, 540.0, 1.8, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    for detections in (boxes[:1], boxes):
        assert _same(*_both("place_boxes", detections, camera))
    line = b'{"kind": "objects", "source": "lidar", "t": 0.1, "objects": []}'
    assert kernel.compiled.plain_structure(line) is True and kernel.reference.plain_structure(line) is False  # never claims


def test_the_compiled_assignment_refuses_every_infinite_score_as_the_reference_does():
    """From a review: a score of -inf was accepted by the runtime and refused by scipy."""
    import numpy as np

    for bad in (-math.inf, math.inf, math.nan):
        scores = np.array([[1.0, bad], [bad, 2.0]]).tobytes()
        for implementation in (kernel.compiled, kernel.reference):
            with pytest.raises(ValueError):
                implementation.assignment(scores, 2, 2)


def test_long_lists_with_few_pairs_need_room_for_the_pairs_not_for_the_lists():
    """From a review: the runtime reserved scratch for the whole lists (about 24 bytes per row x column), so a
    comparison of two long lists with a handful of pairs ran out of memory, and conflicts() refused high indices."""
    far = (1.0, 0.0, 0.0, 0.0)
    args = ([10_000, 10_000], [0, 20_000], [far, far], [10_000], [], (1.0,) * 4, 1e6)
    assert kernel.compiled.conflicts(*args) == kernel.reference.conflicts(*args)
    n = 40_000
    here = (1.0, 0.0, 0.0, 0.3, 0.9, 0.9)
    rows_a = [here, *[(1.0, 1000.0 + k, 0.0, 0.3, 0.9, 0.9) for k in range(1, n)]]
    rows_b = [here, here, *rows_a[2:]]  # object 0 of a has two candidates: the best matching is an assignment
    zones_a, zones_b = [1] + [0] * (n - 1), [0] * n
    ids_a, ids_b = tuple(f"a{k}" for k in range(n)), tuple(f"b{k}" for k in range(n))
    meta = (("distance", "position", "width", "height"), (0.15, 0.25, 0.1, 0.15), (1, 2, 3, 4))
    green = (tr.Comparison, tr.Pair, tr.Largest, ("camera", "lidar"), ids_a, ids_b, ("outside", "clear", "focus"), *meta,
             tuple(1 / limit for limit in LIMITS), 1e6)  # fmt: skip
    args = (rows_a, [0] * n, zones_a, [0], rows_b, [0] * n, zones_b, list(range(n)), LIMITS, True, 1 << 16, green)
    assert _same(kernel.compiled.comparison(*args), kernel.reference.comparison(*args))
