"""What the test modules share: the test profile, the command line, and the fleet's runs.

The profile is one knob, the environment variable ``HYPOTHESIS_PROFILE`` (tests/conftest.py registers
the Hypothesis profiles of the same names):

``dev`` (the default)
    fewer Hypothesis examples, shorter and fewer random drives, fewer rounds, and the fleet's command
    lines in this process (the same code, without an interpreter start-up and its imports per run).
``ci`` (``.ci/run``)
    the full counts and sizes, and every command line as its own process.

Tests marked ``slow`` (whole drives, fleets, replays of every recording, chaos) run in both profiles,
at their reduced size under ``dev``.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "dev")
FULL = PROFILE == "ci"  # the full counts and sizes (CI); any other profile is the reduced default

#: Explicit ``@settings(max_examples=...)`` override the profile: ``examples(n)`` scales them.
DEV_FRACTION = 6
DEV_MINIMUM = 10


def examples(n: int, full: bool = FULL) -> int:
    """``n`` Hypothesis examples under ci; a sixth of them (at least 10, never more than n) under dev."""
    return n if full else min(n, max(DEV_MINIMUM, n // DEV_FRACTION))


def sized(full, reduced):
    """The full size under ci, the reduced one under dev: drive lengths, numbers of drives, rounds."""
    return full if FULL else reduced


ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
MODEL_CAR = SPECS / "model_car.rv"
MODES = SPECS / "model_car_modes.rv"
PASSENGER = SPECS / "passenger_car.rv"

#: The command line as the interpreter the tests run in starts it: never a ``rvmon`` found on PATH.
RVMON = (sys.executable, "-m", "rvmon")
RVMON_SHELL = shlex.join(RVMON)  # the same, in a shell command line


def rvmon_exe() -> str:
    """The ``rvmon`` console script of this interpreter's environment (the tests of the script itself and of
    process groups), never one found on PATH."""
    exe = shutil.which("rvmon", path=str(Path(sys.executable).parent))
    assert exe, f"the rvmon console script is installed beside {sys.executable}"
    return exe


def rvmon_cli(*args: str, stdin: str | None = None, timeout: float = 120, env: dict | None = None) -> subprocess.CompletedProcess:
    """``rvmon ARGS`` as its own process (the interpreter of the tests, ``-m rvmon``)."""
    return subprocess.run([*RVMON, *args], capture_output=True, text=True, input=stdin, timeout=timeout, env=env)


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """``rvmon ARGS`` in this process (fast): rvmon.cli.main with its standard streams captured;
    ``test_cli`` and the tests that run :func:`rvmon_cli` cover the real process."""
    from rvmon.cli.commands import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def rvmon_profiled(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """``rvmon ARGS`` as its own process under ci, in this process under dev (the fleet's command lines:
    each process imports Dask, pandas, scipy and matplotlib again, seconds a run)."""
    return rvmon_cli(*args, timeout=timeout) if FULL else run_cli(*args)


# ---- the fleet ---------------------------------------------------------------------------------------

def fleet(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """``rvmon fleet ARGS`` (see :func:`rvmon_profiled`)."""
    return rvmon_profiled("fleet", *args, timeout=timeout)


_RUN_OUTPUTS: dict[tuple, bytes] = {}


def _digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def run_output(spec: Path, drive: Path, tmp_path: Path, *options: str) -> bytes:
    """The bytes ``rvmon run SPEC DRIVE -q OPTIONS`` writes: what each fleet result must equal. Once per
    spec, drive bytes and options (a file's bytes) in a session: the records name neither file."""
    key = (str(spec), _digest(spec), _digest(drive), *((o, _digest(o) if Path(o).is_file() else "") for o in options))
    if key not in _RUN_OUTPUTS:
        out = tmp_path / f"run-{Path(drive).name}.jsonl"
        result = rvmon_profiled("run", str(spec), str(drive), "-o", str(out), "-q", *options)
        assert result.returncode in (0, 3), result.stderr
        _RUN_OUTPUTS[key] = out.read_bytes()
    return _RUN_OUTPUTS[key]
