"""The language server: rvmon.lsp.analysis behind the protocol (pygls), over stdio.

Diagnostics on open and on every change (the messages and positions of
``rvmon check``), hover, completion, go to definition, find references,
rename of a hazard or requirement id, document symbols and formatting
(``rvmon fmt``). Positions are converted between the protocol's 0-based
lines and columns and rvmon's 1-based ones.
"""

from __future__ import annotations

import logging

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


class _NoTraceForRefusals(logging.Filter):
    """pygls logs a failed request with its traceback; a refusal is an answer, not a failure of the server."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.exc_info and isinstance(record.exc_info[1], FormattingRefused))


_REFUSALS = _NoTraceForRefusals()


def _range(line: int, column: int, width: int = 1) -> types.Range:
    start = types.Position(line=max(line - 1, 0), character=max(column - 1, 0))
    return types.Range(start=start, end=types.Position(line=start.line, character=start.character + max(width, 1)))


def _token_range(token: analysis.Token) -> types.Range:
    return _range(token.line, token.column, token.end_column - token.column)


def build() -> LanguageServer:
    import rvmon

    server = LanguageServer("rvmon", rvmon.__version__)
    logging.getLogger("pygls.protocol.json_rpc").addFilter(_REFUSALS)  # where pygls logs a failed request (once)

    def publish(uri: str) -> None:
        document = server.workspace.get_text_document(uri)
        found, _ = analysis.diagnostics(document.source, document.path or uri)
        items = [
            types.Diagnostic(
                range=_range(d.line, d.column, d.width),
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

    def text(params) -> str:
        return server.workspace.get_text_document(params.text_document.uri).source

    @server.feature(types.TEXT_DOCUMENT_HOVER)
    def hover(params: types.HoverParams) -> types.Hover | None:
        found = analysis.hover(text(params), params.position.line + 1, params.position.character + 1)
        if found is None:
            return None
        return types.Hover(contents=types.MarkupContent(kind=types.MarkupKind.Markdown, value=found))

    @server.feature(types.TEXT_DOCUMENT_COMPLETION, types.CompletionOptions(trigger_characters=[" "]))
    def completion(params: types.CompletionParams) -> types.CompletionList:
        words = analysis.completions(text(params), params.position.line + 1, params.position.character + 1)
        return types.CompletionList(is_incomplete=False, items=[types.CompletionItem(label=w) for w in words])

    @server.feature(types.TEXT_DOCUMENT_DEFINITION)
    def definition(params: types.DefinitionParams) -> types.Location | None:
        found = analysis.definition(text(params), params.position.line + 1, params.position.character + 1)
        return None if found is None else types.Location(uri=params.text_document.uri, range=_token_range(found))

    @server.feature(types.TEXT_DOCUMENT_REFERENCES)
    def references(params: types.ReferenceParams) -> list[types.Location]:
        found = analysis.references(text(params), params.position.line + 1, params.position.character + 1)
        return [types.Location(uri=params.text_document.uri, range=_token_range(t)) for t in found]

    @server.feature(types.TEXT_DOCUMENT_RENAME)
    def rename(params: types.RenameParams) -> types.WorkspaceEdit | None:
        found = analysis.rename(text(params), params.position.line + 1, params.position.character + 1, params.new_name)
        if not found:
            return None
        edits = [types.TextEdit(range=_token_range(t), new_text=params.new_name) for t in found]
        return types.WorkspaceEdit(changes={params.text_document.uri: edits})

    @server.feature(types.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    def symbols(params: types.DocumentSymbolParams) -> list[types.DocumentSymbol]:
        kinds = {"hazard": types.SymbolKind.Constant, "requirement": types.SymbolKind.Function}
        out = []
        for name, kind, first, last in analysis.symbols(text(params)):
            whole = types.Range(start=types.Position(line=first - 1, character=0), end=types.Position(line=last, character=0))
            out.append(
                types.DocumentSymbol(name=name, kind=kinds.get(kind, types.SymbolKind.Namespace), range=whole, selection_range=whole)
            )
        return out

    @server.feature(types.TEXT_DOCUMENT_FORMATTING)
    def formatting(params: types.DocumentFormattingParams) -> list[types.TextEdit]:
        from rvmon.diagnostics import SpecError
        from rvmon.dsl.fmt import format_spec

        document = server.workspace.get_text_document(params.text_document.uri)
        source = document.source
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
        end = types.Position(line=len(source.splitlines()) + 1, character=0)
        return [types.TextEdit(range=types.Range(start=types.Position(line=0, character=0), end=end), new_text=formatted)]

    return server


def serve(args=None) -> int:
    """``rvmon lsp``: serve on standard input and output until the client exits (framing: rvmon.lsp.framing)."""
    import sys

    from rvmon.lsp.framing import serve_stdio

    return serve_stdio(build(), sys.stdin.buffer, sys.stdout.buffer)
