"""The compiled form of the monitor's two hot loops, when it is built.

``rvmon.monitor._native`` (``_native.c``) restates two Python definitions in
C: the zone pre-classification of object rows
(:meth:`~rvmon.monitor.safe_zone.RegionOfInterest.classify_rows`) and the
compatible-pair loop (:func:`~rvmon.monitor.matching.loop_pairs`). The Python
definitions stay the reference: the C loops use the same IEEE operations
(pairs) or hand every point they cannot place exactly back to ``zone_of``
(zones), so both give the same verdicts and the same bytes, and the tests
compare them.

:data:`kernel` is the extension module, or None where it is not built (a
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
        from rvmon.monitor import _native
    except ImportError:
        return None
    return _native


kernel: ModuleType | None = _load()
