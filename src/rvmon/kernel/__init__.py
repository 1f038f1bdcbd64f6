"""The kernel boundary: the compiled form of the monitor's hot loops, when it is built.

The ground floor of the tree: this package imports nothing else of rvmon, and
``rvmon.monitor`` and ``rvmon.temporal`` reach the compiled code only through it
(``kernel.compiled``), so neither imports the other for it.

``rvmon.kernel._native`` (``_native.c``) restates Python definitions in C,
each called where its definition lives: zones
(:meth:`~rvmon.monitor.safe_zone.RegionOfInterest.classify_rows`), compatible
pairs, whole comparisons, the matching's inputs, its assignment (scipy's,
with scipy's choices among equal paths) and records
(:mod:`rvmon.monitor.matching`), object rows, class codes, kept objects and
ids (:mod:`rvmon.monitor.objects`,
:mod:`rvmon.monitor.events`), the ego motion and moved rows of time alignment
(:mod:`rvmon.monitor.alignment`), 2.5D placement
(:mod:`rvmon.monitor.camera`), the structure of a JSON line
(:mod:`rvmon.monitor.json_structure`) and the temporal automata
(:mod:`rvmon.temporal.stepping`). The Python definitions stay the reference:
the C functions use the same IEEE operations in the same order, or hand back
what they cannot decide exactly, so both give the same verdicts and the same
bytes, and the tests compare them.

:data:`compiled` is the extension module, or None where it is not built (a
platform without a C compiler at install time) or where ``RVMON_NATIVE=0``
asks for the reference path.
"""

from __future__ import annotations

import os
from types import ModuleType


def _load() -> ModuleType | None:
    if os.environ.get("RVMON_NATIVE", "1") == "0":
        return None
    try:
        from rvmon.kernel import _kernel
    except ImportError:
        return None
    return _kernel


compiled: ModuleType | None = _load()


def round6(value: float) -> float:
    """``round(value, 6)``: a trace number to the micrometre (or microradian), compiled for a float
    where built (the same double; the tests compare them). Anything else, an int say, keeps
    Python's ``round`` and its type."""
    return compiled.round6(value) if compiled is not None and value.__class__ is float else round(value, 6)


def implementation() -> str:
    """Which implementation of the per-list steps runs: the compiled kernels, or the Python definitions and why."""
    if compiled is not None:
        return "compiled"
    return "python (RVMON_NATIVE=0)" if os.environ.get("RVMON_NATIVE") == "0" else "python (the compiled kernels are not built)"
