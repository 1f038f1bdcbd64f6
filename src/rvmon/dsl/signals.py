"""The signals a temporal formula or a mode transition may read: one table for the checker and the monitor.

* ``consistent(R)``, ``inconsistent(R)``, ``no_data(R)``: the latest verdict of consistency requirement R;
* ``satisfied(T)``, ``violated(T)``, ``no_data(T)``: the latest verdict of temporal requirement T (mode
  transitions only);
* ``silent(S)`` and ``age(S)``: whether object source S is missing or stale, and its age in seconds;
* ``speed``, ``steering_angle``, ``acceleration``: the latest ego state, when fresh.
"""

from __future__ import annotations

from collections.abc import Iterable

#: The statuses of a consistency requirement, as signals ``status(R)``.
CORE_STATUSES = ("consistent", "inconsistent", "no_data")
#: The statuses of a temporal requirement (mode transitions may name them).
TEMPORAL_STATUSES = ("satisfied", "violated", "no_data")
#: Per object source S: ``name(S)`` and its type.
SOURCE_SIGNALS = {"silent": "bool", "age": "number"}
#: The ego state's signals, each a number.
EGO_SIGNALS = ("speed", "steering_angle", "acceleration")


def signal(name: str, argument: str) -> str:
    """``name(argument)``: a signal of one requirement or source, as formulas write it."""
    return f"{name}({argument})"


def signal_types(requirements: Iterable[str], object_sources: Iterable[str]) -> dict[str, str]:
    """Signal name -> ``bool`` or ``number``: everything a formula of a spec with these requirements and
    object sources may read."""
    out = {signal(status, r): "bool" for r in requirements for status in CORE_STATUSES}
    out.update({signal(name, s): kind for s in object_sources for name, kind in SOURCE_SIGNALS.items()})
    out.update(dict.fromkeys(EGO_SIGNALS, "number"))
    return out
