"""Running a fleet on Dask: index the drives, evaluate their units, check the chunk boundaries, assemble.

The client submits plain functions of :mod:`rvmon.fleet.units` and
:mod:`rvmon.fleet.results`; Dask places them on workers, and when a worker
dies its tasks run again elsewhere (each unit writes only its own
content-addressed files, so a re-run unit is harmless). Without a scheduler
address a ``LocalCluster`` with one single-threaded worker process per core
starts and stops with the run.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

from rvmon.fleet import evidence
from rvmon.fleet.horizon import warmup_ns
from rvmon.fleet.manifest import Drive
from rvmon.fleet.results import finish_drive
from rvmon.fleet.units import DriveInfo, RunContext, Unit, index_drive, plan_units, run_unit

#: Default chunk length of long JSON Lines drives (seconds of input).
DEFAULT_CHUNK_S = 600.0


@dataclass
class FleetOptions:
    out: Path
    chunk_s: float | None = DEFAULT_CHUNK_S
    engine: str = "batch"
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
    reruns: int = 0  # chunks re-run because their warm-up did not rebuild the state (rvmon.fleet.units)
    seconds: float = 0.0
    dashboard: str | None = None
    episodes: list[dict] = field(default_factory=list)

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
    from distributed import as_completed

    from rvmon.dsl.loader import parse_spec

    started = time.perf_counter()
    spec = parse_spec(spec_text, str(spec_path))
    out = options.out
    cache = out / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    binding_text, binding_path = binding if binding is not None else (None, None)
    context = RunContext(spec_text, str(spec_path), binding_text, binding_path, options.engine, options.trace, version)
    warmup = warmup_ns(spec)
    say = progress or (lambda *args: None)
    with dask_client(options.scheduler, options.workers) as client:
        dashboard = getattr(client, "dashboard_link", None)
        if dashboard:
            say("dashboard", 0, 0, {"link": dashboard})
        infos: dict[str, DriveInfo] = {}
        futures = [
            client.submit(index_drive, d.id, str(d.path), options.chunk_s, context, warmup, pure=False, retries=options.retries)
            for d in drives
        ]
        for k, future in enumerate(as_completed(futures), start=1):
            info = future.result()
            infos[info.id] = info
            say("index", k, len(drives), {})
        units = {d.id: plan_units(infos[d.id], warmup) for d in drives if infos[d.id].kind != "missing"}
        metas = _evaluate(client, units, context, cache, options, say)
        reruns = _check_boundaries(client, units, metas, context, cache, options, say)
        by_drive = {d.id: d for d in drives}
        finishing = [
            client.submit(
                finish_drive,
                by_drive[d].model_dump(mode="json"),
                infos[d].__dict__,
                [metas[u] for u in units.get(d, [])],
                str(cache),
                str(out),
                pure=False,
                retries=options.retries,
            )
            for d in by_drive
        ]
        rows = []
        for k, future in enumerate(as_completed(finishing), start=1):
            rows.append(future.result())
            say("drives", k, len(finishing), {})
    rows.sort(key=lambda r: r["drive"])
    episodes = [e for r in rows for e in r.pop("episodes")]
    _write_drives_table(out, rows)
    options_record = {"chunk_s": options.chunk_s, "engine": options.engine, "trace": options.trace, "warmup_ns": warmup}
    record = evidence.build(str(spec_path), spec_text, binding, options_record, rows, version)
    _atomic(out / "evidence.json", json.dumps(record, indent=1, sort_keys=True) + "\n")
    final = [u for drive_units in units.values() for u in drive_units]  # after the re-runs replaced some
    n_units, cached = len(final), sum(1 for u in final if metas[u].get("cached"))
    return FleetResult(rows, record, n_units, cached, reruns, time.perf_counter() - started, dashboard, episodes)


def _evaluate(client, units: dict[str, list[Unit]], context: RunContext, cache: Path, options: FleetOptions, say) -> dict[Unit, dict]:
    from distributed import as_completed

    everything = [u for drive_units in units.values() for u in drive_units]
    futures = {
        client.submit(
            run_unit, unit, context, str(cache), pure=False, retries=options.retries, key=f"unit-{unit.key(context.digest())}"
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
    the drive's first chunk: a chunk that does not is re-run with a longer warm-up, and after
    :data:`WIDENINGS` tries the rest of the drive is replayed from its first line (exact by construction).
    Drives are checked in rounds, all in parallel. Returns how many re-runs there were."""
    from distributed import as_completed

    tries: dict[tuple[str, int], int] = {}
    reruns = 0
    while True:
        pending = {}
        for drive_id, drive_units in units.items():
            k = _first_mismatch(drive_units, metas)
            if k is None:
                continue
            unit, count = drive_units[k], tries.get((drive_id, k), 0)
            tries[(drive_id, k)] = count + 1
            if count < WIDENINGS and unit.kind == "jsonl":  # a recording resumes at planned points: replay it instead
                again = replace(unit, warmup_ns=unit.warmup_ns * WIDEN)
            else:
                again = replace(unit, end=None, from_start=True)
            future = client.submit(run_unit, again, context, str(cache), pure=False, retries=options.retries)
            pending[future] = (drive_id, k, again)
        if not pending:
            return reruns
        for future in as_completed(pending):
            drive_id, k, again = pending[future]
            metas[again] = future.result()
            drive_units = units[drive_id]
            units[drive_id] = [*drive_units[:k], again] if again.from_start else [*drive_units[:k], again, *drive_units[k + 1 :]]
            reruns += 1
            say("re-runs", reruns, reruns, {"drive": drive_id, "chunk": k})


def _write_drives_table(out: Path, rows: list[dict]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = pa.schema(
        [
            ("drive", pa.string()), ("path", pa.string()), ("vehicle", pa.string()), ("date", pa.string()), ("km", pa.float64()),
            ("weather", pa.string()), ("software", pa.string()), ("status", pa.string()), ("reason", pa.string()),
            ("hours", pa.float64()), ("lines", pa.int64()), ("rejected", pa.int64()), ("verdicts", pa.int64()),
            ("consistent", pa.int64()), ("inconsistent", pa.int64()), ("no_data", pa.int64()), ("satisfied", pa.int64()),
            ("violated", pa.int64()), ("red_per_hour", pa.float64()), ("mode_changes", pa.int64()),
            ("input_sha256", pa.string()), ("result_sha256", pa.string()), ("summary_sha256", pa.string()),
        ]
    )  # fmt: skip
    table = pa.Table.from_pylist([{name: row.get(name) for name in schema.names} for row in rows], schema=schema)
    path = out / "fleet.parquet" / "drives.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".drives.parquet.{os.getpid()}.tmp")
    pq.write_table(table, tmp)
    tmp.replace(path)


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
