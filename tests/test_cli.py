"""End to end: the installed console script and the Python API on the shipped files."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import pytest

import rvmon

from .helpers import MODEL_CAR, SPECS, rvmon_cli, rvmon_exe

SCENARIOS = sorted((SPECS / "scenarios").glob("ts*.jsonl"))


def test_demo_prints_the_papers_table():
    result = rvmon_cli("demo")
    assert result.returncode == 0, result.stderr
    rows = {line.split()[0]: line.split()[1:4] for line in result.stdout.splitlines() if line.startswith(("H1", "H2"))}
    assert rows == {"H1": ["True", "False", "True"], "H2": ["False", "True", "False"]}
    assert "All cells match the paper's Table I." in result.stdout
    assert "TS 2: 0 consistent" in result.stdout


def test_run_writes_verdicts_and_is_byte_identical(tmp_path):
    out1, out2 = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    for out in (out1, out2):
        result = rvmon_cli("run", str(MODEL_CAR), str(SCENARIOS[1]), "-o", str(out))
        assert result.returncode == 0, result.stderr
    assert out1.read_bytes() == out2.read_bytes()
    records = [json.loads(line) for line in out1.read_text().splitlines()]
    assert {r["kind"] for r in records} == {"verdict"}
    assert "200 verdicts: 0 consistent, 199 inconsistent, 1 no_data" in result.stderr


def test_run_reads_standard_input_and_writes_standard_output():
    text = SCENARIOS[2].read_text()
    result = rvmon_cli("run", str(MODEL_CAR), "-", stdin=text)
    assert result.returncode == 0, result.stderr
    verdicts = [json.loads(line)["verdict"] for line in result.stdout.splitlines()]
    assert verdicts.count("consistent") == 199


def test_ts3_ignores_the_cameras_ghost_detections():
    records = list(rvmon.compile(rvmon.load_spec(MODEL_CAR)).run(rvmon.read_events(SCENARIOS[2])))
    ghosts = [r for r in records if isinstance(r, rvmon.Verdict) and getattr(r.trace, "ignored", ())]
    assert ghosts and all(r.verdict.value == "consistent" for r in ghosts)


def test_python_api_round_trip():
    spec = rvmon.load_spec(MODEL_CAR)
    monitor = rvmon.compile(spec)
    records = list(monitor.run(rvmon.read_events(SCENARIOS[0])))
    assert all(isinstance(r, rvmon.Verdict) for r in records)
    lines = SCENARIOS[0].read_text().splitlines()
    object_lines = [n for n, line in enumerate(lines, 1) if '"kind":"objects"' in line]
    assert [r.trigger["line"] for r in records] == object_lines


def test_version_and_usage_errors():
    from rvmon.kernel import implementation

    assert rvmon_cli("--version").stdout.strip() == f"rvmon {rvmon.__version__} (monitor kernels: {implementation()})"
    assert "(monitor kernels: python (RVMON_NATIVE=0))" in subprocess.run(
        [rvmon_exe(), "--version"], capture_output=True, text=True, env={**os.environ, "RVMON_NATIVE": "0"}
    ).stdout
    usage = rvmon_cli("frobnicate")
    assert usage.returncode == 2 and "Traceback" not in usage.stderr


def test_shipped_scenarios_are_reproducible():
    result = subprocess.run([sys.executable, str(SPECS.parent / "tools" / "make_scenarios.py"), "--check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_the_help_explains_every_command_and_option():
    from rvmon.cli.commands import _parser

    parser = _parser()
    top = parser.format_help()
    assert "exit status:" in top and "examples:" in top and "  70 an internal error" in top
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    documented = {choice.dest for choice in commands._choices_actions}
    assert documented == set(commands.choices), "every command has a one-line description"
    for name, sub in commands.choices.items():
        assert sub.description, name
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name} {action.option_strings or action.dest} has no help"
    live_help = " ".join(commands.choices["live"].format_help().split())
    assert "(default: 0.01)" in live_help and "(default: rmw_zenoh)" in live_help


@pytest.mark.parametrize(
    ("drive", "kinds", "status"),
    [
        ("ts2_pedestrian_inside_roi.jsonl", "red", 4),  # 199 inconsistent
        ("ts3_traffic_light_inside_roi.jsonl", "red", 0),  # consistent but for the first no_data
        ("ts3_traffic_light_inside_roi.jsonl", "red,black", 4),
        ("ts3_traffic_light_inside_roi.jsonl", "rejected", 0),
    ],
)
def test_fail_on_gives_a_non_zero_exit_for_the_named_verdicts(tmp_path, drive, kinds, status):
    out = str(tmp_path / "v.jsonl")
    result = rvmon_cli("run", str(SPECS / "model_car.rv"), str(SPECS / "scenarios" / drive), "--fail-on", kinds, "-o", out)
    assert result.returncode == status, result.stderr


def test_fail_on_rejected_and_an_unknown_kind(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text((SPECS / "scenarios" / "ts3_traffic_light_inside_roi.jsonl").read_text() + "{oops\n")
    out = str(tmp_path / "v.jsonl")
    assert rvmon_cli("run", "-q", str(SPECS / "model_car.rv"), str(bad), "-o", out).returncode == 3
    assert rvmon_cli("run", "-q", str(SPECS / "model_car.rv"), str(bad), "--fail-on", "rejected", "-o", out).returncode == 4
    unknown = rvmon_cli("run", str(SPECS / "model_car.rv"), str(bad), "--fail-on", "green")
    assert unknown.returncode == 2 and "say red, black or rejected" in unknown.stderr


def test_a_build_without_the_compiled_kernels_says_so_on_every_monitoring_run():
    code = (
        "import sys; sys.modules['rvmon.kernel._kernel'] = None\n"
        "from rvmon.cli import main\n"
        f"sys.exit(main(['run', '-q', {str(MODEL_CAR)!r}, {str(SPECS / 'scenarios' / 'ts3_traffic_light_inside_roi.jsonl')!r}]))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, "RVMON_NATIVE": "1"})
    assert result.returncode == 0, result.stderr
    assert "rvmon: note: the compiled kernels are not built" in result.stderr
    chosen = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, "RVMON_NATIVE": "0"})
    assert "note" not in chosen.stderr  # the reference, asked for


def test_a_removed_option_is_said_so_by_its_command():
    """--engine is gone: the message names it and the way instead, not whatever argument was left over."""
    result = rvmon_cli("run", "--engine", "stream", str(MODEL_CAR), str(SCENARIOS[0]))
    assert result.returncode == 2
    assert result.stderr.startswith("rvmon run: error: --engine was removed") and "--jobs 1" in result.stderr, result.stderr
    assert "--engine was removed" in rvmon_cli("fleet", "--engine=batch", str(MODEL_CAR), "x").stderr
    assert "--engine was removed" in rvmon_cli("run", "--eng", "batch", str(MODEL_CAR), str(SCENARIOS[0])).stderr  # as argparse abbreviates


def test_fail_on_says_what_tripped_it(tmp_path):
    drive = SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"
    result = rvmon_cli("run", str(MODEL_CAR), str(drive), "-q", "-o", str(tmp_path / "v.jsonl"), "--fail-on", "red,black")
    assert result.returncode == 4
    assert result.stderr.splitlines()[-1] == "rvmon: --fail-on red,black: 199 red verdicts, 1 black verdict (exit 4)", result.stderr
    clean = rvmon_cli("run", str(MODEL_CAR), str(drive), "-q", "-o", str(tmp_path / "w.jsonl"), "--fail-on", "rejected")
    assert clean.returncode == 0 and "--fail-on" not in clean.stderr


def test_an_output_is_written_in_the_format_its_name_says_or_refused(tmp_path):
    modes = SPECS / "model_car_modes.rv"
    assert rvmon_cli("compile", str(modes), "-o", str(tmp_path / "a.json")).returncode == 0
    assert json.loads((tmp_path / "a.json").read_text())["spec"] == "Model car perception consistency"  # JSON, not DOT
    assert rvmon_cli("compile", str(modes), "-o", str(tmp_path / "a.dot")).returncode == 0
    assert (tmp_path / "a.dot").read_text().startswith("digraph")
    clash = rvmon_cli("compile", str(modes), "--dot", "-o", str(tmp_path / "b.json"))
    assert clash.returncode == 2 and "names one format and --dot the other" in clash.stderr and not (tmp_path / "b.json").exists()
    text = rvmon_cli("run", str(MODEL_CAR), str(SCENARIOS[0]), "--explain", "-o", str(tmp_path / "e.mcap"))
    assert text.returncode == 2 and "--explain writes lines of text, not MCAP" in text.stderr and not (tmp_path / "e.mcap").exists()
