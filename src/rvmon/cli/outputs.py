"""Where a command writes: never over one of its own inputs."""

from __future__ import annotations

from pathlib import Path


def overwritten_input(output: str | Path | None, *inputs: str | Path | None) -> Path | None:
    """The input that writing ``output`` would replace (the same file, or a file of a recording directory), or None.

    ``rvmon run drive.jsonl -o drive.jsonl`` would empty the drive before reading it, and
    ``rvmon inject drive.jsonl -o drive.jsonl`` would replace the nominal drive by its faulty copy.
    """
    if output in (None, "-") or not Path(output).is_file():
        return None
    target = Path(output)
    for source in inputs:
        if source in (None, "-") or not Path(source).exists():
            continue
        path = Path(source)
        files = [p for p in path.rglob("*") if p.is_file()] if path.is_dir() else [path]
        if any(target.samefile(f) for f in files):
            return path
    return None


def refusal(output: str | Path, source: Path) -> str:
    """The message for an output that would overwrite ``source``."""
    where = f"a file of the recording {source}" if source.is_dir() else f"the input {source}"
    return f"rvmon: writing {output} would overwrite {where}; write the output elsewhere"
