"""The prebuilt parser tables: current, and parsing exactly as a parser built from the grammar."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import lark
import pytest

from rvmon import grammars

ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted((ROOT / "specs").glob("*.rv"))


def test_the_shipped_tables_are_current():
    result = subprocess.run([sys.executable, str(ROOT / "tools" / "make_parsers.py"), "--check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize("spec", SPECS, ids=lambda p: p.name)
def test_tables_parse_like_the_grammar(spec):
    text = spec.read_text(encoding="utf-8")
    grammar = (ROOT / "src" / "rvmon" / "dsl" / "grammar.lark").read_text(encoding="utf-8")
    assert grammars.load("rvmon.dsl", "grammar.lark").parse(text) == grammars.build(grammar).parse(text)


def test_stale_tables_are_ignored(tmp_path, monkeypatch):
    """Tables stamped for another grammar text are never used: the grammar is the definition."""
    package = tmp_path / "fake_grammar_pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "g.lark").write_text('start: "a"\n')
    (package / "g.lark.tables").write_bytes(grammars.tables('start: "b"\n'))
    monkeypatch.syspath_prepend(str(tmp_path))
    parser = grammars.load("fake_grammar_pkg", "g.lark")
    assert parser.parse("a") is not None
    with pytest.raises(lark.exceptions.UnexpectedInput):
        parser.parse("b")
