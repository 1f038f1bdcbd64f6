"""Fleet scaling: 1 worker against 2 on a fleet of generated drives, and the overhead per unit.

    python benchmarks/bench_fleet.py [--drives 40] [--seconds 120]

The drives are the fleet tests' random model-car drives (camera 30 Hz, lidar
10 Hz, ego 50 Hz, with inconsistency bursts, silences, mode changes and bad
lines) evaluated with specs/model_car_modes.rv. Each configuration runs on a
local cluster started beforehand (the cluster's start-up is printed
separately), from an empty results directory, whole process of the fleet
run: index, units, boundary checks, per-drive files, Parquet tables,
evidence. Printed: seconds, drive-hours per second, the speed-up of 2 workers
over 1 (target >= 1.7x), the overhead per unit (a fleet of empty drives), and
the scaling model of docs/fleet.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from distributed import LocalCluster  # noqa: E402
from tests.fleet_drives import random_drive  # noqa: E402

from rvmon.fleet.manifest import discover  # noqa: E402
from rvmon.fleet.runner import FleetOptions, run_fleet  # noqa: E402

SPEC = ROOT / "specs" / "model_car_modes.rv"


def timed_run(drives, workers: int, out: Path, chunk: float | None) -> tuple[float, float, object]:
    started = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50) as cluster:
        ready = time.perf_counter()
        result = run_fleet(
            SPEC, SPEC.read_text(), None, drives, FleetOptions(out, chunk, scheduler=cluster.scheduler_address), None, "bench"
        )
        done = time.perf_counter()
    return ready - started, done - ready, result


@contextmanager
def real_cluster(workers: int):
    """A ``dask scheduler`` and ``workers`` ``dask worker`` processes on 127.0.0.1, as a user starts them."""
    import socket
    import subprocess

    from distributed import Client

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stderr": subprocess.DEVNULL, "stdout": subprocess.DEVNULL}
    processes = [
        subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port)], **quiet)
    ]
    for _ in range(workers):
        worker = [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"]
        processes.append(subprocess.Popen(worker, **quiet))
    try:
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(workers, timeout=60)
        yield address
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            process.wait(timeout=30)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--drives", type=int, default=40)
    parser.add_argument("--seconds", type=float, default=120.0, help="length of each drive")
    parser.add_argument("--repeats", type=int, default=2, help="runs of each configuration (alternating order; best kept)")
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores; {args.drives} drives of {args.seconds:g} s; spec {SPEC.name}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        paths = [random_drive(tmp / f"drive{k:03d}.jsonl", args.seconds, seed=k) for k in range(args.drives)]
        drives = discover(paths)
        hours = args.drives * args.seconds / 3600
        times: dict[int, float] = {}
        for repeat in range(args.repeats):  # alternating, best of each: the machine's load drifts
            for workers in (1, 2) if repeat % 2 == 0 else (2, 1):
                startup, seconds, result = timed_run(drives, workers, tmp / f"out{workers}-{repeat}", None)
                times[workers] = min(times.get(workers, seconds), seconds)
                lists = sum(r["verdicts"] for r in result.rows)
                print(
                    f"  {workers} worker{'s' if workers > 1 else ' '}: {seconds:6.2f} s ({hours / seconds * 3600:7.0f} drive-h per h, "
                    f"{lists / seconds:7.0f} verdicts/s), cluster start-up {startup:.2f} s, {result.units} units"
                )
        print(
            f"  best: 1 worker {times[1]:.2f} s, 2 workers {times[2]:.2f} s; speed-up 2 over 1: {times[1] / times[2]:.2f}x (target >= 1.7x)"
        )
        with real_cluster(2) as address:
            started = time.perf_counter()
            options = FleetOptions(tmp / "out-real", None, scheduler=address)
            run_fleet(SPEC, SPEC.read_text(), None, drives, options, None, "bench")
            seconds = time.perf_counter() - started
        print(f"  a real scheduler and 2 worker processes on 127.0.0.1: {seconds:.2f} s ({times[1] / seconds:.2f}x one local worker)")
        per_drive_hour = times[1] / hours
        empty = [tmp / f"empty{k:03d}.jsonl" for k in range(200)]
        for path in empty:
            path.write_text('{"kind":"ego","t":0.0,"speed":0.0,"steering_angle":0.0}\n')
        _, seconds, result = timed_run(discover(empty), 2, tmp / "empty-out", None)
        overhead = seconds / result.units
        print(f"  overhead: {overhead * 1000:.1f} ms per unit on 2 workers ({result.units} one-line drives in {seconds:.2f} s)")
        split = ", ".join(f"{10_000 * per_drive_hour / n / 3600:.1f} h on {n}" for n in (2, 16, 64, 256))
        print(f"  model: {per_drive_hour:.1f} s per drive-hour on one core; 10,000 drive-hours: {split} workers (ideal split)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
