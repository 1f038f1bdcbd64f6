"""Where the shipped specs and scenario logs are: in the wheel, or in the source tree."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def shipped_dir() -> Path:
    """The ``specs/`` directory: packaged as ``rvmon/_shipped`` in a wheel, else the repo's own."""
    packaged = Path(str(resources.files("rvmon"))) / "_shipped"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / "specs"
