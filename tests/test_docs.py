"""What the docs and the README say rvmon does, checked against real runs."""

from __future__ import annotations

import json
import re

import rvmon
from rvmon.io.jsonl import read_events
from rvmon.io.replay import Summary, replay

from .conftest import SPECS
from .helpers import rvmon_cli

ROOT = SPECS.parent


def _records(spec: str, drive: str) -> list[dict]:
    monitor = rvmon.compile(rvmon.load_spec(SPECS / spec))
    return [r.to_dict() for r in replay(monitor, read_events(SPECS / "scenarios" / drive), Summary())]


def test_the_temporal_examples_are_real_records():
    written = {json.dumps(r, separators=(",", ":")) for r in _records("model_car_modes.rv", "degrade_and_recover.jsonl")}
    text = (ROOT / "docs" / "temporal.md").read_text()
    examples = [line for block in re.findall(r"```json\n(.*?)```", text, re.S) for line in block.splitlines() if line.startswith('{"kind"')]
    assert len(examples) >= 2
    for line in examples:
        assert json.dumps(json.loads(line), separators=(",", ":")) in written, line


def test_the_readme_first_verdict_claim():
    for name in ("ts1_pedestrian_outside_roi", "ts2_pedestrian_inside_roi", "ts3_traffic_light_inside_roi"):
        first = next(r for r in _records("model_car.rv", f"{name}.jsonl") if r["kind"] == "verdict")
        assert first["verdict"] == "no_data" and first["trace"]["missing"] == ["camera"], name
    assert "the camera list has not arrived yet" in (ROOT / "README.md").read_text()


def test_the_readme_mode_figures():
    changes = [r for r in _records("model_car_modes.rv", "degrade_and_recover.jsonl") if r["kind"] == "mode"]
    assert [(c["to"], c["t"]) for c in changes] == [("degraded", 2.2125), ("nominal", 4.6455)]
    assert "degrades at 2.2125 s, recovers at 4.6455 s" in (ROOT / "README.md").read_text()


def test_the_readme_live_example_pairs_meet():
    text = (ROOT / "README.md").read_text()
    publish = re.search(r"rvmon publish .*--listen (\S+)", text).group(1)
    assert re.search(rf"rvmon live .*--connect {re.escape(publish)}", text)


def test_the_docs_carry_no_development_notes():
    for path in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]:
        text = path.read_text().lower()
        assert "the issue" not in text and "deviation from the issue" not in text, path


def test_the_summary_speaks_plain_english():
    result = rvmon_cli("run", str(SPECS / "model_car.rv"), "-", stdin='{"kind":"ego","t":0,"speed":0,"steering_angle":0}\n')
    assert "1 line: 1 accepted (1 ego, 0 object lists), 0 rejected, 0 blank; 0 verdicts" in result.stderr, result.stderr
    one = '{"kind":"objects","source":"camera","t":0,"objects":[]}\n'
    result = rvmon_cli("run", str(SPECS / "model_car.rv"), "-", stdin=one)
    assert "1 line: 1 accepted (0 ego, 1 object list), 0 rejected, 0 blank; 1 verdict: 0 consistent" in result.stderr, result.stderr


def test_the_explain_example_lines_are_real():
    result = rvmon_cli(
        "run", str(SPECS / "model_car_modes.rv"), str(SPECS / "scenarios" / "degrade_and_recover.jsonl"), "--explain", "all"
    )
    text = (ROOT / "docs" / "formats.md").read_text()
    block = text[text.index("rvmon run --explain all") :]
    block = block[block.index("```") + 3 : block.index("```", block.index("```") + 3)]
    real = set(result.stdout.splitlines())
    from_this_run = [line for line in block.strip().splitlines() if "2.2125" in line or line.startswith("black 0.0040")]
    assert len(from_this_run) == 3 and all(line in real for line in from_this_run), from_this_run


def test_the_record_examples_are_what_rvmon_writes():
    """docs/formats.md shows real records of the shipped scenarios; they must stay exact."""
    import subprocess
    import sys

    result = subprocess.run([sys.executable, str(ROOT / "tools" / "make_doc_examples.py"), "--check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_the_help_and_the_formats_page_list_the_same_exit_statuses():
    """`rvmon --help` and docs/formats.md's table name the same codes, and each command's special use of 1
    and 3 in both (the README points to the table)."""
    from rvmon.cli.commands import _EPILOG

    table = (ROOT / "docs" / "formats.md").read_text()
    rows = dict(re.findall(r"^\| (\d+(?:, \d+)?) \| (.+) \|$", table, re.MULTILINE))
    said = _EPILOG.split("examples:")[0]
    entries = dict(re.findall(r"^  (\d+(?:, \d+)?) +(.+(?:\n {5}.+)*)", said, re.MULTILINE))  # an entry and its continued lines
    assert set(rows) == set(entries), (sorted(rows), sorted(entries))
    for code, words in (("1", ("fmt --check", "diff", "verify", "calibrate --write-spec")), ("3", ("fleet", "verify", "selftest"))):
        assert all(w in rows[code] for w in words), (code, rows[code])
        assert all(w in entries[code] for w in words), (code, entries[code])
