"""The ranges a checked value must lie in, and the largest count a spec may state."""

from __future__ import annotations

import msgspec

#: Counts ('at most N times') and priorities are whole numbers up to this.
MAX_COUNT = 1_000_000


class Range(msgspec.Struct, frozen=True):
    """The physical range of one kind of quantity, in SI units."""

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False

    def contains(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def render(self, unit: str) -> str:
        return f"{'(' if self.low_open else '['}{self.low:g} {unit}, {self.high:g} {unit}{')' if self.high_open else ']'}"
