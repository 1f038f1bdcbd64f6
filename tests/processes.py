"""Processes of a process group, read from /proc: what a kill left running."""

from __future__ import annotations

from pathlib import Path


def group_alive(pgid: int) -> list[int]:
    """Processes still in the process group ``pgid`` (zombies excepted)."""
    alive = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            alive.append(int(entry.name))
    return alive


def running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (read from /proc, not from a Process object, whose
    is_alive() can say True for a child another thread of the parent has just reaped)."""
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")
