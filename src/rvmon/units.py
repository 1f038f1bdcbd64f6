"""Units of the spec language and their conversion to SI.

Each unit belongs to exactly one dimension; a quantity written with a unit of
another dimension than its clause needs is a compile error, never a silent
conversion.
"""

from __future__ import annotations

import math
import re
from enum import StrEnum


class Dimension(StrEnum):
    LENGTH = "length"
    TIME = "time"
    SPEED = "speed"
    ACCELERATION = "acceleration"
    ANGLE = "angle"
    PIXELS = "pixels"


#: unit spelling -> (dimension, factor to the SI unit of that dimension)
UNITS: dict[str, tuple[Dimension, float]] = {
    "m": (Dimension.LENGTH, 1.0),
    "cm": (Dimension.LENGTH, 0.01),
    "mm": (Dimension.LENGTH, 0.001),
    "km": (Dimension.LENGTH, 1000.0),
    "s": (Dimension.TIME, 1.0),
    "ms": (Dimension.TIME, 0.001),
    "m/s": (Dimension.SPEED, 1.0),
    "km/h": (Dimension.SPEED, 1000.0 / 3600.0),
    "m/s^2": (Dimension.ACCELERATION, 1.0),
    "rad": (Dimension.ANGLE, 1.0),
    "deg": (Dimension.ANGLE, math.pi / 180.0),
    "px": (Dimension.PIXELS, 1.0),
}

SI_UNIT: dict[Dimension, str] = {
    Dimension.LENGTH: "m",
    Dimension.TIME: "s",
    Dimension.SPEED: "m/s",
    Dimension.ACCELERATION: "m/s^2",
    Dimension.ANGLE: "rad",
    Dimension.PIXELS: "px",
}


def units_of(dimension: Dimension) -> list[str]:
    """The spellings accepted for a dimension, in table order."""
    return [name for name, (dim, _) in UNITS.items() if dim is dimension]


def usual_unit(dimension: Dimension, value: float) -> str:
    """The unit a bare number most likely meant: ``250`` as a time is 250 ms, ``0.5`` is 0.5 s."""
    magnitude = abs(value)
    if dimension is Dimension.TIME:
        return "ms" if magnitude >= 10 else "s"
    if dimension is Dimension.SPEED:
        return "km/h" if magnitude > 60 else "m/s"
    if dimension is Dimension.ANGLE:
        return "deg" if magnitude > 3.2 else "rad"
    return SI_UNIT[dimension]


class UnitError(ValueError):
    """A unit that is unknown or of the wrong dimension; ``expected`` says what fits."""

    def __init__(self, message: str, expected: str):
        super().__init__(message)
        self.expected = expected


def to_si(value: float, unit: str, dimension: Dimension) -> float:
    """Convert ``value unit`` to the SI unit of ``dimension`` or raise :class:`UnitError`."""
    accepted = ", ".join(units_of(dimension))
    entry = UNITS.get(unit)
    if entry is None:
        raise UnitError(f"unknown unit '{unit}'", f"a {dimension.value} unit: {accepted}")
    dim, factor = entry
    if dim is not dimension:
        raise UnitError(
            f"wrong unit '{unit}': this is a {dim.value}, but a {dimension.value} is needed here",
            f"a {dimension.value} unit: {accepted}",
        )
    return value * factor


_QUANTITY = re.compile(r"^\s*(?P<value>[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?)\s*(?P<unit>\S*)\s*$")


def split_quantity(text: str) -> tuple[str, str] | None:
    """``"0.25 m"``, ``"0.25m"`` -> ``("0.25", "m")``; a bare number gives an empty unit; anything else None."""
    match = _QUANTITY.match(text)
    return None if match is None else (match["value"], match["unit"])
