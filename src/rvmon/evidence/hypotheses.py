"""Hypotheses about a scenario's verdicts: parsed from controlled natural language, evaluated on a run.

A hypothesis is a claim plus an optional scope (``after T``, ``before T``, a
requirement). The claim forms (``hypotheses.lark``):

=================================================  ==========================================================
``V throughout``                                   at least one verdict in scope, and every one is ``V``
``V at least once``                                some verdict in scope is ``V``
``never V``                                        no verdict in scope is ``V``
``V within D after the SOURCE stops``              a ``V`` verdict in (stop, stop + D], stop = SOURCE's last list
``mode M within D of the first violation``         a change to mode ``M`` in [t, t + D], t = first inconsistent
                                                   or violated verdict in scope
=================================================  ==========================================================

``throughout`` is strict: a ``no_data`` verdict breaks ``consistent
throughout`` (the monitor said nothing), so a scenario's start-up belongs
outside the scope (``after 100 ms``).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from lark import Lark, Token, Transformer, UnexpectedInput

_PARSER = Lark((Path(__file__).parent / "hypotheses.lark").read_text(encoding="utf-8"), parser="lalr")

VIOLATING = ("inconsistent", "violated")


class HypothesisError(ValueError):
    """A claim that does not parse; ``column`` is 1-based within the claim text."""

    def __init__(self, message: str, column: int, expected: str | None = None):
        super().__init__(message)
        self.column = column
        self.expected = expected


@dataclass(frozen=True)
class Hypothesis:
    text: str
    form: str  # throughout, at_least_once, never, after_stop, mode_after_violation
    verdict: str | None = None
    within: float | None = None  # seconds
    source: str | None = None
    mode: str | None = None
    after: float | None = None
    before: float | None = None


@dataclass(frozen=True)
class RunView:
    """What a hypothesis can see of one scenario's run."""

    verdicts: list[tuple[float, str, str]]  # (t, requirement, verdict) in order
    modes: list[tuple[float, str]]  # (t, mode entered)
    last_list: dict[str, float]  # source -> stamp of its last accepted list
    kinds: dict[str, str]  # requirement -> "consistency" | "temporal"


@dataclass(frozen=True)
class Outcome:
    holds: bool
    witness: str
    counts: Counter = field(default_factory=Counter)


def _seconds(token: Token, unit: Token) -> float:
    value = float(token)
    return value / 1000 if unit == "ms" else value


class _Build(Transformer):
    def quantity(self, children):
        return _seconds(children[0], children[1])

    def mode_name(self, children):
        return " ".join(str(c) for c in children)

    def throughout(self, children):
        return {"form": "throughout", "verdict": str(children[0])}

    def at_least_once(self, children):
        return {"form": "at_least_once", "verdict": str(children[0])}

    def never(self, children):
        return {"form": "never", "verdict": str(children[0])}

    def after_stop(self, children):
        verdict, within, source = children
        return {"form": "after_stop", "verdict": str(verdict), "within": within, "source": str(source)}

    def mode_after_violation(self, children):
        mode, within = children
        return {"form": "mode_after_violation", "mode": mode, "within": within}

    def after(self, children):
        return ("after", children[0])

    def before(self, children):
        return ("before", children[0])

    def start(self, children):
        fields = dict(children[0])
        for key, value in children[1:]:
            fields[key] = value
        return fields


def parse_hypothesis(text: str) -> Hypothesis:
    """Parse a claim; raise :class:`HypothesisError` at the offending column."""
    try:
        tree = _PARSER.parse(text)
    except UnexpectedInput as error:
        column = getattr(error, "column", 1) or 1
        expected = sorted(getattr(error, "expected", None) or getattr(error, "allowed", None) or [])
        words = [_readable(name) for name in expected]
        raise HypothesisError(
            "this claim does not parse", column, ", ".join(dict.fromkeys(words)) or "a claim such as 'consistent throughout'"
        ) from None
    return Hypothesis(text=text, **_Build().transform(tree))


def _readable(terminal: str) -> str:
    names = {
        "VERDICT": "a verdict (consistent, inconsistent, no_data, satisfied, violated)",
        "UNIT": "a unit (ms, s)",
        "NUMBER": "a number",
    }
    return names.get(terminal, terminal.strip('"').lower())


def _in_scope(h: Hypothesis, t: float) -> bool:
    return (h.after is None or t >= h.after) and (h.before is None or t < h.before)


def _requirement_matches(verdict: str, kind: str) -> bool:
    if verdict in ("consistent", "inconsistent"):
        return kind == "consistency"
    if verdict in ("satisfied", "violated"):
        return kind == "temporal"
    return True


def evaluate(h: Hypothesis, run: RunView, requirement: str | None = None) -> Outcome:
    """Whether the hypothesis holds on the run, with the verdict counts in scope and a witness."""
    scoped = [
        (t, req, v)
        for t, req, v in run.verdicts
        if _in_scope(h, t)
        and (
            requirement == req if requirement is not None else h.verdict is None or _requirement_matches(h.verdict, run.kinds.get(req, ""))
        )
    ]
    counts = Counter(v for _, _, v in scoped)
    if h.form == "throughout":
        if not scoped:
            return Outcome(False, "no verdict in scope", counts)
        breach = next(((t, req, v) for t, req, v in scoped if v != h.verdict), None)
        if breach is not None:
            return Outcome(False, f"{breach[1]} is {breach[2]} at {breach[0]:g} s", counts)
        return Outcome(True, f"all {len(scoped)} verdicts are {h.verdict}", counts)
    if h.form in ("at_least_once", "never"):
        first = next(((t, req) for t, req, v in scoped if v == h.verdict), None)
        seen = first is not None
        if h.form == "never":
            return Outcome(not seen, f"{first[1]} is {h.verdict} at {first[0]:g} s" if seen else f"no {h.verdict} verdict", counts)
        return Outcome(seen, f"{first[1]} is {h.verdict} at {first[0]:g} s" if seen else f"no {h.verdict} verdict", counts)
    if h.form == "after_stop":
        stop = run.last_list.get(h.source or "")
        if stop is None:
            return Outcome(False, f"the {h.source} never sent a list", counts)
        assert h.within is not None
        hit = next(((t, req) for t, req, v in scoped if v == h.verdict and stop < t <= stop + h.within + 1e-12), None)
        if hit is None:
            return Outcome(False, f"no {h.verdict} verdict within {h.within:g} s after the {h.source}'s last list at {stop:g} s", counts)
        return Outcome(True, f"{hit[1]} is {h.verdict} at {hit[0]:g} s, {hit[0] - stop:.3f} s after the {h.source}'s last list", counts)
    # mode_after_violation
    first = next(((t, req) for t, req, v in scoped if v in VIOLATING), None)
    if first is None:
        return Outcome(False, "no violation in scope", counts)
    assert h.within is not None
    t0 = first[0]
    hit = next((t for t, mode in run.modes if mode == h.mode and t0 <= t <= t0 + h.within + 1e-12), None)
    if hit is None:
        return Outcome(False, f"no change to mode {h.mode} within {h.within:g} s of the first violation ({first[1]} at {t0:g} s)", counts)
    return Outcome(True, f"mode {h.mode} at {hit:g} s, {hit - t0:.3f} s after the first violation ({first[1]} at {t0:g} s)", counts)
