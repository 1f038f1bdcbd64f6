"""Lark parsers for the shipped grammars, with their LALR tables built ahead of time.

Building a grammar's tables costs about 70 ms, a quarter of ``rvmon check``.
``tools/make_parsers.py`` stores them beside each grammar (``NAME.lark.tables``,
Lark's own serialisation) together with the SHA-256 of the grammar text and the
Lark version they were built from. A table file that does not match both is
ignored and the parser is built from the grammar: the grammar text is always
the definition, the tables only a cache that ships with the code.
"""

from __future__ import annotations

import hashlib
import io
from importlib import resources

import lark

#: The options every shipped grammar is built with.
OPTIONS = {"parser": "lalr", "lexer": "contextual", "propagate_positions": True}
_MAGIC = b"rvmon-lark-tables 1\n"


def _stamp(grammar: str) -> bytes:
    digest = hashlib.sha256(grammar.encode("utf-8")).hexdigest()
    return _MAGIC + f"{digest} lark {lark.__version__}\n".encode()


def build(grammar: str) -> lark.Lark:
    return lark.Lark(grammar, **OPTIONS)


def tables(grammar: str) -> bytes:
    """The table file of a grammar: its stamp, then the built parser."""
    out = io.BytesIO()
    build(grammar).save(out)
    return _stamp(grammar) + out.getvalue()


def load(package: str, name: str) -> lark.Lark:
    """The parser of grammar ``name`` in ``package``, from its tables when they are current."""
    files = resources.files(package)
    grammar = files.joinpath(name).read_text(encoding="utf-8")
    stored = files.joinpath(name + ".tables")
    if stored.is_file():
        data = stored.read_bytes()
        stamp = _stamp(grammar)
        if data.startswith(stamp):
            return lark.Lark.load(io.BytesIO(data[len(stamp) :]))
    return build(grammar)
