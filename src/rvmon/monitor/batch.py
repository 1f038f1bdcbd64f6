"""The batch engine: offline replay prepared a chunk of input at a time, columnar.

A file does not need one event at a time. For each chunk of input items the
batch engine

1. predicts, in one cheap pass, which comparisons the monitor will make (the
   latest list of each source, the ego state, staleness, the ROI per ego state);
2. builds every object list of the chunk once and classifies the objects of
   all comparisons against their ROIs in one vectorised pass;
3. tests the candidate pairs of all comparisons in a few numpy passes over
   one table of every object of the chunk (the same arithmetic as the
   streaming path: :mod:`rvmon.monitor.matching`);
4. then steps the chunk through the streaming :class:`~rvmon.monitor.engine.Monitor`,
   which finds each comparison prepared and only decides the matching and
   writes the trace (:func:`~rvmon.monitor.matching.decide`, shared with the
   streaming path).

State, rejections, staleness, temporal requirements and Mode Control are the
streaming engine's own, so the records are the same, byte for byte (tested on
every shipped scenario and recording, and on random drives). A prediction the
monitor does not confirm (an input it rejects, say) is simply not used: that
comparison is computed the streaming way.

Where the compiled loops are built (:mod:`rvmon.monitor.native`), the
streaming engine does each comparison in one compiled call, faster than any
of these passes, so the batch engine prepares nothing and steps the items
through the streaming engine one by one (:func:`prepares`). The columnar
passes serve the Python definitions.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from itertools import combinations, islice
from typing import TYPE_CHECKING

from rvmon.monitor import native
from rvmon.monitor.domain import outside
from rvmon.monitor.events import EgoEvent
from rvmon.monitor.markers import LocatedEvent
from rvmon.monitor.matching import (
    ARRAY_PAIRS,
    VECTORISE_PAIRS,
    Pairs,
    Side,
    block_limits,
    candidates_of,
    loop_pairs,
    near_x_among,
    outside_rows,
)
from rvmon.monitor.objects import ObjectList, zones_many
from rvmon.monitor.plan import THRESHOLD_TOLERANCE
from rvmon.monitor.safe_zone import RegionOfInterest, RoiError

if TYPE_CHECKING:
    from rvmon.monitor.engine import Monitor
    from rvmon.monitor.plan import MatchRule

#: Input items prepared together: bounds the memory of a chunk (its lists and pair tables).
CHUNK_ITEMS = 512
#: Candidate pairs tested in one numpy pass: small enough that a pass stays in the CPU caches
#: (measured: 2^21 pairs per pass is 3x slower per pair than 2^15).
PASS_PAIRS = 1 << 15


@dataclass(frozen=True, slots=True)
class Prepared:
    """One comparison, ready for :func:`~rvmon.monitor.matching.decide`."""

    a: Side
    b: Side
    inside_a: list[int]
    inside_b: list[int]
    pairs: Pairs


@dataclass(slots=True)
class _Job:
    rule: MatchRule
    a: ObjectList
    b: ObjectList
    roi: RegionOfInterest
    key: tuple


def chunks(items: Iterable, size: int | None = None) -> Iterator[list]:
    """The items in lists of ``size`` (default :data:`CHUNK_ITEMS`; the last one shorter)."""
    size = CHUNK_ITEMS if size is None else size
    iterator = iter(items)
    while chunk := list(islice(iterator, size)):
        yield chunk


def prepares(monitor: Monitor) -> bool:
    """Whether preparing chunks can save ``monitor`` work. Where it cannot, the batch engine steps the
    items one by one as they come: holding a chunk of decoded lists only pushes them out of the CPU
    caches before they are used (measured: 1.21x the time in one process, 1.06-1.08x on two)."""
    if monitor.spec.time_alignment or monitor.spec.cameras:  # lists moved per evaluation, or placed on arrival
        return False
    return native.kernel is None  # the compiled comparison does each one in a call: preparing would only add work


def prepare(monitor: Monitor, chunk: list) -> None:
    """Prepare the comparisons ``monitor`` will make over ``chunk`` (it must be fed the chunk next)."""
    monitor._prepared.clear()
    monitor._prebuilt.clear()
    if not prepares(monitor):
        return
    jobs = _predict(monitor, chunk)
    if jobs:
        _solve(monitor, jobs)


def _predict(monitor: Monitor, chunk: list) -> list[_Job]:
    """The comparisons the monitor will make, mirroring its acceptance and staleness rules."""
    last = monitor._last_t_ns
    ego = None if monitor._ego is None else (monitor._ego.event, monitor._ego.t_ns)
    latest = dict(monitor._latest)
    stale, limit = monitor._stale_ns, monitor._max_objects
    jobs: dict[tuple, _Job] = {}
    for item in chunk:
        if item.__class__ is not LocatedEvent:
            continue
        event = item.event
        t_ns = event.t_ns
        if last is not None and t_ns < last:
            continue
        if isinstance(event, EgoEvent):
            ego, last = (event, t_ns), t_ns
            continue
        requirements = monitor._by_source.get(event.source)
        if requirements is None or len(event.objects) > limit[event.source]:
            continue
        objects = ObjectList.from_event(event, monitor._classes, item.line)
        monitor._prebuilt[id(event)] = objects
        latest[event.source] = objects
        last = t_ns
        if ego is None or t_ns - ego[1] >= stale["ego"] or outside(monitor.spec.domain, ego[0].speed, ego[0].steering_angle):
            continue
        try:
            roi = monitor.safe_zone.region(ego[0].speed, ego[0].steering_angle)
        except RoiError:
            continue
        key = (ego[0].speed, ego[0].steering_angle)
        for req in requirements:
            lists = [latest.get(name) for name in req.sources]
            if any(x is None or t_ns - x.t_ns >= stale[x.source] for x in lists):
                continue
            for a, b in [tuple(lists)] if len(lists) == 2 else combinations(lists, 2):
                job_key = (id(a), id(b), key, id(req.rule))
                if job_key not in jobs:
                    jobs[job_key] = _Job(req.rule, a, b, roi, job_key)
    return list(jobs.values())


def _solve(monitor: Monitor, jobs: list[_Job]) -> None:
    """Zones of every list under its comparisons' ROIs, then the candidate pairs of all comparisons."""
    zones = _zones(jobs)
    blocks: list[tuple[_Job, ObjectList, list[int], ObjectList, list[int]]] = []
    ready = []
    found: dict[int, list] = {}
    for job in jobs:
        floor = job.rule.confidence_floor
        a = Side(job.a, job.a.kept(floor), zones[id(job.a), id(job.roi)])
        b = Side(job.b, job.b.kept(floor), zones[id(job.b), id(job.roi)])
        inside_a, inside_b = a.inside(), b.inside()
        rows_out = outside_rows(a, inside_b)
        ready.append((job, a, b, inside_a, inside_b))
        # Blocks with few window-query candidates take the streaming path's loop; the rest one pass for the chunk.
        window = job.rule.limits[1] + THRESHOLD_TOLERANCE
        if inside_a and b.kept.index:
            candidates = candidates_of(job.rule, job.a, b.kept, inside_a, window)
            if sum(map(len, candidates)) >= VECTORISE_PAIRS:
                blocks.append((job, job.a, inside_a, job.b, b.kept.index))
            else:
                found.setdefault(id(job), []).append(loop_pairs(job.rule, a, b, inside_a, candidates))
        if rows_out:
            candidates = near_x_among(job.a.rows, rows_out, job.b.rows, inside_b, window)
            if sum(map(len, candidates)) >= VECTORISE_PAIRS:
                blocks.append((job, job.a, rows_out, job.b, inside_b))
            else:
                found.setdefault(id(job), []).append(loop_pairs(job.rule, a, b, rows_out, candidates))
    for job, pairs in _pairs_of_blocks(blocks):
        found.setdefault(id(job), []).append(pairs)
    for job, a, b, inside_a, inside_b in ready:
        monitor._prepared[job.key] = Prepared(a, b, inside_a, inside_b, _merged(found.get(id(job), [])))


def _zones(jobs: list[_Job]) -> dict[tuple[int, int], list[int]]:
    """{(id of a list, id of a ROI): zones}, classified in one vectorised pass (exact: see zones_many)."""
    wanted: dict[tuple[int, int], tuple[ObjectList, RegionOfInterest]] = {}
    for job in jobs:
        wanted.setdefault((id(job.a), id(job.roi)), (job.a, job.roi))
        wanted.setdefault((id(job.b), id(job.roi)), (job.b, job.roi))
    keys = list(wanted)
    results = zones_many([wanted[k] for k in keys])
    return dict(zip(keys, results, strict=True))


def _pairs_of_blocks(blocks: list) -> Iterator[tuple[_Job, tuple[list, list, list]]]:
    """The compatible pairs of every block (rows x cols of two lists), in passes of at most PASS_PAIRS tests."""
    group: list = []
    size = 0
    by_rule: dict[int, list] = {}
    for block in blocks:
        by_rule.setdefault(id(block[0].rule), []).append(block)
    for same_rule in by_rule.values():
        for block in same_rule:
            tests = len(block[2]) * len(block[4])
            if group and size + tests > PASS_PAIRS:
                yield from _one_pass(group)
                group, size = [], 0
            group.append(block)
            size += tests
        if group:
            yield from _one_pass(group)
            group, size = [], 0


def _one_pass(blocks: list) -> Iterator[tuple[_Job, tuple[list, list, list]]]:
    """One numpy pass over the candidate pairs of ``blocks`` (all under one rule)."""
    import numpy as np

    rule = blocks[0][0].rule
    lists: dict[int, ObjectList] = {}
    for _, a, _, b, _ in blocks:
        lists.setdefault(id(a), a)
        lists.setdefault(id(b), b)
    offsets, start = {}, 0
    for key, objects in lists.items():
        offsets[key] = start
        start += len(objects)
    table = np.concatenate([objects.columns for objects in lists.values()], axis=1)
    codes = np.concatenate([objects.code_array for objects in lists.values()])
    rows = np.concatenate([np.asarray(r, np.intp) + offsets[id(a)] for _, a, r, _, _ in blocks])
    cols = np.concatenate([np.asarray(c, np.intp) + offsets[id(b)] for _, _, _, b, c in blocks])
    n_rows = np.array([len(r) for _, _, r, _, _ in blocks], dtype=np.intp)
    n_cols = np.array([len(c) for _, _, _, _, c in blocks], dtype=np.intp)
    tests = n_rows * n_cols
    first_test = np.cumsum(tests) - tests
    of_block = np.repeat(np.arange(len(blocks)), tests)
    local = np.arange(int(tests.sum()), dtype=np.intp) - first_test[of_block]
    width = n_cols[of_block]
    row_at = (np.cumsum(n_rows) - n_rows)[of_block] + local // width
    col_at = (np.cumsum(n_cols) - n_cols)[of_block] + local % width
    ga, gb = rows[row_at], cols[col_at]
    d = table[:, ga] - table[:, gb]
    np.abs(d, out=d)
    dx, dy = d[1], d[2]
    np.multiply(dx, dx, out=dx)
    dx += dy * dy
    np.sqrt(dx, out=dx)
    ok = (d <= block_limits(rule)[:, :, 0]).all(axis=0)
    if rule.class_equal_line is not None:
        ok &= codes[ga] == codes[gb]
    hits = np.flatnonzero(ok)
    hit_block = of_block[hits]
    bounds = np.searchsorted(hit_block, np.arange(len(blocks) + 1)).tolist()
    offset_a = np.array([offsets[id(a)] for _, a, _, _, _ in blocks], dtype=np.intp)
    offset_b = np.array([offsets[id(b)] for _, _, _, b, _ in blocks], dtype=np.intp)
    hit_rows = (ga[hits] - offset_a[hit_block]).tolist()
    hit_cols = (gb[hits] - offset_b[hit_block]).tolist()
    hit_diffs = d[(0, 1, 3, 4), :][:, hits].T.tolist()
    for k, block in enumerate(blocks):
        lo, hi = bounds[k], bounds[k + 1]
        yield block[0], (hit_rows[lo:hi], hit_cols[lo:hi], hit_diffs[lo:hi])


def _merged(found: list[tuple[list, list, list]]) -> Pairs:
    """The pairs of a comparison's blocks, in the form the streaming path gives them."""
    import numpy as np

    if len(found) == 1:
        rows, cols, diffs = found[0]
    else:
        rows, cols, diffs = [], [], []
        for block_rows, block_cols, block_diffs in found:
            rows += block_rows
            cols += block_cols
            diffs += block_diffs
    if rows and len(rows) >= ARRAY_PAIRS:
        return Pairs(np.asarray(rows, np.intp), np.asarray(cols, np.intp), np.asarray(diffs, np.float64).reshape(-1, 4), vectorised=True)
    return Pairs(rows, cols, diffs)
