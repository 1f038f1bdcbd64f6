"""A recorded drive as the monitor's input: checks first, then a stream of located items."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from rvmon.dsl import ir
from rvmon.io.ros import RecordingDamaged
from rvmon.io.ros.binding import LoadedBinding, check_against_spec
from rvmon.io.ros.convert import CAMERA_INFO, ConversionError, DecodeError
from rvmon.io.ros.ingest import Ingest, Item, check_topics
from rvmon.io.ros.recording import Recording, open_recording
from rvmon.io.ros.types import build_typestore
from rvmon.monitor.records import Rejection


@dataclass
class Drive:
    recording: Recording
    ingest: Ingest
    bound: dict[str, str]  # topic -> message type, the topics that are read

    @property
    def unread(self) -> int:
        """Messages on topics the binding does not name (not input to the monitor)."""
        return sum(n for topic, n in self.recording.counts.items() if topic not in self.bound)

    def items(self) -> Iterator[Item]:
        """Every bound message as an event or a rejection; damage ends the stream with a rejection."""
        ingest = self.ingest
        try:
            for raw in self.recording.messages(set(self.bound)):
                yield from ingest.push(raw)
        except RecordingDamaged as damage:
            yield from ingest.flush()
            yield Rejection(None, str(damage), {"damage": damage.where, "after_message": damage.after})
            return
        yield from ingest.flush()


def open_drive(path: str | Path, spec: ir.Spec, loaded: LoadedBinding) -> Drive:
    """Open a recording and check it against the binding and the spec before any message is read.

    Raises a located binding error (unknown topic, unknown type, missing field) or
    :class:`RecordingDamaged` when the file cannot be opened at all.
    """
    check_against_spec(loaded, spec)
    recording = open_recording(path)
    store = build_typestore(recording.definitions)
    bound = check_topics(loaded, recording.topics, store, f"the recording {path}", spec, recording.damaged)
    ingest = Ingest(loaded, spec, store, bound)
    check_calibrations(recording, loaded, ingest, bound)
    return Drive(recording, ingest, bound)


def check_calibrations(recording: Recording, loaded: LoadedBinding, ingest: Ingest, bound: dict[str, str]) -> None:
    """The first message of every camera-calibration topic agrees with the spec's camera, before any verdict.

    Later calibration messages are checked as they come (a disagreeing one is a
    rejection); the first decides whether the run can start at all.
    """
    problems = []
    for topic in [t for t, msgtype in bound.items() if msgtype == CAMERA_INFO]:
        try:
            first = next(iter(recording.messages({topic})), None)
        except RecordingDamaged:
            continue  # the run reports the damage where it is met
        if first is None:
            continue
        try:
            part = ingest.decode(first)
        except (DecodeError, ConversionError) as error:
            problems.append(loaded.error(("topics", topic, "<key>"), f"{topic}: {error}"))
            continue
        if part.problem is not None:
            problems.append(loaded.error(("topics", topic, "<key>"), f"{topic}, message 1: {part.problem}", "the spec's intrinsics"))
    if problems:
        raise loaded.fail(problems)
