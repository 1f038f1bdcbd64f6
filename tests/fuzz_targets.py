"""Fuzz targets: each reader fed arbitrary bytes must answer only with its documented outcomes.

Shared by the corpus test (tests/test_fuzz.py) and the long coverage-guided run (tools/fuzz.py).
A target returns normally for a documented outcome and raises anything else.
"""

from __future__ import annotations

import tempfile
from functools import cache
from pathlib import Path

import rvmon
from rvmon.evidence.campaign import parse_campaign
from rvmon.io.jsonl import bounded_lines, parse_lines
from rvmon.io.replay import Summary, replay
from rvmon.io.ros import RecordingDamaged
from rvmon.io.ros.binding import load_binding, parse_binding
from rvmon.io.ros.drive import open_drive
from rvmon.monitor.records import to_json_bytes

SPECS = Path(__file__).resolve().parents[1] / "specs"


@cache
def _modes_spec():
    return rvmon.load_spec(SPECS / "model_car_modes.rv")


def spec(data: bytes) -> None:
    """Spec text: compiled, or a located SpecError that is not internal."""
    text = data.decode("utf-8", "replace")
    try:
        parsed = rvmon.parse_spec(text, "fuzz.rv")
    except rvmon.SpecError as error:
        assert error.diagnostics, "a SpecError without diagnostics"
        rendered = error.render()
        assert "internal" not in rendered, rendered
        return
    rvmon.compile(parsed)


def jsonl(data: bytes) -> None:
    """JSON Lines: every line accounted for, every record writable."""
    import io

    monitor = rvmon.compile(_modes_spec())
    summary = Summary()
    lines = list(bounded_lines(io.BytesIO(data), limit=1 << 16))
    records = list(replay(monitor, parse_lines(lines), summary))
    assert summary.lines == len(lines) == summary.accepted + summary.rejected + summary.blank
    for record in records:
        to_json_bytes(record)


def _config(parse, data: bytes) -> None:
    try:
        parse(data.decode("utf-8", "replace"))
    except rvmon.SpecError as error:
        assert error.diagnostics and "internal" not in error.render()


def binding(data: bytes) -> None:
    _config(lambda text: parse_binding(text, "fuzz.yaml"), data)


def campaign(data: bytes) -> None:
    _config(lambda text: parse_campaign(text, SPECS / "campaigns" / "fuzz.yaml"), data)


def recording(data: bytes) -> None:
    """An MCAP file: its messages accounted for, or RecordingDamaged."""
    parsed = rvmon.load_spec(SPECS / "model_car.rv")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.mcap"
        path.write_bytes(data)
        try:
            drive = open_drive(path, parsed, load_binding(SPECS / "model_car.binding.yaml"))
            summary = Summary(unit="messages")
            records = list(replay(rvmon.compile(parsed), drive.items(), summary))
        except (RecordingDamaged, rvmon.SpecError):
            return
    assert summary.lines == summary.accepted + summary.rejected + summary.blank
    for record in records:
        to_json_bytes(record)


TARGETS = {"spec": spec, "jsonl": jsonl, "binding": binding, "campaign": campaign, "recording": recording}
SEEDS = {
    "spec": [SPECS / "model_car.rv", SPECS / "model_car_modes.rv"],
    "jsonl": [SPECS / "scenarios" / "degrade_and_recover.jsonl"],
    "binding": [SPECS / "model_car.binding.yaml"],
    "campaign": [SPECS / "campaigns" / "paper.yaml"],
    "recording": [SPECS / "recordings" / "ts2_pedestrian_inside_roi.mcap"],
}
