"""The monitor core: events, plan, Safe Zone, objects, matching, Mode Control, records and the engines.

Data flow: checked IR -> :func:`~rvmon.monitor.plan.compile_plan` -> an engine
(:class:`~rvmon.monitor.engine.Monitor` streams one event at a time;
:mod:`~rvmon.monitor.batch` evaluates a whole drive) -> records
(:mod:`~rvmon.monitor.records`, traces typed in :mod:`~rvmon.monitor.trace`).
The core never imports :mod:`rvmon.io`, :mod:`rvmon.evidence` or :mod:`rvmon.views`.
"""
