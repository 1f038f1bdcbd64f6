"""Spec file -> IR: the one entry point that reads spec text."""

from __future__ import annotations

from pathlib import Path

from rvmon.diagnostics import Diagnostic, SpecError, normalise
from rvmon.dsl import ir
from rvmon.dsl.check import check_with_warnings
from rvmon.dsl.parser import parse


def parse_spec(text: str, path: str = "<spec>") -> ir.Spec:
    """Parse and check spec text; raise :class:`SpecError` with located messages."""
    return parse_spec_with_warnings(text, path)[0]


def parse_spec_with_warnings(text: str, path: str = "<spec>") -> tuple[ir.Spec, list[str]]:
    """:func:`parse_spec`, and its warnings rendered like errors (``file:line:col: warning: ...``)."""
    text = normalise(text)
    spec, warnings = check_with_warnings(parse(text, path), text, path)
    return spec, [w.render(path, text) for w in warnings]


def load_spec(path: str | Path) -> ir.Spec:
    """Read, parse and check a spec file."""
    return load_spec_with_warnings(path)[0]


def read_spec_text(path: str | Path) -> str:
    """A spec file's text: a located SpecError when it cannot be read or is not UTF-8 (every command that
    reads a spec, check and fmt alike, reads it here)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise SpecError(str(path), "", [Diagnostic(f"cannot read the spec: {error.strerror}", 0, 0)]) from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        line = raw[: error.start].count(b"\n") + 1
        column = error.start - (raw.rfind(b"\n", 0, error.start) + 1) + 1
        raise SpecError(str(path), "", [Diagnostic("the spec is not valid UTF-8 text", line, column)]) from None


def load_spec_with_warnings(path: str | Path) -> tuple[ir.Spec, list[str]]:
    """Read, parse and check a spec file; also return its warnings, rendered."""
    return parse_spec_with_warnings(read_spec_text(path), str(path))
