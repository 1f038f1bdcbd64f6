"""The language server: rvmon.lsp.analysis behind the protocol (pygls), over stdio.

Diagnostics on open and on every change (the messages and positions of
``rvmon check``), hover, completion, go to definition, find references,
rename of a hazard or requirement id (prepared and validated), document
symbols and formatting (``rvmon fmt``). Positions are converted between the
protocol's 0-based lines and characters, counted in the position encoding
negotiated with the client (UTF-16 unless the client offers UTF-8 or UTF-32
first), and rvmon's 1-based lines and columns, counted in code points. A line
ends at ``\n``, ``\r\n`` or ``\r``, the protocol's definition and rvmon's.
"""

from __future__ import annotations

import logging
import re

from lsprotocol import types
from pygls.exceptions import JsonRpcException
from pygls.lsp.server import LanguageServer

from rvmon.lsp import analysis

#: LSP's RequestFailed: the request was valid but could not be carried out.
REQUEST_FAILED = -32803


class FormattingRefused(JsonRpcException):
    """The error response to a formatting request for a text that does not parse (data: rvmon's located report)."""

    CODE = REQUEST_FAILED

    def __init__(self, message: str, report: str):
        super().__init__(message=message, code=REQUEST_FAILED, data={"report": report})


class RenameRefused(JsonRpcException):
    """The error response to a rename (or its preparation) that would not give a spec that checks, saying why."""

    CODE = REQUEST_FAILED

    def __init__(self, message: str):
        super().__init__(message=message, code=REQUEST_FAILED)


class _NoTraceForRefusals(logging.Filter):
    """pygls logs a failed request with its traceback; a refusal is an answer, not a failure of the server."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.exc_info and isinstance(record.exc_info[1], (FormattingRefused, RenameRefused)))


_REFUSALS = _NoTraceForRefusals()
_LINE_BREAK = re.compile(r"\r\n|\r|\n")


class _Positions:
    """Positions in one text, between rvmon's 1-based line and code-point column and the client's units."""

    def __init__(self, source: str, codec):
        self.lines = _LINE_BREAK.split(source)
        self.codec = codec
        self.bom = 1 if source.startswith("\ufeff") else 0  # in the client's text; rvmon drops it (normalise)

    def position(self, line: int, column: int) -> types.Position:
        character = max(column - 1, 0) + (self.bom if line == 1 else 0)
        return self.codec.position_to_client_units(self.lines, types.Position(line=max(line - 1, 0), character=character))

    def range(self, line: int, column: int, width: int = 1) -> types.Range:
        return types.Range(start=self.position(line, column), end=self.position(line, column + max(width, 1)))

    def token(self, token: analysis.Token) -> types.Range:
        return self.range(token.line, token.column, token.end_column - token.column)

    def cursor(self, position: types.Position) -> tuple[int, int]:
        """The client's position as rvmon's (line, column)."""
        found = self.codec.position_from_client_units(self.lines, position)
        return found.line + 1, max(found.character + 1 - (self.bom if found.line == 0 else 0), 1)

    def end(self) -> types.Position:
        """The end of the text: after the last character of its last line."""
        return self.codec.position_to_client_units(
            self.lines, types.Position(line=len(self.lines) - 1, character=len(self.lines[-1]))
        )


def build() -> LanguageServer:
    import rvmon

    # Full sync: the client sends the whole text with each change. pygls applies incremental edits by Python's
    # splitlines, which also ends lines at U+2028, NEL, FF and U+001C-U+001E, so its copy of a text holding one
    # drifts from the editor's: diagnostics of another text, and a formatting edit that writes it back.
    server = LanguageServer("rvmon", rvmon.__version__, text_document_sync_kind=types.TextDocumentSyncKind.Full)
    logging.getLogger("pygls.protocol.json_rpc").addFilter(_REFUSALS)  # where pygls logs a failed request (once)

    def opened(uri: str) -> tuple[str, _Positions]:
        source = server.workspace.get_text_document(uri).source
        return source, _Positions(source, server.workspace.position_codec)

    def publish(uri: str) -> None:
        document = server.workspace.get_text_document(uri)
        source, where = opened(uri)
        found, _ = analysis.diagnostics(source, document.path or uri)
        items = [
            types.Diagnostic(
                range=where.range(d.line, d.column, d.width),
                message=d.message + (f"\nexpected: {d.expected}" if d.expected else ""),
                severity=types.DiagnosticSeverity.Warning if d.severity == "warning" else types.DiagnosticSeverity.Error,
                source="rvmon",
            )
            for d in found
        ]
        server.text_document_publish_diagnostics(types.PublishDiagnosticsParams(uri=uri, diagnostics=items, version=document.version))

    @server.feature(types.TEXT_DOCUMENT_DID_OPEN)
    def did_open(params: types.DidOpenTextDocumentParams) -> None:
        publish(params.text_document.uri)

    @server.feature(types.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(params: types.DidChangeTextDocumentParams) -> None:
        publish(params.text_document.uri)

    def at_cursor(params) -> tuple[str, _Positions, int, int]:
        source, where = opened(params.text_document.uri)
        return source, where, *where.cursor(params.position)

    @server.feature(types.TEXT_DOCUMENT_HOVER)
    def hover(params: types.HoverParams) -> types.Hover | None:
        source, _, line, column = at_cursor(params)
        found = analysis.hover(source, line, column)
        if found is None:
            return None
        return types.Hover(contents=types.MarkupContent(kind=types.MarkupKind.Markdown, value=found))

    @server.feature(types.TEXT_DOCUMENT_COMPLETION, types.CompletionOptions(trigger_characters=[" "]))
    def completion(params: types.CompletionParams) -> types.CompletionList:
        source, _, line, column = at_cursor(params)
        words = analysis.completions(source, line, column)
        return types.CompletionList(is_incomplete=False, items=[types.CompletionItem(label=w) for w in words])

    @server.feature(types.TEXT_DOCUMENT_DEFINITION)
    def definition(params: types.DefinitionParams) -> types.Location | None:
        source, where, line, column = at_cursor(params)
        found = analysis.definition(source, line, column)
        return None if found is None else types.Location(uri=params.text_document.uri, range=where.token(found))

    @server.feature(types.TEXT_DOCUMENT_REFERENCES)
    def references(params: types.ReferenceParams) -> list[types.Location]:
        source, where, line, column = at_cursor(params)
        found = analysis.references(source, line, column, include_declaration=params.context.include_declaration)
        return [types.Location(uri=params.text_document.uri, range=where.token(t)) for t in found]

    @server.feature(types.TEXT_DOCUMENT_PREPARE_RENAME)
    def prepare_rename(params: types.PrepareRenameParams) -> types.PrepareRenamePlaceholder:
        source, where, line, column = at_cursor(params)
        try:
            token = analysis.prepare_rename(source, line, column)
        except analysis.CannotRename as refusal:
            raise RenameRefused(str(refusal)) from None
        return types.PrepareRenamePlaceholder(range=where.token(token), placeholder=token.text)

    @server.feature(types.TEXT_DOCUMENT_RENAME)
    def rename(params: types.RenameParams) -> types.WorkspaceEdit:
        source, where, line, column = at_cursor(params)
        try:
            found = analysis.rename(source, line, column, params.new_name)
        except analysis.CannotRename as refusal:
            raise RenameRefused(str(refusal)) from None
        edits = [types.TextEdit(range=where.token(t), new_text=params.new_name) for t in found]
        return types.WorkspaceEdit(changes={params.text_document.uri: edits})

    @server.feature(types.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    def symbols(params: types.DocumentSymbolParams) -> list[types.DocumentSymbol]:
        kinds = {"hazard": types.SymbolKind.Constant, "requirement": types.SymbolKind.Function}
        source, where = opened(params.text_document.uri)
        out = []
        for name, kind, first, last in analysis.symbols(source):
            end = where.position(last, len(where.lines[last - 1]) + 1 if last <= len(where.lines) else 1)
            whole = types.Range(start=types.Position(line=first - 1, character=0), end=end)
            out.append(
                types.DocumentSymbol(name=name, kind=kinds.get(kind, types.SymbolKind.Namespace), range=whole, selection_range=whole)
            )
        return out

    @server.feature(types.TEXT_DOCUMENT_FORMATTING)
    def formatting(params: types.DocumentFormattingParams) -> list[types.TextEdit]:
        from rvmon.diagnostics import SpecError
        from rvmon.dsl.fmt import format_spec

        document = server.workspace.get_text_document(params.text_document.uri)
        source, where = opened(params.text_document.uri)
        try:
            formatted = format_spec(source, document.path or params.text_document.uri)
        except SpecError as error:  # refused, saying why: never an edit of a text that does not parse, nor a silent null
            first = error.diagnostics[0]
            said = f"rvmon fmt: not formatted, the spec does not parse: {error.path}:{first.line}:{first.column}: {first.message}"
            if first.expected:
                said += f"; expected: {first.expected}"
            server.window_show_message(types.ShowMessageParams(type=types.MessageType.Warning, message=said))
            raise FormattingRefused(said, error.render()) from None
        if formatted == source:
            return []
        # the whole document, from its start to the end of its last line (never past it)
        return [types.TextEdit(range=types.Range(start=types.Position(line=0, character=0), end=where.end()), new_text=formatted)]

    return server


def serve(args=None) -> int:
    """``rvmon lsp``: serve on standard input and output until the client exits (framing: rvmon.lsp.framing)."""
    import sys

    from rvmon.lsp.framing import serve_stdio

    return serve_stdio(build(), sys.stdin.buffer, sys.stdout.buffer)
