"""Where a chunk's warm-up starts (rvmon.fleet.work.warmup_start), against its definition line by line."""

from __future__ import annotations

import io
from unittest.mock import patch

from hypothesis import given, settings
from hypothesis import strategies as st

from rvmon.fleet import work
from rvmon.fleet.work import stamp_of, warmup_start


def defined_start(lines: list[bytes], at: int, horizon_ns: int) -> tuple[int, int]:
    """The docstring's rule on a list of lines: from the first stamped line at or after line ``at``, walk
    back to the first line stamped more than the horizon before it; the warm-up starts just after it."""
    offsets = [0]
    for line in lines:
        offsets.append(offsets[-1] + len(line))
    t_start = next((t for line in lines[at : at + 10_000] if (t := stamp_of(line)) is not None), None)
    if t_start is None:
        return 0, 1
    limit = t_start - horizon_ns / 1e9
    for j in range(at - 1, -1, -1):
        t = stamp_of(lines[j].rstrip(b"\n"))
        if t is not None and t < limit:
            return offsets[j + 1], j + 2
    return 0, 1


def a_line(t: float | None, padding: int) -> bytes:
    if t is None:
        return b"not an event" + b" " * padding + b"\n"
    return b'{"kind": "ego", "t": %r, "speed": 1.0, "steering_angle": 0.0, "pad": "%s"}\n' % (t, b"x" * padding)


lines_strategy = st.lists(
    st.tuples(
        st.one_of(st.none(), st.integers(0, 400).map(lambda k: k / 10)),
        st.one_of(st.integers(0, 50), st.integers(1_000, 40_000)),  # short lines, and lines that span the first steps back
    ),
    min_size=1,
    max_size=60,
)


@settings(max_examples=150, deadline=None)
@given(lines_strategy, st.data(), st.integers(0, 5_000_000_000), st.sampled_from([1, 1 << 16, work.BLOCK]))
def test_the_warm_up_starts_where_its_definition_says(spec_lines, data, horizon_ns, first_step):
    """Whatever the first read back (one byte, the default, a whole block), lines longer than it included."""
    lines = [a_line(t, padding) for t, padding in spec_lines]
    at = data.draw(st.integers(0, len(lines) - 1))
    start = sum(map(len, lines[:at]))
    with patch.object(work, "_FIRST_STEP_BACK", first_step):
        found = warmup_start(io.BytesIO(b"".join(lines)), start, at + 1, horizon_ns)
    assert found == defined_start(lines, at, horizon_ns)


def test_a_line_too_deep_to_decode_has_no_stamp():
    assert stamp_of(b'{"kind":"ego","t":1.5,"x":' + b"[" * 100_000 + b"]" * 100_000 + b"}") is None
    assert stamp_of(b'{"kind":"ego","t":1.5}') == 1.5
