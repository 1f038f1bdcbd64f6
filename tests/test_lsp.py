"""rvmon lsp as a real client drives it: pytest-lsp starts the server as a subprocess and speaks the protocol."""

from __future__ import annotations

import sys

import pytest

pytest.importorskip("pytest_lsp")
import pytest_lsp
from lsprotocol import types
from pytest_lsp import ClientServerConfig, LanguageClient

from .conftest import SPECS

TEXT = (SPECS / "model_car_modes.rv").read_text()
URI = "file:///work/model_car_modes.rv"


@pytest_lsp.fixture(config=ClientServerConfig(server_command=[sys.executable, "-m", "rvmon", "lsp"]))
async def client(lsp_client: LanguageClient):
    await lsp_client.initialize_session(types.InitializeParams(capabilities=types.ClientCapabilities()))
    yield
    await lsp_client.shutdown_session()


def position_of(text: str, needle: str, offset: int = 0) -> types.Position:
    for line, content in enumerate(text.splitlines()):
        if needle in content:
            return types.Position(line=line, character=content.index(needle) + offset)
    raise AssertionError(needle)


async def open_document(client: LanguageClient, text: str, uri: str = URI) -> list[types.Diagnostic]:
    client.text_document_did_open(
        types.DidOpenTextDocumentParams(text_document=types.TextDocumentItem(uri=uri, language_id="rvmon", version=1, text=text))
    )
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    return client.diagnostics[uri]


@pytest.mark.asyncio
async def test_diagnostics_are_rvmon_checks_messages_at_their_positions(client: LanguageClient):
    assert list(await open_document(client, TEXT)) == []
    bad = TEXT.replace("0.25 m", "0.25 parsecs")
    client.text_document_did_change(
        types.DidChangeTextDocumentParams(
            text_document=types.VersionedTextDocumentIdentifier(uri=URI, version=2),
            content_changes=[types.TextDocumentContentChangeWholeDocument(text=bad)],
        )
    )
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    (diagnostic,) = client.diagnostics[URI]
    assert diagnostic.message.startswith("unknown unit 'parsecs'") and diagnostic.severity == types.DiagnosticSeverity.Error
    assert diagnostic.range.start == position_of(bad, "parsecs")  # at the unit, as rvmon check underlines it


@pytest.mark.asyncio
async def test_hover_gives_si_values_uses_and_compiled_meanings(client: LanguageClient):
    await open_document(client, TEXT)
    doc = types.TextDocumentIdentifier(uri=URI)
    quantity = await client.text_document_hover_async(types.HoverParams(text_document=doc, position=position_of(TEXT, "0.25 m", 1)))
    assert "0.25 m" in quantity.contents.value and "hazard H-01" in quantity.contents.value and "SR-1" in quantity.contents.value
    stale = await client.text_document_hover_async(types.HoverParams(text_document=doc, position=position_of(TEXT, "250 ms", 1)))
    assert "0.25 s" in stale.contents.value and "source lidar" in stale.contents.value
    requirement = await client.text_document_hover_async(
        types.HoverParams(text_document=doc, position=position_of(TEXT, "requirement SR-2", len("requirement ") + 1))
    )
    assert "compiles to" in requirement.contents.value and "since" in requirement.contents.value


@pytest.mark.asyncio
async def test_completion_definition_references_rename_symbols_and_formatting(client: LanguageClient):
    await open_document(client, TEXT)
    doc = types.TextDocumentIdentifier(uri=URI)
    units = await client.text_document_completion_async(
        types.CompletionParams(text_document=doc, position=position_of(TEXT, "250 ms", len("250 ")))
    )
    assert {"ms", "s"} <= {item.label for item in units.items}
    where = position_of(TEXT, "when SR-2", len("when ") + 1)
    definition = await client.text_document_definition_async(types.DefinitionParams(text_document=doc, position=where))
    assert definition.range.start == position_of(TEXT, "requirement SR-2", len("requirement "))
    found = await client.text_document_references_async(
        types.ReferenceParams(text_document=doc, position=where, context=types.ReferenceContext(include_declaration=True))
    )
    assert len(found) == TEXT.count("SR-2 ") + TEXT.count("SR-2:")
    edit = await client.text_document_rename_async(types.RenameParams(text_document=doc, position=where, new_name="SR-20"))
    assert len(edit.changes[URI]) == len(found) and {e.new_text for e in edit.changes[URI]} == {"SR-20"}
    outline = await client.text_document_document_symbol_async(types.DocumentSymbolParams(text_document=doc))
    assert [s.name.split('"')[0].strip() for s in outline if s.name.startswith("requirement")] == [
        f"requirement SR-{k}" for k in (1, 2, 3, 4)
    ]
    options = types.FormattingOptions(tab_size=2, insert_spaces=True)
    edits = await client.text_document_formatting_async(types.DocumentFormattingParams(text_document=doc, options=options))
    assert list(edits) == []  # the shipped spec is in the canonical layout
    messy = "file:///work/messy.rv"
    await open_document(client, TEXT.replace("0.25 m", "0.25m").replace("  initially", "initially"), messy)
    edits = await client.text_document_formatting_async(
        types.DocumentFormattingParams(text_document=types.TextDocumentIdentifier(uri=messy), options=options)
    )
    assert len(edits) == 1 and edits[0].new_text == TEXT


#: The shipped spec with SR-2's sentence mistyped: one block that does not parse, in the middle of the file.
BROKEN = TEXT.replace("  SR-1 may be inconsistent for at most 200 ms", "  SR-1 may be inconsistant for at most 200 ms")


@pytest.mark.asyncio
async def test_hover_answers_on_every_block_that_parses_while_another_has_a_syntax_error(client: LanguageClient):
    (diagnostic,) = await open_document(client, BROKEN)
    assert "inconsistant" in diagnostic.message and diagnostic.range.start == position_of(BROKEN, "inconsistant")
    doc = types.TextDocumentIdentifier(uri=URI)

    async def hover(needle: str, offset: int) -> str | None:
        found = await client.text_document_hover_async(types.HoverParams(text_document=doc, position=position_of(BROKEN, needle, offset)))
        return None if found is None else found.contents.value

    threshold = await hover("0.25 m", 1)  # before the error
    assert "0.25 m" in threshold and 'hazard H-01 "Undetected' in threshold and "binds SR-1" in threshold
    assert "source lidar" in await hover("250 ms", 1)
    assert "compiles to `age(lidar) <= 0.3`" in await hover("requirement SR-3", len("requirement ") + 1)  # after it
    assert "the zones straight ahead" in await hover("clear zone extends", 1)
    assert "0.3 s" in await hover("300 ms", 1)
    assert await hover("inconsistant", 1) is None  # the block that does not parse has nothing to say


@pytest.mark.asyncio
async def test_formatting_a_text_that_does_not_parse_is_refused_with_the_parse_error(client: LanguageClient):
    await open_document(client, BROKEN)
    params = types.DocumentFormattingParams(
        text_document=types.TextDocumentIdentifier(uri=URI), options=types.FormattingOptions(tab_size=2, insert_spaces=True)
    )
    where = position_of(BROKEN, "inconsistant")
    with pytest.raises(Exception) as refused:  # an error response, not null and not an edit
        await client.text_document_formatting_async(params)
    said = str(refused.value)
    assert f"model_car_modes.rv:{where.line + 1}:{where.character + 1}: unknown keyword 'inconsistant'" in said, said
    assert "not formatted" in said and "Traceback" not in said
    (shown,) = [m for m in client.messages if "not formatted" in m.message]  # and said where a person sees it
    assert f":{where.line + 1}:{where.character + 1}:" in shown.message and shown.type == types.MessageType.Warning


def test_the_vscode_extension_files_are_valid_and_highlight_the_shipped_specs():
    import json
    import re

    from .conftest import ROOT

    folder = ROOT / "editors" / "vscode"
    package = json.loads((folder / "package.json").read_text())
    (language,) = package["contributes"]["languages"]
    assert language["extensions"] == [".rv"] and package["main"] == "./extension.js" and (folder / "extension.js").is_file()
    grammar = json.loads((folder / "syntaxes" / "rvmon.tmLanguage.json").read_text())
    patterns = {p["name"]: re.compile(p["match"]) for p in grammar["patterns"]}  # Oniguruma-compatible subset
    for spec in SPECS.glob("*.rv"):
        text = spec.read_text()
        sections = [line for line in text.splitlines() if line and not line.startswith((" ", "#"))]
        assert all(patterns["keyword.control.section.rvmon"].match(line) for line in sections), spec.name
        assert patterns["constant.numeric.quantity.rvmon"].search(text) and patterns["string.quoted.double.rvmon"].search(text)


def test_the_analysis_never_fails_on_any_text_or_position():
    """An editor sends half-typed text: every request answers (possibly nothing), never raises."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from rvmon.lsp import analysis

    pieces = st.sampled_from([*TEXT.split(" "), "\n", "  ", "0.25", "m", "H-01", "SR-1", '"', "#", ":", ",", "mitigates", "using", "treat"])

    texts = st.one_of(st.lists(pieces, max_size=60).map(" ".join), st.integers(0, len(TEXT)).map(lambda k: TEXT[:k]))  # or half-typed

    @settings(max_examples=150, deadline=None)
    @given(texts, st.integers(1, 40), st.integers(1, 120))
    def check(text, line, column):
        analysis.diagnostics(text)
        analysis.symbols(text)
        analysis.hover(text, line, column)
        analysis.completions(text, line, column)
        analysis.definition(text, line, column)
        analysis.references(text, line, column)

    check()


#: The shipped spec with an emoji (one code point, two UTF-16 units, four UTF-8 bytes) in H-01's title and an error after it.
EMOJI_AND_ERROR = TEXT.replace('hazard H-01 "Undetected', 'hazard H-01 "\U0001f697 Undetected').replace(
    'driving path" ASIL B', 'driving path" ASIL Q'
)


@pytest.mark.asyncio
async def test_positions_after_a_character_outside_the_bmp_are_in_utf16_units(client: LanguageClient):
    """Issue 34: an emoji is one code point (rvmon's column) and two UTF-16 units (the protocol's default encoding)."""
    bad = EMOJI_AND_ERROR
    (diagnostic,) = await open_document(client, bad, "file:///work/emoji.rv")
    row = bad.splitlines()[diagnostic.range.start.line]
    code_points = row.index("ASIL Q") + len("ASIL ")
    assert diagnostic.range.start.character == code_points + 1  # the emoji counts twice
    assert diagnostic.range.end.character == code_points + 2
    doc = types.TextDocumentIdentifier(uri="file:///work/emoji.rv")
    after = types.Position(line=diagnostic.range.start.line + 1, character=2)  # the next line: a threshold, read as written
    hover = await client.text_document_hover_async(types.HoverParams(text_document=doc, position=after))
    assert hover is None or "\U0001f697" not in hover.contents.value


@pytest.mark.asyncio
async def test_references_without_the_declaration_and_a_rename_that_is_prepared_and_validated(client: LanguageClient):
    await open_document(client, TEXT)
    doc = types.TextDocumentIdentifier(uri=URI)
    where = position_of(TEXT, "when SR-2", len("when ") + 1)
    every = await client.text_document_references_async(
        types.ReferenceParams(text_document=doc, position=where, context=types.ReferenceContext(include_declaration=True))
    )
    uses = await client.text_document_references_async(
        types.ReferenceParams(text_document=doc, position=where, context=types.ReferenceContext(include_declaration=False))
    )
    declaration = position_of(TEXT, "requirement SR-2", len("requirement "))
    assert len(uses) == len(every) - 1 and all(u.range.start != declaration for u in uses)
    prepared = await client.text_document_prepare_rename_async(types.PrepareRenameParams(text_document=doc, position=where))
    assert prepared.placeholder == "SR-2" and prepared.range.start == position_of(TEXT, "when SR-2", len("when "))
    on_keyword = position_of(TEXT, "requirement SR-2", 1)
    with pytest.raises(Exception, match="only a hazard or requirement id"):
        await client.text_document_prepare_rename_async(types.PrepareRenameParams(text_document=doc, position=on_keyword))
    for new_name, refusal in (("SR-1", "already used"), ("not an id!", "is not an id")):
        with pytest.raises(Exception, match=refusal):
            await client.text_document_rename_async(types.RenameParams(text_document=doc, position=where, new_name=new_name))


@pytest.mark.asyncio
async def test_a_formatting_edit_ends_at_the_end_of_the_document(client: LanguageClient):
    messy = TEXT.replace("0.25 m", "0.25m")
    await open_document(client, messy, "file:///work/messy2.rv")
    options = types.FormattingOptions(tab_size=2, insert_spaces=True)
    (edit,) = await client.text_document_formatting_async(
        types.DocumentFormattingParams(text_document=types.TextDocumentIdentifier(uri="file:///work/messy2.rv"), options=options)
    )
    lines = messy.split("\n")
    assert edit.range.end == types.Position(line=len(lines) - 1, character=len(lines[-1]))


@pytest_lsp.fixture(config=ClientServerConfig(server_command=[sys.executable, "-m", "rvmon", "lsp"]))
async def utf8_client(lsp_client: LanguageClient):
    general = types.GeneralClientCapabilities(position_encodings=[types.PositionEncodingKind.Utf8, types.PositionEncodingKind.Utf16])
    result = await lsp_client.initialize_session(types.InitializeParams(capabilities=types.ClientCapabilities(general=general)))
    assert result.capabilities.position_encoding == types.PositionEncodingKind.Utf8
    yield
    await lsp_client.shutdown_session()


@pytest.mark.asyncio
async def test_a_client_that_offers_utf8_first_gets_byte_positions(utf8_client: LanguageClient):
    bad = EMOJI_AND_ERROR
    (diagnostic,) = await open_document(utf8_client, bad, "file:///work/emoji8.rv")
    row = bad.splitlines()[diagnostic.range.start.line]
    assert diagnostic.range.start.character == len(row[: row.index("ASIL Q") + len("ASIL ")].encode("utf-8"))


@pytest.mark.asyncio
async def test_a_cursor_after_a_character_outside_the_bmp_is_read_in_utf16_units(client: LanguageClient):
    line = next(text for text in TEXT.splitlines() if text.startswith("requirement SR-1"))
    text = TEXT.replace(line, line.replace('"Consistent', '"\U0001f697 Consistent'))
    assert list(await open_document(client, text, "file:///work/emoji-def.rv")) == []
    row = next(r for r in text.splitlines() if r.startswith("requirement SR-1"))
    last = types.Position(line=text.splitlines().index(row), character=row.index("H-01") + 3 + 1)  # H-01's '1', the emoji counted twice
    doc = types.TextDocumentIdentifier(uri="file:///work/emoji-def.rv")
    found = await client.text_document_definition_async(types.DefinitionParams(text_document=doc, position=last))
    assert found is not None and found.range.start == position_of(text, "hazard H-01", len("hazard "))


async def _labels(client: LanguageClient, text: str, uri: str, line_text: str) -> set[str]:
    """The completion labels at the end of the (first) line that is ``line_text``, in ``text`` opened as ``uri``."""
    await open_document(client, text, uri)
    line = text.split("\n").index(line_text)
    doc, cursor = types.TextDocumentIdentifier(uri=uri), types.Position(line=line, character=len(line_text))
    found = await client.text_document_completion_async(types.CompletionParams(text_document=doc, position=cursor))
    return {item.label for item in found.items}


@pytest.mark.asyncio
async def test_completion_of_a_partial_word_offers_what_the_grammar_accepts_there(client: LanguageClient):
    """Issue 34: in a text that does not parse, a partial word completes to the keywords, phrases and ids valid at the cursor."""
    assert "hazard" in await _labels(client, TEXT.replace("mode control:", "haz\nmode control:"), "file:///work/c1.rv", "haz")
    inside = TEXT.replace("  ignore detections with confidence below 0.30", "  pos")
    assert {"position", "position may differ by at most"} <= await _labels(client, inside, "file:///work/c2.rv", "  pos")
    typing = 'requirement SR-9 "New" mitigates '
    assert await _labels(client, TEXT.replace("mode control:", typing + "\nmode control:"), "file:///work/c3.rv", typing) == {"H-01"}
    assert "initially" in await _labels(client, TEXT.replace("  initially nominal", "  init"), "file:///work/c4.rv", "  init")


@pytest.mark.asyncio
async def test_a_misspelled_heading_spoils_no_other_block(client: LanguageClient):
    """Issue 34: with 'requirment SR-3', go-to-definition of SR-2, hover on a threshold and the outline still answer."""
    broken = TEXT.replace('requirement SR-3 "The lidar', 'requirment SR-3 "The lidar')
    uri = "file:///work/misspelled.rv"
    diagnostics = await open_document(client, broken, uri)
    assert diagnostics and diagnostics[0].range.start == position_of(broken, "requirment SR-3")
    doc = types.TextDocumentIdentifier(uri=uri)
    where = position_of(broken, "when SR-2", len("when ") + 1)
    found = await client.text_document_definition_async(types.DefinitionParams(text_document=doc, position=where))
    assert found is not None and found.range.start == position_of(broken, "requirement SR-2", len("requirement "))
    hover = await client.text_document_hover_async(types.HoverParams(text_document=doc, position=position_of(broken, "0.25 m", 1)))
    assert hover is not None and "0.25 m" in hover.contents.value
    outline = await client.text_document_document_symbol_async(types.DocumentSymbolParams(text_document=doc))
    assert {"requirement SR-1", "requirement SR-2", "requirement SR-4"} <= {s.name.split('"')[0].strip() for s in outline}


def _checked_whole(text: str) -> list:
    """rvmon check's diagnostics of a text: the whole text parsed and checked at once (the oracle of the block-wise analysis)."""
    from rvmon.diagnostics import SpecError, control_characters, normalise
    from rvmon.dsl.check import check_with_warnings
    from rvmon.dsl.parser import parse

    text = normalise(text)
    if found := control_characters(text):
        return found
    try:
        return list(check_with_warnings(parse(text, "x.rv"), text, "x.rv")[1])
    except SpecError as error:
        return list(error.diagnostics)


def test_the_block_wise_analysis_says_what_rvmon_check_says():
    """Diagnostics from the blocks, each parsed once and shifted where it moved, equal the whole text's check: on every
    shipped spec and on mutations of them (deleted, duplicated, swapped, indented and broken lines), edited in sequence so
    that the caches of earlier texts are in play."""
    import random

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from rvmon.lsp import analysis

    specs = [p.read_text() for p in sorted(SPECS.glob("*.rv"))]
    for text in specs:
        assert analysis.diagnostics(text, "x.rv")[0] == _checked_whole(text)

    @settings(max_examples=200, deadline=None)
    @given(st.sampled_from(specs), st.integers(0, 10**6), st.integers(1, 4))
    def check(text, seed, edits):
        rng = random.Random(seed)
        lines = text.split("\n")
        for _ in range(edits):
            k = rng.randrange(len(lines))
            kind = rng.randrange(6)
            if kind == 0:
                del lines[k]
            elif kind == 1:
                lines.insert(k, lines[rng.randrange(len(lines))])
            elif kind == 2:
                lines.insert(k, "")
            elif kind == 3:
                lines[k] = "  " + lines[k]
            elif kind == 4:
                lines[k] = lines[k].lstrip()
            else:
                cut = rng.randrange(len(lines[k]) + 1)
                lines[k] = lines[k][:cut] + rng.choice(["x", " ", ":", '"', "0.5 m", "requirment", ""]) + lines[k][cut:]
            mutated = "\n".join(lines)
            assert analysis.diagnostics(mutated, "x.rv")[0] == _checked_whole(mutated), mutated

    check()


@pytest_lsp.fixture(config=ClientServerConfig(server_command=[sys.executable, "-m", "rvmon", "lsp"]))
async def bare_client(lsp_client: LanguageClient):
    yield


@pytest.mark.asyncio
async def test_the_server_asks_for_whole_texts_so_its_copy_never_drifts_from_the_editors(bare_client: LanguageClient):
    """A review found pygls's incremental edits (applied by str.splitlines) turning a text with a U+2028 into another:
    the server asks for full sync, and a byte-order mark does not shift line 1's positions."""
    result = await bare_client.initialize_session(types.InitializeParams(capabilities=types.ClientCapabilities()))
    sync = result.capabilities.text_document_sync
    assert (sync.change if hasattr(sync, "change") else sync) == types.TextDocumentSyncKind.Full
    bom = "\ufeff" + TEXT.replace("version 1.0", "versoin 1.0")
    (diagnostic,) = await open_document(bare_client, bom, "file:///work/bom.rv")
    row = bom.split("\n")[diagnostic.range.start.line]
    assert row[diagnostic.range.start.character :].startswith("versoin"), (row, diagnostic.range)
    await bare_client.shutdown_session()


def test_unicode_spaces_before_the_header_are_the_error_rvmon_check_says():
    from rvmon.lsp import analysis

    for space in ("\xa0", "\u3000", "  \xa0  "):
        text = space + "\n" + TEXT
        assert analysis.diagnostics(text, "x.rv")[0] == _checked_whole(text) != []


def test_a_rename_reaches_the_ids_inside_a_quoted_formula():
    """From a review: the edits covered ID tokens only, so 'formula \\"... inconsistent(SR-1)\\"' kept the old id."""
    from rvmon.lsp import analysis

    text = TEXT.replace("SR-1 may be inconsistent for at most 200 ms", 'formula "historically[0 s, 1 s] not inconsistent(SR-1)"')
    line = text.split("\n").index(next(row for row in text.split("\n") if row.startswith("requirement SR-1"))) + 1
    edits = analysis.rename(text, line, len("requirement ") + 1, "SR-10")
    lines = text.split("\n")
    for t in sorted(edits, key=lambda t: (t.line, -t.column)):
        row = lines[t.line - 1]
        lines[t.line - 1] = row[: t.column - 1] + "SR-10" + row[t.end_column - 1 :]
    renamed = "\n".join(lines)
    assert "inconsistent(SR-10)" in renamed and _checked_whole(renamed) == []
