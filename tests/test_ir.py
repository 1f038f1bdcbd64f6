"""The checked IR: plain data, built only with valid values."""

from __future__ import annotations

import math

import msgspec
import pytest

import rvmon
from rvmon.dsl import ir

from .conftest import SPECS


@pytest.mark.parametrize("path", sorted(SPECS.glob("*.rv")), ids=lambda p: p.name)
def test_a_checked_spec_is_plain_data_that_builds_back_to_itself(path):
    spec = rvmon.load_spec(path)
    data = ir.dump(spec)
    assert isinstance(data["hazards"], tuple) and isinstance(data["vehicle"], dict)
    assert msgspec.convert(data, ir.Spec) == spec


@pytest.mark.parametrize(
    ("fields", "problem"),
    [
        ({"attribute": "position", "limit": -0.1, "line": 3}, ">= 0"),
        ({"attribute": "position", "limit": math.nan, "line": 3}, ">= 0"),
        ({"attribute": "colour", "limit": 0.1, "line": 3}, "Invalid enum value 'colour'"),
        ({"attribute": "position", "limit": 0.1, "line": 3.5}, "Expected `int`"),
        ({"attribute": "position", "limit": 0.1, "line": 3, "unit": "m"}, "unknown field `unit`"),
        ({"attribute": "position", "limit": 0.1}, "missing required field `line`"),
    ],
)
def test_build_refuses_what_the_ir_cannot_hold(fields, problem):
    with pytest.raises(msgspec.ValidationError, match=problem.replace("(", r"\(")):
        ir.build(ir.Threshold, **fields)


def test_replace_checks_the_changed_fields_too():
    threshold = ir.build(ir.Threshold, attribute="width", limit=0.2, line=7)
    assert ir.replace(threshold, limit=0.3) == ir.build(ir.Threshold, attribute="width", limit=0.3, line=7)
    with pytest.raises(msgspec.ValidationError, match=">= 0"):
        ir.replace(threshold, limit=-1.0)


def test_ir_nodes_are_immutable(model_car_spec):
    with pytest.raises(AttributeError):
        model_car_spec.vehicle.length = 1.0
