"""report.html in a real browser: headless Chromium (Debian's chromium package) lays it out.

The page's own check (inline script, run on load) counts the figures that were
drawn with a non-empty box; Chromium's DOM dump after load carries the count.
A screenshot is saved beside the bundle. Without Chromium the test is skipped,
unless RVMON_REQUIRE_BROWSER is set (CI sets it and installs chromium).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import pytest

from rvmon.evidence.bundle import BundleOptions, write_bundle

from .conftest import SPECS

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
]

if CHROMIUM is None and os.environ.get("RVMON_REQUIRE_BROWSER"):
    raise RuntimeError("RVMON_REQUIRE_BROWSER is set but chromium is not installed (apt-get install chromium)")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium not installed (apt-get install chromium)")


def _chromium(tmp_path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp_path / "profile"
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True, timeout=120)


def test_the_report_renders_its_timelines_and_pictures(tmp_path):
    out = tmp_path / "evidence"
    options = BundleOptions(SPECS / "model_car_modes.rv", [("degrade", SPECS / "scenarios" / "degrade_and_recover.jsonl")])
    write_bundle(options, out)
    url = (out / "report.html").resolve().as_uri()
    dom = _chromium(tmp_path, "--virtual-time-budget=5000", "--dump-dom", url)
    assert dom.returncode == 0, dom.stderr[-2000:]
    match = re.search(r'data-rendered="(\d+)/(\d+) timeline:(\d+) scene:(\d+)"', dom.stdout)
    assert match, "the page's load-time check did not run"
    drawn, figures, timelines, scenes = map(int, match.groups())
    assert drawn == figures and timelines == 1 and scenes >= 3
    screenshot = out / "report.png"
    shot = _chromium(tmp_path, "--window-size=1280,2400", f"--screenshot={screenshot}", url)
    assert shot.returncode == 0 and screenshot.stat().st_size > 50_000  # a picture, not a blank page
    # nothing on the page asks the network for anything
    html = (out / "report.html").read_text()
    assert not re.search(r'(src|href)="https?://', html)


def test_the_fleet_report_renders_in_a_browser(tmp_path):
    pytest.importorskip("distributed")
    from rvmon.fleet.manifest import discover
    from rvmon.fleet.report import write_report
    from rvmon.fleet.runner import FleetOptions, run_fleet

    spec = SPECS / "model_car.rv"
    drives = discover([SPECS / "scenarios" / "moving_vehicle.jsonl", SPECS / "scenarios" / "ts2_pedestrian_inside_roi.jsonl"])
    out = tmp_path / "fleet"
    result = run_fleet(spec, spec.read_text(), None, drives, FleetOptions(out, workers=1), None, "test")
    write_report(out, result)
    url = (out / "report.html").resolve().as_uri()
    dom = _chromium(tmp_path, "--virtual-time-budget=5000", "--dump-dom", url)
    assert dom.returncode == 0, dom.stderr[-2000:]
    match = re.search(r'data-rendered="(\d+)/(\d+) timeline:(\d+)', dom.stdout)
    assert match, "the page's load-time check did not run"
    drawn, figures, rates = map(int, match.groups())
    assert drawn == figures == rates == 1
    assert "moving_vehicle" in dom.stdout and "red / h" in dom.stdout


def test_the_calibration_report_renders_in_a_browser(tmp_path):
    from .calibration_drives import noisy_drive
    from .helpers import rvmon_cli

    drive = noisy_drive(tmp_path / "nominal.jsonl", 40.0, seed=0)
    faulty = tmp_path / "faulty.jsonl"
    assert rvmon_cli("inject", str(drive), "--fault", "shift=0.5", "--fault", "dropped", "--count", "2", "-o", str(faulty)).returncode == 0
    out = tmp_path / "cal"
    args = [
        "calibrate",
        str(SPECS / "model_car.rv"),
        str(drive),
        "-o",
        str(out),
        "--quantile",
        "0.99",
        "--faults",
        str(tmp_path / "faulty.faults.json"),
    ]
    result = rvmon_cli(*args)
    assert result.returncode == 0, result.stderr
    dom = _chromium(tmp_path, "--virtual-time-budget=5000", "--dump-dom", (out / "report.html").resolve().as_uri())
    match = re.search(r'data-rendered="(\d+)/(\d+) timeline:(\d+) scene:(\d+)"', dom.stdout)
    assert match, "the page's load-time check did not run"
    drawn, figures, distributions, sensitivity = map(int, match.groups())
    assert drawn == figures == 4 + 1 + 4 and distributions == 4 and sensitivity == 1  # 4 ECDF pairs, 1 sensitivity, 4 ROC
