"""``rvmon diff``: what changed in meaning between two specs, and which results it invalidates.

Two specs are compared as checked specs (values in SI units), not as text:
every threshold, zone, staleness limit, source, camera, class synonym,
requirement (with the formula it compiles to) and Mode Control transition,
matched by its name or id. Each change says the old and new value and the
spec lines. Specs whose checked forms are equal differ only in layout,
comments or order, and the diff says so.

A change affects requirements: the vehicle, the zones, the cameras, the class
synonyms, time alignment and the operating domain every requirement; a source the requirements that
use it; a hazard those that mitigate it; a requirement itself; and a temporal
requirement or Mode Control whatever reads an affected requirement. An acceptance
criterion affects no verdict, only how the results are judged.

A rename is one change: a hazard or requirement id that is gone, and a new id
whose node is the same once every mention of the old id (mitigations,
formulas, transitions, acceptance criteria) reads the new one, with nothing
else different. It affects nothing but the renamed requirement, whose
records carry the new id; renaming a hazard affects nothing that is evaluated.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from rvmon.dsl import ir

#: How collections are matched: by this field (else by position).
KEYS = {
    "sources": "name", "cameras": "name", "hazards": "id", "requirements": "id", "temporal": "id", "thresholds": "attribute",
    "acceptance": "key",
}  # fmt: skip
#: Units of SI fields, for display.
UNITS = {
    "stale_after": ("ms", 1000), "limit": ("m", 1), "length": ("m", 1), "lateral_margin": ("m", 1), "width": ("m", 1),
    "wheelbase": ("m", 1), "front_overhang": ("m", 1), "reaction_time": ("s", 1), "max_deceleration": ("m/s^2", 1),
    "held_for": ("s", 1), "duration": ("s", 1), "x": ("m", 1), "y": ("m", 1), "z": ("m", 1),
    "yaw": ("deg", 180 / math.pi), "pitch": ("deg", 180 / math.pi), "roll": ("deg", 180 / math.pi),
    "max_speed": ("m/s", 1), "max_steering_angle": ("deg", 180 / math.pi), "fraction": ("%", 100), "confidence": ("%", 100),
}  # fmt: skip
_POSITIONS = ("line", "path", "text")  # where a node is, and a criterion's words (its values are compared)


@dataclass(frozen=True)
class Change:
    where: tuple[str, ...]  # e.g. ("hazards", "H-01", "thresholds", "position", "limit")
    old: object
    new: object
    old_line: int | None
    new_line: int | None

    def render(self) -> str:
        if self.where[-1] == "renamed":
            return f"{_place(self.where[:-1])}: renamed to {self.new} (line {self.old_line} -> {self.new_line})"
        field = self.where[-1]
        lines = f"line {self.old_line}" if self.old_line == self.new_line else f"lines {self.old_line} -> {self.new_line}"
        if self.old is _MISSING:
            return f"{_place(self.where)}: added (line {self.new_line})"
        if self.new is _MISSING:
            return f"{_place(self.where)}: removed (was line {self.old_line})"
        return f"{_place(self.where[:-1])}: {field.replace('_', ' ')} {_value(field, self.old)} -> {_value(field, self.new)} ({lines})"


_MISSING = type("Missing", (), {"__repr__": lambda self: "missing"})()


def _place(where: tuple[str, ...]) -> str:
    names = {"hazards": "hazard", "requirements": "requirement", "temporal": "requirement", "sources": "source", "cameras": "camera",
             "thresholds": "threshold", "safe_zone": "safe zone", "modes": "mode control", "class_synonyms": "class synonym",
             "domain": "operating domain", "acceptance": "acceptance criterion"}  # fmt: skip
    parts, k = [], 0
    while k < len(where):
        part = where[k]
        if part in KEYS and k + 1 < len(where):
            parts.append(f"{names.get(part, part)} {where[k + 1]}")
            k += 2
            continue
        parts.append(names.get(part, part).replace("_", " "))
        k += 1
    return ", ".join(parts) or "spec"


def _value(field: str, value) -> str:
    if isinstance(value, float) and field in UNITS:
        unit, factor = UNITS[field]
        return f"{value * factor:g} {unit}"
    return repr(value) if isinstance(value, str) else str(value)


def _strip(value):
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in _POSITIONS and not k.endswith("_line")}
    if isinstance(value, list | tuple):
        return [_strip(v) for v in value]
    return value


#: The collections whose ids a rename can change.
_RENAMEABLE = ("hazards", "requirements", "temporal")


def _mention(name: str) -> re.Pattern:
    """``name`` as a whole id in a text (the grammar's ID: letters, digits, parts joined by - _ or .)."""
    return re.compile(rf"(?<![A-Za-z0-9_.-]){re.escape(name)}(?![A-Za-z0-9_]|[-.][A-Za-z0-9])")


#: The fields of a dumped spec that name a hazard or requirement (an id, a mitigation, a formula's signal, a
#: transition's or a criterion's requirement, a criterion's key and words); no other text is touched.
_MENTIONS = frozenset({"id", "mitigates", "formula", "target", "requirement", "key", "text"})


def _renamed(value, renames: dict[str, str], mention: bool = False):
    """A dumped spec (or part) with every mention of an old id reading the new one (in :data:`_MENTIONS` only)."""
    if isinstance(value, dict):
        return {k: _renamed(v, renames, k in _MENTIONS) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_renamed(v, renames, mention) for v in value]
    if isinstance(value, str) and mention:
        for old_id, new_id in renames.items():
            value = _mention(old_id).sub(new_id, value)
    return value


def _mentions(value, name: str, mention: bool = False) -> int:
    """How often ``name`` is mentioned in the :data:`_MENTIONS` fields of a dumped spec (or part)."""
    if isinstance(value, dict):
        return sum(_mentions(v, name, k in _MENTIONS) for k, v in value.items())
    if isinstance(value, list | tuple):
        return sum(_mentions(v, name, mention) for v in value)
    return len(_mention(name).findall(value)) if isinstance(value, str) and mention else 0


def renames(old: dict, new: dict) -> dict[str, str]:
    """Old id -> new id for each hazard or requirement that was only renamed (see the module docstring)."""
    found: dict[str, str] = {}
    for _ in range(sum(len(old[c]) for c in _RENAMEABLE) + 1):  # a rename can reveal another (a formula reads a renamed id)
        more = dict(found)
        for collection in _RENAMEABLE:
            old_by = {item["id"]: item for item in old[collection]}
            new_by = {item["id"]: item for item in new[collection]}
            gone = [i for i in old_by if i not in new_by and i not in more]
            fresh = [i for i in new_by if i not in old_by and i not in more.values()]
            for old_id in gone:
                for new_id in fresh:
                    trial = {**more, old_id: new_id}
                    same_node = _strip(_renamed(old_by[old_id], trial)) == _strip(new_by[new_id])
                    # every mention moved: as many of the new id in the new spec as of the old id in the old one
                    moved = _mentions(old, old_id) == _mentions(new, new_id) and _mentions(old, new_id) == 0
                    if new_id not in more.values() and same_node and moved:
                        more[old_id] = new_id
                        break
        if more == found:
            break
        found = more
    return found


def diff(old: ir.Spec, new: ir.Spec) -> list[Change]:
    """Every change in meaning, in spec order; a rename is one change (see the module docstring)."""
    out: list[Change] = []
    old_dump, new_dump = ir.dump(old), ir.dump(new)
    found = renames(old_dump, new_dump)
    for collection in _RENAMEABLE:
        for item in old_dump[collection]:
            if item["id"] in found:
                new_id = found[item["id"]]
                new_line = next(n["line"] for n in new_dump[collection] if n["id"] == new_id)
                out.append(Change((collection, item["id"], "renamed"), item["id"], new_id, item["line"], new_line))
    _walk(_renamed(old_dump, found) if found else old_dump, new_dump, (), None, None, out)
    if (old.time_alignment_line is None) != (new.time_alignment_line is None):
        out.append(Change(("time_alignment",), old.time_alignment, new.time_alignment, old.time_alignment_line, new.time_alignment_line))
    for name in ir.OPTIONAL_CLAUSES:  # dumped only where stated: added or removed as a whole
        before, after = getattr(old, name), getattr(new, name)
        if bool(before) != bool(after):
            out.append(_whole(name, before, after))
    return out


def _whole(name: str, before, after) -> Change:
    """A clause stated in one spec only: added or removed."""
    where = ("acceptance criteria",) if name == "acceptance" else (name,)
    return Change(where, before or _MISSING, after or _MISSING, _clause_line(before), _clause_line(after))


def _clause_line(clause) -> int | None:
    """The first spec line of an optional clause (a node, or a tuple of them), None when absent."""
    if not clause:
        return None
    return clause.line if isinstance(clause, ir.OperatingDomain) else clause[0].line


def _line_of(node: dict, field: str | None = None):
    if field is not None and f"{field}_line" in node:
        return node[f"{field}_line"]
    return node.get("line")


def _walk(old, new, where: tuple, old_line, new_line, out: list[Change]) -> None:
    if isinstance(old, dict) and isinstance(new, dict):
        old_line, new_line = old.get("line", old_line), new.get("line", new_line)
        for key in [k for k in old if k not in _POSITIONS and not k.endswith("_line")]:
            if key not in new:
                continue
            o, n = old[key], new[key]
            if _strip(o) == _strip(n):
                continue
            if isinstance(o, dict | list | tuple) and isinstance(n, dict | list | tuple) and key != "class_synonyms":
                _walk(o, n, (*where, key), old_line, new_line, out)
            else:
                out.append(Change((*where, key), o, n, _line_of(old, key) or old_line, _line_of(new, key) or new_line))
        return
    key = KEYS.get(where[-1]) if where else None
    if key is not None:
        old_by, new_by = {item[key]: item for item in old}, {item[key]: item for item in new}
        for name in list(old_by) + [n for n in new_by if n not in old_by]:
            o, n = old_by.get(name), new_by.get(name)
            if o is None:
                out.append(Change((*where, name), _MISSING, n, None, n.get("line")))
            elif n is None:
                out.append(Change((*where, name), o, _MISSING, o.get("line"), None))
            elif _strip(o) != _strip(n):
                _walk(o, n, (*where, name), o.get("line"), n.get("line"), out)
        return
    if len(old) != len(new) or not all(isinstance(x, dict) for x in (*old, *new)):
        out.append(Change(where, _strip(old), _strip(new), old_line, new_line))
        return
    for k, (o, n) in enumerate(zip(old, new, strict=True)):
        if _strip(o) != _strip(n):
            _walk(o, n, (*where, str(k + 1)), o.get("line"), n.get("line"), out)


def affected(old: ir.Spec, new: ir.Spec, changes: list[Change]) -> set[str]:
    """Requirement ids (and ``"mode control"``) whose results the changes can alter."""
    everything = {r.id for r in (*old.requirements, *new.requirements)} | {t.id for t in (*old.temporal, *new.temporal)}
    hit: set[str] = set()
    relabelled: set[str] = set()  # renamed requirements: the same verdicts under a new id, read by nothing new
    for change in changes:
        section = change.where[0]
        name = change.where[1] if len(change.where) > 1 else None
        if section in ("vehicle", "safe_zone", "cameras", "class_synonyms", "time_alignment", "domain"):
            hit |= everything
        elif section == "sources":
            hit |= {r.id for r in (*old.requirements, *new.requirements) if name in r.sources}
            hit |= {t.id for t in (*old.temporal, *new.temporal) if t.target == name}
        elif section == "hazards" and change.where[-1] == "renamed":
            continue  # no record carries a hazard's id
        elif section == "hazards":
            hit |= {r.id for r in (*old.requirements, *new.requirements) if name in r.mitigates}
        elif section in ("requirements", "temporal") and change.where[-1] == "renamed":
            relabelled.add(change.new)  # its records carry the new id; nothing else changes
        elif section in ("requirements", "temporal") and name is not None:
            hit.add(name)
        elif section == "modes":
            hit.add("mode control")
        # acceptance criteria change no verdict: only the judgement of the results (rvmon.evidence.acceptance)
    for _ in range(len(everything) + 1):  # temporal requirements and modes read other requirements' verdicts
        more = {t.id for t in (*old.temporal, *new.temporal) if t.target in hit or any(r in t.formula for r in hit)}
        if (old.modes or new.modes) and any(tr.requirement in hit for m in (old.modes, new.modes) if m for tr in m.transitions):
            more.add("mode control")
        if more <= hit:
            break
        hit |= more
    return hit | relabelled
