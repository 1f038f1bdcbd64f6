"""The kernel boundary: the definitions of the per-list arithmetic and the one implementation that runs.

The ground floor of the tree: this package imports nothing else of rvmon. ``rvmon.monitor`` calls
``kernel.impl.f(...)`` for every function of the boundary and never asks which implementation it got:

- :mod:`rvmon.kernel.reference`, the Python definitions, with exactly the binding's signatures;
- ``rvmon.kernel._kernel``, the CPython binding (``_binding.c``: argument conversion and records)
  of the pure-C99 runtime (``runtime/rvmon_rt.c``), which restates each definition's arithmetic in
  the same IEEE operations and order, or hands back what it cannot decide exactly; ``_kernel.pyi``
  types it. The same runtime is what a generated vehicle monitor links.

:data:`impl` is the binding where it is built and the reference otherwise: a platform without a C
compiler at install time, or ``RVMON_NATIVE=0``, which asks for the reference. :data:`compiled` is
the binding or None (the temporal automata, whose reference is ``rvmon.temporal.stepping``, and the
tests that compare the two read it). tests/test_native.py holds each function of the binding to its
definition, tests/test_back_to_back.py whole drives.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType

from rvmon.kernel import reference


def _load() -> ModuleType | None:
    if os.environ.get("RVMON_NATIVE", "1") == "0":
        return None
    try:
        from rvmon.kernel import _kernel
    except ImportError:
        return None
    return _kernel


compiled: ModuleType | None = _load()
impl: ModuleType = compiled if compiled is not None else reference


@contextmanager
def python_definitions() -> Iterator[None]:
    """Inside: the Python definitions run, as with ``RVMON_NATIVE=0`` (``impl`` the reference,
    ``compiled`` None), for what compares the two back to back. Monitors built inside keep them."""
    global compiled, impl
    saved = compiled, impl
    compiled, impl = None, reference
    try:
        yield
    finally:
        compiled, impl = saved


def round6(value: float) -> float:
    """``round(value, 6)``: a trace number to the micrometre (or microradian), the one rounding rule
    (docs/formats.md). Anything but a float, an int say, keeps Python's ``round`` and its type."""
    return impl.round6(value) if value.__class__ is float else round(value, 6)


def implementation() -> str:
    """Which implementation of the per-list steps runs: the compiled runtime, or the Python definitions and why."""
    if compiled is not None:
        return "compiled"
    return "python (RVMON_NATIVE=0)" if os.environ.get("RVMON_NATIVE") == "0" else "python (the compiled kernels are not built)"
