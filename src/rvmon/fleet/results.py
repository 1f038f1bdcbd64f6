"""A drive's results from its units: the verdict file, its summary, its rows of the Parquet tables.

Runs on a worker once every unit of the drive is done, so that the client only
handles small per-drive rows. Every file is written under a temporary name and
renamed when complete.

Tables (schemas in docs/formats.md):

* ``verdicts``: drive, t, t_ns, requirement, verdict, trigger (JSON), trace (the
  record's compact trace, JSON), zone (the innermost zone of an unmatched
  object), classes (their classes);
* ``episodes``: maximal runs of one non-green verdict of a requirement (red:
  ``inconsistent`` or ``violated``, black: ``no_data``) and the intervals of
  every mode other than the initial one: drive, requirement, kind, value,
  start, end, duration, verdicts, zone, classes;
* ``drives``: one row per drive (see :func:`drive_row`).
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from pathlib import Path

import msgspec

from rvmon.fleet.cache import temporary, write_atomic
from rvmon.fleet.manifest import file_name

RED = ("inconsistent", "violated")
BLACK = ("no_data",)
_ZONE_RANK = {"clear": 2, "focus": 1}
_DECODE = msgspec.json.Decoder()


def merge_summaries(metas: list[dict]) -> dict:
    """The summary of a whole drive from its units' (counts add up; the final mode is the last one known)."""
    out: dict = {}
    for meta in metas:
        part = meta["summary"]
        for key, value in part.items():
            if isinstance(value, int) and not isinstance(value, bool):
                out[key] = out.get(key, 0) + value
            elif isinstance(value, dict):
                inner = out.setdefault(key, {})
                for k, v in value.items():
                    inner[k] = inner.get(k, 0) + v
            elif key == "mode":
                out[key] = value if value is not None else out.get(key)
            else:
                out.setdefault(key, value)
    return out


def finish_drive(drive: dict, info: dict, metas: list[dict], cache: str, out: str) -> dict:
    """Assemble one drive: ``drives/<id>/verdicts.jsonl`` and ``summary.json``, its verdict and episode tables."""
    failed = next((m for m in metas if "failed" in m), None)
    if failed is not None or info.get("problem"):
        reason = info.get("problem") or failed["failed"]
        unreadable = info.get("problem") is not None or failed.get("unreadable", False)
        return drive_row(drive, info, None, None, reason, unreadable=unreadable) | {"episodes": []}
    try:
        return _assemble(drive, info, metas, Path(cache), Path(out))
    except OSError as error:  # an entry removed meanwhile (by hand): the next run computes it again
        reason = f"a unit's records cannot be read ({error.strerror}: {error.filename}); run again"
        return drive_row(drive, info, None, None, reason) | {"episodes": []}


def _assemble(drive: dict, info: dict, metas: list[dict], cache: Path, out: Path) -> dict:
    import pyarrow as pa
    import pyarrow.parquet as pq

    drive_id, name = drive["id"], file_name(drive["id"])
    directory = out / "drives" / name
    verdict_table = out / "fleet.parquet" / "verdicts" / f"{name}.parquet"
    directory.mkdir(parents=True, exist_ok=True)
    verdict_table.parent.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256()
    episodes, rejections, per_requirement = _Episodes(drive_id), Counter(), Counter()
    tmp, tmp_table = temporary(directory / "verdicts.jsonl"), temporary(verdict_table)
    schema = VERDICT_SCHEMA(pa)
    try:  # one unit at a time: memory stays bounded by a chunk, however long the drive
        with open(tmp, "wb") as target, pq.ParquetWriter(tmp_table, schema) as table:
            for meta in metas:
                data = (cache / meta["part"]).read_bytes()
                digest.update(data)
                target.write(data)
                rows = _verdict_rows(drive_id, data, rejections)
                for row in rows:
                    episodes.add(row)
                    per_requirement[row["requirement"]] += 1
                table.write_table(pa.Table.from_pylist(rows, schema=schema))
        tmp.replace(directory / "verdicts.jsonl")
        tmp_table.replace(verdict_table)
    finally:
        tmp.unlink(missing_ok=True)
        tmp_table.unlink(missing_ok=True)
    summary = merge_summaries(metas)
    summary_bytes = json.dumps(summary, indent=1, sort_keys=True).encode() + b"\n"
    write_atomic(directory / "summary.json", summary_bytes)
    modes = [change for meta in metas for change in meta.get("modes", [])]
    found = episodes.finish(modes, metas[-1].get("last_t_ns"))
    write_parquet(pa, pq, out / "fleet.parquet" / "episodes" / f"{name}.parquet", found, EPISODE_SCHEMA(pa))
    row = drive_row(drive, info, summary, digest.hexdigest(), None, metas[0].get("first_t_ns"), metas[-1].get("last_t_ns"))
    row["summary_sha256"] = hashlib.sha256(summary_bytes).hexdigest()
    row["rejections"] = dict(sorted(rejections.items(), key=lambda item: (-item[1], item[0])))
    row["units"] = [{"key": m["key"], "part_sha256": m["part_sha256"], "cached": bool(m.get("cached"))} for m in metas]
    row["requirement_verdicts"] = dict(sorted(per_requirement.items()))  # for the acceptance criteria (rvmon.fleet.runner)
    row["lists"] = summary.get("events", {}).get("objects", 0)
    return row | {"episodes": found}


def write_parquet(pa, pq, path: Path, rows: list[dict], schema) -> None:
    """A Parquet table, whole or not at all (a temporary name, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist(rows, schema=schema)
    tmp = temporary(path)
    try:
        pq.write_table(table, tmp)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def VERDICT_SCHEMA(pa):  # noqa: N802 - a schema, built where pyarrow is imported
    return pa.schema(
        [
            ("drive", pa.string()),
            ("t", pa.float64()),
            ("t_ns", pa.int64()),
            ("requirement", pa.string()),
            ("verdict", pa.string()),
            ("trigger", pa.string()),
            ("trace", pa.string()),
            ("zone", pa.string()),
            ("classes", pa.list_(pa.string())),
        ]
    )


def EPISODE_SCHEMA(pa):  # noqa: N802
    return pa.schema(
        [
            ("drive", pa.string()),
            ("requirement", pa.string()),
            ("kind", pa.string()),
            ("value", pa.string()),
            ("start", pa.float64()),
            ("end", pa.float64()),
            ("duration", pa.float64()),
            ("verdicts", pa.int64()),
            ("zone", pa.string()),
            ("classes", pa.list_(pa.string())),
        ]
    )


def _verdict_rows(drive_id: str, data: bytes, rejections: Counter) -> list[dict]:
    """The verdict table's rows of some records; their rejections counted by reason."""
    rows = []
    for line in data.splitlines():
        record = _DECODE.decode(line)
        if record.get("kind") == "rejected":
            rejections[str(record.get("reason"))] += 1
        if record.get("kind") != "verdict":
            continue
        trace = record.get("trace") or {}
        zone, classes = _unmatched(trace)
        rows.append(
            {
                "drive": drive_id,
                "t": record["t"],
                "t_ns": round(record["t"] * 1e9),
                "requirement": record["requirement"],
                "verdict": record["verdict"],
                "trigger": msgspec.json.encode(record.get("trigger")).decode(),
                "trace": msgspec.json.encode(trace).decode(),
                "zone": zone,
                "classes": classes,
            }
        )
    return rows


def _unmatched(trace: dict) -> tuple[str | None, list[str]]:
    """The innermost zone and the sorted classes of a trace's unmatched objects."""
    zone, classes = None, set()
    for comparison in trace.get("comparisons") or ():
        for lonely in comparison.get("unmatched") or ():
            classes.add(lonely.get("class"))
            if _ZONE_RANK.get(lonely.get("zone"), 0) > _ZONE_RANK.get(zone, 0):
                zone = lonely.get("zone")
    return zone, sorted(c for c in classes if c)


class _Episodes:
    """Red and black runs per requirement, built verdict by verdict (in time order), and mode intervals."""

    def __init__(self, drive_id: str):
        self.drive_id = drive_id
        self.open: dict[str, dict | None] = {}  # requirement -> its current run
        self.closed: list[dict] = []

    def add(self, row: dict) -> None:
        requirement, verdict = row["requirement"], row["verdict"]
        kind = "red" if verdict in RED else "black" if verdict in BLACK else None
        current = self.open.get(requirement)
        if current is not None and (kind is None or verdict != current["value"]):
            current["end"] = row["t"]
            self.closed.append(_closed(current))
            current = None
        if kind is not None and current is None:
            current = {"drive": self.drive_id, "requirement": requirement, "kind": kind, "value": verdict, "start": row["t"],
                       "verdicts": 0, "zone": None, "classes": set()}  # fmt: skip
        if current is not None:
            current["verdicts"] += 1
            current["classes"].update(row["classes"])
            if _ZONE_RANK.get(row["zone"], 0) > _ZONE_RANK.get(current["zone"], 0):
                current["zone"] = row["zone"]
        self.open[requirement] = current

    def finish(self, modes: list[list], last_t_ns: int | None) -> list[dict]:
        """Every episode, those still open ending at the drive's end, in time order."""
        out = list(self.closed)
        end_of_drive = last_t_ns / 1e9 if last_t_ns is not None else None
        for current in self.open.values():
            if current is not None:
                current["end"] = max(end_of_drive if end_of_drive is not None else current["start"], current["start"])
                out.append(_closed(current))
        for k, (t_ns, _, target) in enumerate(modes):
            end = modes[k + 1][0] / 1e9 if k + 1 < len(modes) else end_of_drive if end_of_drive is not None else t_ns / 1e9
            out.append({"drive": self.drive_id, "requirement": None, "kind": "mode", "value": target, "start": t_ns / 1e9, "end": end,
                        "duration": round(end - t_ns / 1e9, 9), "verdicts": 0, "zone": None, "classes": []})  # fmt: skip
        out.sort(key=lambda e: (e["start"], e["kind"], e["requirement"] or ""))
        return out


def _closed(episode: dict) -> dict:
    episode["duration"] = round(episode["end"] - episode["start"], 9)
    episode["classes"] = sorted(c for c in episode["classes"] if c)
    return episode


def drive_row(
    drive: dict,
    info: dict,
    summary: dict | None,
    result_sha256: str | None,
    problem: str | None,
    first_t_ns: int | None = None,
    last_t_ns: int | None = None,
    unreadable: bool = False,
) -> dict:
    """One row of the drives table: metadata, hours, km, counts, rates, hashes, and the processing
    status apart from the safety outcome (:func:`processing`, :func:`outcome`)."""
    verdicts = (summary or {}).get("verdicts", {})
    hours = (last_t_ns - first_t_ns) / 3.6e12 if first_t_ns is not None and last_t_ns is not None else 0.0
    red = verdicts.get("inconsistent", 0) + verdicts.get("violated", 0)
    status = "failed" if problem else ("rejections" if (summary or {}).get("rejected") else "ok")
    row = {
        "drive": drive["id"],
        "path": str(drive["path"]),
        **{key: drive.get(key) for key in ("vehicle", "date", "km", "weather", "software")},
        "status": status,
        "reason": problem,
        "hours": hours,
        "lines": (summary or {}).get("lines", 0),
        "rejected": (summary or {}).get("rejected", 0),
        "verdicts": verdicts.get("total", 0),
        "consistent": verdicts.get("consistent", 0),
        "inconsistent": verdicts.get("inconsistent", 0),
        "no_data": verdicts.get("no_data", 0),
        "satisfied": verdicts.get("satisfied", 0),
        "violated": verdicts.get("violated", 0),
        "red_per_hour": red / hours if hours > 0 else None,
        "mode_changes": (summary or {}).get("mode_changes", 0),
        "input_sha256": info.get("sha256"),
        "result_sha256": result_sha256,
    }
    unreadable = unreadable or info.get("kind") == "missing"
    return row | {"processing": processing(row, unreadable), "outcome": outcome(row)}


def processing(row: dict, unreadable: bool = False) -> str:
    """How far the drive was processed: ``complete``, ``complete with rejections``, ``unreadable``
    (it could not be opened) or ``failed`` (its evaluation stopped)."""
    if row["status"] == "failed":
        return "unreadable" if unreadable else "failed"
    return "complete with rejections" if row["rejected"] else "complete"


def outcome(row: dict) -> str:
    """The safety outcome, apart from the processing: ``red`` (an inconsistent or violated verdict),
    ``black`` (no data, without red), ``green`` (verdicts, all of them green), ``no verdicts``, or
    ``not evaluated``."""
    if row["status"] == "failed":
        return "not evaluated"
    if row["inconsistent"] or row["violated"]:
        return "red"
    if row["no_data"]:
        return "black"
    return "green" if row["verdicts"] else "no verdicts"
