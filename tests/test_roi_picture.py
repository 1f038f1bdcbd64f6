"""rvmon roi: the zones drawn are the exact geometry, for every requested ego state."""

from __future__ import annotations

import math

import pytest

import rvmon
from rvmon.monitor.safe_zone import SafeZone
from rvmon.views.roi_picture import default_speeds, roi_figure

from .conftest import SPECS
from .helpers import rvmon_cli

SPEC = rvmon.load_spec(SPECS / "model_car.rv")


@pytest.mark.parametrize("steering", [0.0, math.radians(15), -math.radians(25)])
def test_the_drawn_polygons_are_the_zones_geometry(steering):
    states = [(v, steering) for v in (0.0, 0.5, 1.0)]
    figure, drawn = roi_figure(SPEC, states)
    zones = SafeZone(SPEC.vehicle, SPEC.safe_zone)
    assert len(drawn) == 2 * len(states)
    for item in drawn:
        roi = zones.region(item.speed, item.steering_angle)
        geometry = roi.clear if item.zone == "clear" else roi.focus
        (ring,) = item.rings
        assert ring == list(geometry.exterior.coords)
    patches = [p for p in figure.axes[0].patches if p.get_label() and ": " in p.get_label()]
    assert len(patches) == 2 * len(states)
    first = patches[0].get_xy()
    assert first[:-1].tolist() == [list(p) for p in drawn[0].rings[0][:-1]] or first.tolist()[: len(drawn[0].rings[0])] == [
        list(p) for p in drawn[0].rings[0]
    ]


def test_default_speeds_span_the_zones():
    speeds = default_speeds(SPEC)
    assert speeds[0] == 0.0 and speeds[1] < speeds[2]


def test_the_command_writes_svg_and_png_and_check_plots(tmp_path):
    for name in ("roi.svg", "roi.png"):
        result = rvmon_cli("roi", str(SPECS / "model_car.rv"), "--speed", "0,0.5,1.0", "--steering", "0,15deg", "-o", str(tmp_path / name))
        assert result.returncode == 0, result.stderr
        assert (tmp_path / name).stat().st_size > 5_000 and "6 ego states" in result.stderr
    assert (tmp_path / "roi.svg").read_text().count("<path") >= 6
    result = rvmon_cli("check", str(SPECS / "passenger_car.rv"), "--plot", str(tmp_path / "check.svg"))
    assert result.returncode == 0 and (tmp_path / "check.svg").is_file()
    bad = rvmon_cli("roi", str(SPECS / "model_car.rv"), "--steering", "15 furlongs", "-o", str(tmp_path / "x.svg"))
    assert bad.returncode == 2 and "unknown unit" in bad.stderr and "Traceback" not in bad.stderr


def test_a_speed_with_no_roi_is_said_so(tmp_path):
    result = rvmon_cli("roi", str(SPECS / "model_car.rv"), "--speed", "1e308", "-o", str(tmp_path / "roi.svg"))
    assert result.returncode == 2 and "no ROI for this ego state" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "roi.svg").exists()
