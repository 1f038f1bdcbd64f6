"""rvmon lsp on raw bytes: a broken header is answered or ends the server, never wedges it."""

from __future__ import annotations

import io
import json
import queue
import subprocess
import sys
import threading

import pytest

from rvmon.lsp import framing

TIMEOUT = 5.0


def frame(message: dict) -> bytes:
    body = json.dumps(message).encode()
    return b"Content-Length: %d\r\n\r\n" % len(body) + body


INITIALIZE = frame({"jsonrpc": "2.0", "id": 1, "method": "initialize", "params": {"capabilities": {}}})
SHUTDOWN = frame({"jsonrpc": "2.0", "id": 2, "method": "shutdown"})
EXIT = frame({"jsonrpc": "2.0", "method": "exit"})


class Server:
    """``rvmon lsp`` as a subprocess: raw bytes in, framed replies out (read by a thread, waited for with a timeout)."""

    def __init__(self):
        command = [sys.executable, "-m", "rvmon", "lsp"]
        self.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.replies: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        while (body := framing.read_message(self.process.stdout)) is not None:
            self.replies.put(json.loads(body))

    def send(self, data: bytes) -> None:
        self.process.stdin.write(data)
        self.process.stdin.flush()

    def reply(self, msg_id) -> dict:
        """The next response with this id (notifications such as window/logMessage skipped)."""
        while True:
            message = self.replies.get(timeout=TIMEOUT)
            if "method" not in message and message.get("id") == msg_id:
                return message

    def ended(self) -> tuple[int, str]:
        code = self.process.wait(timeout=TIMEOUT)
        return code, self.process.stderr.read().decode()

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        for stream in (self.process.stdin, self.process.stdout, self.process.stderr):
            stream.close()


@pytest.fixture
def server():
    started = Server()
    started.send(INITIALIZE)
    assert "capabilities" in started.reply(1)["result"]
    yield started
    started.stop()


BROKEN_HEADERS = {
    "no Content-Length": b"Content-Type: x\r\n\r\n{}",
    "not a number": b"Content-Length: abc\r\n\r\n{}",
    "negative": b"Content-Length: -5\r\n\r\n{}",
    "beyond 64 MiB": b"Content-Length: %d\r\n\r\n{}" % (framing.MAX_BODY + 1),
    "beyond memory": b"Content-Length: 999999999999999\r\n\r\n{}",
    "not a header": b"{}\r\n\r\n",
}


@pytest.mark.parametrize("header", sorted(BROKEN_HEADERS))
def test_a_broken_header_gets_a_parse_error_and_a_one_line_exit(server, header):
    server.send(BROKEN_HEADERS[header] + SHUTDOWN)  # stdin stays open: only the server can end this
    error = server.reply(None)["error"]
    assert error["code"] == -32700
    code, stderr = server.ended()
    assert code == 1 and stderr.startswith("rvmon lsp: ") and stderr.count("\n") == 1 and "Traceback" not in stderr


def test_a_body_that_is_not_json_gets_a_parse_error_and_serving_goes_on(server):
    server.send(b"Content-Length: 3\r\n\r\n{x}")
    assert server.reply(None)["error"]["code"] == -32700
    server.send(frame({"jsonrpc": "2.0", "id": 3, "method": "rvmon/unknown", "params": {}}) + frame({"id": 4}))
    assert server.reply(3)["error"]["code"] == -32601  # pygls's own answer
    assert server.reply(4)["error"]["code"] == -32600  # JSON, but not JSON-RPC 2.0
    server.send(SHUTDOWN)
    assert server.reply(2)["result"] is None
    server.send(EXIT)
    code, stderr = server.ended()
    assert code == 0 and "Traceback" not in stderr


def test_stdin_closing_inside_a_body_exits_with_one_line(server):
    server.send(b'Content-Length: 100\r\n\r\n{"jsonrpc"')
    server.process.stdin.close()
    code, stderr = server.ended()
    assert code == 1 and stderr == "rvmon lsp: the input ended inside a message body (10 of 100 bytes); stopping\n"


def test_stdin_closing_between_messages_is_the_normal_end(server):
    server.process.stdin.close()
    assert server.ended() == (0, "")


class Unreadable(io.BytesIO):
    def read(self, size=-1):
        raise AssertionError("the body of an oversized message was read")


def test_an_oversized_body_is_refused_before_it_is_read():
    stream = Unreadable(b"Content-Length: %d\r\n\r\n" % (framing.MAX_BODY + 1))
    with pytest.raises(framing.FramingError, match="more than the 67108864 bytes allowed"):
        framing.read_message(stream)


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (b"Content-Length: 2\r\nContent-Type: application/vscode-jsonrpc; charset=utf-8\r\n\r\n{}", b"{}"),
        (b"content-length:2\n\n{}", b"{}"),
        (b"Content-Length: 0\r\n\r\n", b""),
        (b"", None),
    ],
)
def test_well_formed_headers_are_read(data, expected):
    assert framing.read_message(io.BytesIO(data)) == expected


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        (b"Content-Length: 2\r\nContent-Length: 3\r\n\r\n{}", "two Content-Length"),
        (b"X: " + b"y" * framing.MAX_HEADER_LINE + b"\r\n\r\n", "longer than"),
        (b"X: y\r\n" * (framing.MAX_HEADERS + 1), "more than 32 lines"),
        (b"Content-Length: 2\r\n", "ended inside a message header"),
        (b"Content-Length: +2\r\n\r\n{}", "not a decimal number"),
        (b"Content-Length: " + b"9" * 5000 + b"\r\n\r\n", "more than the"),
    ],
)
def test_broken_headers_are_refused(data, needle):
    with pytest.raises(framing.FramingError, match=needle):
        framing.read_message(io.BytesIO(data))
