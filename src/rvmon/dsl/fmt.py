"""``rvmon fmt``: the canonical layout of a spec, from its parse tree, comments kept.

The layout: the header on the first line; each section's heading (up to its
``:``) at the left margin and every clause of it on its own line, indented by
two spaces (vehicle properties each on their own line, separated by commas);
tokens separated by one space, none before ``,`` or ``:``; a quantity as its
number, one space and its unit as written (``0.25m`` becomes ``0.25 m``); a
line longer than 100 characters wrapped between clauses, the rest indented by
two more spaces. At most one blank line is kept where the text had one or
more.

Where a line may break (:func:`_break_rank`): between two clauses of a
sentence (after a comma or colon followed by a keyword, or one that ends a
clause: ``..., principal point``, ``while speed is above 0.5 m/s, SR-1 ...``);
failing that, before the keyword phrase that follows a value (``"TITLE"
mitigates``, ``"TITLE" ASIL``, ``perception system must ...``) or between two
keyword phrases that the grammar marks (its ``_phrase_`` rules); failing that,
between the items of a list. Never inside a keyword phrase (a run of keywords
in one rule of the grammar: ``located inside the region of interest``), never
between a keyword and the value it introduces, never inside a quoted text, a
name of several words (a subject, a mode) or a quantity. A clause that cannot
be broken stays whole, however long. A comment on a line of its own stays before what followed it, at its
indentation; a comment after code stays at the end of that code's line.

The formatted text parses to the same checked spec (tested), and formatting it
again changes nothing.
"""

from __future__ import annotations

import functools
import re

import lark

from rvmon.diagnostics import normalise
from rvmon.dsl.parser import parse
from rvmon.units import split_quantity

WIDTH = 100
_NO_SPACE_BEFORE = {",", ":"}


#: Terminals that are values (what the user chose); every other token is a keyword of the grammar.
_VALUES = frozenset({"STRING", "VERSION", "NUMBER", "QUANTITY", "ASIL", "ID", "NAME", "SEMANTICS"})
#: Keywords that join the items of a list (``camera and lidar``, ``1920 px by 1080 px``).
_CONJUNCTIONS = frozenset({"and", "by"})
#: Break ranks: the lower the better.
CLAUSE, PHRASE, ITEM = 1, 2, 3


@functools.lru_cache(maxsize=1)
def _parser() -> lark.Lark:
    """The spec grammar with every token kept and its ``_phrase_`` rules as subtrees (the formatter's view).

    Start symbols: a whole spec (``start``), and for the language server's
    block-by-block analysis, a ``header`` or one ``section`` alone.
    """
    from importlib import resources

    from rvmon.grammars import OPTIONS

    grammar = resources.files("rvmon.dsl").joinpath("grammar.lark").read_text(encoding="utf-8")
    grammar = re.sub(r"\b_phrase_", "phrase_", grammar)
    return lark.Lark(grammar, keep_all_tokens=True, start=["start", "header", "section"], **OPTIONS)


class _Tok:
    """A token with the rule it belongs to (a quantity's rule is looked through), for where a line may break."""

    __slots__ = ("keyword", "owner", "phrase", "token")

    def __init__(self, token: lark.Token, owner: lark.Tree):
        self.token, self.owner = token, owner
        self.keyword = token.type not in _VALUES
        self.phrase = str(owner.data).startswith("phrase_")


def _tokens(node, owner: lark.Tree | None = None) -> list[_Tok]:
    if isinstance(node, lark.Token):
        return [_Tok(node, owner)]
    inner = owner if node.data == "quantity" and owner is not None else node
    return [t for child in node.children for t in _tokens(child, inner)]


def _text(token: lark.Token) -> str:
    if token.type == "QUANTITY" and (split := split_quantity(str(token))) is not None:
        return f"{split[0]} {split[1]}"
    return str(token)


def _break_rank(before: _Tok, after: _Tok) -> int | None:
    """Whether a line may break between two tokens, and how good a place it is (None: never)."""
    if str(after.token) in _NO_SPACE_BEFORE:
        return None
    if str(before.token) in _NO_SPACE_BEFORE:
        return CLAUSE if after.keyword or after.owner is not before.owner else ITEM
    if before.keyword and after.keyword:  # one keyword phrase, unless the grammar marks two
        return PHRASE if after.owner is not before.owner and (before.phrase or after.phrase) else None
    if after.keyword:
        return ITEM if str(after.token) in _CONJUNCTIONS else PHRASE
    return None  # a keyword and its value, or the words of one name


def _join(tokens: list[_Tok]) -> list[tuple[str, int | None]]:
    """The tokens as words, each with the rank of a break before it; a comma or colon glued to the word before."""
    words: list[tuple[str, int | None]] = []
    for k, tok in enumerate(tokens):
        text = _text(tok.token)
        if text in _NO_SPACE_BEFORE and words:
            words[-1] = (words[-1][0] + text, words[-1][1])
        else:
            words.append((text, _break_rank(tokens[k - 1], tok) if k else None))
    return words


class _Line:
    __slots__ = ("first", "indent", "last", "words")

    def __init__(self, indent: int, tokens: list[_Tok]):
        self.indent, self.words = indent, _join(tokens)
        self.first, self.last = tokens[0].token.line, max(t.token.end_line for t in tokens)


def _section_lines(section) -> list[_Line]:
    children = section.children
    colon = next((k for k, c in enumerate(children) if isinstance(c, lark.Token) and str(c) == ":"), None)
    if colon is None:  # the header
        return [_Line(0, _tokens(section, section))]
    lines = [_Line(0, [t for c in children[: colon + 1] for t in _tokens(c, section)])]
    clause: list[_Tok] = []
    for child in children[colon + 1 :]:
        if isinstance(child, lark.Token) and str(child) == ",":
            clause.append(_Tok(child, section))
            continue
        if clause:
            lines.append(_Line(2, clause))
        clause = _tokens(child, section)
    if clause:
        lines.append(_Line(2, clause))
    if section.data == "vehicle":  # one property per line, separated by commas
        for line in lines[1:-1]:
            if not line.words[-1][0].endswith(","):
                line.words[-1] = (line.words[-1][0] + ",", line.words[-1][1])
    return lines


def _comments(text: str) -> tuple[dict[int, str], dict[int, str]]:
    """(line -> a comment alone on it, line -> a comment after code), outside strings."""
    alone, after = {}, {}
    for number, line in enumerate(text.split("\n"), start=1):
        in_string = escaped = False
        for k, ch in enumerate(line):
            if in_string:  # a backslash escapes the next character, a quote among them
                if escaped:
                    escaped = False
                elif ch == "\\":
                    escaped = True
                elif ch == '"':
                    in_string = False
            elif ch == '"':
                in_string = True
            elif ch == "#":
                (alone if not line[:k].strip() else after)[number] = line[k:].rstrip()
                break
    return alone, after


def _wrap(indent: int, words: list[tuple[str, int | None]]) -> list[str]:
    """Lines of at most WIDTH characters where the breaks allow: the best rank that fits, as late as it fits."""
    out: list[str] = []
    start, pad = 0, indent
    while True:
        rest = " " * pad + " ".join(w for w, _ in words[start:])
        if len(rest) <= WIDTH:
            break
        length, end = pad + len(words[start][0]), start + 1  # words[start:end] fit
        while end < len(words) and length + 1 + len(words[end][0]) <= WIDTH:
            length, end = length + 1 + len(words[end][0]), end + 1
        fitting = [(rank, k) for k in range(start + 1, min(end + 1, len(words))) if (rank := words[k][1]) is not None]
        if fitting:
            best = min(rank for rank, _ in fitting)
            cut = max(k for rank, k in fitting if rank == best)
        else:  # nothing fits: the first break there is, or the rest stays whole
            cut = next((k for k in range(end + 1, len(words)) if words[k][1] is not None), None)
            if cut is None:
                break
        out.append(" " * pad + " ".join(w for w, _ in words[start:cut]))
        start, pad = cut, indent + 2
    out.append(rest)
    return out


def format_spec(text: str, path: str = "<spec>") -> str:
    """The canonical layout of ``text``; raises :class:`rvmon.dsl.SpecError` when it does not parse."""
    text = normalise(text)  # one definition of a line (rvmon.diagnostics)
    parse(text, path)  # located syntax errors, as rvmon check gives them
    tree = _parser().parse(text, start="start")
    lines: list[_Line] = []
    for section in tree.children:
        lines.extend(_section_lines(section))
    alone, after = _comments(text)
    source = text.split("\n")
    blank = {n for n, line in enumerate(source, start=1) if not line.strip()}
    # Each comment after code goes with exactly one output line: the last one made from its source line
    # (a line that fmt splits, such as the vehicle's properties, keeps the comment once, at its end).
    owner: dict[int, int] = {}
    for index, line in enumerate(lines):
        for n in range(line.first, line.last + 1):
            if n in after:
                owner[n] = index
    for n in set(after) - set(owner):  # after code that made no line of its own: kept, on a line of its own
        alone[n] = after[n]
    out: list[str] = []
    pending = sorted(alone)
    previous_last = 0
    for index, line in enumerate(lines):
        gap = range(previous_last + 1, line.first)
        if out and any(n in blank for n in gap):
            out.append("")
        while pending and pending[0] < line.first:
            out.append(" " * line.indent + alone[pending.pop(0)])
        trailing = [after[n] for n in sorted(owner) if owner[n] == index]
        out.extend(" " * line.indent + comment for comment in trailing[:-1])  # one comment a line: never two joined into one
        wrapped = _wrap(line.indent, line.words)
        if trailing:
            wrapped[-1] += "  " + trailing[-1]
        out.extend(wrapped)
        previous_last = line.last
    out.extend(alone[n] for n in pending)
    while out and not out[-1].strip():
        out.pop()
    return "\n".join(out) + "\n"
