"""rvmon: runtime verification of redundant AI perception (the dependability cage's function monitor).

The pipeline: spec text -> AST -> checked IR -> compiled :class:`Monitor` ->
verdict records -> sinks. The public API::

    spec = rvmon.load_spec("specs/model_car.rv")
    monitor = rvmon.compile(spec)
    for record in monitor.run(rvmon.read_events("drive.jsonl")):
        ...
"""

from rvmon.compile import compile
from rvmon.dsl import Diagnostic, SpecError, load_spec, parse_spec
from rvmon.events import DetectedObject, EgoEvent, EventError, ObjectsEvent, parse_event
from rvmon.io.jsonl import Blank, read_events
from rvmon.monitor import EventRejected, LocatedEvent, Monitor
from rvmon.replay import Summary, replay
from rvmon.verdict import Record, Rejection, Verdict, VerdictValue, to_json

__version__ = "0.1.0"

__all__ = [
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
