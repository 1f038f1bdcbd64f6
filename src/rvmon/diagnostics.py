"""Located, human-actionable spec errors.

Every problem found in a spec becomes a :class:`Diagnostic` that knows its file,
line and column; :class:`SpecError` carries one or more of them and renders the
``file:line:col: message`` form with the offending line, a caret under the
token and what was expected instead.
"""

from __future__ import annotations

import re

import msgspec

BOM = "\ufeff"


def normalise(text: str) -> str:
    """One definition of a line for every message, the Language Server Protocol's: ``\\n``, ``\\r\\n`` and
    ``\\r`` end a line (each becomes ``\\n``), nothing else does; a leading byte-order mark is dropped. The
    parser, every diagnostic and the language server then count lines and columns the same way, as an
    editor does. Other control characters are refused where they stand (:func:`control_characters`)."""
    text = text.removeprefix(BOM)
    return text.replace("\r\n", "\n").replace("\r", "\n")


#: What may not appear in a spec: control characters but tab and the line breaks, and the Unicode line and
#: paragraph separators (Python's splitlines ends lines at some of them; an editor does not).
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u2028\u2029]")


def control_characters(text: str) -> list[Diagnostic]:
    """A located error per control character of a normalised text, at its own line and column."""
    found = []
    for match in _CONTROL.finditer(text):
        line = text.count("\n", 0, match.start()) + 1
        column = match.start() - (text.rfind("\n", 0, match.start()) + 1) + 1
        code = f"U+{ord(match.group()):04X}"
        found.append(Diagnostic(f"control character {code} in the spec", line, column, 1, "text, tabs and line breaks only: delete it"))
    return found


class Diagnostic(msgspec.Struct, frozen=True):
    message: str
    line: int
    column: int
    width: int = 1
    expected: str | None = None
    severity: str = "error"  # or "warning"

    def render(self, path: str, text: str, lines: list[str] | None = None) -> str:
        lines = text.split("\n") if lines is None else lines
        if self.line <= 0:  # a problem with the file as a whole
            return f"{path}: {self.severity}: {self.message}"
        head = f"{path}:{self.line}:{self.column}: {self.severity}: {self.message}"
        if not 1 <= self.line <= len(lines):
            return head if self.expected is None else f"{head}\n  expected: {self.expected}"
        source = _CONTROL.sub("\ufffd", lines[self.line - 1].expandtabs(1))  # shown, never sent to the terminal
        caret = " " * (self.column - 1) + "^" * max(1, min(self.width, len(source) - self.column + 1))
        out = [head, f"  {source}", f"  {caret}"]
        if self.expected is not None:
            out.append(f"  expected: {self.expected}")
        return "\n".join(out)


class SpecError(Exception):
    """A spec that cannot be compiled; ``str()`` gives the full located report."""

    def __init__(self, path: str, text: str, diagnostics: list[Diagnostic]):
        self.path = path
        self.text = text
        self.diagnostics = sorted(diagnostics, key=lambda d: (d.line, d.column))
        super().__init__(self.render())

    def render(self) -> str:
        lines = self.text.split("\n")
        return "\n".join(d.render(self.path, self.text, lines) for d in self.diagnostics)
