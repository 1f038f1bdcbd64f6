"""Every command in the README and the docs runs as written, from the files that ship.

Each fenced ``sh`` block of README.md, CONTRIBUTING.md and docs/*.md is run line by line in a scratch
copy of the shipped tree (specs/, tools/, editors/), with ``rvmon`` and ``python`` standing for the
interpreter this test runs under, never a command found on PATH. A document's blocks run in order in
one copy, so a later block may use what an earlier one wrote (``out/``). A line must exit 0, unless its
comment says ``(exit N)``. A block that cannot run here carries ``<!-- not run by the tests: why -->``
on the line before it; every such reason is listed below, so a new one is a decision, not an accident.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from .helpers import FULL

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]
SHIPPED = ("specs", "tools", "editors")
SHELL = ("sh", "bash", "shell")
SKIP = re.compile(r"<!-- not run by the tests: (?P<why>.+?) -->\s*$")
HEREDOC = re.compile(r"<<-?\s*'?([A-Za-z_]+)'?\s*$")
EXPECTED_EXIT = re.compile(r"\(exit (\d+)\)")
ACCEPTED_REASONS = ("a live peer", "installs packages", "an editor", "the test suite itself", "a cluster of machines", "fuzzes")


@dataclass(frozen=True)
class Command:
    document: str
    line: int
    text: str
    status: int


@dataclass(frozen=True)
class Skipped:
    document: str
    line: int
    why: str


def _commands(text: str) -> list[str]:
    """The block's commands: comment lines dropped, backslash continuations joined, a here-document
    (``cat > robot.rv <<'EOF'`` ... ``EOF``) kept whole with its lines."""
    commands, pending, heredoc = [], "", None
    for raw in text.splitlines():
        if heredoc is not None:
            pending += "\n" + raw
            if raw == heredoc:
                commands.append(pending)
                pending, heredoc = "", None
            continue
        if not pending and (not raw.strip() or raw.lstrip().startswith("#")):
            continue
        raw = raw.lstrip() if pending else raw
        if raw.endswith("\\"):
            pending += raw[:-1].rstrip() + " "
            continue
        pending += raw
        if (opened := HEREDOC.search(raw)) is not None:
            heredoc = opened.group(1)
            continue
        commands.append(pending)
        pending = ""
    assert heredoc is None, f"a here-document that never ends (no {heredoc} line)"
    return commands


def fences(text: str) -> list[tuple[str, int, str, str]]:
    """Every fenced block: its info string, the line of its first body line, its body, and the last line
    before it that is not blank (where a ``not run`` comment stands)."""
    found, lines, open_at = [], text.splitlines(), None
    for number, raw in enumerate(lines):
        stripped = raw.strip()
        if open_at is None and stripped.startswith("```"):
            open_at, info = number, stripped[3:].strip()
        elif open_at is not None and stripped == "```":
            indent = len(lines[open_at]) - len(lines[open_at].lstrip())  # a fence inside a list item
            body = "\n".join(line[indent:] if line[:indent].isspace() else line for line in lines[open_at + 1 : number])
            before = [line for line in lines[:open_at] if line.strip()]
            found.append((info, open_at + 2, body, before[-1] if before else ""))
            open_at = None
    return found


def blocks(path: Path) -> tuple[list[Command], list[Skipped]]:
    name = str(path.relative_to(ROOT))
    run, skipped = [], []
    for info, line, body, previous in fences(path.read_text()):
        if info not in SHELL:
            continue
        if (why := SKIP.search(previous)) is not None:
            skipped.append(Skipped(name, line, why.group("why")))
            continue
        for command in _commands(body):
            expected = EXPECTED_EXIT.search(command.partition(" #")[2])
            run.append(Command(name, line, command, int(expected.group(1)) if expected else 0))
    return run, skipped


def _shims(directory: Path) -> dict[str, str]:
    """``rvmon`` and ``python`` on PATH, both this interpreter."""
    directory.mkdir()
    for name, target in (("rvmon", f'exec "{sys.executable}" -m rvmon "$@"'), ("python", f'exec "{sys.executable}" "$@"')):
        shim = directory / name
        shim.write_text(f"#!/bin/sh\n{target}\n")
        shim.chmod(0o755)
    return {**os.environ, "PATH": f"{directory}{os.pathsep}{os.environ['PATH']}", "COLUMNS": "120"}


# The newcomer's path runs in every profile; the rest of the docs (minutes of fleet, calibration and
# evidence runs) in the full one, as CI runs it.
NEWCOMER = {"README.md", "CONTRIBUTING.md", "tutorial.md"}


@pytest.mark.slow
@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: p.name)
def test_every_documented_command_runs_as_written(document, tmp_path):
    """And in the tutorial, every line of a ``text`` block (but ``...``) is printed by a command before it."""
    if not FULL and document.name not in NEWCOMER:
        pytest.skip("the full profile runs this document's commands (HYPOTHESIS_PROFILE=ci)")
    commands, _ = blocks(document)
    if not commands:
        pytest.skip(f"{document.name} has no shell block to run")
    work = tmp_path / "clone"
    work.mkdir()
    for name in SHIPPED:
        shutil.copytree(ROOT / name, work / name, ignore=shutil.ignore_patterns("node_modules", "__pycache__"))
    session = Session(work, _shims(tmp_path / "bin"), tmp_path / "pwd")
    pending = iter(commands)
    for info, line, body, previous in fences(document.read_text()):
        if info in SHELL and not SKIP.search(previous):
            for _ in _commands(body):
                command = next(pending)
                result = session.run(command.text)
                assert result.returncode == command.status, (
                    f"{command.document}:{command.line}: `{command.text}` exited {result.returncode}, expected {command.status}\n"
                    f"{result.stderr[-2000:]}"
                )
        elif info == "text" and document.name == "tutorial.md":
            printed = {row.rstrip() for row in session.output.splitlines()}
            for number, row in enumerate(body.splitlines(), start=line):
                if row.strip() and row.strip() != "...":
                    assert row.rstrip() in printed, f"tutorial.md:{number}: {row!r} is not what the commands print"


class Session:
    """Commands run one by one, as in one terminal: a ``cd`` carries over to the next command."""

    SCRIPT = 'cd -- "$RVMON_DOC_CWD" || exit 99; eval "$RVMON_DOC_COMMAND"; status=$?; pwd > "$RVMON_DOC_PWD"; exit $status'

    def __init__(self, cwd: Path, env: dict[str, str], pwd: Path):
        self.cwd, self.env, self.pwd = cwd, env, pwd
        self.output = ""

    def run(self, command: str) -> subprocess.CompletedProcess:
        env = {**self.env, "RVMON_DOC_CWD": str(self.cwd), "RVMON_DOC_COMMAND": command, "RVMON_DOC_PWD": str(self.pwd)}
        result = subprocess.run(["bash", "-o", "pipefail", "-c", self.SCRIPT], env=env, capture_output=True, text=True, timeout=600)
        if self.pwd.exists():
            self.cwd = Path(self.pwd.read_text().strip())
        self.output += result.stdout + result.stderr
        return result


def test_the_tutorial_shows_real_output():
    """The check of the tutorial's ``text`` blocks above has something to check."""
    blocks_of_text = [body for info, _, body, _ in fences((ROOT / "docs" / "tutorial.md").read_text()) if info == "text"]
    assert sum(len([r for r in b.splitlines() if r.strip() not in ("", "...")]) for b in blocks_of_text) >= 20


def test_every_block_that_is_not_run_says_why_in_an_accepted_way():
    for document in DOCUMENTS:
        for skipped in blocks(document)[1]:
            assert skipped.why.startswith(ACCEPTED_REASONS), f"{skipped.document}:{skipped.line}: {skipped.why!r}"


def test_commands_are_in_shell_blocks_so_that_they_are_run():
    """A command shown in a bare fence would escape the test above: it must be an ``sh`` block (or a
    ``text`` block, which says it is a synopsis with placeholders, not a command to type)."""
    for document in DOCUMENTS:
        for info, line, body, _ in fences(document.read_text()):
            first = body.lstrip().split(" ", 1)[0]
            assert info or first not in ("rvmon", "python", "pip", "$"), f"{document.name}:{line}: a command outside an sh block"


def test_the_parser_of_documented_commands():
    text = (
        "intro\n<!-- x -->\n   ```sh\n   # a comment\n   rvmon check a \\\n     --strict   # ok\n"
        "   rvmon fmt --check x  # (exit 1)\n   ```\n```\nplain\n```\n"
    )
    (info, line, body, previous), plain = fences(text)
    assert (info, line, previous, plain[0], plain[2]) == ("sh", 4, "<!-- x -->", "", "plain")
    assert _commands(body) == ["rvmon check a --strict   # ok", "rvmon fmt --check x  # (exit 1)"]
    assert EXPECTED_EXIT.search("rvmon fmt --check x  # (exit 1)".partition(" #")[2]).group(1) == "1"
    heredoc = "cat > a.rv <<'EOF'\n# kept\n\nspec\n  indented\nEOF"
    assert _commands(heredoc + "\nrvmon check a.rv\n") == [heredoc, "rvmon check a.rv"]


def test_the_shipped_drives_are_what_their_tool_writes():
    result = subprocess.run([sys.executable, "tools/make_drives.py", "--check"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout == "make_drives: 6 files fresh\n", result.stderr
