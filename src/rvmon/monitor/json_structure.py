"""The shape a JSON Lines event may have beyond its fields: nested at most 64 levels, each key once.

msgspec reads a line by its fields. A key given twice in one object would be
taken at its last value, silently (RFC 8259 leaves the meaning of such a text
open; I-JSON, RFC 7493, forbids it), so the monitor and any other reader of
the same log could see different objects; and a value nested thousands of
levels deep would exhaust the interpreter's recursion at a depth that depends
on the caller's stack. rvmon rejects both, by a rule that depends on the line
alone, whichever engine reads it:

* a line nested more than :data:`MAX_DEPTH` levels deep (an event needs
  three: the event, its ``objects`` array, an object) is rejected, at the byte
  that opens the level too many;
* a line with a key given twice in one object (keys compared after their
  escapes are decoded: ``"x"`` and ``"\\u0078"`` are one key) is rejected,
  naming the key and the bytes where it starts both times.

:func:`structure_problem` is the definition, for a line msgspec has
decoded (a line too deep for msgspec's own recursion gets :func:`too_deep`).
The compiled ``plain_structure`` (``runtime/rvmon_rt.c``) answers "surely neither" for
the common line (no backslash, at most 512 keys open at once) and leaves every
other line to the definition, which counts brackets (a line with at most 64 in
all cannot nest deeper), measures the depth with its strings left out when
there are more, and lets :mod:`json`'s decoder report the keys of each object;
only a line that is refused is walked token by token, to say where.
"""

from __future__ import annotations

import json
import re
from itertools import accumulate

#: The deepest nesting a line may have (the event object counts as level 1).
MAX_DEPTH = 64

#: A JSON string (escapes included) or a structural character; numbers and literals hold neither.
_TOKEN = re.compile(rb'"(?:[^"\\]|\\.)*"|[\[\]{},]')


def structure_problem(line: bytes | str) -> str | None:
    """Why a line that msgspec decoded is refused for its structure (too deep, a key twice), or None.

    Byte positions count from 1. For a line msgspec could not read for its depth, see :func:`too_deep`.
    """
    raw = _utf8(line)
    if raw.count(b"{") + raw.count(b"[") > MAX_DEPTH and _depth(raw) > MAX_DEPTH:
        return too_deep(raw)
    try:
        doubled = _has_duplicate_keys(raw)
    except (ValueError, RecursionError):  # a line json cannot read: the walk alone decides
        doubled = None
    if doubled is False:
        return None
    duplicate = _first_duplicate(raw)
    if duplicate is None:
        if doubled is None:
            return None
        return "invalid JSON: a key is given twice in one object; give each key once"  # json saw one the walk cannot place
    key, first, second = duplicate
    return f"invalid JSON: key {key!r} given twice in one object (bytes {first} and {second}); give each key once"


def too_deep(line: bytes | str) -> str:
    """The refusal of a line nested too deeply, at the bracket that opens the level too many.

    The walk stops there, so a line whose text goes wrong after that point costs no more than its valid start.
    """
    raw = _utf8(line)
    depth = 0
    for token in _TOKEN.finditer(raw):
        char = raw[token.start()]
        if char in b"[{":
            depth += 1
            if depth > MAX_DEPTH:
                return f"invalid JSON: nested more than {MAX_DEPTH} levels deep (byte {token.start() + 1} opens level {MAX_DEPTH + 1})"
        elif char in b"]}":
            depth -= 1
    return f"invalid JSON: nested too deeply to be read (more than {MAX_DEPTH} levels are refused)"


def _utf8(line: bytes | str) -> bytes:
    return line if line.__class__ is bytes else line.encode("utf-8", "surrogatepass")


_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')
_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")
_STEP = {ord("["): 1, ord("{"): 1, ord("]"): -1, ord("}"): -1}


def _depth(raw: bytes) -> int:
    """The deepest nesting of a JSON text, its strings left out (C-level passes: no loop per byte here)."""
    brackets = _STRING.sub(b"", raw).translate(None, _NOT_BRACKETS)
    return max(accumulate(map(_STEP.__getitem__, brackets)), default=0)


def _has_duplicate_keys(raw: bytes) -> bool:
    """Whether some object gives a key twice, by json's own decoder (keys compared decoded)."""
    found: list[bool] = []

    def pairs(items: list[tuple[str, object]]) -> None:
        if not found and len({key for key, _ in items}) < len(items):
            found.append(True)

    json.loads(raw, object_pairs_hook=pairs)
    return bool(found)


def _first_duplicate(raw: bytes) -> tuple[str, int, int] | None:
    """(key, byte of its first quote, byte of its second) of the first key repeated in its object, in text order."""
    frames: list[dict[str, int] | None] = []  # per open container: its keys and where each starts, None for an array
    expect_key = False
    for token in _TOKEN.finditer(raw):
        text, start = token.group(), token.start()
        if text[:1] == b'"':
            if expect_key and frames and (keys := frames[-1]) is not None:
                try:
                    key = json.loads(text)
                except ValueError:  # not UTF-8 (a str line with a lone surrogate): compared as written
                    key = text.decode("utf-8", "replace")
                if key in keys:
                    return key, keys[key] + 1, start + 1
                keys[key] = start
            expect_key = False
        elif text in (b"{", b"["):
            frames.append({} if text == b"{" else None)
            expect_key = text == b"{"
        elif text in (b"}", b"]"):
            if frames:
                frames.pop()
            expect_key = False
        else:  # a comma: a key follows in an object
            expect_key = bool(frames) and frames[-1] is not None
    return None
