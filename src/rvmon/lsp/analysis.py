"""What the language server knows about one spec text: pure functions of the text, tested without a client.

Positions are 1-based lines and columns, as in rvmon's messages; the server
converts to the protocol's 0-based ones.
"""

from __future__ import annotations

import functools
import itertools
import math
import re
from dataclasses import dataclass

import lark

from rvmon.diagnostics import Diagnostic, SpecError, control_characters, normalise
from rvmon.dsl import ir
from rvmon.lsp.blocks import BLOCK_START, Block, body, spec_ast, split, token_tree
from rvmon.units import UNITS, Dimension, split_quantity

SECTIONS = (
    "vehicle",
    "cameras:",
    "sources:",
    "safe zone:",
    "classes:",
    "hazard",
    "requirement",
    "mode control:",
    "operating domain:",
    "acceptance:",
)
#: Openings of the indented clauses (hazards and requirements, where a user types most).
CLAUSES = (
    "class must be equal",
    "distance may differ by at most",
    "position may differ by at most",
    "width may differ by at most",
    "height may differ by at most",
    "ignore detections with confidence below",
    "boxes must overlap with an IoU of at least",
    "the perception system must always consistently detect the objects located inside the region of interest using",
)
#: Units by the dimension a clause's quantity needs (for completion after a number).
_UNITS_BY_DIMENSION: dict[Dimension, list[str]] = {}
for _unit, (_dimension, _) in UNITS.items():
    _UNITS_BY_DIMENSION.setdefault(_dimension, []).append(_unit)


@dataclass(frozen=True)
class Token:
    type: str
    text: str
    line: int
    column: int  # 1-based
    end_column: int  # exclusive
    section: str  # the section's rule name (vehicle, sources, hazard, ...)
    clause: str | None  # the clause's rule name (tolerance, object_source, ...)
    owner: str | None  # the id of the hazard or requirement it is in


def blocks(text: str) -> list[Block]:
    """The spec's top-level blocks (rvmon.lsp.blocks)."""
    return split(normalise(text).split("\n"))


def _parsed_blocks(text: str) -> list[tuple[Block, lark.Tree]]:
    """Every block that parses on its own, with its tree (positions from the block's first line: see :func:`tokens`)."""
    lines = normalise(text).split("\n")
    out = []
    for block in split(lines):
        tree = token_tree(body(lines, block), block.start)
        if tree is not None:
            out.append((block, tree))
    return out


def diagnostics(text: str, path: str = "<spec>") -> tuple[list[Diagnostic], ir.Spec | None]:
    """Errors and warnings as rvmon check gives them, and the checked spec when there are no errors (kept for the
    last texts: hover and definition after a change read what publishing its diagnostics computed)."""
    found, spec = _diagnostics(text, path)
    return list(found), spec


@functools.lru_cache(maxsize=8)
def _diagnostics(text: str, path: str) -> tuple[tuple[Diagnostic, ...], ir.Spec | None]:
    from rvmon.dsl.check import check_with_warnings

    text = normalise(text)
    if found := control_characters(text):
        return tuple(found), None
    tree = spec_ast(text, path)  # block by block, each parsed once (rvmon.lsp.blocks)
    if isinstance(tree, Diagnostic):
        return (tree,), None
    try:
        spec, warnings = check_with_warnings(tree, text, path)
    except SpecError as error:
        return tuple(error.diagnostics), None
    return tuple(warnings), spec


def tokens(text: str) -> list[Token]:
    """Every token with its section, clause and owning hazard or requirement.

    When the text does not parse, the tokens of every top-level block that
    parses on its own: a syntax error in one section leaves the others known.
    """
    lines = normalise(text).split("\n")
    out: list[Token] = []
    for block in split(lines):
        out += _block_tokens(body(lines, block), block.start, block.first)
    return out


@functools.lru_cache(maxsize=16384)
def _block_tokens(text: str, start: str, first: int) -> tuple[Token, ...]:
    """The tokens of one block's own text at line ``first`` of the whole text (none where it does not parse),
    kept: after an edit only the blocks whose text or place changed are read again."""
    section = token_tree(text, start)
    if section is None:
        return ()
    children = section.children
    owner = str(children[1]) if str(section.data) in ("hazard", "requirement") and len(children) > 1 else None
    out: list[Token] = []
    for child in children:
        if isinstance(child, lark.Token):
            out.append(_token(child, str(section.data), None, owner, first - 1))
        else:
            _collect(child, str(section.data), str(child.data), owner, out, first - 1)
    return tuple(out)


def _token(token: lark.Token, section: str, clause: str | None, owner: str | None, shift: int = 0) -> Token:
    end = token.end_column if token.end_line == token.line else token.column + len(str(token).split("\n")[0])
    return Token(token.type, str(token), token.line + shift, token.column, end, section, clause, owner)


def _collect(node, section: str, clause: str, owner: str | None, out: list[Token], shift: int = 0) -> None:
    for child in node.children:
        if isinstance(child, lark.Token):
            out.append(_token(child, section, clause, owner, shift))
        else:
            _collect(child, section, clause, owner, out, shift)


def at(toks: list[Token], line: int, column: int) -> Token | None:
    return next((t for t in toks if t.line == line and t.column <= column < t.end_column), None)


def _definitions(toks: list[Token]) -> dict[str, Token]:
    """Hazard and requirement id -> the token that declares it."""
    out = {}
    for previous, token in itertools.pairwise(toks):
        if token.type == "ID" and previous.text in ("hazard", "requirement") and previous.section == token.section:
            out.setdefault(token.text, token)
    return out


def token_at(text: str, line: int, column: int) -> Token | None:
    """The token under the cursor, from the tokens of its block alone (kept per block: see :func:`tokens`)."""
    lines = normalise(text).split("\n")
    block = next((b for b in split(lines) if b.first <= line <= b.last), None)
    return None if block is None else at(list(_block_tokens(body(lines, block), block.start, block.first)), line, column)


def declaration(text: str, name: str) -> Token | None:
    """The token that declares hazard or requirement ``name``: found by its heading's line, then read from that block."""
    lines = normalise(text).split("\n")
    heading = re.compile(rf"^\s*(?:hazard|requirement)\s+{re.escape(name)}(?![A-Za-z0-9_]|[-.][A-Za-z0-9])")
    for block in split(lines):
        if heading.match(lines[block.first - 1]):
            found = _definitions(list(_block_tokens(body(lines, block), block.start, block.first))).get(name)
            if found is not None:
                return found
    return None


def definition(text: str, line: int, column: int) -> Token | None:
    token = token_at(text, line, column)
    if token is None or token.type != "ID":
        return None
    return declaration(text, token.text)


def references(text: str, line: int, column: int, include_declaration: bool = True) -> list[Token]:
    """Every use of the id under the cursor, its declaration too unless ``include_declaration`` is false."""
    toks = tokens(text)
    token = at(toks, line, column)
    if token is None or token.type != "ID":
        return []
    declared = _definitions(toks).get(token.text)
    found = [t for t in toks if t.type == "ID" and t.text == token.text and (include_declaration or t != declared)]
    return sorted(found + _in_formulas(toks, token.text), key=lambda t: (t.line, t.column))


def _in_formulas(toks: list[Token], name: str) -> list[Token]:
    """The mentions of ``name`` inside the quoted formulas of ``formula "..."`` clauses, as tokens of their own."""
    word = re.compile(rf"(?<![A-Za-z0-9_.-]){re.escape(name)}(?![A-Za-z0-9_]|[-.][A-Za-z0-9])")
    out = []
    for k, t in enumerate(toks):
        before = [p.text for p in toks[max(0, k - 2) : k]]
        if t.type == "STRING" and (before[-1:] == ["formula"] or before == ["formula", ":"]):
            out += [Token("ID", name, t.line, t.column + m.start(), t.column + m.end(), t.section, t.clause, t.owner)
                    for m in word.finditer(t.text)]  # fmt: skip
    return out


def symbols(text: str) -> list[tuple[str, str, int, int]]:
    """(name, kind, first line, last line) per section: the outline."""
    toks = tokens(text)
    out: list[tuple[str, str, int, int]] = []
    sections: list[list[Token]] = []
    for token in toks:
        if not sections or token.section != sections[-1][0].section or (token.text in ("hazard", "requirement") and token.type != "ID"):
            sections.append([token])
        else:
            sections[-1].append(token)
    for group in sections:
        head = group[0]
        if head.section in ("hazard", "requirement") and len(group) > 2:
            name, kind = f"{head.text} {group[1].text} {group[2].text}", head.section
        else:
            name, kind = " ".join(t.text for t in group[:3] if t.text != ":"), head.section
        out.append((name, kind, head.line, group[-1].line))
    return out


def checked(text: str) -> ir.Spec | None:
    """The checked spec, or when the text has errors, the spec of the blocks without any (None when those do not make one).

    A block that does not parse is left out (its lines kept empty, so every
    line number stays), then any block with a check error, a few times over:
    what an error elsewhere leaves intact is still known to hover.
    """
    found, spec = diagnostics(text)
    if spec is not None:
        return spec
    lines = normalise(text).split("\n")
    keep = [block for block, _ in _parsed_blocks(text)]
    for _ in range(3):
        partial = _partial(lines, keep)
        if partial is None:
            return None
        found, spec = diagnostics(partial)
        if spec is not None:
            return spec
        errors = {d.line for d in found if d.severity == "error"}
        still = [b for b in keep if not any(b.first <= n <= b.last for n in errors)]
        if len(still) == len(keep):
            return None
        keep = still
    return None


def _partial(lines: list[str], keep: list[Block]) -> str | None:
    """The text with only the ``keep`` blocks (every other line empty); None without a header to keep."""
    out = [""] * len(lines)
    for block in keep:
        out[block.first - 1 : block.last] = lines[block.first - 1 : block.last]
    if not any(b.start == "header" for b in keep):
        return None
    return "\n".join(out)


def hover(text: str, line: int, column: int) -> str | None:
    """Markdown for the token under the cursor: a quantity's SI value and use, an id's meaning, a zone's extent.

    A syntax or check error elsewhere in the text does not stop it: every block
    that parses answers (see :func:`tokens` and :func:`checked`).
    """
    token = token_at(text, line, column)
    if token is None:
        return None
    spec = checked(text)
    if token.type == "QUANTITY":
        return _hover_quantity(token, spec)
    if token.type == "ID" and spec is not None and (found := _hover_id(token.text, spec)) is not None:
        return found
    if token.type == "ID":
        return _hover_declaration(text, token.text)
    if token.section == "safe_zone" and spec is not None:
        return _hover_zone(spec)
    return None


def _hover_declaration(text: str, name: str) -> str | None:
    """An id's heading as written, when the spec cannot be checked: 'hazard H-01 "TITLE" ASIL B'."""
    declared = declaration(text, name)
    if declared is None:
        return None
    lines = normalise(text).split("\n")
    block = next(b for b in split(lines) if b.first <= declared.line <= b.last)
    toks = _block_tokens(body(lines, block), block.start, block.first)
    heading = [t for t in toks if t.line == declared.line and t.section == declared.section and t.owner == name]
    words = " ".join(t.text for t in heading if t.text != ":")
    return f"**{words}** (the spec does not check yet: only its heading is known)"


def _si(token: Token) -> tuple[float, str] | None:
    from rvmon.units import UnitError, to_si

    split = split_quantity(token.text)
    entry = UNITS.get(split[1]) if split is not None else None
    if entry is None:
        return None
    try:
        return to_si(float(split[0]), split[1], entry[0]), entry[0].value
    except (UnitError, ValueError):
        return None


_SI_UNITS = {"length": "m", "time": "s", "speed": "m/s", "acceleration": "m/s^2", "angle": "rad", "pixels": "px"}


def _hover_quantity(token: Token, spec: ir.Spec | None) -> str:
    si = _si(token)
    lines = [f"**{token.text}**" + (f" = {si[0]:g} {_SI_UNITS.get(si[1], '')} ({si[1]})" if si else "")]
    if spec is not None and token.clause == "tolerance" and token.owner:
        hazard = spec.hazard(token.owner)
        bound = [r.id for r in spec.requirements if hazard.id in r.mitigates]
        lines.append(
            f'a threshold of hazard {hazard.id} "{hazard.title}" (ASIL {hazard.asil}); binds {", ".join(bound) or "no requirement"}'
        )
    elif spec is not None and token.clause in ("object_source", "box_source", "projected_source", "ego_source"):
        source = next((s for s in spec.sources if s.line == token.line), None)
        if source is not None:
            lines.append(
                f"the staleness limit of source {source.name}: a list {source.stale_after * 1000:g} ms old or older is no evidence"
            )
    return "\n\n".join(lines)


def _hover_id(name: str, spec: ir.Spec) -> str | None:
    from rvmon.monitor.plan import compile_plan

    if any(h.id == name for h in spec.hazards):
        h = spec.hazard(name)
        limits = ", ".join(f"{t.attribute} <= {t.limit:g} m" for t in h.thresholds) or "no distance thresholds"
        bound = [r.id for r in spec.requirements if name in r.mitigates]
        return f'**hazard {h.id}** "{h.title}", ASIL {h.asil}: {limits}; mitigated by {", ".join(bound) or "nothing"}'
    for requirement in compile_plan(spec).requirements:
        if requirement.id == name:
            rule = requirement.rule
            parts = ["class equal"] if rule.class_equal_line is not None else []
            parts += [f"{a} <= {v:g} m" for a, v in zip(ir.ATTRIBUTES, rule.limits, strict=True) if v != math.inf]
            sources = " and ".join(requirement.sources)
            return f"**requirement {name}**: {sources} must match one-to-one inside the ROI: {', '.join(parts)}"
    for temporal in spec.temporal:
        if temporal.id == name:
            from rvmon.temporal import compile_formula

            monitor = compile_formula(temporal.formula, temporal.semantics)
            return f"**requirement {name}** compiles to `{temporal.formula}` ({len(monitor.network)} automata)"
    return None


def _hover_zone(spec: ir.Spec) -> str:
    from rvmon.monitor.safe_zone import SafeZone
    from rvmon.views.roi_picture import default_speeds

    zones = SafeZone(spec.vehicle, spec.safe_zone)
    rows = ["| speed | stopping distance | clear zone | focus zone |", "|---|---|---|---|"]
    for speed in default_speeds(spec):
        roi = zones.region(speed, 0.0)
        d = roi.describe()
        rows.append(f"| {speed:g} m/s | {d.stopping_distance:g} m | {d.clear.length:g} m, half-width {d.clear.half_width:g} m | "
                    f"{d.focus.length:g} m, half-width {d.focus.half_width:g} m |")  # fmt: skip
    return "**the zones straight ahead**\n\n" + "\n".join(rows)


def completions(text: str, line: int, column: int) -> list[str]:
    """Words that fit at the cursor: section keywords at the left margin, clause openings when indented, units
    after a number, hazard ids after 'mitigates', source names after 'using', class names after 'treat', else ids."""
    lines = normalise(text).split("\n")
    before = lines[line - 1][: column - 1] if 1 <= line <= len(lines) else ""
    if not before.strip():
        return list(SECTIONS) if not before else list(CLAUSES)
    toks = tokens(text)
    partial = re.search(r"[A-Za-z][A-Za-z0-9_-]*$", before)
    if partial is not None and (expected := _grammar_completions(lines, line, before, partial.group(), toks)) is not None:
        return expected
    words = before.split()
    if before.endswith(" ") and _is_number(words[-1]):
        return _units_for(before)
    if "mitigates" in words:
        return sorted({t.text for t in toks if t.type == "ID" and t.section == "hazard"})
    if "using" in words:
        return sorted({t.text for t in toks if t.section == "sources" and t.type == "NAME"})
    if words[0] == "treat":
        return sorted({t.text for t in toks if t.type == "STRING" and t.section == "classes"})
    return sorted({t.text for t in toks if t.type == "ID"})


def _accepted(lines: list[str], line: int, head: str, margin: bool) -> set[str] | None:
    """The terminals the grammar accepts after ``head`` on ``line``, in the block the line belongs to (a line
    whose text starts at the ``margin`` opens one); None where the block before the cursor does not parse."""
    from rvmon.dsl.fmt import _parser

    first, start = line, "section"
    if not margin:  # an indented line continues the block above it
        for n in range(line - 1, 0, -1):
            if (m := BLOCK_START.match(lines[n - 1])) is not None:
                first, start = n, "header" if m["header"] else "section"
                break
    elif head.startswith("spec"):
        start = "header"
    if not any(BLOCK_START.match(content) for content in lines[: line - 1]) and start == "section" and first == line:
        start = "header"  # nothing above: the spec's header comes first
    prefix = "\n" * (first - 1) + "\n".join([*lines[first - 1 : line - 1], head])
    try:
        interactive = _parser().parse_interactive(prefix, start=start)
        interactive.exhaust_lexer()
    except lark.exceptions.LarkError:
        return None
    return set(interactive.accepts())


def _grammar_completions(lines: list[str], line: int, before: str, partial: str, toks: list[Token]) -> list[str] | None:
    """Keywords, phrases and ids the grammar accepts where a partial word is being typed, starting with it."""
    from rvmon.dsl.fmt import _parser

    accepted = _accepted(lines, line, before[: len(before) - len(partial)], margin=not lines[line - 1][:1].isspace())
    if accepted is None:
        return None
    terminals = {t.name: t for t in _parser().terminals}
    keywords = {terminals[n].pattern.value for n in accepted if n in terminals and terminals[n].pattern.type == "str"}
    found = {w for w in keywords if w[:1].isalpha()}
    phrases = SECTIONS if not before[:1].isspace() else CLAUSES
    found |= {p for p in phrases if p.split()[0].rstrip(":") in keywords}
    if "ID" in accepted:
        found |= {t.text for t in toks if t.type == "ID"}
    if "NAME" in accepted:
        found |= {t.text for t in toks if t.type == "NAME"}
    return sorted(w for w in found if w.startswith(partial) and w != partial)


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def _units_for(before: str) -> list[str]:
    text = before.lower()
    if "stale after" in text or "time" in text or "for at most" in text or "within" in text:
        dimension = Dimension.TIME
    elif "deceleration" in text:
        dimension = Dimension.ACCELERATION
    elif "speed is" in text:
        dimension = Dimension.SPEED
    elif "yaw" in text or "pitch" in text or "roll" in text:
        dimension = Dimension.ANGLE
    elif "focal" in text or "principal" in text or "image" in text:
        dimension = Dimension.PIXELS
    else:
        dimension = Dimension.LENGTH
    return sorted(_UNITS_BY_DIMENSION.get(dimension, []))


#: An id as the grammar reads one (grammar.lark's ID).
_ID = re.compile(r"[A-Z][A-Za-z0-9]*(?:[-_.][A-Za-z0-9]+)*")


class CannotRename(ValueError):
    """A rename that is not offered, or would not give a spec that checks: the message says why."""


def prepare_rename(text: str, line: int, column: int) -> Token:
    """The declared hazard or requirement id under the cursor, which a rename replaces everywhere."""
    toks = tokens(text)
    token = at(toks, line, column)
    if token is None or token.type != "ID":
        raise CannotRename("only a hazard or requirement id can be renamed: the cursor is on none")
    if token.text not in _definitions(toks):
        raise CannotRename(f"'{token.text}' is not declared by a hazard or requirement of this spec: nothing to rename")
    return token


def rename(text: str, line: int, column: int, new_name: str) -> list[Token]:
    """The tokens to replace to rename the id under the cursor to ``new_name``; refused (:class:`CannotRename`)
    when the new name is not an id, is already taken, or the id also appears in lines that do not parse."""
    token = prepare_rename(text, line, column)
    if not _ID.fullmatch(new_name):
        raise CannotRename(f"'{new_name}' is not an id: a capital letter, then letters and digits, parts joined by - _ or . (e.g. SR-20)")
    toks = tokens(text)
    if new_name != token.text and (taken := next((t for t in toks if t.type == "ID" and t.text == new_name), None)) is not None:
        raise CannotRename(f"'{new_name}' is already used in this spec (line {taken.line}): the renamed spec would not check")
    unread = _unparsed_mentions(text, token.text)
    if unread:
        raise CannotRename(f"'{token.text}' also appears on line {unread[0]}, which does not parse: fix that first, then rename")
    return [] if new_name == token.text else references(text, line, column)


def _unparsed_mentions(text: str, name: str) -> list[int]:
    """Lines outside every block that parses where ``name`` occurs as a word (a rename would miss them)."""
    lines = normalise(text).split("\n")
    parsed = {n for block, _ in _parsed_blocks(text) for n in range(block.first, block.last + 1)}
    word = re.compile(rf"(?<![A-Za-z0-9_.-]){re.escape(name)}(?![A-Za-z0-9_]|[-.][A-Za-z0-9])")
    return [n for n, content in enumerate(lines, 1) if n not in parsed and word.search(content.split("#")[0])]
