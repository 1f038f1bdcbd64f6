"""The compiled function monitor: explicit state, stepped one event at a time.

State is exactly the latest accepted list per source, the latest ego state
(with its ROI), the time of the first and of the last instant (event or timer
tick) and the latest verdicts. Each accepted ``objects`` event evaluates every
requirement that uses its source and yields one verdict per requirement; every
instant, event or tick, steps the temporal requirements and Mode Control. The
monitor never says ``consistent`` without fresh evidence from every source it
compares and from the ego state. Time is integer nanoseconds throughout.

Every verdict carries the :class:`Evaluation` it was computed from (the ego
state, its ROI and the lists), so that a consumer that runs later, buffered or
reordered, draws exactly what was evaluated; records are immutable.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from itertools import combinations

from rvmon import kernel
from rvmon.dsl import ir
from rvmon.dsl.signals import CORE_STATUSES, signal
from rvmon.monitor import trace as tr
from rvmon.monitor.alignment import EgoHistory
from rvmon.monitor.camera import CameraModel
from rvmon.monitor.domain import outside
from rvmon.monitor.events import EgoEvent, EventError, ObjectsEvent, parse_event, to_ns
from rvmon.monitor.markers import Absorbed, Blank, LocatedEvent, StreamItem
from rvmon.monitor.matching import Side, compare
from rvmon.monitor.modes import ModeController
from rvmon.monitor.objects import CONFIDENCE, ClassTable, ObjectList
from rvmon.monitor.plan import CompiledRequirement, MatchRule, Plan, compile_plan
from rvmon.monitor.records import Evaluation, EventRejected, FrozenDict, ModeChange, Record, Rejection, Verdict, VerdictValue
from rvmon.monitor.safe_zone import RegionOfInterest, RoiError, SafeZone
from rvmon.monitor.stream import Summary, drive
from rvmon.monitor.temporal_verdicts import CompiledTemporal

_STREAM_ITEMS = (LocatedEvent, Blank, Absorbed, Rejection)


@dataclass(slots=True)
class _EgoState:
    event: EgoEvent
    t_ns: int
    line: int | None
    roi: RegionOfInterest | None = None


_TIMER = FrozenDict(timer=True)


def _micro(value: float) -> float:
    """A trace number to the micrometre (or microradian)."""
    return kernel.round6(value) + 0.0  # round(value, 6); + 0.0: no negative zero in the output


def _seconds(ns: int) -> float:
    # Integer nanoseconds / 1e9 is the double nearest the decimal: it prints short.
    return ns / 1e9


class Monitor:
    """Steps events through a compiled plan; build one with :func:`rvmon.compile`."""

    def __init__(self, plan: Plan, trace: str = "lean"):
        if trace not in tr.TRACE_LEVELS:
            raise ValueError(f"trace must be one of {', '.join(tr.TRACE_LEVELS)}, not {trace!r}")
        spec = plan.spec
        self.full_traces = trace == "full"
        #: Called with every checked comparison's inputs and results (requirement id, t_ns, ego event, ROI,
        #: rule, the compared lists, [(consistent, Comparison)]): for tools that study the matching
        #: (rvmon.calibration). It only reads; the records do not change.
        self.observer = None
        self.plan = plan
        self.spec = spec
        self.requirements = plan.requirements
        self.temporal = tuple(CompiledTemporal.build(t) for t in spec.temporal)
        self.modes = ModeController(spec.modes) if spec.modes is not None else None
        self.safe_zone = SafeZone(spec.vehicle, spec.safe_zone)
        self._classes = ClassTable(spec.class_synonyms)
        self._history = None
        if spec.time_alignment:  # ego states back to the oldest list that can still be fresh
            horizon = max(s.stale_after_ns for s in spec.object_sources)
            self._history = EgoHistory(horizon, spec.vehicle.wheelbase)
        self._stale_ns = {s.name: s.stale_after_ns for s in spec.sources}
        self._stale_line = {s.name: s.line for s in spec.sources}
        self._max_objects = {s.name: s.max_objects for s in spec.object_sources}
        self._cameras = {s.name: CameraModel(spec.camera(s.camera)) for s in spec.object_sources if s.camera is not None}
        self._projections = {s.name: CameraModel(spec.camera(s.projected_into)) for s in spec.object_sources if s.projected_into}
        self._by_source: dict[str, tuple[CompiledRequirement, ...]] = {
            s.name: tuple(r for r in self.requirements if s.name in r.sources) for s in spec.object_sources
        }
        self.reset()

    def reset(self) -> None:
        """Forget all inputs: back to the state right after compilation."""
        self._latest: dict[str, ObjectList] = {}
        self._ego: _EgoState | None = None
        self._first_t_ns: int | None = None  # the first instant: silence is measured from here
        self._last_t_ns: int | None = None
        self._verdicts: dict[str, str] = {}  # latest verdict of every requirement
        self._witnesses: dict[str, str] = {}
        for temporal in self.temporal:
            temporal.monitor.reset()
        if self.modes is not None:
            self.modes.reset()
        if self._history is not None:
            self._history.clear()

    def state_key(self) -> str:
        """A digest of everything the monitor remembers that can reach a later record: the latest list of
        each source and the ego state (by stamp and line), the clock, the latest verdicts and witnesses,
        the ego history of time alignment, the temporal automata and Mode Control. Two monitors with
        equal keys write the same bytes for the same further input (rvmon.fleet checks its chunk
        boundaries with it). Caches are left out: they change speed, never output."""
        latest = tuple(sorted((name, lst.t_ns, lst.line, lst.seq) for name, lst in self._latest.items()))
        ego = None if self._ego is None else (self._ego.t_ns, self._ego.line)
        everyone_seen = all(s.name in self._latest for s in self.spec.object_sources)
        history = None if self._history is None else self._history.state_key()
        temporal = tuple(t.monitor.state_key() for t in self.temporal)
        modes = None if self.modes is None else self.modes.state_key()
        state = (
            latest,
            ego,
            None if everyone_seen else self._first_t_ns,  # read only for a source that has never delivered
            self._last_t_ns,
            tuple(sorted(self._verdicts.items())),
            tuple(sorted(self._witnesses.items())),
            history,
            temporal,
            modes,
        )
        return hashlib.sha256(repr(state).encode()).hexdigest()

    @property
    def mode(self) -> str | None:
        """The current mode of Mode Control (None when the spec declares none)."""
        return None if self.modes is None else self.modes.mode

    @property
    def clock(self) -> float | None:
        """Time of the last accepted event in seconds (None before the first)."""
        return None if self._last_t_ns is None else self._last_t_ns / 1e9

    def latest_verdicts(self) -> dict[str, str]:
        """Each requirement's latest verdict (``no_data`` before its first), for status displays."""
        ids = [r.id for r in self.requirements] + [t.requirement.id for t in self.temporal]
        return {i: self._verdicts.get(i, VerdictValue.NO_DATA.value) for i in ids}

    def snapshot(self) -> Evaluation:
        """The current inputs. A verdict's own inputs are ``verdict.evaluated``: use those for what it was computed from."""
        ego = self._ego
        return Evaluation(None if ego is None else ego.event, None if ego is None else ego.roi, self._latest, self.safe_zone)

    def _start(self, t_ns: int) -> None:
        self._last_t_ns = t_ns
        if self._first_t_ns is None:
            self._first_t_ns = t_ns

    # stepping --------------------------------------------------------------
    def feed(self, event: EgoEvent | ObjectsEvent | Mapping, line: int | None = None) -> list[Verdict | ModeChange]:
        """Accept one event and return the records it triggers: the verdicts of the
        consistency requirements, then of the temporal requirements, then a mode change.

        Raises :class:`EventRejected` (state unchanged) for an event that is
        malformed, goes back in time or names an undeclared source.
        """
        if not isinstance(event, (EgoEvent, ObjectsEvent)):
            try:
                event = parse_event(event)
            except EventError as error:
                raise EventRejected(str(error)) from None
        t_ns = event.t_ns
        if self._last_t_ns is not None and t_ns < self._last_t_ns:
            raise EventRejected(f"time goes backwards: t={event.t} s is before the previous event at {_seconds(self._last_t_ns)} s")
        if isinstance(event, EgoEvent):
            self._start(t_ns)
            self._ego = _EgoState(event, t_ns, line)
            if self._history is not None:
                self._history.add(event)
            return []
        requirements = self._by_source.get(event.source)
        if requirements is None:
            declared = ", ".join(s.name for s in self.spec.object_sources)
            raise EventRejected(f"unknown source '{event.source}'; the spec declares the object lists: {declared}")
        boxes = event.boxes
        count = len(event.objects) if boxes is None else len(boxes)
        if count > self._max_objects[event.source]:
            limit = self._max_objects[event.source]
            raise EventRejected(
                f"the {event.source} list has {count} objects, more than the limit of {limit} "
                f"(spec line {self._stale_line[event.source]}: '..., at most N objects' sets it)"
            )
        placed = self._placed(event) if self._cameras or boxes is not None else None
        objects = ObjectList.from_event(event, self._classes, line, placed)
        if boxes is not None:
            objects.camera = self._cameras[event.source].camera.name
        elif self._projections and (projection := self._projections.get(event.source)) is not None:
            objects.boxes = [projection.project(o) for o in event.objects]
            objects.camera = projection.camera.name
        self._last_t_ns = t_ns
        if self._first_t_ns is None:
            self._first_t_ns = t_ns
        self._latest[event.source] = objects
        trigger = FrozenDict(source=event.source, seq=event.seq, line=line)
        evaluation = self.snapshot()
        records: list[Verdict | ModeChange] = []
        verdicts = self._verdicts
        for req in requirements:
            verdict = self._evaluate(req, objects, trigger, evaluation)
            verdicts[verdict.requirement] = verdict.verdict._value_  # the member's string (enum's value property is Python)
            records.append(verdict)
        if self.temporal or self.modes is not None:
            records.extend(self._supervise(t_ns, trigger, evaluation, every=True))
        return records

    def _placed(self, event: ObjectsEvent) -> list[tuple] | None:
        """The rows of a 2.5D list's image boxes placed in the vehicle frame by the camera model
        (rvmon.monitor.camera), or None for a bird's-eye list."""
        camera = self._cameras.get(event.source)
        if camera is None:
            if event.boxes is not None:
                raise EventRejected(f"the {event.source} list is a bird's-eye list (objects with x, y), but this one gives image boxes")
            return None
        if event.boxes is None:
            name = camera.camera.name
            raise EventRejected(f"the {event.source} list gives image boxes with depth from camera {name} ('boxes'), not objects")
        placed, refused = camera.place_all(event.boxes)
        if refused is not None:
            raise EventRejected(f"boxes.{refused}: {camera.problem(event.boxes[refused])}")
        return placed

    def tick(self, t: float) -> list[Verdict | ModeChange]:
        """:meth:`tick_ns` at ``t`` seconds (read by its decimal digits, like an event's ``t``)."""
        return self.tick_ns(to_ns(t))

    def tick_ns(self, t_ns: int) -> list[Verdict | ModeChange]:
        """Time has passed without input (a live timer): react to silence at ``t_ns``.

        Every consistency requirement whose inputs are missing or stale and whose
        latest verdict is not already ``no_data`` gets a ``no_data`` verdict
        (trigger ``{"timer": true}``). Then every temporal requirement and Mode
        Control step at ``t_ns``, whatever changed: a temporal verdict is
        reported when it differs from that requirement's latest one, and a mode
        change whenever one fires. The clock moves to ``t_ns``, so an event
        stamped earlier is rejected afterwards; a tick before the clock changes
        nothing.
        """
        if self._last_t_ns is not None and t_ns < self._last_t_ns:
            return []
        self._start(t_ns)
        trigger = _TIMER
        evaluation = self.snapshot()
        records: list[Verdict | ModeChange] = []
        for req in self.requirements:
            if self._verdicts.get(req.id) == VerdictValue.NO_DATA.value:
                continue
            inputs, ego_record, missing, stale, _ = self._freshness(req, t_ns)
            beyond = None if missing or stale else self._outside()
            if missing or stale or beyond is not None:
                trace = tr.NoDataTrace(inputs, ego_record, missing, stale, beyond)
                records.append(Verdict(t_ns / 1e9, req.id, VerdictValue.NO_DATA, trigger, trace, evaluation, t_ns))
                self._verdicts[req.id] = VerdictValue.NO_DATA.value
        if self.temporal or self.modes is not None:
            records.extend(self._supervise(t_ns, trigger, evaluation, every=False))
        return records

    def _supervise(self, t_ns: int, trigger: Mapping, evaluation: Evaluation, every: bool) -> list[Verdict | ModeChange]:
        """Temporal requirements and Mode Control at one instant (``every``: report each verdict, else only changes)."""
        values, ego_fresh = self._valuation(t_ns)
        never_received = frozenset(s.name for s in self.spec.object_sources if s.name not in self._latest)
        beyond = self._outside() if ego_fresh else None
        out: list[Verdict | ModeChange] = []
        for temporal in self.temporal:
            verdict = temporal.step(t_ns, values, ego_fresh, trigger, never_received, evaluation, beyond)
            previous = self._verdicts.get(verdict.requirement)
            self._verdicts[verdict.requirement] = verdict.verdict.value
            if verdict.trace.witness is not None:
                self._witnesses[verdict.requirement] = verdict.trace.witness
            if every or previous != verdict.verdict.value:
                out.append(verdict)
        if self.modes is not None:
            statuses = {req.id: self._verdicts.get(req.id, "no_data") for req in self.requirements}
            statuses.update({tr.requirement.id: self._verdicts.get(tr.requirement.id, "no_data") for tr in self.temporal})
            change = self.modes.step(t_ns, statuses, self._witnesses)
            if change is not None:
                out.append(change)
        return out

    def _valuation(self, t_ns: int) -> tuple[dict, bool]:
        """The signals temporal formulas read at this instant (see rvmon.monitor.temporal_verdicts).

        A source that has not delivered yet has been silent since the first
        instant of monitoring: its age counts from there, not from minus infinity.
        """
        values: dict[str, bool | float] = {}
        for req in self.requirements:
            latest = self._verdicts.get(req.id, "no_data")
            for status in CORE_STATUSES:
                values[signal(status, req.id)] = latest == status
        for source in self.spec.object_sources:
            current = self._latest.get(source.name)
            since = self._first_t_ns if current is None else current.t_ns
            age_ns = t_ns - since if since is not None else 0
            values[signal("age", source.name)] = age_ns / 1e9
            values[signal("silent", source.name)] = current is None or age_ns >= self._stale_ns[source.name]
        ego = self._ego
        ego_fresh = ego is not None and t_ns - ego.t_ns < self._stale_ns["ego"]
        if ego_fresh:
            values.update(speed=ego.event.speed, steering_angle=ego.event.steering_angle, acceleration=ego.event.acceleration)
        return values, ego_fresh

    def _outside(self) -> str | None:
        """Why the latest ego state lies outside the spec's operating domain (None: inside, or no domain, or no ego state)."""
        ego = self._ego
        return None if ego is None else outside(self.spec.domain, ego.event.speed, ego.event.steering_angle)

    def run(self, events: Iterable[EgoEvent | ObjectsEvent | Mapping | StreamItem]) -> Iterator[Record]:
        """Feed a stream; yield verdicts and rejections in input order (nothing dropped): the stream driver
        of every command (:func:`rvmon.monitor.stream.drive`), so a blank line is counted, not rejected."""
        items = (item if isinstance(item, _STREAM_ITEMS) else LocatedEvent(None, item) for item in events)
        yield from drive(self, items, Summary())

    # evaluation ------------------------------------------------------------
    def _compare(self, rule: MatchRule, a: ObjectList, b: ObjectList, roi: RegionOfInterest, full: bool):
        """One comparison of two lists under the ROI."""
        kept_a, kept_b = a.kept(rule.confidence_floor), b.kept(rule.confidence_floor)
        return compare(rule, Side(a, kept_a, a.zones(roi)), Side(b, kept_b, b.zones(roi)), full)

    def _evaluate(self, req: CompiledRequirement, trigger_list: ObjectList, trigger: Mapping, evaluation: Evaluation) -> Verdict:
        t_ns = trigger_list.t_ns
        try:
            verdict, trace = self._check(req, t_ns)
        except Exception as error:  # fail-safe: an evaluation fault is never green
            reason = f"internal error while evaluating: {type(error).__name__}: {error}"
            verdict, trace = VerdictValue.NO_DATA, tr.NoDataTrace((), None, (), (), reason)
        return Verdict(trigger_list.t, req.id, verdict, trigger, trace, evaluation, t_ns)

    @staticmethod
    def _ignored(objects: ObjectList, kept: set[int], rule: MatchRule) -> list[tr.Ignored]:
        floor, line, ids, rows, source = rule.confidence_floor, rule.confidence_floor_line, objects.ids, objects.rows, objects.source
        return [tr.Ignored(source, ids[k], rows[k][CONFIDENCE], floor, line) for k in range(len(rows)) if k not in kept]

    def _freshness(
        self, req: CompiledRequirement, t_ns: int
    ) -> tuple[tuple[tr.InputList, ...], tr.EgoInput | None, tuple[str, ...], tuple[tr.StaleInput, ...], list[ObjectList]]:
        """(fresh input records, ego record, missing, stale, fresh lists) of a requirement at ``t_ns``."""
        inputs, missing, stale = [], [], []
        lists: list[ObjectList] = []
        latest, stale_ns, history = self._latest, self._stale_ns, self._history
        for name in req.sources:
            current = latest.get(name)
            if current is None:
                missing.append(name)
                continue
            age = t_ns - current.t_ns
            if age >= stale_ns[name]:
                limit = _seconds(stale_ns[name])
                stale.append(
                    tr.StaleInput(name, current.t, current.line, age / 1e9, limit, self._stale_line[name], current.seq, len(current.rows))
                )
            elif history is not None and age > 0:  # time alignment: moved to t_ns by the ego motion
                shift, rows = history.moved(current.rows, current.motion, current.t_ns, t_ns)
                moved = tr.Alignment(shift.gap_ns / 1e9, _micro(shift.dx), _micro(shift.dy), _micro(shift.dyaw))
                inputs.append(tr.InputList(name, current.t, current.seq, current.line, age / 1e9, len(current.rows), moved))
                lists.append(current.moved(rows))
            else:
                inputs.append(tr.InputList(name, current.t, current.seq, current.line, age / 1e9, len(current.rows)))
                lists.append(current)
        ego = self._ego
        ego_record = None
        if ego is None:
            missing.append("ego")
        else:
            age = t_ns - ego.t_ns
            event = ego.event
            if age >= stale_ns["ego"]:
                limit = _seconds(stale_ns["ego"])
                line = self._stale_line["ego"]
                stale.append(
                    tr.StaleInput("ego", event.t, ego.line, age / 1e9, limit, line, speed=event.speed, steering_angle=event.steering_angle)
                )
            else:
                ego_record = tr.EgoInput(event.t, ego.line, age / 1e9, event.speed, event.steering_angle)
        return tuple(inputs), ego_record, tuple(missing), tuple(stale), lists

    def _check(self, req: CompiledRequirement, t_ns: int) -> tuple[VerdictValue, tr.CheckedTrace | tr.NoDataTrace]:
        inputs, ego_record, missing, stale, lists = self._freshness(req, t_ns)
        if missing or stale:
            return VerdictValue.NO_DATA, tr.NoDataTrace(inputs, ego_record, missing, stale)

        ego = self._ego
        assert ego is not None and ego_record is not None
        beyond = self._outside()
        if beyond is not None:  # the zones were not sized for it: never evidence
            return VerdictValue.NO_DATA, tr.NoDataTrace(inputs, ego_record, (), (), beyond)
        if ego.roi is None:
            try:
                ego.roi = self.safe_zone.region(ego.event.speed, ego.event.steering_angle)
            except RoiError as error:  # NaN or infinite geometry is never evidence
                return VerdictValue.NO_DATA, tr.NoDataTrace(inputs, ego_record, (), (), str(error))
        roi = ego.roi
        rule = req.rule
        floor = rule.confidence_floor
        ignored = []
        for objects in lists:
            kept = objects.kept(floor)
            if len(kept.index) < len(objects.rows):
                ignored.extend(self._ignored(objects, set(kept.index), rule))
        full = self.full_traces
        if len(lists) == 2 and self.observer is None:  # the common case: one pair of lists, one comparison
            consistent, comparison = self._compare(rule, lists[0], lists[1], roi, full)
            comparisons: tuple | list = (comparison,)
        else:
            pairs_of_lists = [tuple(lists)] if len(lists) == 2 else list(combinations(lists, 2))
            results = [self._compare(rule, a, b, roi, full) for a, b in pairs_of_lists]
            if self.observer is not None:
                self.observer(req.id, t_ns, ego.event, roi, rule, pairs_of_lists, results)
            consistent = all(ok for ok, _ in results)
            comparisons = [comparison for _, comparison in results]
            if not consistent and not full:  # a red verdict carries every pair's differences, in each comparison
                comparisons = [
                    c if not ok else self._compare(rule, a, b, roi, True)[1]
                    for (ok, c), (a, b) in zip(results, pairs_of_lists, strict=True)
                ]
        trace = tr.CheckedTrace(inputs, ego_record, roi.describe(), tuple(ignored), tuple(comparisons))
        return (VerdictValue.CONSISTENT if consistent else VerdictValue.INCONSISTENT), trace


def compile_spec(spec: ir.Spec, trace: str = "lean") -> Monitor:
    """Compile a checked spec into a fresh :class:`Monitor` with empty state (``rvmon.compile``).

    ``trace="full"`` records every matched pair's differences in consistent
    verdicts too (see :mod:`rvmon.monitor.trace`).
    """
    return Monitor(compile_plan(spec), trace)
