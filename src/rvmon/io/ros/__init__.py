"""ROS 2 adapters: recordings (rosbag2, MCAP) and live topics, decoded without a ROS installation.

Everything here sits at the edge: it turns ROS messages into the core's
events and never reaches into the monitor. It needs the ``ros`` extra
(``pip install 'rvmon[ros]'``); this package's own ``__init__`` imports
nothing optional, so the CLI can name the missing extra.
"""

from __future__ import annotations


class RecordingDamaged(Exception):
    """The recording cannot be read past this point (``after`` messages were read)."""

    def __init__(self, after: int, where: str, reason: str):
        self.after = after
        self.where = where
        self.reason = reason
        super().__init__(f"recording damaged after message {after} ({where}): {reason}")
