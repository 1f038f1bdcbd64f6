"""Spec text -> AST.

The grammar lives in ``grammar.lark`` beside this module; a lark ``Transformer``
turns the parse tree into the typed nodes of :mod:`rvmon.dsl.ast`. Parse errors
are translated into :class:`~rvmon.diagnostics.Diagnostic` objects that say,
in the words of the language, what was found and what was expected.
"""

from __future__ import annotations

import difflib
import json
import re
from functools import cache

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken, VisitError

from rvmon import grammars
from rvmon.diagnostics import Diagnostic, SpecError, control_characters
from rvmon.dsl import ast
from rvmon.units import Dimension, units_of, usual_unit

#: Human names for the grammar's named terminals, used in "expected ..." hints.
_TERMINAL_NAMES = {
    "STRING": 'a quoted text such as "Model car"',
    "VERSION": "a version number such as 1.0",
    "NUMBER": "a number",
    "QUANTITY": "a number with its unit, e.g. 0.60 m or 100 ms",
    "ASIL": "an ASIL: QM, A, B, C or D",
    "ID": "an identifier such as H-01 or SR-1",
    "NAME": "a lower-case name such as camera",
    "$END": "the end of the file",
}

_QUANTITY_PARTS = re.compile(r"(?P<number>[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)[ \t]*(?P<unit>\S+)")
_WORD = re.compile(r"[A-Za-z0-9_'\-./^%]+|\S")


@cache
def _parser() -> Lark:
    return grammars.load("rvmon.dsl", "grammar.lark")


def _count(token: Token) -> int | None:
    """A whole, non-negative count; None (reported by the checker) otherwise."""
    value = float(token)
    return int(value) if value.is_integer() and value >= 0 else None


def _pos(meta_or_token) -> ast.Pos:
    return ast.Pos(meta_or_token.line, meta_or_token.column, meta_or_token.end_line, meta_or_token.end_column)


class _Located(Exception):
    """A problem found while building the AST, at a token: becomes a located diagnostic."""

    def __init__(self, message: str, line: int, column: int, width: int = 1, expected: str | None = None):
        super().__init__(message)
        self.diagnostic = Diagnostic(message, line, column, max(1, width), expected)


_ESCAPES = '\\" \\\\ \\/ \\b \\f \\n \\r \\t \\uXXXX'


def _string(token: Token) -> str:
    """A quoted text: JSON string syntax, decoded as data (never evaluated)."""
    raw = str(token)
    for k, char in enumerate(raw):
        if char < " " or char == "\x7f":
            raise _Located(
                f"a text cannot contain the control character {char!r}",
                token.line,
                token.column + k,
                1,
                f"an escape such as \\t, or {_ESCAPES}",
            )
    try:
        value = json.loads(raw)
    except json.JSONDecodeError as error:
        bad = raw[error.pos : error.pos + 6]
        raise _Located(
            f"invalid escape in a text: {bad!r} ({error.msg.lower()})", token.line, token.column + error.pos, 2, f"one of {_ESCAPES}"
        ) from None
    if any("\ud800" <= char <= "\udfff" for char in value):
        message = "a text cannot contain a lone surrogate (\\ud800-\\udfff without its pair)"
        raise _Located(message, token.line, token.column, len(raw), "a whole character, e.g. \\u00e9")
    return value


@v_args(meta=True)
class _ToAst(Transformer):
    """Build :mod:`rvmon.dsl.ast` nodes; one method per rule or alias (``text``: the spec, for sentences quoted whole)."""

    def __init__(self, text: str = ""):
        super().__init__()
        self.text = text

    def start(self, meta, items):
        return ast.SpecFile(header=items[0], sections=tuple(items[1:]))

    def header(self, meta, items):
        name, version = items
        return ast.Header(_string(name), str(version), _pos(meta))

    def quantity(self, meta, items):
        (token,) = items
        number, unit = _QUANTITY_PARTS.fullmatch(str(token)).group("number", "unit")
        offset = len(str(token)) - len(unit)
        unit_pos = ast.Pos(token.line, token.column + offset, token.line, token.column + len(str(token)))
        return ast.Quantity(float(number), unit, f"{number} {unit}", _pos(token), unit_pos)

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

    # operating domain ------------------------------------------------------
    def operating_domain(self, meta, items):
        return ast.OperatingDomain(tuple(items), _pos(meta))

    def max_speed(self, meta, items):
        return ast.DomainLimit("max_speed", items[0], _pos(meta))

    def max_steering_angle(self, meta, items):
        return ast.DomainLimit("max_steering_angle", items[0], _pos(meta))

    # acceptance ------------------------------------------------------------
    def acceptance(self, meta, items):
        return ast.Acceptance(tuple(items), _pos(meta))

    def rate_criterion(self, meta, items):
        rid, verdict, (times, text, where), exposure, *rest = items
        confidence = rest[0] if rest else None
        return ast.Criterion(
            "rate", self._sentence(meta), _pos(meta), ast.Ref(str(rid), _pos(rid)), verdict, times, text, where, exposure,
            confidence=confidence,
        )  # fmt: skip

    def fraction_criterion(self, meta, items):
        rid, verdict, limit, of, *rest = items
        confidence = rest[0] if rest else None
        target = ast.Ref(str(rid), _pos(rid))
        return ast.Criterion("fraction", self._sentence(meta), _pos(meta), target, verdict, limit=limit, of=of, confidence=confidence)

    def complete_criterion(self, meta, items):
        return ast.Criterion("complete", self._sentence(meta), _pos(meta), without_rejections=bool(items))

    def accepted_verdict(self, meta, items):
        return "no_data" if str(items[0]) == "without" else str(items[0])

    def once(self, meta, items):
        return 1.0, "once", _pos(meta)

    def twice(self, meta, items):
        return 2.0, "twice", _pos(meta)

    def times(self, meta, items):
        return float(items[0]), str(items[0]), _pos(items[0])

    def have_no_data(self, meta, items):
        return "no_data"

    def fraction_verdict(self, meta, items):
        return items[0]

    def fraction_of(self, meta, items):
        return "time" if str(items[0]) == "the" else "verdicts"

    def confidence(self, meta, items):
        return items[0]

    def without_rejections(self, meta, items):
        return True

    def _sentence(self, meta) -> str:
        """The criterion's words as ``rvmon fmt`` writes them: one space apart, a comma glued, a quantity as 'number unit'."""
        raw = re.sub(r"#[^\n]*", " ", self.text[meta.start_pos : meta.end_pos])
        words = []
        for word in re.findall(r",|[^\s,]+", raw):
            split = _QUANTITY_PARTS.fullmatch(word)
            if split and (split["unit"][0].isalpha() or split["unit"][0] == "%"):
                word = f"{split['number']} {split['unit']}"
            if word == "," and words:
                words[-1] += ","
            else:
                words.append(word)
        return " ".join(words)

    # sources ---------------------------------------------------------------
    def sources(self, meta, items):
        return ast.Sources(tuple(items), _pos(meta))

    def object_source(self, meta, items):
        name, stale, *limit = items
        if not limit:
            return ast.SourceDecl(str(name), "objects", stale, _pos(meta))
        return ast.SourceDecl(str(name), "objects", stale, _pos(meta), float(limit[0]), str(limit[0]), _pos(limit[0]))

    def box_source(self, meta, items):
        name, camera, stale, *limit = items
        decl = ast.SourceDecl(str(name), "objects", stale, _pos(meta), camera=str(camera), camera_pos=_pos(camera))
        if limit:
            return ast.SourceDecl(
                decl.name, "objects", stale, decl.pos, float(limit[0]), str(limit[0]), _pos(limit[0]), decl.camera, decl.camera_pos
            )
        return decl

    def projected_source(self, meta, items):
        name, camera, stale, *limit = items
        number, text, pos = (float(limit[0]), str(limit[0]), _pos(limit[0])) if limit else (None, None, None)
        return ast.SourceDecl(str(name), "objects", stale, _pos(meta), number, text, pos, str(camera), _pos(camera), projected=True)

    # cameras ---------------------------------------------------------------
    def cameras(self, meta, items):
        return ast.Cameras(tuple(items), _pos(meta))

    def camera_decl(self, meta, items):
        name, fx, fy, cx, cy, width, height, x, y, z, yaw, pitch, roll = items
        return ast.CameraDecl(str(name), (fx, fy), (cx, cy), (width, height), (x, y, z), (yaw, pitch, roll), _pos(meta))

    def ego_source(self, meta, items):
        return ast.SourceDecl("ego", "ego", items[0], _pos(meta))

    def alignment(self, meta, items):
        return ast.Alignment(_pos(meta))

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

    def iou_floor(self, meta, items):
        return ast.IouFloor(float(items[0]), str(items[0]), _pos(meta), _pos(items[0]))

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
    if found := control_characters(text):
        raise SpecError(path, text, found)
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as error:
        raise SpecError(path, text, [_describe(error, text)]) from None
    try:
        return _ToAst(text).transform(tree)
    except VisitError as error:
        if isinstance(error.orig_exc, _Located):
            raise SpecError(path, text, [error.orig_exc.diagnostic]) from None
        raise  # a transformer bug: the CLI reports it as an internal error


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
        lines = text.rstrip("\n").split("\n")
        expected = _expected_words(set(error.expected))
        return Diagnostic("the spec ends too early", len(lines), len(lines[-1]) + 1, 1, ", ".join(expected))
    if isinstance(error, UnexpectedToken):
        names = set(error.expected) | set(getattr(error, "accepts", None) or ())
        if error.token.type == "$END":
            lines = text.rstrip("\n").split("\n")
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

    if "QUANTITY" in names and re.fullmatch(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?", found):
        if _in_acceptance(text, word_start):
            unit, what = ("h", _EXPOSURE) if re.search(r"per\s*$", text[max(0, word_start - 20) : word_start]) else ("%", "a percentage: %")
            return Diagnostic(f"missing unit: {found} needs its unit, e.g. {found} {unit}", line, column, width, what)
        dimension = _dimension_before(text, word_start)
        suggestion = f"{found} {usual_unit(dimension, float(found))}"
        return Diagnostic(
            f"missing unit: {found} needs its unit, e.g. {suggestion}",
            line,
            column,
            width,
            f"a unit of {dimension.value}: {', '.join(units_of(dimension))}",
        )
    structural = _structure(found, {w.strip("'") for w in expected if w.startswith("'")}, text, word_start)
    if structural is not None:
        return Diagnostic(structural[0], line, column, width, structural[1])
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


#: Each section's clauses: their first keywords, and an example for the message.
_SECTIONS = {
    "vehicle": ({"length", "width", "wheelbase", "rear", "reaction", "maximum"}, "'length 0.60 m'"),
    "cameras": ({"camera"}, "'camera front: focal lengths 1000 px and 1000 px, principal point 960 px and 540 px, ...'"),
    "sources": ({"ego", "lists"}, "'camera object list, stale after 100 ms'"),
    "safe zone": ({"clear", "focus"}, "'clear zone extends 0.20 m beyond the stopping distance, 0.05 m to each side'"),
    "classes": ({"treat"}, '\'treat "car" and "vehicle" as the same class\''),
    "hazard": ({"class", "distance", "position", "width", "height", "ignore", "boxes"}, "'position may differ by at most 0.25 m'"),
    "mode control": ({"modes", "initially", "from"}, "'from nominal to degraded when SR-2 is violated'"),
    "operating domain": ({"speed", "steering"}, "'speed at most 30 m/s, steering angle at most 35 deg'"),
    "acceptance": ({"every"}, "'SR-1 may be inconsistent at most once per 1000 h of driving, at 95 % confidence'"),
}
_SECTION_STARTS = {"vehicle", "cameras", "sources", "safe", "classes", "hazard", "requirement", "mode", "operating", "acceptance"}


def _structure(found: str, expected: set[str], text: str = "", offset: int = 0) -> tuple[str, str] | None:
    """A message about the spec's structure: a clause outside its section, or a section without clauses."""
    for section, (clauses, example) in _SECTIONS.items():
        if expected and expected <= clauses | {","} and found in _SECTION_STARTS:
            return f"the {section} section ends before its first clause: it needs at least one", example
    homes = [section for section, (clauses, _) in _SECTIONS.items() if found in clauses]
    rest = text[offset : text.find("\n", offset) % (len(text) + 1)]
    if "hazard" in homes and _HAZARD_CLAUSE.match(rest):  # 'width may differ ...' is a threshold, not the vehicle's width
        homes = ["hazard"]
    if homes and found not in expected:
        if homes == ["hazard"]:
            return _threshold_outside(found, rest, text)
        where = " or ".join(f"{'an' if h[0] in 'aeiou' else 'a'} {h} section" for h in homes)
        return f"'{found} ...' belongs inside {where}, and this is not one", _SECTIONS[homes[-1]][1]
    return None


#: A hazard clause as its first words show it (the rest of the line may be anything).
_HAZARD_CLAUSE = re.compile(r"(?:distance|position|width|height)\s+may\b|class\s+must\b|ignore\s+detections\b|boxes\s+must\b")
#: Each hazard clause: its words up to its value, and an example of the value.
_THRESHOLDS = {
    "class": ("class must be equal", ""),
    "distance": ("distance may differ by at most", "0.15 m"),
    "position": ("position may differ by at most", "0.25 m"),
    "width": ("width may differ by at most", "0.10 m"),
    "height": ("height may differ by at most", "0.15 m"),
    "ignore": ("ignore detections with confidence below", "0.30"),
    "boxes": ("boxes must overlap with an IoU of at least", "0.5"),
}
_WRITTEN_VALUE = re.compile(
    r"(?P<number>[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)[ \t]*(?P<unit>[A-Za-z%][A-Za-z0-9]*(?:/[A-Za-z]+(?:\^[0-9])?)?)?(?:\s|$)"
)
_HAZARD_HEADING = re.compile(r"^[ \t]*hazard[ \t\n]+([A-Z][A-Za-z0-9]*(?:[-_.][A-Za-z0-9]+)*)", re.MULTILINE)


def _threshold_outside(found: str, rest: str, text: str) -> tuple[str, str]:
    """A hazard clause outside any hazard: the clause for the attribute written, and the hazards it could move into."""
    words, example = _THRESHOLDS[found]
    written, after = re.sub(r"#.*", "", rest).split(), words.split()
    if example and written[: len(after)] == after:  # the user's own value, when the line says the clause's words
        value = _WRITTEN_VALUE.match(" ".join(written[len(after) :]))
        if value is not None and (value["unit"] is not None) == (" " in example):
            example = f"{value['number']} {value['unit']}" if value["unit"] else value["number"]
    phrase = f"{words} {example}".strip()
    hazards = list(dict.fromkeys(_HAZARD_HEADING.findall(text)))
    if hazards:
        names = hazards[0] if len(hazards) == 1 else f"{', '.join(hazards[:-1])} or {hazards[-1]}"
        where = f"move it into hazard {names}"
    else:
        where = 'declare a hazard for it first: hazard H-01 "TITLE" ASIL B:'
    what = "a threshold" if found in ("distance", "position", "width", "height") else f"'{words}'"
    return f"{what} belongs inside a hazard section, and this is not one: {where}", f"'{phrase}' in a hazard section"


#: What the words before a quantity say it measures (the vehicle's and zones' lengths otherwise).
_DIMENSION_CUES = (
    (re.compile(r"(stale\s+after|reaction\s+time|for\s+at\s+most|more\s+than|within|\bfor)\s*$"), Dimension.TIME),
    (re.compile(r"deceleration\s*$|acceleration\s+is\s+(above|below)\s*$"), Dimension.ACCELERATION),
    (re.compile(r"speed\s+(is\s+(above|below)|at\s+most)\s*$"), Dimension.SPEED),
    (re.compile(r"angle\s+(is\s+(above|below)|at\s+most)\s*$"), Dimension.ANGLE),
)


_EXPOSURE = "an exposure: h (hours driven), km (kilometres driven) or lists (object lists evaluated)"
_SECTION_HEADING = re.compile(
    r"^[ \t]*(acceptance\s*:|vehicle\b|cameras\s*:|sources\s*:|safe\s+zone\b|classes\s*:|hazard\b|requirement\b"
    r"|mode\s+control\b|operating\s+domain\b)",
    re.MULTILINE,
)


def _in_acceptance(text: str, offset: int) -> bool:
    """Whether ``offset`` lies in the acceptance section (the last heading before it is 'acceptance:')."""
    last = None
    for last in _SECTION_HEADING.finditer(text, 0, offset):  # noqa: B007 - the last one counts
        pass
    return last is not None and last.group(1).startswith("acceptance")


def _dimension_before(text: str, offset: int) -> Dimension:
    before = text[max(0, offset - 60) : offset]
    return next((dimension for cue, dimension in _DIMENSION_CUES if cue.search(before)), Dimension.LENGTH)


@cache
def _all_keywords() -> frozenset[str]:
    return frozenset(t.pattern.value for t in _parser().terminals if t.pattern.type == "str")


def _is_word_char(char: str) -> bool:
    return char.isalnum() or char == "_"
