"""The README's install table is true: every row's commands run with exactly the extras it names.

Nothing is installed: each command runs in a fresh interpreter in which the modules that only the
*other* extras bring (their whole dependency closure, less what the default install and the row's own
extras need) cannot be imported (``sys.modules[name] = None``: ``import`` raises ModuleNotFoundError and
``importlib.util.find_spec`` answers None, as when a package is absent). A new row without commands
here fails, so the table cannot drift from what runs.
"""

from __future__ import annotations

import functools
import importlib.metadata as metadata
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from .helpers import FULL

ROOT = Path(__file__).resolve().parents[1]
DRIVE = "specs/scenarios/ts2_pedestrian_inside_roi.jsonl"
RECORDING = "specs/recordings/ts2_pedestrian_inside_roi.mcap"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _lsp_session() -> bytes:
    frames = [
        {"jsonrpc": "2.0", "id": 1, "method": "initialize", "params": {"processId": None, "rootUri": None, "capabilities": {}}},
        {"jsonrpc": "2.0", "method": "initialized", "params": {}},
        {"jsonrpc": "2.0", "id": 2, "method": "shutdown"},
        {"jsonrpc": "2.0", "method": "exit"},
    ]
    out = b""
    for frame in frames:
        body = json.dumps(frame).encode()
        out += b"Content-Length: %d\r\n\r\n%s" % (len(body), body)
    return out


# The commands of each row, keyed by the row's first command as the README writes it: (argv, exit status,
# stdin). The default profile runs the first two of each row; the full one (CI) all of them.
ROWS: dict[str, list[tuple[list[str], int, bytes | None]]] = {
    "`rvmon check`": [
        (["rvmon", "run", "specs/model_car.rv", DRIVE, "-o", "out/verdicts.jsonl"], 0, None),
        (["rvmon", "check", "specs/model_car.rv"], 0, None),
        (["rvmon", "compile", "specs/model_car_modes.rv", "-o", "out/automata.dot"], 0, None),
        (["rvmon", "fmt", "--stdout", "specs/model_car.rv"], 0, None),
        (["rvmon", "diff", "specs/model_car.rv", "specs/model_car_modes.rv"], 1, None),
        (["rvmon", "demo"], 0, None),
        (["rvmon", "campaign", "specs/campaigns/paper.yaml", "-o", "out/campaign/"], 0, None),
        (["rvmon", "inject", DRIVE, "--fault", "shift=0.3", "--count", "2", "-o", "out/faulty.jsonl"], 0, None),
    ],
    "`rvmon run` on rosbag2": [
        (["rvmon", "run", "specs/model_car.rv", RECORDING, "-o", "out/verdicts.mcap"], 0, None),
        (["rvmon", "selftest", "-o", "out/qualification/"], 0, None),
    ],
    "`rvmon live`": [
        (["rvmon", "live", "specs/model_car.rv", "--listen", "tcp/127.0.0.1:{port}", "--duration", "0.5", "-o", "out/live.jsonl"], 0, None),
        (["rvmon", "publish", "specs/model_car.rv", RECORDING, "--listen", "tcp/127.0.0.1:{port}", "--wait", "0", "--rate", "50"], 0, None),
    ],
    "`rvmon evidence`": [
        (["rvmon", "evidence", "specs/model_car.rv", DRIVE, "-o", "out/bundle/"], 0, None),
        (["rvmon", "verify", "out/bundle/"], 0, None),
        (["rvmon", "campaign", "specs/campaigns/paper.yaml", "--evidence", "out/campaign-bundle/"], 0, None),
        (["rvmon", "calibrate", "specs/model_car.rv", "specs/drives/d01.jsonl", "--quantile", "0.99", "-o", "out/calibration/"], 0, None),
        (["rvmon", "roi", "specs/model_car.rv", "--speed", "0,1", "-o", "out/roi.svg"], 0, None),
        (["rvmon", "check", "specs/model_car.rv", "--plot", "out/zones.png"], 0, None),
    ],
    "`rvmon fleet`": [
        (["rvmon", "fleet", "specs/model_car.rv", "specs/drives/d01.jsonl", "specs/drives/d02.jsonl", "-o", "out/fleet/",
          "--workers", "1"], 0, None),
        (["rvmon", "verify", "out/fleet/"], 0, None),
    ],
    "`rvmon lsp`": [
        (["rvmon", "lsp"], 0, _lsp_session()),
    ],
    "`tools/make_highway.py`": [
        (["python", "tools/make_highway.py", "--check"], 0, None),
    ],
    "`tools/fuzz.py`": [
        (["python", "tools/fuzz.py", "spec", "--minutes", "0.05"], 0, None),
    ],
}


def table() -> list[tuple[str, set[str]]]:
    """The README's rows: the commands cell, and the extras the install cell names."""
    text = (ROOT / "README.md").read_text()
    start = text.index("| command | install |")
    rows = []
    for line in text[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        command, install = (cell.strip() for cell in line.strip("|").split("|"))
        named = re.search(r"pip install (?:'\.\[([a-z,]+)\]'|\.)(?:\s|$|`)", install)
        assert named is not None, f"an install cell without a pip command: {install!r}"
        rows.append((command, set(named.group(1).split(",")) if named.group(1) else set()))
    return rows


@functools.cache
def _extras() -> dict[str, list[str]]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]


def _name(requirement: str) -> str:
    return re.split(r"[\s<>=!~;\[]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _with_extras(names: set[str]) -> set[str]:
    """The extras ``names`` pull in (``rvmon[ros,evidence]`` inside an extra), these included."""
    found, todo = set(), list(names)
    while todo:
        extra = todo.pop()
        if extra not in found:
            found.add(extra)
            todo += [x for r in _extras()[extra] if r.startswith("rvmon[") for x in r[6:].split("]")[0].split(",")]
    return found


def _extras_of(requirement: str) -> set[str]:
    """``dask[distributed]>=1`` -> {"distributed"}."""
    head = re.split(r"[\s<>=!~;]", requirement, maxsplit=1)[0]
    return set(head[head.index("[") + 1 : head.index("]")].split(",")) if "[" in head else set()


def _closure(requirements: list[str]) -> set[str]:
    """The installed distributions these requirements need, transitively, with the extras they ask of
    their dependencies (``dask[distributed]``)."""
    found: set[tuple[str, str]] = set()
    todo = [(_name(r), x) for r in requirements if not r.startswith("rvmon[") for x in {"", *_extras_of(r)}]
    while todo:
        name, extra = todo.pop()
        if (name, extra) in found:
            continue
        try:
            needs = metadata.requires(name) or []
        except metadata.PackageNotFoundError:
            continue
        found.add((name, extra))
        for r in needs:
            wanted = re.search(r"extra\s*==\s*[\"']([^\"']+)[\"']", r)
            if (wanted.group(1) if wanted else "") == extra:
                todo += [(_name(r), x) for x in {"", *_extras_of(r)}]
    return {name for name, _ in found}


def blocked_modules(allowed: set[str]) -> list[str]:
    allowed = _with_extras(allowed)
    base = _closure(metadata.requires("rvmon") and [r for r in metadata.requires("rvmon") if "extra ==" not in r])
    kept = base | _closure([r for x in allowed for r in _extras()[x]])
    others = _closure([r for x in _extras() if x not in allowed for r in _extras()[x]]) - kept
    modules = set()
    for module, dists in metadata.packages_distributions().items():
        names = {_name(d) for d in dists}
        if names and names <= others and module.isidentifier():
            modules.add(module)
    return sorted(modules)


# Installed through PYTHONPATH as ``sitecustomize``, so that every interpreter a command starts (the
# fleet's Dask workers, ``run --jobs`` workers) has the same modules missing.
BLOCKER = """
import importlib.abc, importlib.util, os, sys

BLOCKED = frozenset(filter(None, os.environ.get("RVMON_BLOCKED", "").split(",")))


class _Absent(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


_find_spec = importlib.util.find_spec


def _find_spec_absent(name, package=None):
    return None if name.partition(".")[0] in BLOCKED else _find_spec(name, package)


sys.meta_path.insert(0, _Absent())
importlib.util.find_spec = _find_spec_absent
"""


def run_blocked(argv: list[str], blocked: list[str], cwd: Path, stdin: bytes | None = None, timeout: float = 600):
    site = cwd / ".blocker"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(BLOCKER)
    env = {**os.environ, "RVMON_BLOCKED": ",".join(blocked), "PYTHONPATH": str(site)}
    command = [sys.executable, "-m", "rvmon", *argv[1:]] if argv[0] == "rvmon" else [sys.executable, *argv[1:]]
    return subprocess.run(command, cwd=cwd, env=env, input=stdin, capture_output=True, timeout=timeout)


@pytest.fixture
def clone(tmp_path) -> Path:
    for name in ("specs", "tools"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def test_every_row_of_the_table_has_its_commands_here():
    rows = [command for command, _ in table()]
    assert len(rows) == len(ROWS), rows
    for command in rows:
        assert any(command.startswith(key) for key in ROWS), f"no commands for the row {command!r}"


def test_the_blocker_blocks_what_the_other_extras_bring_and_nothing_the_default_needs():
    blocked = blocked_modules(set())
    assert {"rosbags", "mcap", "zenoh", "matplotlib", "rich", "dask", "distributed", "pyarrow", "pygls"} <= set(blocked)
    assert not {"numpy", "lark", "msgspec", "yaml", "pydantic", "scipy", "shapely", "orjson"} & set(blocked)
    assert "rosbags" not in blocked_modules({"ros"}) and "rich" not in blocked_modules({"fleet"})


def test_a_blocked_extra_is_missing_as_a_user_would_see_it(clone):
    result = run_blocked(["rvmon", "run", "specs/model_car.rv", RECORDING], blocked_modules(set()), clone)
    assert result.returncode == 2 and "pip install 'rvmon[ros]'" in result.stderr.decode(), result.stderr.decode()


def test_the_hint_for_a_missing_module_names_an_extra_that_installs_it():
    """rvmon.cli's table of optional modules covers every distribution the user-facing extras name, and
    each module's extra really brings the distribution (pyproject.toml is the one list of extras)."""
    from rvmon.cli.commands import OPTIONAL_MODULES

    modules_of: dict[str, set[str]] = {}
    for module, dists in metadata.packages_distributions().items():
        for dist in dists:
            modules_of.setdefault(_name(dist), set()).add(module)
    for extra in ("ros", "live", "evidence", "fleet", "lsp"):
        for requirement in _extras()[extra]:
            if requirement.startswith("rvmon["):
                continue
            hinted = modules_of.get(_name(requirement), set()) & OPTIONAL_MODULES.keys()
            assert hinted, f"{requirement} (extra {extra}): none of its modules is in rvmon.cli's OPTIONAL_MODULES"
            for module in hinted:
                brings = {_name(r) for x in _with_extras({OPTIONAL_MODULES[module]}) for r in _extras()[x]}
                assert _name(requirement) in brings, (module, OPTIONAL_MODULES[module])


def test_a_missing_required_module_is_a_defect_not_a_missing_extra(clone):
    """Only an optional dependency gets 'pip install rvmon[...]': lark missing is a broken install, exit 70."""
    result = run_blocked(["rvmon", "check", "specs/model_car.rv"], ["lark"], clone)
    said = result.stderr.decode()
    assert result.returncode == 70 and "internal error: ModuleNotFoundError" in said and "pip install" not in said, said


@pytest.mark.slow
@pytest.mark.parametrize("row", [command for command, _ in table()], ids=lambda c: re.sub(r"\W+", "-", c[:40]).strip("-"))
def test_a_row_runs_with_only_its_extras(row, clone):
    extras = dict(table())[row]
    if not FULL and ("make_highway" in row or "fuzz" in row):
        pytest.skip("the full profile runs the simulator and the fuzzer (HYPOTHESIS_PROFILE=ci)")
    missing = [x for x in _with_extras(extras) for r in _extras()[x] if not _installed(r)]
    if missing:
        pytest.skip(f"the {', '.join(sorted(set(missing)))} extra is not installed here")
    blocked = blocked_modules(extras)
    (key,) = [k for k in ROWS if row.startswith(k)]
    port = _free_port()
    for argv, status, stdin in ROWS[key] if FULL else ROWS[key][:2]:
        argv = [a.replace("{port}", str(port)) for a in argv]
        result = run_blocked(argv, blocked, clone, stdin)
        assert result.returncode == status, f"{' '.join(argv)} with {sorted(extras) or 'no extras'}: exit {result.returncode}\n" + (
            result.stderr.decode(errors="replace")[-3000:]
        )


def _installed(requirement: str) -> bool:
    if requirement.startswith("rvmon["):
        return True
    try:
        metadata.distribution(_name(requirement))
    except metadata.PackageNotFoundError:
        return False
    return True


def test_selftest_without_the_ros_extra_is_partial_and_says_so(clone):
    result = run_blocked(["rvmon", "selftest", "-o", "out/q"], blocked_modules(set()), clone)
    assert result.returncode == 3, result.stderr.decode()
    assert "PARTIAL: 1 not run" in result.stdout.decode()
    data = json.loads((clone / "out" / "q" / "qualification.json").read_text())
    assert data["complete"] is False and data["qualified"] is False and data["passed"] is True
    assert [c["passed"] for c in data["cases"] if not c["run"]] == [None]


def test_only_an_absent_optional_module_reads_as_a_missing_extra():
    from rvmon.cli.commands import missing_extra

    assert missing_extra(ModuleNotFoundError("No module named 'rosbags'", name="rosbags.typesys"), "run") == "ros"
    assert missing_extra(ModuleNotFoundError("No module named 'rich'", name="rich"), "fleet") == "fleet"  # the command's extra
    assert missing_extra(ModuleNotFoundError("No module named 'numpy'", name="numpy"), "run") is None  # required: a broken install
    assert missing_extra(ImportError("cannot import name 'x' from 'rvmon.monitor'", name="rvmon.monitor"), "run") is None  # a defect
    assert missing_extra(ImportError("cannot import name 'Writer' from 'mcap.writer'", name="mcap.writer"), "run") is None
