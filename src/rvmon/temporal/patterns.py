"""Controlled-natural-language temporal sentences -> formula templates (kept as data).

Each sentence of the spec language maps to one formula template over the
core monitor's signals; ``rvmon check`` prints the formula, and the witness
text of a violation is phrased in the sentence's own terms.

==================================================  =====================================================
sentence                                            formula (P: the verdict predicate, S: the scope)
==================================================  =====================================================
R may be V for at most D                            not (P since(D, inf) P)
R may be V at most N times within D                 count[0 s, D] (P and not prev P) <= N
the SOURCE must never be silent for more than D     age(SOURCE) <= D
while X is above|below Q, ...                       P becomes (P and X > Q); "never silent" becomes S -> ...
formula "..."                                       the formula itself
==================================================  =====================================================

"for at most D" is violated only when the run lasts *longer* than D: the
interval (D, inf) is open at D. A run counts from the first instant of the
run; a no_data instant interrupts an "inconsistent" run (and is covered by
its own sentences).
"""

from __future__ import annotations

from rvmon.temporal import ast

PREDICATES = {
    "inconsistent": "inconsistent({r})",
    "no_data": "no_data({r})",
    "not_consistent": "(not consistent({r}))",
}
LABELS = {"inconsistent": "inconsistent", "no_data": "without data", "not_consistent": "not consistent"}
SCOPE_OPS = {"above": ">", "below": "<"}


def _ns(seconds: float) -> int:
    return round(seconds * 1e9)


def _duration(seconds: float) -> str:
    return ast.Interval(_ns(seconds), None).render()[1:].split(",")[0]


def predicate(verdict: str, requirement: str, scope: str | None) -> str:
    p = PREDICATES[verdict].format(r=requirement)
    return f"({p} and {scope})" if scope else p


def scope_formula(signal: str, comparison: str, value: float) -> str:
    return f"{signal} {SCOPE_OPS[comparison]} {value:g}"


def tolerated_for(requirement: str, verdict: str, seconds: float, scope: str | None) -> str:
    p = predicate(verdict, requirement, scope)
    return f"not ({p} since({_duration(seconds)}, inf) {p})"


def tolerated_times(requirement: str, verdict: str, times: int, seconds: float, scope: str | None) -> str:
    p = predicate(verdict, requirement, scope)
    return f"count[0 s, {_duration(seconds)}] ({p} and not prev {p}) <= {times}"


def never_silent(source: str, seconds: float, scope: str | None) -> str:
    core = f"age({source}) <= {seconds:g}"
    return f"{scope} -> {core}" if scope else core


def held(status: str, requirement: str, seconds: float) -> str:
    """``R has been STATUS for D``: STATUS without interruption for at least D."""
    atom = f"{status}({requirement})"
    return f"{atom} since[{_duration(seconds)}, inf) {atom}"


def witness(
    kind: str,
    explanation: dict,
    t: float,
    line: int,
    *,
    verdict: str | None,
    seconds: float | None,
    times: int | None,
    target: str | None,
    age: float | None,
) -> str:
    """The violation in the sentence's own words, with the spec line."""
    if kind == "tolerated_for":
        since = _find(explanation, "since")
        start = since["witness"]["from"] if since and "witness" in since else t
        return (
            f"{LABELS[verdict]} continuously from {start:.4f} s to {t:.4f} s, "
            f"{(t - start) * 1000:.1f} ms > {seconds * 1000:g} ms, spec line {line}"
        )
    if kind == "tolerated_times":
        count = _find(explanation, "count")
        n = count["witness"]["count"] if count and "witness" in count else times + 1
        return f"{LABELS[verdict]} {n} times within {seconds * 1000:g} ms up to {t:.4f} s, more than {times}, spec line {line}"
    if kind == "never_silent":
        if age is None or age == float("inf"):
            return f"no {target} list received by {t:.4f} s, more than {seconds * 1000:g} ms after monitoring started, spec line {line}"
        return f"no {target} list for {age * 1000:.1f} ms at {t:.4f} s, {age * 1000:.1f} ms > {seconds * 1000:g} ms, spec line {line}"
    return f"formula false at {t:.4f} s, spec line {line}"


def _find(explanation: dict, operator: str) -> dict | None:
    """The outermost sub-formula with this operator (breadth first)."""
    queue = [explanation]
    while queue:
        node = queue.pop(0)
        if node.get("operator") == operator:
            return node
        queue.extend(node.get("children", []))
    return None
