"""Spec text -> AST.

The grammar lives in ``grammar.lark`` beside this module; a lark ``Transformer``
turns the parse tree into the typed nodes of :mod:`rvmon.dsl.ast`. Parse errors
are translated into :class:`~rvmon.dsl.diagnostics.Diagnostic` objects that say,
in the words of the language, what was found and what was expected.
"""

from __future__ import annotations

import difflib
import json
import re
from functools import cache
from importlib import resources

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken, VisitError

from rvmon.dsl import ast
from rvmon.dsl.diagnostics import Diagnostic, SpecError

#: Human names for the grammar's named terminals, used in "expected ..." hints.
_TERMINAL_NAMES = {
    "STRING": 'a quoted text such as "Model car"',
    "VERSION": "a version number such as 1.0",
    "NUMBER": "a number",
    "UNIT": "a unit (m, cm, mm, s, ms, m/s, km/h, m/s^2, deg, rad)",
    "ASIL": "an ASIL: QM, A, B, C or D",
    "ID": "an identifier such as H-01 or SR-1",
    "NAME": "a lower-case name such as camera",
    "$END": "the end of the file",
}

_WORD = re.compile(r"[A-Za-z0-9_'\-./^%]+|\S")


@cache
def _parser() -> Lark:
    grammar = resources.files("rvmon.dsl").joinpath("grammar.lark").read_text(encoding="utf-8")
    return Lark(grammar, parser="lalr", lexer="contextual", propagate_positions=True)


def _count(token: Token) -> int | None:
    """A whole, non-negative count; None (reported by the checker) otherwise."""
    value = float(token)
    return int(value) if value.is_integer() and value >= 0 else None


def _pos(meta_or_token) -> ast.Pos:
    return ast.Pos(meta_or_token.line, meta_or_token.column, meta_or_token.end_line, meta_or_token.end_column)


def _string(token: Token) -> str:
    # The STRING terminal is a JSON-compatible string literal: decode it as data.
    return json.loads(str(token))


@v_args(meta=True)
class _ToAst(Transformer):
    """Build :mod:`rvmon.dsl.ast` nodes; one method per rule or alias."""

    def start(self, meta, items):
        return ast.SpecFile(header=items[0], sections=tuple(items[1:]))

    def header(self, meta, items):
        name, version = items
        return ast.Header(_string(name), str(version), _pos(meta))

    def quantity(self, meta, items):
        number, unit = items
        return ast.Quantity(float(number), str(unit), f"{number} {unit}", _pos(meta), _pos(unit))

    # vehicle ---------------------------------------------------------------
    def vehicle(self, meta, items):
        return ast.Vehicle(_string(items[0]), tuple(items[1:]), _pos(meta))

    def _prop(key):  # noqa: N805 - builds a rule method
        def method(self, meta, items):
            return ast.VehicleProp(key, items[0], _pos(meta))

        return method

    length = _prop("length")
    width = _prop("width")
    wheelbase = _prop("wheelbase")
    front_overhang = _prop("front_overhang")
    reaction_time = _prop("reaction_time")
    max_deceleration = _prop("max_deceleration")
    del _prop

    # sources ---------------------------------------------------------------
    def sources(self, meta, items):
        return ast.Sources(tuple(items), _pos(meta))

    def object_source(self, meta, items):
        name, stale = items
        return ast.SourceDecl(str(name), "objects", stale, _pos(meta))

    def ego_source(self, meta, items):
        return ast.SourceDecl("ego", "ego", items[0], _pos(meta))

    # safe zone -------------------------------------------------------------
    def safe_zone(self, meta, items):
        return ast.SafeZone(tuple(items), _pos(meta))

    def clear_zone(self, meta, items):
        return ast.ZoneDecl("clear", items[0], items[1], _pos(meta))

    def focus_zone(self, meta, items):
        return ast.ZoneDecl("focus", items[0], items[1], _pos(meta))

    # classes ---------------------------------------------------------------
    def classes(self, meta, items):
        return ast.Classes(tuple(items), _pos(meta))

    def synonym(self, meta, items):
        return ast.Synonym(tuple(_string(t) for t in items), tuple(_pos(t) for t in items), _pos(meta))

    # hazards ---------------------------------------------------------------
    def hazard(self, meta, items):
        hid, title, asil, *clauses = items
        return ast.Hazard(str(hid), _string(title), str(asil), tuple(clauses), _pos(meta), _pos(hid))

    def class_equal(self, meta, items):
        return ast.ClassEqual(_pos(meta))

    def attribute(self, meta, items):
        return str(items[0])

    def tolerance(self, meta, items):
        attribute, limit = items
        return ast.Tolerance(attribute, limit, _pos(meta))

    def confidence_floor(self, meta, items):
        return ast.ConfidenceFloor(float(items[0]), str(items[0]), _pos(meta), _pos(items[0]))

    # requirements ----------------------------------------------------------
    def requirement(self, meta, items):
        rid, title, *rest = items
        mitigates = rest[0] if len(rest) == 2 else ()
        body = rest[-1]
        if len(body) == 2:  # the consistency sentence: (subject, sources)
            subject, sources = body
            return ast.Requirement(str(rid), _string(title), mitigates, subject, sources, _pos(meta), _pos(rid))
        scope, clause, semantics = body
        name, where = semantics if semantics else ("points", None)
        return ast.TemporalRequirement(str(rid), _string(title), mitigates, scope, clause, _pos(meta), _pos(rid), name, where)

    # temporal requirements ---------------------------------------------------
    def temporal_sentence(self, meta, items):
        scope = items[0] if isinstance(items[0], ast.Scope) else None
        clause = next(i for i in items if isinstance(i, ast.TemporalClause))
        semantics = next((i for i in items if isinstance(i, tuple)), None)
        return scope, clause, semantics

    def time_semantics(self, meta, items):
        return (str(items[0]), _pos(meta))

    def scope(self, meta, items):
        signal, comparison, quantity = items
        return ast.Scope(signal, comparison, quantity, _pos(meta))

    def ego_signal(self, meta, items):
        return "_".join(str(t) for t in items)

    def comparison(self, meta, items):
        return str(items[0])

    def verdict_word(self, meta, items):
        return {"inconsistent": "inconsistent", "without": "no_data", "not": "not_consistent"}[str(items[0])]

    def tolerated_for(self, meta, items):
        target, verdict, duration = items
        return ast.TemporalClause("tolerated_for", _pos(meta), ast.Ref(str(target), _pos(target)), verdict, duration)

    def tolerated_times(self, meta, items):
        target, verdict, times, duration = items
        return ast.TemporalClause(
            "tolerated_times", _pos(meta), ast.Ref(str(target), _pos(target)), verdict, duration, _count(times), _pos(times)
        )

    def never_silent(self, meta, items):
        subject, duration = items
        return ast.TemporalClause("never_silent", _pos(meta), ast.Ref(subject, _pos(meta)), None, duration)

    def formula(self, meta, items):
        return ast.TemporalClause("formula", _pos(meta), formula=_string(items[0]), formula_pos=_pos(items[0]))

    # mode control ------------------------------------------------------------
    def mode_control(self, meta, items):
        modes = tuple(r for kind, value in items if kind == "modes" for r in value)
        initial = tuple(value for kind, value in items if kind == "initially")
        transitions = tuple(value for kind, value in items if kind == "transition")
        return ast.ModeControl(modes, initial, transitions, _pos(meta))

    def modes(self, meta, items):
        return ("modes", tuple(items))

    def initially(self, meta, items):
        return ("initially", items[0])

    def mode_name(self, meta, items):
        return ast.Ref(" ".join(str(t) for t in items), _pos(meta))

    def mode_source(self, meta, items):
        return items[0]

    def any_mode(self, meta, items):
        return ast.Ref("", _pos(meta))

    def transition(self, meta, items):
        source, target, condition, *priority = items
        value, text, where = priority[0] if priority else (None, None, None)
        return (
            "transition",
            ast.Transition(source.name or None, target.name, condition, value, _pos(meta), source.pos, target.pos, text, where),
        )

    def status(self, meta, items):
        return "no_data" if str(items[0]) == "without" else str(items[0])

    def is_condition(self, meta, items):
        rid, status = items
        return ast.Condition(ast.Ref(str(rid), _pos(rid)), status, None, _pos(meta))

    def held_condition(self, meta, items):
        rid, status, duration = items
        return ast.Condition(ast.Ref(str(rid), _pos(rid)), status, duration, _pos(meta))

    def priority(self, meta, items):
        return float(items[0]), str(items[0]), _pos(items[0])

    def id_list(self, meta, items):
        return tuple(ast.Ref(str(t), _pos(t)) for t in items)

    def source_list(self, meta, items):
        return tuple(ast.Ref(str(t), _pos(t)) for t in items)

    def subject(self, meta, items):
        return " ".join(str(t) for t in items)

    def consistency_sentence(self, meta, items):
        return items[0], items[1]


def parse(text: str, path: str = "<spec>") -> ast.SpecFile:
    """Parse spec text into an AST or raise :class:`SpecError` with a located message."""
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as error:
        raise SpecError(path, text, [_describe(error, text)]) from None
    try:
        return _ToAst().transform(tree)
    except VisitError as error:  # pragma: no cover - a transformer bug, not a user error
        raise SpecError(path, text, [Diagnostic(f"internal error while reading the spec: {error.orig_exc}", 1, 1)]) from None


def _expected_words(names: set[str]) -> list[str]:
    terminals = {t.name: t for t in _parser().terminals}
    words = []
    for name in names:
        if name in _TERMINAL_NAMES:
            words.append(_TERMINAL_NAMES[name])
            continue
        pattern = getattr(terminals.get(name), "pattern", None)
        if pattern is not None and pattern.type == "str":
            words.append(f"'{pattern.value}'")
        else:
            words.append(name.lower())
    return sorted(set(words))


def _describe(error: UnexpectedInput, text: str) -> Diagnostic:
    """Turn a lark error into a diagnostic a safety engineer can act on."""
    if isinstance(error, UnexpectedEOF):
        lines = text.splitlines() or [""]
        expected = _expected_words(set(error.expected))
        return Diagnostic("the spec ends too early", len(lines), len(lines[-1]) + 1, 1, ", ".join(expected))
    if isinstance(error, UnexpectedToken):
        names = set(error.expected) | set(getattr(error, "accepts", None) or ())
        if error.token.type == "$END":
            lines = text.splitlines() or [""]
            hint = ", ".join(_expected_words(names))
            return Diagnostic("the spec ends too early", len(lines), len(lines[-1]) + 1, 1, hint)
        start = error.token.start_pos
    else:
        assert isinstance(error, UnexpectedCharacters)
        names = set(error.allowed or ())
        start = error.pos_in_stream
    line, column = error.line, error.column
    # Keywords are matched as literals, so "objects" lexes as 'object' + 's'.
    # Report the whole word the user wrote and the keyword it started with.
    word_start = start
    while word_start > 0 and _is_word_char(text[word_start - 1]) and _is_word_char(text[start]):
        word_start -= 1
    if word_start < start:
        column -= start - word_start
        names = {"_prefix"}
        prefix_keyword = text[word_start:start]
    match = _WORD.match(text, word_start)
    found = match.group(0) if match else text[word_start : word_start + 1]
    width = max(1, len(found))
    if names == {"_prefix"}:
        message = f"unknown keyword '{found}'; did you mean '{prefix_keyword}'?"
        return Diagnostic(message, line, column, width, f"'{prefix_keyword}'")
    expected = _expected_words(names)
    hint = ", ".join(expected) if expected else None

    if names == {"UNIT"}:
        return Diagnostic("missing unit: every quantity needs its unit, e.g. 0.60 m or 100 ms", line, column, width, hint)
    keywords = [w.strip("'") for w in expected if w.startswith("'")]
    if found in _all_keywords():
        return Diagnostic(f"'{found}' cannot appear here", line, column, width, hint)
    if re.fullmatch(r"[A-Za-z][A-Za-z_'\-]*", found) and keywords:
        close = difflib.get_close_matches(found, keywords, n=1, cutoff=0.6)
        message = f"unknown keyword '{found}'"
        if close:
            message += f"; did you mean '{close[0]}'?"
        return Diagnostic(message, line, column, width, hint)
    return Diagnostic(f"unexpected '{found}'", line, column, width, hint)


@cache
def _all_keywords() -> frozenset[str]:
    return frozenset(t.pattern.value for t in _parser().terminals if t.pattern.type == "str")


def _is_word_char(char: str) -> bool:
    return char.isalnum() or char == "_"
