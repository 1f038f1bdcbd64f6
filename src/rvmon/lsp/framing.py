"""The base protocol of ``rvmon lsp`` on stdio: strict headers, bounded bodies, clean ends.

pygls's own stdio loop skips header lines it does not understand and then waits
for a Content-Length that may never come, reading the next body as a header:
the server no longer answers anything. Here a header block must carry one
decimal Content-Length of at most ``MAX_BODY`` bytes. When the framing is
lost (no or a bad Content-Length, an oversized header) the server answers
with a JSON-RPC parse error, says why on stderr in one line and exits 1; a
body that is not JSON is answered with a parse error and serving goes on.
Input that ends inside a message exits 1 with one line; at a message
boundary it is the normal end.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import re
import sys
from typing import BinaryIO

from pygls.exceptions import JsonRpcException
from pygls.io_ import StdoutWriter

MAX_BODY = 64 * 1024 * 1024
MAX_HEADER_LINE = 8192
MAX_HEADERS = 32
PARSE_ERROR = -32700
INVALID_REQUEST = -32600

_DECIMAL = re.compile(rb"[0-9]+")
logger = logging.getLogger(__name__)


class FramingError(Exception):
    """The input broke the base protocol; ``reply`` is False when the input has ended (no one to answer)."""

    def __init__(self, message: str, *, reply: bool = True):
        super().__init__(message)
        self.reply = reply


def _shown(data: bytes) -> str:
    return repr(data[:40].decode("utf-8", "replace")) + ("..." if len(data) > 40 else "")


def _content_length(value: bytes) -> int:
    value = value.strip()
    if not _DECIMAL.fullmatch(value):
        raise FramingError(f"Content-Length {_shown(value)} is not a decimal number of bytes")
    if len(value.lstrip(b"0")) > len(str(MAX_BODY)) or int(value) > MAX_BODY:
        raise FramingError(f"Content-Length {_shown(value)} is more than the {MAX_BODY} bytes allowed")
    return int(value)


def _header_line(stream: BinaryIO) -> bytes | None:
    """One header line without its line end; None at the end of input."""
    line = stream.readline(MAX_HEADER_LINE + 1)
    if line.endswith(b"\n"):
        return line[:-1].removesuffix(b"\r")
    if len(line) > MAX_HEADER_LINE:
        raise FramingError(f"a header line is longer than {MAX_HEADER_LINE} bytes")
    if line:
        raise FramingError("the input ended inside a message header", reply=False)
    return None


def read_headers(stream: BinaryIO) -> int | None:
    """The Content-Length of the next header block; None when the input ends before it."""
    length = None
    for count in range(MAX_HEADERS + 1):
        line = _header_line(stream)
        if line is None:
            if count:
                raise FramingError("the input ended inside a message header", reply=False)
            return None
        if not line:
            if length is None:
                raise FramingError("a message header without Content-Length")
            return length
        name, colon, value = line.partition(b":")
        if not colon:
            raise FramingError(f"a header line {_shown(line)} is not 'Name: value'")
        if name.strip().lower() == b"content-length":
            if length is not None:
                raise FramingError("a message header with two Content-Length fields")
            length = _content_length(value)
    raise FramingError(f"a message header of more than {MAX_HEADERS} lines")


def read_message(stream: BinaryIO) -> bytes | None:
    """The next message body; None at a clean end of input."""
    length = read_headers(stream)
    if length is None:
        return None
    body = stream.read(length) if length else b""
    if len(body) < length:
        raise FramingError(f"the input ended inside a message body ({len(body)} of {length} bytes)", reply=False)
    return body


def reply_error(writer, msg_id, code: int, message: str) -> None:
    """A JSON-RPC error response, with ``"id": null`` when the request's id is unknown."""
    body = json.dumps({"jsonrpc": "2.0", "id": msg_id, "error": {"code": code, "message": message}}).encode()
    writer.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)


def _structured(server, raw):
    """The pygls message of a parsed body, or None once what is wrong with it has been answered."""
    writer = server.protocol.writer
    msg_id = raw.get("id") if isinstance(raw, dict) and isinstance(raw.get("id"), int | str) else None
    try:
        message = server.protocol.structure_message(raw) if isinstance(raw, dict) else raw
    except JsonRpcException as error:
        if isinstance(raw, dict) and "id" in raw:
            reply_error(writer, msg_id, error.code, error.message)
        else:  # a notification gets no response: as pygls, reported to the user
            server.report_server_error(error, JsonRpcException)
        return None
    if not hasattr(message, "jsonrpc"):
        reply_error(writer, msg_id, INVALID_REQUEST, "Invalid Request: not a JSON-RPC 2.0 message")
        return None
    return message


def dispatch(server, body: bytes) -> None:
    """Parse one body and hand it to pygls; what pygls cannot take is answered, not dropped."""
    try:
        raw = json.loads(body)
    except (ValueError, RecursionError) as error:  # not UTF-8, not JSON, or nested beyond the parser
        reply_error(server.protocol.writer, None, PARSE_ERROR, f"Parse error: {error}")
        return
    if (message := _structured(server, raw)) is None:
        return
    try:
        server.protocol.handle_message(message)
    except Exception as error:  # as pygls's loop: reported, serving goes on
        logger.exception("Unable to handle message")
        server.report_server_error(error, JsonRpcException)


async def _loop(server, stdin: BinaryIO) -> None:
    loop = asyncio.get_running_loop()
    while (body := await loop.run_in_executor(server.thread_pool, read_message, stdin)) is not None:
        dispatch(server, body)


def serve_stdio(server, stdin: BinaryIO, stdout: BinaryIO) -> int:
    """Serve until the input ends or the client sends exit; the exit status."""
    writer = StdoutWriter(stdout)
    server.protocol.set_writer(writer)
    try:
        asyncio.run(_loop(server, stdin))
    except FramingError as error:
        if error.reply:
            with contextlib.suppress(OSError):  # the client may be gone already
                reply_error(writer, None, PARSE_ERROR, f"Parse error: {error}")
        print(f"rvmon lsp: {error}; stopping", file=sys.stderr)
        return 1
    except SystemExit as done:  # the exit notification (pygls: 0 after shutdown, 1 without)
        return done.code if isinstance(done.code, int) else 0
    except BrokenPipeError:
        print("rvmon lsp: the client closed the connection; stopping", file=sys.stderr)
        return 1
    finally:
        server.shutdown()
    return 0
