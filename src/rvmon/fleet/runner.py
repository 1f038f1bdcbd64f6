"""Running a fleet on Dask: index the drives, evaluate their units, check the chunk boundaries, assemble.

The client submits plain functions of :mod:`rvmon.fleet.work` and
:mod:`rvmon.fleet.results`; Dask places them on workers, and when a worker
dies its tasks run again elsewhere (each unit writes only its own
content-addressed files, so a re-run unit is harmless). Without a scheduler
address a ``LocalCluster`` with one single-threaded worker process per core
starts and stops with the run.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

from rvmon.fleet import evidence
from rvmon.fleet.cache import sweep, write_atomic
from rvmon.fleet.horizon import warmup_ns
from rvmon.fleet.manifest import Drive, file_name
from rvmon.fleet.results import finish_drive, write_parquet
from rvmon.fleet.work import DriveInfo, RunContext, Unit, index_drive, plan_units, run_unit

#: Default chunk length of long JSON Lines drives (seconds of input).
DEFAULT_CHUNK_S = 600.0


@dataclass
class FleetOptions:
    out: Path
    chunk_s: float | None = DEFAULT_CHUNK_S
    trace: str = "lean"
    scheduler: str | None = None
    workers: int | None = None
    retries: int = 3


@dataclass
class FleetResult:
    rows: list[dict]
    evidence: dict
    units: int = 0
    cached: int = 0
    reruns: int = 0  # chunks re-run because their warm-up did not rebuild the state (rvmon.fleet.work)
    seconds: float = 0.0
    dashboard: str | None = None
    episodes: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # cache entries that were not whole and were computed again

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.rows if r["status"] == "failed"]


@contextmanager
def dask_client(scheduler: str | None, workers: int | None):
    """A client of the cluster at ``scheduler``, or of a LocalCluster of ``workers`` processes (default: one per core)."""
    import dask
    from distributed import Client, LocalCluster

    for name in ("distributed", "distributed.worker", "distributed.nanny", "distributed.scheduler", "distributed.core"):
        logging.getLogger(name).setLevel(logging.CRITICAL)  # a worker's shutdown chatter is not the user's business
    with dask.config.set({"distributed.scheduler.allowed-failures": 5, "distributed.logging.distributed": "critical"}):
        if scheduler is not None:
            with Client(scheduler, timeout="30s") as client:
                yield client
            return
        n = workers or os.cpu_count() or 1
        quiet = logging.CRITICAL
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=quiet) as cluster:
            with Client(cluster) as client:
                yield client


class FleetBusy(Exception):
    """Another fleet run is writing into the same results directory."""


@contextmanager
def exclusive(out: Path):
    """Hold ``out`` for one run (a lock file): temporary files left in it are then a dead run's, removed at the
    start and at the end, whatever the end."""
    import fcntl

    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".rvmon-fleet.lock", "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FleetBusy(f"{out} is in use by another rvmon fleet run") from None
        sweep(out)
        try:
            yield
        finally:
            sweep(out)


def run_fleet(
    spec_path: Path,
    spec_text: str,
    binding: tuple[str, str] | None,  # (text, path) of the topic binding, for recordings
    drives: list[Drive],
    options: FleetOptions,
    progress: Callable[[str, int, int, dict], None] | None = None,
    version: str = "",
) -> FleetResult:
    """Evaluate every drive; write the results under ``options.out``; return the drives' rows."""
    from rvmon.dsl.loader import parse_spec

    started = time.perf_counter()
    spec = parse_spec(spec_text, str(spec_path))
    out = options.out
    binding_text, binding_path = binding if binding is not None else (None, None)
    context = RunContext(spec_text, str(spec_path), binding_text, binding_path, options.trace, version)
    warmup = warmup_ns(spec)
    say = progress or (lambda *args: None)
    with exclusive(out), dask_client(options.scheduler, options.workers) as client:
        (out / "cache").mkdir(exist_ok=True)
        dashboard = getattr(client, "dashboard_link", None)
        if dashboard:
            say("dashboard", 0, 0, {"link": dashboard})
        infos = _index(client, drives, context, warmup, options, say)
        units = {d.id: plan_units(infos[d.id], warmup) for d in drives if infos[d.id].kind != "missing"}
        metas = _evaluate(client, units, context, out / "cache", options, say)
        reruns = _check_boundaries(client, units, metas, context, out / "cache", options, say)
        rows = _finish(client, drives, infos, units, metas, out, options, say)
        stale = _prune(out, rows)
        episodes = [e for r in rows for e in r.pop("episodes")]
        _write_drives_table(out, rows)
        options_record = {"chunk_s": options.chunk_s, "trace": options.trace, "warmup_ns": warmup}
        record = evidence.build(str(spec_path), spec_text, binding, options_record, rows, version)
        if spec.acceptance:
            record["acceptance"] = criteria(spec, rows, episodes)
        write_atomic(out / "evidence.json", evidence.dumps(record).encode())
    final = [u for drive_units in units.values() for u in drive_units]  # after the re-runs replaced some
    n_units, cached = len(final), sum(1 for u in final if metas[u].get("cached"))
    result = FleetResult(rows, record, n_units, cached, reruns, time.perf_counter() - started, dashboard, episodes)
    result.notes = _recomputed_notes(metas)
    if stale:
        result.notes.append(f"removed the files of {stale} earlier drives not in this run ({out}/drives/, fleet.parquet/)")
    return result


def criteria(spec, rows: list[dict], episodes: list[dict]) -> list[dict]:
    """The spec's acceptance criteria judged on the fleet (rvmon.evidence.acceptance): hours, km (known only
    where the manifest gives every drive's), lists, per requirement its red and black episodes from the
    episodes table, and every drive's processing (a failed drive is not complete)."""
    from rvmon.evidence.acceptance import DriveResult, Exposure, RequirementResult, Results, evaluate

    evaluated = [r for r in rows if r["status"] != "failed"]
    km = None if any(r.get("km") is None for r in evaluated) else sum(r["km"] for r in evaluated)
    exposure = Exposure(hours=sum(r["hours"] for r in evaluated), km=km, lists=sum(r.get("lists", 0) for r in evaluated))
    ids = [r.id for r in spec.requirements] + [t.id for t in spec.temporal]
    requirements = {}
    for rid in ids:
        own = [e for e in episodes if e["requirement"] == rid]
        red, black = [e for e in own if e["kind"] == "red"], [e for e in own if e["kind"] == "black"]
        requirements[rid] = RequirementResult(
            red_episodes=len(red),
            black_episodes=len(black),
            red_seconds=sum(e["duration"] for e in red),
            black_seconds=sum(e["duration"] for e in black),
            verdicts=sum(r.get("requirement_verdicts", {}).get(rid, 0) for r in evaluated),
            red_verdicts=sum(e["verdicts"] for e in red),
            black_verdicts=sum(e["verdicts"] for e in black),
        )
    drives = {r["drive"]: DriveResult(rejected=r["rejected"], complete=r["status"] != "failed") for r in rows}
    return [c.to_dict() for c in evaluate(spec, exposure, Results(requirements, drives))]


def _index(client, drives: list[Drive], context: RunContext, warmup: int, options: FleetOptions, say) -> dict[str, DriveInfo]:
    from distributed import as_completed

    futures = [
        client.submit(index_drive, d.id, str(d.path), options.chunk_s, context, warmup, pure=False, retries=options.retries) for d in drives
    ]
    infos: dict[str, DriveInfo] = {}
    for k, future in enumerate(as_completed(futures), start=1):
        info = future.result()
        infos[info.id] = info
        say("index", k, len(drives), {})
    return infos


def _finish(client, drives: list[Drive], infos, units, metas, out: Path, options: FleetOptions, say) -> list[dict]:
    """Every drive's files and rows (rvmon.fleet.results.finish_drive), sorted by id."""
    from distributed import as_completed

    finishing = [
        client.submit(
            finish_drive,
            d.model_dump(mode="json"),
            infos[d.id].__dict__,
            [metas[u] for u in units.get(d.id, [])],
            str(out / "cache"),
            str(out),
            pure=False,
            retries=options.retries,
        )
        for d in drives
    ]
    rows = []
    for k, future in enumerate(as_completed(finishing), start=1):
        rows.append(future.result())
        say("drives", k, len(finishing), {})
    return sorted(rows, key=lambda r: r["drive"])


def _prune(out: Path, rows: list[dict]) -> int:
    """Remove the per-drive files of drives this run did not produce (an earlier run's, or a drive that failed
    now), so that the tables hold exactly the drives of evidence.json; how many drives had some."""
    keep = {file_name(r["drive"]) for r in rows if r["status"] != "failed"}
    stale: set[str] = set()
    for table in ("verdicts", "episodes"):
        for path in (out / "fleet.parquet" / table).glob("*.parquet"):
            if path.stem not in keep:
                stale.add(path.stem)
                path.unlink()
    for directory in (out / "drives").glob("*") if (out / "drives").is_dir() else ():
        if directory.name not in keep and directory.is_dir():
            stale.add(directory.name)
            for name in ("verdicts.jsonl", "summary.json"):
                (directory / name).unlink(missing_ok=True)
            with contextlib.suppress(OSError):
                directory.rmdir()
    return len(stale)


def _recomputed_notes(metas: dict[Unit, dict]) -> list[str]:
    """One line per cache entry that was there but not whole, and was computed again."""
    return sorted(
        f"cache entry {m['key'][:16]} (drive {m['drive']}, unit {m['index']}): {m['recomputed']}; computed again"
        for m in metas.values()
        if m.get("recomputed")
    )


def _evaluate(client, units: dict[str, list[Unit]], context: RunContext, cache: Path, options: FleetOptions, say) -> dict[Unit, dict]:
    from distributed import as_completed

    everything = [u for drive_units in units.values() for u in drive_units]
    digest = context.digest()
    futures = {  # a task per unit, though units of drives with the same bytes share a cache entry
        client.submit(
            run_unit, unit, context, str(cache), pure=False, retries=options.retries, key=f"unit-{unit.drive}-{unit.key(digest)}"
        ): unit
        for unit in everything
    }
    metas: dict[Unit, dict] = {}
    lists = 0
    for k, future in enumerate(as_completed(futures), start=1):
        meta = future.result()
        metas[futures[future]] = meta
        lists += meta.get("summary", {}).get("events", {}).get("objects", 0)
        say("units", k, len(futures), {"lists": lists, "cached": meta.get("cached", False)})
    return metas


#: A chunk whose warm-up did not rebuild the state is re-run with a warm-up this many times longer, at most
#: WIDENINGS times; then the rest of its drive is replayed from the first line as one unit.
WIDEN, WIDENINGS = 8, 3


def _first_mismatch(units: list[Unit], metas: dict[Unit, dict]) -> int | None:
    for k in range(1, len(units)):
        before, after = metas[units[k - 1]], metas[units[k]]
        if "failed" in before or "failed" in after:
            return None
        if before.get("end_key") != after.get("start_key"):
            return k
    return None


def _check_boundaries(client, units, metas, context, cache, options, say) -> int:
    """Make every chunk start in the state its predecessor ended in (the state keys agree), by induction from
    the drive's first chunk (:func:`_retries`). Drives are checked in rounds, all in parallel. Returns how
    many re-runs there were."""
    from distributed import as_completed

    tries: dict[tuple[str, int], int] = {}
    reruns = 0
    while True:
        pending = {}
        for drive_id, drive_units in units.items():
            k = _first_mismatch(drive_units, metas)
            for j, again in _retries(drive_units, k, metas, tries) if k is not None else ():
                future = client.submit(run_unit, again, context, str(cache), pure=False, retries=options.retries)
                pending[future] = (drive_id, j, again)
        if not pending:
            return reruns
        for future in as_completed(pending):
            drive_id, j, again = pending[future]
            metas[again] = future.result()
            drive_units = units[drive_id]
            units[drive_id] = [*drive_units[:j], again] if again.from_start else [*drive_units[:j], again, *drive_units[j + 1 :]]
            reruns += 1
            say("re-runs", reruns, reruns, {"drive": drive_id, "chunk": j})


def _retries(drive_units: list[Unit], k: int, metas: dict[Unit, dict], tries: dict) -> list[tuple[int, Unit]]:
    """What to run again when chunk ``k`` does not start where chunk ``k - 1`` ended. Where that end is a
    mode Mode Control cannot leave, every later chunk of the drive is in it too: all of them again,
    starting in it. Else the chunk with a warm-up :data:`WIDEN` times longer, :data:`WIDENINGS` times
    (JSON Lines; a recording resumes at planned points), and then the rest of the drive replayed from
    its first line or message as one unit (exact by construction)."""
    unit, held = drive_units[k], metas[drive_units[k - 1]].get("absorbing")
    if held is not None and unit.mode != held and not unit.from_start:
        return [(j, replace(later, mode=held)) for j, later in enumerate(drive_units) if j >= k]
    count = tries.get((unit.drive, k), 0)
    tries[(unit.drive, k)] = count + 1
    if count < WIDENINGS and unit.kind == "jsonl":
        return [(k, replace(unit, warmup_ns=unit.warmup_ns * WIDEN))]
    return [(k, replace(unit, end=None, from_start=True))]


def _write_drives_table(out: Path, rows: list[dict]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = pa.schema(
        [
            ("drive", pa.string()), ("path", pa.string()), ("vehicle", pa.string()), ("date", pa.string()), ("km", pa.float64()),
            ("weather", pa.string()), ("software", pa.string()), ("status", pa.string()), ("reason", pa.string()),
            ("processing", pa.string()), ("outcome", pa.string()),
            ("hours", pa.float64()), ("lines", pa.int64()), ("rejected", pa.int64()), ("verdicts", pa.int64()),
            ("consistent", pa.int64()), ("inconsistent", pa.int64()), ("no_data", pa.int64()), ("satisfied", pa.int64()),
            ("violated", pa.int64()), ("red_per_hour", pa.float64()), ("mode_changes", pa.int64()),
            ("input_sha256", pa.string()), ("result_sha256", pa.string()), ("summary_sha256", pa.string()),
        ]
    )  # fmt: skip
    table_rows = [{name: row.get(name) for name in schema.names} for row in rows]
    write_parquet(pa, pq, out / "fleet.parquet" / "drives.parquet", table_rows, schema)
