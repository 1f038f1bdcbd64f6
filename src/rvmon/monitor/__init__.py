"""The monitor core: events, plan, Safe Zone, objects, matching, Mode Control, records and the engine.

Data flow: checked IR -> :func:`~rvmon.monitor.plan.compile_plan` -> the engine
(:class:`~rvmon.monitor.engine.Monitor`, one event at a time, driven by
:func:`~rvmon.monitor.stream.drive`) -> records
(:mod:`~rvmon.monitor.records`, traces typed in :mod:`~rvmon.monitor.trace`).
The core never imports :mod:`rvmon.io`, :mod:`rvmon.evidence` or :mod:`rvmon.views`.
"""
