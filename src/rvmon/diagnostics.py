"""Located, human-actionable spec errors.

Every problem found in a spec becomes a :class:`Diagnostic` that knows its file,
line and column; :class:`SpecError` carries one or more of them and renders the
``file:line:col: message`` form with the offending line, a caret under the
token and what was expected instead.
"""

from __future__ import annotations

import msgspec

BOM = "\ufeff"


def normalise(text: str) -> str:
    """One definition of a line for every message: Python's line boundaries
    (``\\n``, ``\\r\\n``, ``\\r``, NEL, the Unicode separators, ...) all become ``\\n``,
    and a leading byte-order mark is dropped. The parser and every diagnostic
    then count lines and columns the same way."""
    text = text.removeprefix(BOM)
    lines = text.splitlines()
    ends_with_break = bool(lines) and len((text + "x").splitlines()) > len(lines)
    return "\n".join(lines) + ("\n" if ends_with_break else "")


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
        source = lines[self.line - 1].expandtabs(1)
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
