"""rvmon: runtime verification of redundant AI perception (the dependability cage's function monitor).

The pipeline: spec text -> AST -> checked IR (:mod:`rvmon.dsl`) -> plan and
engines (:mod:`rvmon.monitor`) -> records -> sinks (:mod:`rvmon.io`,
:mod:`rvmon.evidence`, :mod:`rvmon.views`). The public API::

    spec = rvmon.load_spec("specs/model_car.rv")
    monitor = rvmon.compile(spec)
    for record in monitor.run(rvmon.read_events("drive.jsonl")):
        ...

The facade is lazy: ``import rvmon`` loads nothing but the version, and each
name below is imported on first use, so ``rvmon check`` never pays for numpy,
shapely or scipy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Public name -> (module, attribute) it is imported from on first use.
_EXPORTS = {
    "Absorbed": ("rvmon.monitor.markers", "Absorbed"),
    "Blank": ("rvmon.monitor.markers", "Blank"),
    "DetectedObject": ("rvmon.monitor.events", "DetectedObject"),
    "Diagnostic": ("rvmon.diagnostics", "Diagnostic"),
    "EgoEvent": ("rvmon.monitor.events", "EgoEvent"),
    "EventError": ("rvmon.monitor.events", "EventError"),
    "EventRejected": ("rvmon.monitor.records", "EventRejected"),
    "LocatedEvent": ("rvmon.monitor.markers", "LocatedEvent"),
    "Monitor": ("rvmon.monitor.engine", "Monitor"),
    "ObjectsEvent": ("rvmon.monitor.events", "ObjectsEvent"),
    "Record": ("rvmon.monitor.records", "Record"),
    "Rejection": ("rvmon.monitor.records", "Rejection"),
    "SpecError": ("rvmon.diagnostics", "SpecError"),
    "Summary": ("rvmon.monitor.stream", "Summary"),
    "Verdict": ("rvmon.monitor.records", "Verdict"),
    "VerdictValue": ("rvmon.monitor.records", "VerdictValue"),
    "compile": ("rvmon.monitor.engine", "compile_spec"),
    "load_spec": ("rvmon.dsl.loader", "load_spec"),
    "parse_event": ("rvmon.monitor.events", "parse_event"),
    "parse_spec": ("rvmon.dsl.loader", "parse_spec"),
    "read_events": ("rvmon.io.jsonl", "read_events"),
    "replay": ("rvmon.io.replay", "replay"),
    "to_json": ("rvmon.monitor.records", "to_json"),
}

#: The facade's names, literal so that linters and type checkers read them (tests/test_layout.py holds
#: this list, _EXPORTS and the imports for type checkers below to the same names).
__all__ = [
    "Absorbed",
    "Blank",
    "DetectedObject",
    "Diagnostic",
    "EgoEvent",
    "EventError",
    "EventRejected",
    "LocatedEvent",
    "Monitor",
    "ObjectsEvent",
    "Record",
    "Rejection",
    "SpecError",
    "Summary",
    "Verdict",
    "VerdictValue",
    "__version__",
    "compile",
    "load_spec",
    "parse_event",
    "parse_spec",
    "read_events",
    "replay",
    "to_json",
]


def _version() -> str:
    """The installed distribution's version (pyproject.toml is its one source)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("rvmon")
    except PackageNotFoundError:  # a source tree on sys.path without an install
        return "0.0.0+unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":  # read on first use: importlib.metadata costs 50 ms at start-up
        globals()[name] = value = _version()
        return value
    try:
        module, attribute = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'rvmon' has no attribute '{name}'") from None
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:
    from rvmon.diagnostics import Diagnostic, SpecError
    from rvmon.dsl.loader import load_spec, parse_spec
    from rvmon.io.jsonl import read_events
    from rvmon.io.replay import replay
    from rvmon.monitor.engine import Monitor
    from rvmon.monitor.engine import compile_spec as compile
    from rvmon.monitor.events import DetectedObject, EgoEvent, EventError, ObjectsEvent, parse_event
    from rvmon.monitor.markers import Absorbed, Blank, LocatedEvent
    from rvmon.monitor.records import EventRejected, Record, Rejection, Verdict, VerdictValue, to_json
    from rvmon.monitor.stream import Summary
