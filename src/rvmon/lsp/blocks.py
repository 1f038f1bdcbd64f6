"""A spec's top-level blocks, each parsed once: what keeps the language server fast on long specs.

A spec is a header and sections, and the grammar reads each on its own; so the server splits the
text into blocks (a line that starts at the margin, or a section keyword, opens one), parses each
block by itself and keeps the result by the block's text. After an edit only the blocks whose text
changed are parsed again; a block that only moved (lines added above it) is shifted, not re-parsed.

Two parses per block are kept: the formatter's (every token, for tokens, hover, completion and
the outline) and the checker's syntax tree (for diagnostics). :func:`spec_ast` assembles the
checker's tree of the whole text from the blocks, or says the first syntax error exactly as
``rvmon check`` says it.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import lark
import msgspec

from rvmon.diagnostics import Diagnostic
from rvmon.dsl import ast


@dataclass(frozen=True)
class Block:
    """One top-level block of a spec (its header or a section), lines ``first`` to ``last`` (1-based, inclusive)."""

    first: int
    last: int
    start: str  # the grammar's start symbol for it: header or section


#: A line that opens a top-level block: anything but a comment at the left margin (sections start there and
#: clauses are indented, so a misspelled heading still opens a block of its own and spoils no other), or a
#: section keyword however indented.
BLOCK_START = re.compile(
    r"^(?:(?P<header>spec)\b|[^ \t\f\n#]|[ \t]+(?:vehicle|cameras|sources|safe[ \t]+zone|classes|hazard|requirement"
    r"|mode[ \t]+control|operating[ \t]+domain|acceptance)\b)"
)


def split(lines: list[str]) -> list[Block]:
    """The blocks of a text's lines (comments and blank lines before the first are in none)."""
    starts = [(n, "header" if m["header"] else "section") for n, line in enumerate(lines, 1) if (m := BLOCK_START.match(line))]
    ends = [n - 1 for n, _ in starts[1:]] + [len(lines)] if starts else []
    return [Block(first, last, start) for (first, start), last in zip(starts, ends, strict=True)]


def body(lines: list[str], block: Block) -> str:
    """The block's own text (its first line as line 1)."""
    return "\n".join(lines[block.first - 1 : block.last])


def padded(lines: list[str], block: Block) -> str:
    """The block at its own lines and columns in the whole text (the lines before it empty)."""
    return "\n" * (block.first - 1) + body(lines, block)


# ---- the formatter's view: every token --------------------------------------------------------------


@functools.lru_cache(maxsize=16384)
def token_tree(text: str, start: str) -> lark.Tree | None:
    """The formatter's parse of one block's own text (None: it does not parse)."""
    from rvmon.dsl.fmt import _parser

    try:
        return _parser().parse(text, start=start)
    except lark.exceptions.LarkError:
        return None


# ---- the checker's view: the syntax tree -------------------------------------------------------------


@functools.lru_cache(maxsize=1)
def _check_parser() -> lark.Lark:
    """The checker's grammar (rvmon.dsl.parser's) with a header or one section as start symbols too."""
    from importlib import resources

    from rvmon.grammars import OPTIONS

    grammar = resources.files("rvmon.dsl").joinpath("grammar.lark").read_text(encoding="utf-8")
    return lark.Lark(grammar, start=["start", "header", "section"], **OPTIONS)


class _Failed(msgspec.Struct, frozen=True):
    """A block whose syntax tree could not be built: a located problem of the block itself, if any."""

    diagnostic: Diagnostic | None = None


@functools.lru_cache(maxsize=16384)
def _node(text: str, start: str) -> ast.Header | ast.Section | _Failed:
    """One block's syntax tree from its own text (positions from line 1)."""
    from lark.exceptions import UnexpectedInput, VisitError

    from rvmon.dsl.parser import _Located, _ToAst

    try:
        tree = _check_parser().parse(text, start=start)
    except UnexpectedInput:
        return _Failed()
    try:
        return _ToAst(text).transform(tree)
    except VisitError as error:
        if isinstance(error.orig_exc, _Located):
            return _Failed(error.orig_exc.diagnostic)
        raise


_PLAIN = (str, int, float, bool, type(None))


def _shifted(node, by: int):
    """``node`` with every position ``by`` lines further down (values without positions are kept as they are)."""
    kind = node.__class__
    if kind is ast.Pos:
        return ast.Pos(node.line + by, node.column, node.end_line + by, node.end_column)
    if kind is tuple:
        return tuple([item if item.__class__ in _PLAIN else _shifted(item, by) for item in node])
    if isinstance(node, msgspec.Struct):
        changes = {}
        for name in kind.__struct_fields__:
            value = getattr(node, name)
            if value.__class__ not in _PLAIN:
                changes[name] = _shifted(value, by)
        return msgspec.structs.replace(node, **changes)
    return node


@functools.lru_cache(maxsize=16384)
def _node_at(text: str, start: str, first: int):
    """:func:`_node` at line ``first`` of the whole text."""
    node = _node(text, start)
    if isinstance(node, _Failed):
        if node.diagnostic is None or first == 1:
            return node
        return _Failed(msgspec.structs.replace(node.diagnostic, line=node.diagnostic.line + first - 1))
    return node if first == 1 else _shifted(node, first - 1)


def spec_ast(text: str, path: str) -> ast.SpecFile | Diagnostic:
    """The checker's syntax tree of a normalised text, built from its blocks, or its first syntax error as
    ``rvmon check`` reports it (rvmon.dsl.parser.parse on the whole text would give the same)."""
    lines = text.split("\n")
    found = split(lines)
    covered = {n for block in found for n in range(block.first, block.last + 1)}
    blank = " \t\f"  # the grammar's whitespace (Python's strip() also drops U+00A0, U+3000, ..., which lark refuses)
    stray = any(
        n not in covered and content.strip(blank) and not content.lstrip(blank).startswith("#") for n, content in enumerate(lines, 1)
    )
    if stray or not found or found[0].start != "header" or any(b.start == "header" for b in found[1:]):
        return _whole(text, path)
    nodes = [_node_at(body(lines, block), block.start, block.first) for block in found]
    for k, node in enumerate(nodes):  # a syntax error anywhere comes first, as the whole parse meets it before building
        if isinstance(node, _Failed) and node.diagnostic is None:
            return _first_error(text, lines, found, k, path)
    for node in nodes:
        if isinstance(node, _Failed):
            return node.diagnostic
    return ast.SpecFile(header=nodes[0], sections=tuple(nodes[1:]))


def _whole(text: str, path: str) -> ast.SpecFile | Diagnostic:
    from rvmon.diagnostics import SpecError
    from rvmon.dsl.parser import parse

    try:
        return parse(text, path)
    except SpecError as error:
        return error.diagnostics[0]


def _first_error(text: str, lines: list[str], found: list[Block], k: int, path: str) -> ast.SpecFile | Diagnostic:
    """The syntax error of block ``k``, the first that does not parse, as the whole text's parse reports it.

    The whole grammar reads the header, the block before (whose list a line at the margin may continue),
    that block and the next (whose first token may be the one the whole parse stops at), every other
    character a space, so offsets are the text's; the error is then said with the whole text
    (rvmon.dsl.parser._describe names hazards and keywords found anywhere in it). Where those blocks
    parse together after all (a sentence continued at the margin), or end early before the text does,
    the whole text decides."""
    from lark.exceptions import UnexpectedEOF, UnexpectedInput, UnexpectedToken

    from rvmon.dsl.parser import _describe

    near = (found[0], *found[max(k - 1, 1) : k + 2])  # the block before too: a margin line may continue its list
    keep = {n for block in near for n in range(block.first, block.last + 1)}
    last = k == len(found) - 1
    out = [content if n in keep or (last and n > found[k].last) else " " * len(content) for n, content in enumerate(lines, 1)]
    try:
        _check_parser().parse("\n".join(out), start="start")
    except UnexpectedInput as error:
        ends = isinstance(error, UnexpectedEOF) or (isinstance(error, UnexpectedToken) and error.token.type == "$END")
        if not ends or last:
            return _describe(error, text)
    return _whole(text, path)
