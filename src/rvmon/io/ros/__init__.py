"""ROS 2 adapters: recordings (rosbag2, MCAP) and live topics, decoded without a ROS installation.

Everything here sits at the edge: it turns ROS messages into the core's
events and never reaches into the monitor. It needs the ``ros`` extra
(``pip install 'rvmon[ros]'``); this package's own ``__init__`` imports
nothing optional, so the CLI can name the missing extra.
"""

from __future__ import annotations

from pathlib import Path


def is_recording(path: str | Path) -> bool:
    """A rosbag2 directory, a ``.mcap`` or a ``.db3`` file (anything else is read as JSON Lines)."""
    path = Path(path)
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or path.suffix in (".mcap", ".db3")


class RecordingDamaged(Exception):
    """The recording cannot be read past this point (``after`` messages were read)."""

    def __init__(self, after: int, where: str, reason: str):
        self.after = after
        self.where = where
        self.reason = reason
        super().__init__(f"recording damaged after message {after} ({where}): {reason}")
