"""The bounded reorder window: stamp order restored within the window, later arrivals rejected."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rvmon.io.reorder import ReorderWindow, TooLate


def test_releases_in_stamp_order_once_the_window_has_passed():
    window: ReorderWindow[str] = ReorderWindow(50)
    assert window.push(100, "a") == []
    assert window.push(120, "c") == []
    assert window.push(110, "b") == []
    assert window.push(160, "d") == ["a", "b"]  # 160 - 50 = 110: a and b are settled
    assert window.flush() == ["c", "d"]


def test_ties_keep_arrival_order():
    window: ReorderWindow[str] = ReorderWindow(10)
    for item in "xyz":
        window.push(5, item)
    assert window.flush() == ["x", "y", "z"]


def test_an_item_older_than_a_released_one_is_too_late():
    window: ReorderWindow[str] = ReorderWindow(50_000_000)
    window.push(1_000_000_000, "a")
    window.push(1_100_000_000, "b")  # releases a
    with pytest.raises(TooLate, match=r"stamp 0.9 s arrived after a message stamped 100 ms later.*reorder window 50 ms"):
        window.push(900_000_000, "late")
    assert window.push(1_000_000_000, "tie") == ["tie"]  # equal to the released stamp: still in order
    assert window.flush() == ["b"]


def test_a_zero_window_releases_at_once():
    window: ReorderWindow[int] = ReorderWindow(0)
    assert window.push(3, 3) == [3]
    with pytest.raises(TooLate):
        window.push(2, 2)


@given(
    stamps=st.lists(st.integers(0, 10_000), min_size=1, max_size=60),
    delays=st.lists(st.integers(0, 100), min_size=60, max_size=60),
    window_ns=st.integers(0, 200),
)
def test_output_is_sorted_and_every_item_is_released_or_rejected(stamps, delays, window_ns):
    """Nothing lost, order restored: arrival = stamp + delay; delays within the window are never rejected."""
    arrivals = sorted(((s + d, k, s) for k, (s, d) in enumerate(zip(stamps, delays, strict=False))))
    window: ReorderWindow[tuple[int, int]] = ReorderWindow(window_ns)
    released, rejected = [], []
    for _, k, stamp in arrivals:
        try:
            released.extend(window.push(stamp, (stamp, k)))
        except TooLate:
            rejected.append(k)
    released.extend(window.flush())
    assert [s for s, _ in released] == sorted(s for s, _ in released)
    assert sorted([k for _, k in released] + rejected) == list(range(len(stamps)))
    if max(delays[: len(stamps)]) - min(delays[: len(stamps)]) <= window_ns:
        assert rejected == []
