"""YAML as data, with the position of every key and value, for located errors.

Configuration files (bindings, campaigns) are composed with PyYAML's safe
loader into a node tree and turned into plain data (str, int, float, bool,
None, lists, dicts), never Python objects; each node's line and column is
kept under its path so that a pydantic validation error can point at the text
it is about, in the ``file:line:col`` form of spec errors.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import BeforeValidator, Field, ValidationError

from rvmon.diagnostics import Diagnostic, SpecError
from rvmon.units import Dimension, UnitError, split_quantity, to_si, units_of, usual_unit

Marks = dict[tuple, tuple[int, int]]


def read_config(path: str | Path, what: str) -> str:
    """A configuration file's text; a located error (not a traceback) when it cannot be read."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except OSError as error:
        raise SpecError(str(path), "", [Diagnostic(f"cannot read the {what}: {error.strerror}", 0, 0)]) from None
    except UnicodeDecodeError:
        raise SpecError(str(path), "", [Diagnostic(f"the {what} is not valid UTF-8 text", 0, 0)]) from None


def read_json(path: str | Path, what: str) -> tuple[Any, str]:
    """A JSON file's data and its text; a located error (not a traceback) when it cannot be read or is not JSON."""
    text = read_config(path, what)
    try:
        return json.loads(text), text
    except json.JSONDecodeError as error:
        diagnostic = Diagnostic(f"the {what} is not valid JSON: {error.msg}", error.lineno, error.colno)
    except RecursionError:
        diagnostic = Diagnostic(f"the {what} is not valid JSON: nested too deeply", 0, 0)
    raise SpecError(str(path), text, [diagnostic])


def load_located(text: str, path: str) -> tuple[Any, Marks]:
    """(data, marks); marks map a path (keys and indices) to (line, column), and
    ``(*path, key, "<key>")`` to the position of the key itself."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        line, column = (mark.line + 1, mark.column + 1) if mark is not None else (0, 0)
        raise SpecError(path, text, [Diagnostic(f"not valid YAML: {error.problem or error.context}", line, column)]) from None
    except yaml.reader.ReaderError as error:  # a character YAML does not allow, e.g. NUL
        before = text[: error.position]
        line, column = before.count("\n") + 1, error.position - (before.rfind("\n") + 1) + 1
        message = f"not valid YAML: the character {chr(error.character)!r} is not allowed in YAML text"
        raise SpecError(path, text, [Diagnostic(message, line, column)]) from None
    except RecursionError:
        raise SpecError(path, text, [Diagnostic("not valid YAML here: nested too deeply", 0, 0)]) from None
    marks: Marks = {}
    if node is None:
        return None, marks
    try:
        return _plain(node, (), marks, [MAX_NODES]), marks
    except NotPlainData as error:
        raise SpecError(path, text, [Diagnostic(str(error), error.mark.line + 1, error.mark.column + 1)]) from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        line, column = (mark.line + 1, mark.column + 1) if mark is not None else (0, 0)
        raise SpecError(
            path, text, [Diagnostic(f"not valid YAML data: {getattr(error, 'problem', None) or error}", line, column)]
        ) from None


#: At most this many values in one configuration file: aliases cannot multiply a small text into a huge one.
MAX_NODES = 100_000

#: The only tags a configuration file may carry: JSON's data types.
PLAIN_TAGS = {f"tag:yaml.org,2002:{name}" for name in ("str", "int", "float", "bool", "null", "seq", "map")}


class NotPlainData(ValueError):
    def __init__(self, node: yaml.Node, message: str | None = None):
        super().__init__(
            message or f"not plain data: the tag {node.tag} is not allowed here (only strings, numbers, booleans, null, lists, mappings)"
        )
        self.mark = node.start_mark


TIMESTAMP_TAG = "tag:yaml.org,2002:timestamp"


def _plain(node: yaml.Node, where: tuple, marks: Marks, budget: list[int]) -> Any:
    budget[0] -= 1
    if budget[0] < 0:
        raise NotPlainData(node, f"more than {MAX_NODES} values (aliases that repeat a part count each time): not a configuration file")
    if len(where) > 64:
        raise NotPlainData(node, "nested more than 64 levels deep: not a configuration file")
    marks[where] = (node.start_mark.line + 1, node.start_mark.column + 1)
    if node.tag == TIMESTAMP_TAG and isinstance(node, yaml.ScalarNode):
        return node.value  # a date as written (2026-05-01): text, validated by the model that reads it
    if node.tag not in PLAIN_TAGS:
        raise NotPlainData(node)
    if isinstance(node, yaml.MappingNode):
        out: dict = {}
        for key_node, value_node in node.value:
            key = str(_scalar(key_node))
            if key in out:  # YAML keeps the last silently: a second value would hide the first one a reader sees
                first, _ = marks[(*where, key, "<key>")]
                raise NotPlainData(key_node, f"duplicate key '{key}' (first given on line {first}): give each key once")
            marks[(*where, key, "<key>")] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            out[key] = _plain(value_node, (*where, key), marks, budget)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_plain(item, (*where, i), marks, budget) for i, item in enumerate(node.value)]
    return _scalar(node)


def _scalar(node: yaml.Node) -> Any:
    return yaml.SafeLoader("").construct_object(node, deep=True)


#: pydantic's wording of the common type errors, in the words of a configuration file's reader.
_PLAIN_WORDS = {
    "float_parsing": "expected a number, got {value}",
    "float_type": "expected a number, got {value}",
    "int_parsing": "expected a whole number, got {value}",
    "int_type": "expected a whole number, got {value}",
    "int_from_float": "expected a whole number, got {value}",
    "bool_parsing": "expected true or false, got {value}",
    "bool_type": "expected true or false, got {value}",
    "string_type": "expected a text, got {value}",
    "list_type": "expected a list, got {value}",
    "dict_type": "expected a mapping of keys to values, got {value}",
    "finite_number": "expected a finite number, got {value}",
}


def _shown(value: Any) -> str:
    """A value as a message quotes it: short, and never more than a line."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def validation_diagnostics(error: ValidationError, marks: Marks) -> Iterator[Diagnostic]:
    """pydantic's errors, each at the YAML position it is about."""
    for problem in error.errors():
        loc = tuple(problem["loc"])
        message = problem["msg"].removeprefix("Value error, ")
        if problem["type"] == "extra_forbidden":
            where = (*loc, "<key>")
            message = f"unknown key '{loc[-1]}'"
        elif problem["type"] == "missing":
            where = loc[:-1]
            message = f"'{loc[-1]}' is missing"
        else:
            where = loc
            message = _PLAIN_WORDS.get(problem["type"], message).format(value=_shown(problem.get("input")))
        while where and where not in marks:
            where = where[:-1]
        line, column = marks.get(where, (0, 0))
        label = ".".join(str(part) for part in loc)
        yield Diagnostic(f"{label}: {message}" if label else message, line, column)


# Quantities in configuration files (bindings, campaigns): text with a unit, validated by pydantic.


def _quantity(dimension: Dimension) -> BeforeValidator:
    """'50 ms' -> 0.05: a quantity written with its unit, converted to SI; a bare non-zero number is an error."""

    def parse(value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise ValueError(f"expected a {dimension.value} with its unit, e.g. '0 {units_of(dimension)[0]}'")
        if isinstance(value, (int, float)):
            if value == 0:
                return 0.0
            raise ValueError(f"a {dimension.value} needs its unit: write '{value} {usual_unit(dimension, value)}'")
        split = split_quantity(value)
        if split is None or not split[1]:
            raise ValueError(f"expected a {dimension.value} with its unit, e.g. '50 {units_of(dimension)[-1]}' (got {value!r})")
        try:
            return to_si(float(split[0]), split[1], dimension)
        except UnitError as error:
            raise ValueError(f"{error} (expected {error.expected})") from None

    return BeforeValidator(parse)


Length = Annotated[float, _quantity(Dimension.LENGTH)]
Angle = Annotated[float, _quantity(Dimension.ANGLE)]
Duration = Annotated[float, _quantity(Dimension.TIME), Field(ge=0)]
