"""How much input before a chunk rebuilds the monitor's state: the warm-up horizon of a compiled spec.

At a chunk's first line the monitor must be in the state a run over the whole
drive would have there. Everything it remembers reaches back a bounded time:

* the latest list of each source and the ego state matter until they are
  stale: the longest staleness limit;
* time alignment keeps the ego states of the longest object-list staleness
  limit;
* a temporal requirement's automata look back the sum of the upper bounds of
  its nested operators (``once``, ``historically``, ``since``, ``count``);
* Mode Control's held transitions look back their ``for`` duration, and its
  inputs are the verdicts above.

The horizon is the longest staleness limit plus the longest temporal look-back
(formulas and holds), plus one staleness limit again so that the verdicts the
temporal automata read at the start of their look-back are themselves built
on a full state. An unbounded operator (``historically`` without a bound), a
source silent for longer than the horizon, or a mode that depends on older
history makes the state at a chunk start differ from the whole run's; the
fleet run detects this exactly (rvmon.fleet.work: the monitor's state key at
the boundary) and then replays that drive from its beginning.
"""

from __future__ import annotations

from rvmon.dsl import ir
from rvmon.temporal import ast
from rvmon.temporal.parser import parse_formula


def lookback_ns(node: ast.Node) -> int | None:
    """How far back a formula's value at an instant can depend on its inputs (None: unbounded)."""
    below = [lookback_ns(child) for child in ast.children(node)]
    if any(b is None for b in below):
        return None
    deepest = max(below, default=0)
    if isinstance(node, (ast.Once, ast.Historically, ast.Since, ast.Count)):
        interval = node.interval
        if interval is None or interval.high is None:
            return None
        return deepest + interval.high
    return deepest


def warmup_ns(spec: ir.Spec) -> int:
    """The warm-up horizon of ``spec`` in nanoseconds (see the module docstring); unbounded parts count as 0."""
    stale = max(s.stale_after_ns for s in spec.sources)
    temporal = [lookback_ns(parse_formula(t.formula)) for t in spec.temporal]
    holds = [round(tr.held_for * 1e9) for tr in spec.modes.transitions if tr.held_for] if spec.modes is not None else []
    look = max([b for b in temporal if b is not None] + holds, default=0)
    return 2 * stale + look
