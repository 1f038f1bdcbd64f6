"""AST -> IR: name resolution, units, duplicates and value ranges.

The checker collects every problem it finds (not just the first), each with
the position of the offending token, and only builds the IR when there are
none. Values are converted to SI here and nowhere else.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from pydantic import ValidationError

from rvmon import ir
from rvmon.dsl import ast
from rvmon.dsl.diagnostics import Diagnostic, SpecError
from rvmon.dsl.units import Dimension, UnitError, to_si

_VEHICLE_KEYS = {
    "length": "length",
    "width": "width",
    "wheelbase": "wheelbase",
    "front_overhang": "rear axle to front bumper",
    "reaction_time": "reaction time",
    "max_deceleration": "maximum deceleration",
}
_VEHICLE_DIMENSIONS = {
    "length": Dimension.LENGTH,
    "width": Dimension.LENGTH,
    "wheelbase": Dimension.LENGTH,
    "front_overhang": Dimension.LENGTH,
    "reaction_time": Dimension.TIME,
    "max_deceleration": Dimension.ACCELERATION,
}
_SECTION_NAMES = {
    ast.Vehicle: "vehicle",
    ast.Sources: "sources",
    ast.SafeZone: "safe zone",
    ast.Classes: "classes",
}


class _Checker:
    def __init__(self, path: str):
        self.path = path
        self.problems: list[Diagnostic] = []

    # helpers ---------------------------------------------------------------
    def error(self, message: str, pos: ast.Pos, expected: str | None = None) -> None:
        width = pos.end_column - pos.column if pos.end_line == pos.line else 1
        self.problems.append(Diagnostic(message, pos.line, pos.column, max(1, width), expected))

    def si(self, quantity: ast.Quantity, dimension: Dimension, *, positive: bool = False) -> float:
        try:
            value = to_si(quantity.value, quantity.unit, dimension)
        except UnitError as problem:
            self.error(str(problem), quantity.unit_pos, problem.expected)
            return float("nan")
        if positive and value <= 0:
            self.error(f"{quantity.text} must be greater than zero", quantity.pos)
        elif value < 0:
            self.error(f"{quantity.text} must not be negative", quantity.pos)
        return value

    def node(self, model: type, pos: ast.Pos, **fields):
        """Build an IR node, or None when a value was already reported as wrong."""
        if any(isinstance(v, float) and v != v for v in fields.values()):
            return None
        try:
            return model(**fields)
        except ValidationError as error:
            if not self.problems:  # a range the checker missed: still report it, located
                self.error(f"invalid value: {error.errors(include_url=False)[0]['msg']}", pos)
            return None

    def unknown(self, kind: str, ref: ast.Ref, known: Iterable[str]) -> None:
        known = sorted(known)
        close = difflib.get_close_matches(ref.name, known, n=1, cutoff=0.6)
        message = f"undeclared {kind} '{ref.name}'" + (f"; did you mean '{close[0]}'?" if close else "")
        self.error(message, ref.pos, f"one of the declared {kind}s: {', '.join(known) or '(none)'}")

    # sections --------------------------------------------------------------
    def check(self, tree: ast.SpecFile) -> ir.Spec | None:
        singles: dict[type, ast.Section] = {}
        hazards: list[ast.Hazard] = []
        requirements: list[ast.Requirement] = []
        synonyms: list[ast.Synonym] = []
        for section in tree.sections:
            if isinstance(section, ast.Hazard):
                hazards.append(section)
            elif isinstance(section, ast.Requirement):
                requirements.append(section)
            elif isinstance(section, ast.Classes):
                synonyms.extend(section.synonyms)
            elif type(section) in singles:
                first = singles[type(section)].pos.line
                self.error(f"duplicate '{_SECTION_NAMES[type(section)]}' section (first on line {first})", section.pos)
            else:
                singles[type(section)] = section
        for kind, name in _SECTION_NAMES.items():
            if kind not in singles and kind is not ast.Classes:
                self.error(f"the spec has no '{name}' section", tree.header.pos, f"a '{name}:' section")
        if not requirements:
            self.error(
                "the spec declares no requirement: there is nothing to monitor",
                tree.header.pos,
                "a 'requirement ID \"title\" mitigates HAZARD:' section",
            )

        vehicle = self.vehicle(singles[ast.Vehicle]) if ast.Vehicle in singles else None
        sources = self.sources(singles[ast.Sources]) if ast.Sources in singles else ()
        safe_zone = self.safe_zone(singles[ast.SafeZone]) if ast.SafeZone in singles else None
        class_map = self.synonyms(synonyms)
        checked_hazards = tuple(h for h in (self.hazard(h) for h in self.unique(hazards, requirements)) if h)
        checked_requirements = tuple(r for r in (self.requirement(r, hazards, singles.get(ast.Sources)) for r in requirements) if r)
        if self.problems or vehicle is None or safe_zone is None:
            return None
        return ir.Spec(
            name=tree.header.name,
            version=tree.header.version,
            path=self.path,
            vehicle=vehicle,
            sources=sources,
            safe_zone=safe_zone,
            class_synonyms=class_map,
            hazards=checked_hazards,
            requirements=checked_requirements,
        )

    def unique(self, hazards: list[ast.Hazard], requirements: list[ast.Requirement]) -> list[ast.Hazard]:
        seen: dict[str, int] = {}
        for node in sorted([*hazards, *requirements], key=lambda n: (n.pos.line, n.pos.column)):
            if node.id in seen:
                self.error(f"duplicate id '{node.id}' (first declared on line {seen[node.id]})", node.id_pos, "a new, unique id")
            else:
                seen[node.id] = node.pos.line
        return hazards

    def vehicle(self, node: ast.Vehicle) -> ir.Vehicle | None:
        values: dict[str, float] = {}
        for prop in node.props:
            if prop.key in values:
                self.error(f"'{_VEHICLE_KEYS[prop.key]}' is given twice", prop.pos)
                continue
            values[prop.key] = self.si(prop.quantity, _VEHICLE_DIMENSIONS[prop.key], positive=prop.key not in ("reaction_time",))
        missing = [label for key, label in _VEHICLE_KEYS.items() if key not in values]
        if missing:
            self.error(f"the vehicle is missing: {', '.join(missing)}", node.pos, ", ".join(f"'{m} <quantity>'" for m in missing))
            return None
        if values["front_overhang"] > values["length"]:
            prop = next(p for p in node.props if p.key == "front_overhang")
            self.error("the rear axle cannot be more than the vehicle length behind the front bumper", prop.quantity.pos)
        return self.node(ir.Vehicle, node.pos, name=node.name, line=node.pos.line, **values)

    def sources(self, node: ast.Sources) -> tuple[ir.Source, ...]:
        out: list[ir.Source] = []
        seen: dict[str, int] = {}
        for decl in node.decls:
            if decl.name in seen:
                what = "the ego state" if decl.kind == "ego" else f"source '{decl.name}'"
                self.error(f"{what} is declared twice (first on line {seen[decl.name]})", decl.pos)
                continue
            seen[decl.name] = decl.pos.line
            stale = self.si(decl.stale_after, Dimension.TIME, positive=True)
            source = self.node(ir.Source, decl.pos, name=decl.name, kind=decl.kind, stale_after=stale, line=decl.pos.line)
            if source is not None:
                out.append(source)
        if "ego" not in seen:
            self.error("the safe zone needs the ego state: declare it as a source", node.pos, "'ego state, stale after <time>'")
        if sum(1 for d in node.decls if d.kind == "objects") < 2:
            self.error("at least two object-list sources are needed to compare", node.pos, "'<name> object list, stale after <time>'")
        return tuple(out)

    def safe_zone(self, node: ast.SafeZone) -> ir.SafeZone | None:
        zones: dict[str, ir.Zone] = {}
        for decl in node.zones:
            if decl.zone in zones:
                self.error(f"the {decl.zone} zone is given twice", decl.pos)
                continue
            length = self.si(decl.length, Dimension.LENGTH)
            lateral = self.si(decl.lateral, Dimension.LENGTH)
            zones[decl.zone] = self.node(ir.Zone, decl.pos, length=length, lateral_margin=lateral, line=decl.pos.line)
        for zone, sentence in (
            ("clear", "clear zone extends <length> beyond the stopping distance, <length> to each side"),
            ("focus", "focus zone extends <length> beyond the clear zone, <length> to each side"),
        ):
            if zone not in zones:
                self.error(f"the safe zone has no {zone} zone", node.pos, f"'{sentence}'")
        if len(zones) < 2 or None in zones.values():
            return None
        return ir.SafeZone(clear=zones["clear"], focus=zones["focus"])

    def synonyms(self, groups: list[ast.Synonym]) -> dict[str, str]:
        """Merge synonym groups (transitively); each class maps to its merged group's first-written name."""
        canonical: dict[str, str] = {}
        for group in groups:
            names = [name.casefold() for name in group.classes]
            for name, pos in zip(names, group.class_pos, strict=True):
                if not name.strip():
                    self.error("a class name must not be empty", pos)
            roots = {canonical.get(n, n) for n in names}
            # The group joins the earliest group it shares a class with, keeping that group's name.
            target = next((canonical[n] for n in names if n in canonical), names[0])
            for cls, root in list(canonical.items()):
                if root in roots:
                    canonical[cls] = target
            for name in names:
                canonical[name] = target
        return {cls: root for cls, root in sorted(canonical.items()) if cls != root}

    def hazard(self, node: ast.Hazard) -> ir.Hazard | None:
        class_line: int | None = None
        thresholds: dict[str, ir.Threshold] = {}
        floor: tuple[float, int] | None = None
        for clause in node.clauses:
            if isinstance(clause, ast.ClassEqual):
                if class_line is not None:
                    self.error(f"'class must be equal' is given twice (first on line {class_line})", clause.pos)
                class_line = clause.pos.line
            elif isinstance(clause, ast.Tolerance):
                if clause.attribute in thresholds:
                    self.error(
                        f"the {clause.attribute} threshold is given twice (first on line {thresholds[clause.attribute].line})", clause.pos
                    )
                    continue
                limit = self.si(clause.limit, Dimension.LENGTH)
                threshold = self.node(ir.Threshold, clause.pos, attribute=clause.attribute, limit=limit, line=clause.pos.line)
                if threshold is not None:
                    thresholds[clause.attribute] = threshold
            else:
                if floor is not None:
                    self.error(f"the confidence floor is given twice (first on line {floor[1]})", clause.pos)
                elif not 0.0 <= clause.value <= 1.0:
                    self.error(f"confidence {clause.text} is outside [0, 1]", clause.pos, "a number between 0 and 1, e.g. 0.30")
                else:
                    floor = (clause.value, clause.pos.line)
        if class_line is None and not thresholds:
            self.error(
                f"hazard {node.id} sets no threshold: any two objects would match",
                node.id_pos,
                "'class must be equal' or '<attribute> may differ by at most <length>'",
            )
            return None
        ordered = tuple(thresholds[a] for a in ir.ATTRIBUTES if a in thresholds)
        return self.node(
            ir.Hazard,
            node.pos,
            id=node.id,
            title=node.title,
            asil=node.asil,
            class_equal_line=class_line,
            thresholds=ordered,
            confidence_floor=floor[0] if floor else None,
            confidence_floor_line=floor[1] if floor else None,
            line=node.pos.line,
        )

    def requirement(self, node: ast.Requirement, hazards: list[ast.Hazard], sources: ast.Sources | None) -> ir.Requirement | None:
        hazard_ids = {h.id for h in hazards}
        object_sources = {d.name for d in sources.decls if d.kind == "objects"} if sources else set()
        ok = True
        seen_hazards: set[str] = set()
        for ref in node.mitigates:
            if ref.name not in hazard_ids:
                self.unknown("hazard", ref, hazard_ids)
                ok = False
            elif ref.name in seen_hazards:
                self.error(f"hazard '{ref.name}' is named twice", ref.pos)
                ok = False
            seen_hazards.add(ref.name)
        seen_sources: list[str] = []
        for ref in node.sources:
            if ref.name == "ego":
                self.error(
                    "the ego state is not an object list and cannot be compared",
                    ref.pos,
                    f"object-list sources: {', '.join(sorted(object_sources))}",
                )
                ok = False
            elif ref.name not in object_sources:
                self.unknown("source", ref, object_sources)
                ok = False
            elif ref.name in seen_sources:
                self.error(f"source '{ref.name}' is named twice", ref.pos)
                ok = False
            seen_sources.append(ref.name)
        if len(set(seen_sources)) < 2:
            self.error("a consistency requirement needs at least two different sources", node.sources[0].pos, "'using camera and lidar'")
            ok = False
        if not ok:
            return None
        return self.node(
            ir.Requirement,
            node.pos,
            id=node.id,
            title=node.title,
            mitigates=tuple(r.name for r in node.mitigates),
            subject=node.subject,
            sources=tuple(seen_sources),
            line=node.pos.line,
        )


def check(tree: ast.SpecFile, text: str, path: str = "<spec>") -> ir.Spec:
    """Check an AST and build the IR, or raise :class:`SpecError` listing every problem."""
    checker = _Checker(path)
    spec = checker.check(tree)
    if checker.problems or spec is None:
        raise SpecError(path, text, checker.problems or [Diagnostic("the spec is incomplete", 1, 1)])
    return spec
