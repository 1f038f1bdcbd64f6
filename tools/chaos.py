"""Kill rvmon at random points and check that nothing is torn, orphaned or left behind.

    python tools/chaos.py --kills 40 [--seed 1]

Each round starts one command on a drive long enough for worker processes
(``rvmon run --jobs 2 -o``, ``rvmon run -o x.mcap``, ``rvmon evidence``), sends
SIGKILL, SIGTERM or SIGINT after a random delay, and checks:

* no process of the command's process group survives it;
* the output is the previous file, byte for byte, or the complete output of
  an uninterrupted run (never a torn one), and no ``.rvmon-run-*`` scratch or
  ``.partial-*`` bundle remains (a SIGKILL may leave one hidden ``.tmp`` file,
  never a torn target);
* an interrupted command exits 130 / 143 and says so in one line, with no traceback.

Prints one line per round and a summary; exits 1 if any round broke a rule.
"""

from __future__ import annotations

import argparse
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.fleet_drives import random_drive  # noqa: E402
from tests.processes import group_alive  # noqa: E402

SPEC = ROOT / "specs" / "model_car.rv"
PREVIOUS = b"previous\n"


def _commands(drive: Path, out: Path) -> dict[str, list[str]]:
    rvmon = shutil.which("rvmon", path=str(Path(sys.executable).parent)) or "rvmon"
    return {
        "run --jobs 2": [rvmon, "run", "-q", str(SPEC), str(drive), "--jobs", "2", "-o", str(out / "v.jsonl")],
        "run -o .mcap": [rvmon, "run", "-q", str(SPEC), str(drive), "--jobs", "1", "-o", str(out / "v.mcap")],
        "evidence": [rvmon, "evidence", str(SPEC), str(drive), "-o", str(out / "bundle")],
    }


def _target(name: str, out: Path) -> Path:
    return out / {"run --jobs 2": "v.jsonl", "run -o .mcap": "v.mcap", "evidence": "bundle"}[name]


def _round(name: str, command: list[str], out: Path, how: signal.Signals, delay: float, complete: dict[str, bytes]) -> list[str]:
    target = _target(name, out)
    if name != "evidence":
        target.write_bytes(PREVIOUS)
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    time.sleep(delay)
    process.send_signal(how)
    _, stderr = process.communicate(timeout=120)
    problems = []
    deadline = time.monotonic() + 10
    while (alive := group_alive(process.pid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    if alive:
        problems.append(f"processes survive: {alive}")
    if name == "evidence":
        if target.exists() and not (target / "SHA256SUMS").is_file():
            problems.append("a bundle without SHA256SUMS")
    else:
        data = target.read_bytes()
        if data not in (PREVIOUS, complete[name]):
            problems.append(f"torn output ({len(data)} bytes)")
    leftovers = [p.name for p in out.iterdir() if p.name.startswith((".rvmon-run-", ".bundle.partial-"))]
    if leftovers and how != signal.SIGKILL:  # a SIGKILL cannot clean up: the next run must (checked below)
        problems.append(f"left behind: {leftovers}")
    if name == "evidence" and how == signal.SIGKILL and leftovers:
        subprocess.run(command, capture_output=True, check=False)
        if [p for p in out.iterdir() if p.name.startswith(".bundle.partial-")]:
            problems.append("a partial bundle of a killed run survives the next run")
    text = stderr.decode(errors="replace")
    if "Traceback" in text:
        problems.append("a traceback")
    finished = name != "evidence" and target.read_bytes() == complete[name]
    if finished and process.returncode not in (0, 3):  # done before the signal: the run's own status
        problems.append(f"exit {process.returncode} after a complete output")
    elif not finished and how != signal.SIGKILL and process.returncode not in (130, 143, -how.value, 0, 3):
        problems.append(f"exit {process.returncode}")  # -N: the signal came before Python's handler was set (nothing written)
    for stale in out.glob(".*.tmp"):
        stale.unlink()  # a SIGKILL's hidden temporary file: allowed, never the target
    if name == "evidence" and target.exists():
        shutil.rmtree(target)
    return problems


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        drive = random_drive(work / "drive.jsonl", 240.0, seed=7)
        out = work / "out"
        out.mkdir()
        commands = _commands(drive, out)
        complete = {}
        for name in ("run --jobs 2", "run -o .mcap"):
            started = time.monotonic()
            subprocess.run(commands[name], check=False, capture_output=True)
            complete[name] = _target(name, out).read_bytes()
            print(f"{name}: an uninterrupted run takes {time.monotonic() - started:.2f} s")
        failures = 0
        for k in range(args.kills):
            name = rng.choice(sorted(commands))
            how = rng.choice([signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
            delay = rng.uniform(0.05, 3.0)
            problems = _round(name, commands[name], out, how, delay, complete)
            failures += bool(problems)
            print(f"{k + 1:3d} {name:14s} {how.name:7s} after {delay:.2f} s: {'; '.join(problems) or 'held'}")
        print(f"{args.kills - failures} of {args.kills} kills held")
        return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
