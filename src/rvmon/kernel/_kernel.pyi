"""The typed signatures of everything the CPython binding (``_binding.c`` over ``runtime/rvmon_rt.c``) exposes.

Each function restates the Python definition named in its docstring (``rvmon.kernel`` lists where each
is called); tests/test_native.py holds every one to that definition, and tests/test_layout.py holds this
stub to the module's names. Rows are ``(distance, x, y, width, height, confidence)`` tuples of floats;
``Limits`` are the four of distance, position, width and height, tolerance included.
"""

from collections.abc import Sequence
from typing import Any

Row = tuple[float, float, float, float, float, float]
Limits = tuple[float, float, float, float]
Differences = tuple[float, float, float, float]
Block = tuple[Sequence[int], Sequence[int]]

def rows_of(objects: list[Any], detected_object: type, /) -> list[Row] | None:
    """Object rows of detections; None when a value is not a float (Python's int arithmetic decides)."""

def motion_of(objects: list[Any], detected_object: type, /) -> tuple[list[float], ...] | None:
    """Velocities and given distances of detections, or None when all are static."""

def codes_of(objects: list[Any], detected_object: type, seen: dict[str, int], /) -> list[int] | None:
    """Class codes of detections whose names the class table has seen; None when one is new."""

def kept_index(rows: list[Row], floor: float, /) -> list[int]:
    """Indices of the rows at or above a confidence floor."""

def ids_of(objects: list[Any], /) -> list[str]:
    """The ids of detections as traces show them (``#k`` where a detection has none)."""

def zones(rows: list[Row], roi: tuple[Any, ...], /) -> list[int]:
    """Zones of object rows under a ROI's parameters; -1 where the exact scalar test must decide."""

def pairs(
    rows_a: list[Row], codes_a: list[int], rows_b: list[Row], codes_b: list[int], blocks: Sequence[Block], limits: Limits,
    same_class: bool, /,
) -> tuple[list[int], list[int], list[Differences], bool]:
    """The compatible pairs of the blocks with their differences, sorted, and whether they are disjoint."""

def comparison(
    rows_a: list[Row], codes_a: list[int], zones_a: list[int], kept_a: list[int],
    rows_b: list[Row], codes_b: list[int], zones_b: list[int], kept_b: list[int],
    limits: Limits, same_class: bool, candidates: int, green: tuple[Any, ...] | None, /,
) -> Any:
    """One comparison: its finished lean record when green, else its pairs and matching (None: too many candidates)."""

def largest(diffs: Sequence[Differences], /) -> tuple[tuple[float, int], ...]:
    """Per attribute, the largest difference and the first pair having it."""

def pair_records(
    pair: type, rows: list[int], cols: list[int], ids_a: tuple[str, ...], ids_b: tuple[str, ...], zones_a: list[int],
    zones_b: list[int], labels: tuple[str, ...], differences: type | None = ..., diffs: list[Differences] | None = ..., /,
) -> tuple[Any, ...]:
    """The lean trace records of matched pairs (with their rounded differences when ``differences`` is given)."""

def conflicts(
    rows: list[int], cols: list[int], diffs: list[Differences], inside_a: Sequence[int], inside_b: Sequence[int],
    scale: Limits, score: float, /,
) -> Any:
    """The forced pairs and the score matrix of the others (the exact matching's input)."""

def assignment(scores: bytes, n_rows: int, n_cols: int, /) -> list[int]:
    """The positive cells (row * n_cols + col) of a maximum-score assignment, as scipy chooses it."""

def place_boxes(detections: list[Any], camera: tuple[float, ...], /) -> list[Any]:
    """Image detections placed in the vehicle frame (2.5D)."""

def shift(states: list[tuple[int, float, float, float]], t0_ns: int, t1_ns: int, straight_turn: float, /) -> tuple[float, float, float]:
    """The vehicle's motion (dx, dy, dyaw) over a gap, from its ego states."""

def align(
    states: list[tuple[int, float, float, float]], t0_ns: int, t1_ns: int, straight_turn: float, rows: list[Row], motion: Any, /,
) -> tuple[float, float, float, list[Row]]:
    """The shift over a gap and the rows moved by it."""

def round6(value: float, /) -> float:
    """``round(value, 6)``, Python's: the one rounding rule of every trace number."""

def plain_structure(text: bytes | str, /) -> bool:
    """True when a JSON line surely nests at most 64 deep with each key once (else json_structure decides)."""

class TemporalKernel:
    """A temporal formula's automata network, stepped in C."""

    def step(self, t_ns: int, values: dict[str, bool | float], /) -> Any: ...
    def reset(self) -> None: ...
    def state(self) -> tuple[Any, ...]: ...

def temporal_kernel(program: tuple[Any, ...], /) -> TemporalKernel:
    """The automata of a formula's network (present where the compiler has 128-bit integers)."""
