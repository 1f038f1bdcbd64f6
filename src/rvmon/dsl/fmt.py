"""``rvmon fmt``: the canonical layout of a spec, from its parse tree, comments kept.

The layout: the header on the first line; each section's heading (up to its
``:``) at the left margin and every clause of it on its own line, indented by
two spaces (vehicle properties each on their own line, separated by commas);
tokens separated by one space, none before ``,`` or ``:``; a quantity as its
number, one space and its unit as written (``0.25m`` becomes ``0.25 m``); a
line longer than 100 characters wrapped at a token boundary, the rest indented
by two more spaces. At most one blank line is kept where the text had one or
more. A comment on a line of its own stays before what followed it, at its
indentation; a comment after code stays at the end of that code's line.

The formatted text parses to the same checked spec (tested), and formatting it
again changes nothing.
"""

from __future__ import annotations

import functools

import lark

from rvmon.dsl.parser import parse
from rvmon.units import split_quantity

WIDTH = 100
_NO_SPACE_BEFORE = {",", ":"}


@functools.lru_cache(maxsize=1)
def _parser() -> lark.Lark:
    from importlib import resources

    from rvmon.grammars import OPTIONS

    grammar = resources.files("rvmon.dsl").joinpath("grammar.lark").read_text(encoding="utf-8")
    return lark.Lark(grammar, keep_all_tokens=True, **OPTIONS)


def _tokens(node) -> list[lark.Token]:
    if isinstance(node, lark.Token):
        return [node]
    return [t for child in node.children for t in _tokens(child)]


def _text(token: lark.Token) -> str:
    if token.type == "QUANTITY" and (split := split_quantity(str(token))) is not None:
        return f"{split[0]} {split[1]}"
    return str(token)


def _join(tokens: list[lark.Token]) -> list[str]:
    """The tokens as words, a comma or colon glued to the word before it."""
    words: list[str] = []
    for token in tokens:
        text = _text(token)
        if text in _NO_SPACE_BEFORE and words:
            words[-1] += text
        else:
            words.append(text)
    return words


class _Line:
    __slots__ = ("first", "indent", "last", "words")

    def __init__(self, indent: int, tokens: list[lark.Token]):
        self.indent, self.words = indent, _join(tokens)
        self.first, self.last = tokens[0].line, max(t.end_line for t in tokens)


def _section_lines(section) -> list[_Line]:
    children = section.children
    colon = next((k for k, c in enumerate(children) if isinstance(c, lark.Token) and str(c) == ":"), None)
    if colon is None:  # the header
        return [_Line(0, _tokens(section))]
    lines = [_Line(0, [t for c in children[: colon + 1] for t in _tokens(c)])]
    clause: list[lark.Token] = []
    for child in children[colon + 1 :]:
        if isinstance(child, lark.Token) and str(child) == ",":
            clause.append(child)
            continue
        if clause:
            lines.append(_Line(2, clause))
        clause = _tokens(child)
    if clause:
        lines.append(_Line(2, clause))
    if section.data == "vehicle":  # one property per line, separated by commas
        for line in lines[1:-1]:
            if not line.words[-1].endswith(","):
                line.words[-1] += ","
    return lines


def _comments(text: str) -> tuple[dict[int, str], dict[int, str]]:
    """(line -> a comment alone on it, line -> a comment after code), outside strings."""
    alone, after = {}, {}
    for number, line in enumerate(text.splitlines(), start=1):
        in_string = escaped = False
        for k, ch in enumerate(line):
            if in_string:
                escaped = not escaped and ch == "\\"
                if ch == '"' and not escaped:
                    in_string = False
            elif ch == '"':
                in_string = True
            elif ch == "#":
                (alone if not line[:k].strip() else after)[number] = line[k:].rstrip()
                break
    return alone, after


def _wrap(indent: int, words: list[str]) -> list[str]:
    out, current = [], " " * indent
    for word in words:
        candidate = current + ("" if current.strip() == "" else " ") + word
        if len(candidate) > WIDTH and current.strip():
            out.append(current)
            current = " " * (indent + 2) + word
        else:
            current = candidate
    out.append(current)
    return out


def format_spec(text: str, path: str = "<spec>") -> str:
    """The canonical layout of ``text``; raises :class:`rvmon.dsl.SpecError` when it does not parse."""
    parse(text, path)  # located syntax errors, as rvmon check gives them
    tree = _parser().parse(text)
    lines: list[_Line] = []
    for section in tree.children:
        lines.extend(_section_lines(section))
    alone, after = _comments(text)
    source = text.splitlines()
    blank = {n for n, line in enumerate(source, start=1) if not line.strip()}
    out: list[str] = []
    pending = sorted(alone)
    previous_last = 0
    for line in lines:
        gap = range(previous_last + 1, line.first)
        if out and any(n in blank for n in gap):
            out.append("")
        while pending and pending[0] < line.first:
            out.append(" " * line.indent + alone[pending.pop(0)])
        trailing = [after[n] for n in range(line.first, line.last + 1) if n in after]
        wrapped = _wrap(line.indent, line.words)
        if trailing:
            wrapped[-1] += "  " + " ".join(trailing)
        out.extend(wrapped)
        previous_last = line.last
    out.extend(alone[n] for n in pending)
    while out and not out[-1].strip():
        out.pop()
    return "\n".join(out) + "\n"
