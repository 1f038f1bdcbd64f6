"""AST -> IR: name resolution, units, duplicates and value ranges.

The checker collects every problem it finds (not just the first), each with
the position of the offending token, and only builds the IR when there are
none. Values are converted to SI here and nowhere else, and every quantity
must be finite and inside the physical range of what it states
(:data:`RANGES`): a spec never compiles to a check that cannot fail.
Warnings (a hazard no requirement mitigates, a Mode Control that can never
react) do not stop compilation; ``rvmon check --strict`` treats them as errors.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable

import msgspec

from rvmon.diagnostics import Diagnostic, SpecError
from rvmon.dsl import ast, ir
from rvmon.dsl.signals import CORE_STATUSES, TEMPORAL_STATUSES, signal_types
from rvmon.temporal import ast as fast
from rvmon.temporal import compile_formula, patterns
from rvmon.temporal.parser import FormulaError, parse_formula
from rvmon.temporal.tautology import is_tautology
from rvmon.units import SI_UNIT, Dimension, UnitError, to_si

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


class Range(msgspec.Struct, frozen=True):
    """The physical range of one kind of quantity, in SI units."""

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False

    def contains(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def render(self, unit: str) -> str:
        return f"{'(' if self.low_open else '['}{self.low:g} {unit}, {self.high:g} {unit}{')' if self.high_open else ']'}"


#: What each quantity of a spec may be (SI). Outside: a located error that names the range.
RANGES: dict[str, Range] = {
    "vehicle length": Range(0, 50, low_open=True),
    "vehicle width": Range(0, 10, low_open=True),
    "wheelbase": Range(0, 50, low_open=True),
    "rear axle to front bumper": Range(0, 50, low_open=True),
    "reaction time": Range(0, 10),
    "maximum deceleration": Range(0, 50, low_open=True),
    "staleness limit": Range(0, 60, low_open=True),
    "zone length": Range(0, 1000, low_open=True),
    "lateral margin": Range(0, 100),
    "threshold": Range(0, 1000),
    "duration": Range(0, 86_400, low_open=True),
    "speed": Range(-150, 150),
    "steering angle": Range(-math.pi / 2, math.pi / 2, low_open=True, high_open=True),
    "acceleration": Range(-100, 100),
    "focal length": Range(0, 100_000, low_open=True),
    "principal point": Range(0, 100_000),
    "image size": Range(0, 100_000, low_open=True),
    "camera position": Range(-100, 100),
    "camera angle": Range(-math.pi, math.pi),
    "maximum speed": Range(0, 150, low_open=True),
    "maximum steering angle": Range(0, math.pi / 2, low_open=True, high_open=True),
}
_VEHICLE_RANGES = {
    "length": "vehicle length",
    "width": "vehicle width",
    "wheelbase": "wheelbase",
    "front_overhang": "rear axle to front bumper",
    "reaction_time": "reaction time",
    "max_deceleration": "maximum deceleration",
}
#: Counts ('at most N times') and priorities are whole numbers up to this.
MAX_COUNT = 1_000_000
#: The largest objects-per-list limit a spec may set: the matching's cost grows with its square.
MAX_OBJECTS_LIMIT = 2_000
_SECTION_NAMES = {
    ast.Vehicle: "vehicle",
    ast.Cameras: "cameras",
    ast.Sources: "sources",
    ast.SafeZone: "safe zone",
    ast.Classes: "classes",
    ast.ModeControl: "mode control",
    ast.OperatingDomain: "operating domain",
    ast.Acceptance: "acceptance",
}
_OPTIONAL_SECTIONS = (ast.Classes, ast.ModeControl, ast.Cameras, ast.OperatingDomain, ast.Acceptance)
_DOMAIN_LIMITS = {
    "max_speed": ("speed", Dimension.SPEED, "maximum speed"),
    "max_steering_angle": ("steering angle", Dimension.ANGLE, "maximum steering angle"),
}


class _Checker:
    def __init__(self, path: str):
        self.path = path
        self.problems: list[Diagnostic] = []
        self.warnings: list[Diagnostic] = []
        self.hazard_ids: frozenset[str] = frozenset()  # the declared hazards, set in check(): O(1) look-ups in big specs

    # helpers ---------------------------------------------------------------
    def error(self, message: str, pos: ast.Pos, expected: str | None = None) -> None:
        width = pos.end_column - pos.column if pos.end_line == pos.line else 1
        self.problems.append(Diagnostic(message, pos.line, pos.column, max(1, width), expected))

    def warn(self, message: str, pos: ast.Pos, expected: str | None = None) -> None:
        width = pos.end_column - pos.column if pos.end_line == pos.line else 1
        self.warnings.append(Diagnostic(message, pos.line, pos.column, max(1, width), expected, "warning"))

    def si(self, quantity: ast.Quantity, dimension: Dimension, what: str) -> float:
        """The quantity in SI, or NaN after reporting a wrong unit, a non-finite value or one outside ``RANGES[what]``."""
        try:
            value = to_si(quantity.value, quantity.unit, dimension)
        except UnitError as problem:
            self.error(str(problem), quantity.unit_pos, problem.expected)
            return math.nan
        allowed = RANGES[what]
        unit = SI_UNIT[dimension]
        if not math.isfinite(value):
            self.error(f"{quantity.text} is not a finite number", quantity.pos, f"a {what} in {allowed.render(unit)}")
            return math.nan
        if not allowed.contains(value):
            if allowed.low == 0 and allowed.low_open and value <= 0:
                message = f"{quantity.text} must be greater than zero"
            elif allowed.low == 0 and value < 0:
                message = f"{quantity.text} must not be negative"
            else:
                message = f"{quantity.text} is outside the physical range of a {what}"
            self.error(message, quantity.pos, f"a {what} in {allowed.render(unit)}")
            return math.nan
        return value

    def node(self, model: type, pos: ast.Pos, **fields):
        """Build an IR node, or None when a value was already reported as wrong."""
        if any(isinstance(v, float) and v != v for v in fields.values()):
            return None
        try:
            return ir.build(model, **fields)
        except msgspec.ValidationError as error:
            if not self.problems:  # a range the checker missed: still report it, located
                self.error(f"invalid value: {error}", pos)
            return None

    def unknown(self, kind: str, ref: ast.Ref, known: Iterable[str]) -> None:
        known = sorted(known)
        close = difflib.get_close_matches(ref.name, known, n=1, cutoff=0.6)
        message = f"undeclared {kind} '{ref.name}'" + (f"; did you mean '{close[0]}'?" if close else "")
        self.error(message, ref.pos, f"one of the declared {kind}s: {', '.join(known) or '(none)'}")

    # sections --------------------------------------------------------------
    def check(self, tree: ast.SpecFile) -> ir.Spec | None:
        self.alignment_line: int | None = None
        singles: dict[type, ast.Section] = {}
        hazards: list[ast.Hazard] = []
        requirements: list[ast.Requirement] = []
        temporal: list[ast.TemporalRequirement] = []
        synonyms: list[ast.Synonym] = []
        for section in tree.sections:
            if isinstance(section, ast.Hazard):
                hazards.append(section)
            elif isinstance(section, ast.Requirement):
                requirements.append(section)
            elif isinstance(section, ast.TemporalRequirement):
                temporal.append(section)
            elif isinstance(section, ast.Classes):
                synonyms.extend(section.synonyms)
            elif type(section) in singles:
                first = singles[type(section)].pos.line
                self.error(f"duplicate '{_SECTION_NAMES[type(section)]}' section (first on line {first})", section.pos)
            else:
                singles[type(section)] = section
        for kind, name in _SECTION_NAMES.items():
            if kind not in singles and kind not in _OPTIONAL_SECTIONS:
                self.error(f"the spec has no '{name}' section", tree.header.pos, f"a '{name}:' section")
        if not requirements:
            self.error(
                "the spec declares no requirement: there is nothing to monitor",
                tree.header.pos,
                "a 'requirement ID \"title\" mitigates HAZARD:' section",
            )

        vehicle = self.vehicle(singles[ast.Vehicle]) if ast.Vehicle in singles else None
        cameras = self.cameras(singles[ast.Cameras]) if ast.Cameras in singles else ()
        self.camera_names = {c.name for c in cameras}
        sources = self.sources(singles[ast.Sources]) if ast.Sources in singles else ()
        safe_zone = self.safe_zone(singles[ast.SafeZone]) if ast.SafeZone in singles else None
        class_map = self.synonyms(synonyms)
        self.hazard_ids = frozenset(h.id for h in hazards)
        checked_hazards = tuple(h for h in (self.hazard(h) for h in self.unique(hazards, [*requirements, *temporal])) if h)
        checked_requirements = tuple(r for r in (self.requirement(r, hazards, singles.get(ast.Sources)) for r in requirements) if r)
        names = _Names(requirements, temporal, singles.get(ast.Sources))
        checked_temporal = tuple(t for t in (_check_temporal(self, t, hazards, names) for t in temporal) if t)
        modes = _check_modes(self, singles[ast.ModeControl], names) if ast.ModeControl in singles else None
        self.traceability(hazards, requirements, temporal)
        domain = self.domain(singles[ast.OperatingDomain], vehicle, safe_zone) if ast.OperatingDomain in singles else None
        acceptance = _check_acceptance(self, singles[ast.Acceptance], names) if ast.Acceptance in singles else ()
        if self.problems or vehicle is None or safe_zone is None:
            return None
        return ir.build(
            ir.Spec,
            name=tree.header.name,
            version=tree.header.version,
            path=self.path,
            vehicle=vehicle,
            cameras=cameras,
            sources=sources,
            safe_zone=safe_zone,
            class_synonyms=class_map,
            hazards=checked_hazards,
            requirements=checked_requirements,
            temporal=checked_temporal,
            modes=modes,
            time_alignment_line=self.alignment_line,
            domain=domain,
            acceptance=acceptance,
        )

    def traceability(self, hazards: list[ast.Hazard], requirements: list[ast.Requirement], temporal: list[ast.TemporalRequirement]) -> None:
        """Warnings: a hazard no requirement mitigates, a temporal requirement traced to no hazard."""
        mitigated = {ref.name for node in [*requirements, *temporal] for ref in node.mitigates}
        for hazard in hazards:
            if hazard.id not in mitigated:
                self.warn(
                    f"hazard {hazard.id} is mitigated by no requirement: its thresholds are never checked",
                    hazard.id_pos,
                    f"'... mitigates {hazard.id}' in a requirement",
                )
        for node in temporal:
            if not node.mitigates:
                self.warn(
                    f"requirement {node.id} is traced to no hazard", node.id_pos, f"'requirement {node.id} \"...\" mitigates <HAZARD>:'"
                )

    def unique(self, hazards: list[ast.Hazard], requirements: list) -> list[ast.Hazard]:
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
            values[prop.key] = self.si(prop.quantity, _VEHICLE_DIMENSIONS[prop.key], _VEHICLE_RANGES[prop.key])
        missing = [label for key, label in _VEHICLE_KEYS.items() if key not in values]
        if missing:
            self.error(f"the vehicle is missing: {', '.join(missing)}", node.pos, ", ".join(f"'{m} <quantity>'" for m in missing))
            return None
        if values["front_overhang"] > values["length"]:
            prop = next(p for p in node.props if p.key == "front_overhang")
            self.error("the rear axle cannot be more than the vehicle length behind the front bumper", prop.quantity.pos)
        return self.node(ir.Vehicle, node.pos, name=node.name, line=node.pos.line, **values)

    def domain(self, node: ast.OperatingDomain, vehicle: ir.Vehicle | None, zones: ir.SafeZone | None) -> ir.OperatingDomain | None:
        """The operating domain, and a located error where the ROI is not defined at its edge."""
        values: dict[str, float] = {}
        lines: dict[str, int] = {}
        for limit in node.limits:
            words, dimension, what = _DOMAIN_LIMITS[limit.key]
            if limit.key in values:
                self.error(f"the operating domain gives the {words} twice (first on line {lines[limit.key]})", limit.pos)
                continue
            values[limit.key] = self.si(limit.quantity, dimension, what)
            lines[limit.key] = limit.pos.line
        if "max_speed" not in values:
            self.error("the operating domain needs a maximum speed", node.pos, "'speed at most <speed>', e.g. 'speed at most 30 m/s'")
            return None
        domain = self.node(
            ir.OperatingDomain, node.pos, max_speed=values["max_speed"], max_steering_angle=values.get("max_steering_angle"),
            max_speed_line=lines["max_speed"], max_steering_angle_line=lines.get("max_steering_angle"), line=node.pos.line,
        )  # fmt: skip
        if domain is not None and vehicle is not None and zones is not None:
            self.roi_over(domain, vehicle, zones, node)
        return domain

    def roi_over(self, domain: ir.OperatingDomain, vehicle: ir.Vehicle, zones: ir.SafeZone, node: ast.OperatingDomain) -> None:
        """The ROI must be finite at every ego state of the domain: its corners bound the stopping distance and curvature."""
        from rvmon.monitor.safe_zone import RoiError, SafeZone

        geometry = SafeZone(vehicle, zones, cache_size=0)
        steering = domain.max_steering_angle or 0.0
        for speed in (domain.max_speed, -domain.max_speed):
            for angle in (steering, -steering):
                try:
                    geometry._compute(speed, angle)
                except RoiError as error:
                    self.error(
                        f"the ROI is not defined over the whole operating domain: {error}",
                        node.pos,
                        "a smaller maximum speed, or a vehicle whose stopping distance is finite at it",
                    )
                    return

    def sources(self, node: ast.Sources) -> tuple[ir.Source, ...]:
        out: list[ir.Source] = []
        seen: dict[str, int] = {}
        for decl in node.decls:
            if isinstance(decl, ast.Alignment):
                if self.alignment_line is not None:
                    self.error(f"time alignment is declared twice (first on line {self.alignment_line})", decl.pos)
                self.alignment_line = decl.pos.line
                continue
            if decl.name in seen:
                what = "the ego state" if decl.kind == "ego" else f"source '{decl.name}'"
                self.error(f"{what} is declared twice (first on line {seen[decl.name]})", decl.pos)
                continue
            seen[decl.name] = decl.pos.line
            stale = self.si(decl.stale_after, Dimension.TIME, "staleness limit")
            limit = ir.DEFAULT_MAX_OBJECTS
            if decl.max_objects is not None:
                if not (decl.max_objects.is_integer() and 1 <= decl.max_objects <= MAX_OBJECTS_LIMIT):
                    self.error(
                        f"at most {decl.max_objects_text} objects: the limit must be a whole number from 1 to {MAX_OBJECTS_LIMIT}",
                        decl.max_objects_pos or decl.pos,
                        f"e.g. 'at most {ir.DEFAULT_MAX_OBJECTS} objects'",
                    )
                    continue
                limit = int(decl.max_objects)
            if decl.camera is not None and decl.camera not in self.camera_names:
                self.unknown_camera(decl)
                continue
            source = self.node(
                ir.Source,
                decl.pos,
                name=decl.name,
                kind=decl.kind,
                stale_after=stale,
                max_objects=limit,
                camera=None if decl.projected else decl.camera,
                projected_into=decl.camera if decl.projected else None,
                line=decl.pos.line,
            )
            if source is not None:
                out.append(source)
        if "ego" not in seen:
            self.error("the safe zone needs the ego state: declare it as a source", node.pos, "'ego state, stale after <time>'")
        if sum(1 for d in node.decls if d.kind == "objects") < 2:
            self.error("at least two object-list sources are needed to compare", node.pos, "'<name> object list, stale after <time>'")
        return tuple(out)

    def cameras(self, node: ast.Cameras) -> tuple[ir.Camera, ...]:
        out, seen = [], {}
        for decl in node.decls:
            if decl.name in seen:
                self.error(f"camera '{decl.name}' is declared twice (first on line {seen[decl.name]})", decl.pos)
                continue
            seen[decl.name] = decl.pos.line
            fx, fy = (self.si(q, Dimension.PIXELS, "focal length") for q in decl.focal)
            width, height = (self.si(q, Dimension.PIXELS, "image size") for q in decl.image)
            cx, cy = (self.si(q, Dimension.PIXELS, "principal point") for q in decl.principal)
            x, y, z = (self.si(q, Dimension.LENGTH, "camera position") for q in decl.position)
            yaw, pitch, roll = (self.si(q, Dimension.ANGLE, "camera angle") for q in decl.angles)
            for value, limit, quantity, axis in ((cx, width, decl.principal[0], "width"), (cy, height, decl.principal[1], "height")):
                if value == value and limit == limit and value > limit:
                    message = f"the principal point lies outside the image ({value:g} px > the image {axis} of {limit:g} px)"
                    self.error(message, quantity.pos)
            camera = self.node(
                ir.Camera, decl.pos, name=decl.name, fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height,
                x=x, y=y, z=z, yaw=yaw, pitch=pitch, roll=roll, line=decl.pos.line,
            )  # fmt: skip
            if camera is not None:
                out.append(camera)
        return tuple(out)

    def unknown_camera(self, decl: ast.SourceDecl) -> None:
        known = sorted(self.camera_names)
        hint = f"a camera declared in the 'cameras:' section ({', '.join(known)})" if known else "a 'cameras:' section declaring it"
        self.error(f"source '{decl.name}': no camera '{decl.camera}' is declared", decl.camera_pos or decl.pos, hint)

    def safe_zone(self, node: ast.SafeZone) -> ir.SafeZone | None:
        zones: dict[str, ir.Zone] = {}
        for decl in node.zones:
            if decl.zone in zones:
                self.error(f"the {decl.zone} zone is given twice", decl.pos)
                continue
            length = self.si(decl.length, Dimension.LENGTH, "zone length")
            lateral = self.si(decl.lateral, Dimension.LENGTH, "lateral margin")
            zones[decl.zone] = self.node(ir.Zone, decl.pos, length=length, lateral_margin=lateral, line=decl.pos.line)
        for zone, sentence in (
            ("clear", "clear zone extends <length> beyond the stopping distance, <length> to each side"),
            ("focus", "focus zone extends <length> beyond the clear zone, <length> to each side"),
        ):
            if zone not in zones:
                self.error(f"the safe zone has no {zone} zone", node.pos, f"'{sentence}'")
        if len(zones) < 2 or None in zones.values():
            return None
        return ir.build(ir.SafeZone, clear=zones["clear"], focus=zones["focus"])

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
        iou: tuple[float, int] | None = None
        for clause in node.clauses:
            if isinstance(clause, ast.IouFloor):
                if iou is not None:
                    self.error(f"the IoU bound is given twice (first on line {iou[1]})", clause.pos)
                elif not 0.0 < clause.value <= 1.0:
                    self.error(
                        f"an IoU of {clause.text} is outside (0, 1]",
                        clause.value_pos or clause.pos,
                        "a number above 0 and at most 1, e.g. 0.5",
                    )
                else:
                    iou = (clause.value, clause.pos.line)
            elif isinstance(clause, ast.ClassEqual):
                if class_line is not None:
                    self.error(f"'class must be equal' is given twice (first on line {class_line})", clause.pos)
                class_line = clause.pos.line
            elif isinstance(clause, ast.Tolerance):
                if clause.attribute in thresholds:
                    self.error(
                        f"the {clause.attribute} threshold is given twice (first on line {thresholds[clause.attribute].line})", clause.pos
                    )
                    continue
                limit = self.si(clause.limit, Dimension.LENGTH, "threshold")
                threshold = self.node(ir.Threshold, clause.pos, attribute=clause.attribute, limit=limit, line=clause.pos.line)
                if threshold is not None:
                    thresholds[clause.attribute] = threshold
            else:
                if floor is not None:
                    self.error(f"the confidence floor is given twice (first on line {floor[1]})", clause.pos)
                elif not 0.0 <= clause.value <= 1.0:
                    self.error(
                        f"confidence {clause.text} is outside [0, 1]", clause.value_pos or clause.pos, "a number between 0 and 1, e.g. 0.30"
                    )
                else:
                    floor = (clause.value, clause.pos.line)
        if class_line is None and not thresholds and iou is None:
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
            iou_floor=iou[0] if iou else None,
            iou_floor_line=iou[1] if iou else None,
            line=node.pos.line,
        )

    def requirement(self, node: ast.Requirement, hazards: list[ast.Hazard], sources: ast.Sources | None) -> ir.Requirement | None:
        hazard_ids = self.hazard_ids
        object_sources = {d.name for d in sources.decls if d.kind == "objects"} if sources else set()
        ok = True
        if not node.mitigates:
            self.error(
                f"requirement {node.id} mitigates no hazard, so it has no threshold to check: any one-to-one pairing would pass",
                node.id_pos,
                f"'requirement {node.id} \"...\" mitigates <HAZARD>:' naming a hazard that sets thresholds",
            )
            ok = False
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


class _Names:
    """What a temporal sentence or a mode transition may refer to."""

    def __init__(self, requirements: list[ast.Requirement], temporal: list[ast.TemporalRequirement], sources: ast.Sources | None):
        # ordered sets (dicts): membership in O(1), the declared order for messages
        self.core = dict.fromkeys(r.id for r in requirements)
        self.temporal = dict.fromkeys(t.id for t in temporal)
        self.object_sources = dict.fromkeys(d.name for d in sources.decls if d.kind == "objects") if sources else {}

    def signals(self) -> dict[str, str]:
        """Signal name -> 'bool' or 'number', as formulas may read them (rvmon.dsl.signals)."""
        return signal_types(self.core, self.object_sources)


_SCOPE_DIMENSIONS = {"speed": Dimension.SPEED, "steering_angle": Dimension.ANGLE, "acceleration": Dimension.ACCELERATION}


def _check_temporal(checker: _Checker, node: ast.TemporalRequirement, hazards: list[ast.Hazard], names: _Names):
    ok = True
    for ref in node.mitigates:
        if ref.name not in checker.hazard_ids:
            checker.unknown("hazard", ref, [h.id for h in hazards])
            ok = False
    scope = None
    if node.scope is not None:
        value = checker.si(node.scope.quantity, _SCOPE_DIMENSIONS[node.scope.signal], node.scope.signal.replace("_", " "))
        if value == value:
            scope = patterns.scope_formula(node.scope.signal, node.scope.comparison, value)
        else:
            ok = False
    clause = node.clause
    duration = None
    if clause.duration is not None:
        duration = checker.si(clause.duration, Dimension.TIME, "duration")
        ok &= duration == duration and duration > 0
    target = clause.target.name if clause.target else None
    if clause.kind in ("tolerated_for", "tolerated_times"):
        if target in names.temporal:
            checker.error(f"'{target}' is a temporal requirement; these sentences speak of consistency requirements", clause.target.pos)
            ok = False
        elif target not in names.core:
            checker.unknown("requirement", clause.target, names.core)
            ok = False
        if clause.kind == "tolerated_times" and (clause.times is None or clause.times > MAX_COUNT):
            checker.error(f"the number of times must be a whole number from 0 to {MAX_COUNT}", clause.times_pos, "e.g. 3")
            ok = False
    if clause.kind == "never_silent" and target not in names.object_sources:
        checker.unknown("source", clause.target, names.object_sources)
        ok = False
    formula = None
    if ok and clause.kind == "tolerated_for":
        formula = patterns.tolerated_for(target, clause.verdict, duration, scope)
    elif ok and clause.kind == "tolerated_times":
        formula = patterns.tolerated_times(target, clause.verdict, clause.times, duration, scope)
    elif ok and clause.kind == "never_silent":
        formula = patterns.never_silent(target, duration, scope)
    elif clause.kind == "formula":
        formula = _check_formula(checker, clause.formula, clause.formula_pos, names)
    if ok and formula is not None and node.semantics == "piecewise" and "count[" in formula:
        checker.error(
            "counting instants ('at most N times', count[...]) has no meaning in the piecewise semantics",
            node.semantics_pos or node.pos,
            "'with points semantics'",
        )
        ok = False
    if ok and formula is not None and not _compiles(checker, formula, node.semantics, clause.formula_pos or clause.pos):
        ok = False
    if ok and formula is not None and is_tautology(parse_formula(formula)):
        where = clause.formula_pos if clause.kind == "formula" and clause.formula_pos else clause.pos
        checker.error(
            f"requirement {node.id} can never be violated: its formula {formula!r} is true at every instant",
            where,
            "a formula that some trace makes false",
        )
        ok = False
    if not ok or formula is None:
        return None
    return checker.node(
        ir.TemporalRequirement,
        node.pos,
        id=node.id,
        title=node.title,
        mitigates=tuple(r.name for r in node.mitigates),
        kind=clause.kind,
        formula=formula,
        target=target,
        verdict=clause.verdict,
        duration=duration,
        times=clause.times,
        semantics=node.semantics,
        line=node.pos.line,
    )


#: Units of an exposure ('per 1000 h'): hours driven, kilometres driven, object lists evaluated.
EXPOSURE_UNITS = {"h": "h", "km": "km", "lists": "lists", "list": "lists"}
#: The largest exposure a rate may be stated per, in its own unit.
MAX_EXPOSURE = 1e12
_EXPOSURE_HINT = "an exposure: h (hours driven), km (kilometres driven) or lists (object lists evaluated)"
_ACCEPTED_VERDICTS = {"core": ("inconsistent", "no_data"), "temporal": ("violated", "no_data")}
_VERDICT_WORDS = {"inconsistent": "inconsistent", "violated": "violated", "no_data": "without data"}


def _check_acceptance(checker: _Checker, node: ast.Acceptance, names: _Names) -> tuple[ir.Criterion, ...]:
    """The acceptance criteria; each bounds one thing (its key) at most once."""
    out: list[ir.Criterion] = []
    seen: dict[str, int] = {}
    for criterion in node.criteria:
        checked = _check_criterion(checker, criterion, names)
        if checked is None:
            continue
        if checked.key in seen:
            checker.error(f"an acceptance criterion on {checked.key} is given twice (first on line {seen[checked.key]})", criterion.pos)
            continue
        seen[checked.key] = checked.line
        out.append(checked)
    return tuple(out)


def _check_criterion(checker: _Checker, node: ast.Criterion, names: _Names) -> ir.Criterion | None:
    if node.kind == "complete":
        key = "every drive complete"
        return checker.node(ir.Criterion, node.pos, key=key, kind="complete", text=node.text, without_rejections=node.without_rejections,
                            line=node.pos.line)  # fmt: skip
    target = node.target
    kind = "core" if target.name in names.core else "temporal" if target.name in names.temporal else None
    if kind is None:
        checker.unknown("requirement", target, [*names.core, *names.temporal])
        return None
    if node.verdict not in _ACCEPTED_VERDICTS[kind]:
        what = "a consistency" if kind == "core" else "a temporal"
        allowed = " or ".join(f"'{_VERDICT_WORDS[v]}'" for v in _ACCEPTED_VERDICTS[kind])
        checker.error(f"{target.name} is {what} requirement: it is never '{_VERDICT_WORDS[node.verdict]}'", target.pos, allowed)
        return None
    if node.kind == "rate":
        return _check_rate(checker, node)
    return _check_fraction(checker, node)


def _check_rate(checker: _Checker, node: ast.Criterion) -> ir.Criterion | None:
    ok = True
    if node.times is None or not node.times.is_integer() or not 0 <= node.times <= MAX_COUNT:
        checker.error(
            f"the number of times must be a whole number from 1 to {MAX_COUNT}", node.times_pos or node.pos, "e.g. 'at most 3 times'"
        )
        ok = False
    elif node.times == 0:
        checker.error(
            "a criterion that allows no episode at all can never be shown by driving: no exposure bounds a rate of zero",
            node.times_pos or node.pos,
            "'at most once per <exposure>'",
        )
        ok = False
    exposure = _exposure(checker, node.exposure)
    confidence = _confidence(checker, node, required=True)
    if not ok or exposure is None or confidence != confidence:
        return None
    unit, per = exposure
    return checker.node(
        ir.Criterion, node.pos, key=f"{node.target.name} {node.verdict} per {unit}", kind="rate", text=node.text,
        requirement=node.target.name, verdict=node.verdict, count=int(node.times), per=per, exposure=unit, confidence=confidence,
        line=node.pos.line,
    )  # fmt: skip


def _check_fraction(checker: _Checker, node: ast.Criterion) -> ir.Criterion | None:
    measured = node.of == "time"  # a share of the driving time is measured, a share of the verdicts estimated
    allowed = Range(0, 100, high_open=True) if measured else Range(0, 100, low_open=True, high_open=True)
    fraction = _percent(checker, node.limit, allowed, "share")
    confidence = _confidence(checker, node, required=not measured)
    if fraction != fraction or confidence != confidence:
        return None
    of = "the driving time" if measured else "its verdicts"
    return checker.node(
        ir.Criterion, node.pos, key=f"{node.target.name} {node.verdict} of {of}", kind="fraction", text=node.text,
        requirement=node.target.name, verdict=node.verdict, fraction=fraction, of=node.of, confidence=confidence, line=node.pos.line,
    )  # fmt: skip


def _exposure(checker: _Checker, quantity: ast.Quantity) -> tuple[str, float] | None:
    unit = EXPOSURE_UNITS.get(quantity.unit)
    if unit is None:
        checker.error(f"unknown unit '{quantity.unit}' for an exposure", quantity.unit_pos, _EXPOSURE_HINT)
        return None
    if not (math.isfinite(quantity.value) and 0 < quantity.value <= MAX_EXPOSURE):
        checker.error(f"an exposure of {quantity.text} is outside (0, {MAX_EXPOSURE:g} {unit}]", quantity.pos, "e.g. 'per 1000 h'")
        return None
    return unit, quantity.value


def _confidence(checker: _Checker, node: ast.Criterion, required: bool) -> float | None:
    """The confidence as a fraction; None where the criterion has none; NaN after an error."""
    if node.confidence is None:
        if required:
            checker.error("this criterion needs its confidence", node.pos, "', at 95 % confidence' at the end of the sentence")
            return math.nan
        return None
    if not required:
        checker.error(
            "a share of the driving time is measured, not estimated: it has no confidence",
            node.confidence.pos,
            "no ', at ... confidence', or 'of its verdicts' for a bound at a confidence",
        )
        return math.nan
    return _percent(checker, node.confidence, Range(50, 100, high_open=True), "confidence")


def _percent(checker: _Checker, quantity: ast.Quantity, allowed: Range, what: str) -> float:
    """A percentage as a fraction, or NaN after reporting a unit other than % or a value outside ``allowed`` (in %)."""
    if quantity.unit != "%":
        checker.error(f"a {what} is written in %, not '{quantity.unit}'", quantity.unit_pos, f"a {what} in {allowed.render('%')}")
        return math.nan
    if not (math.isfinite(quantity.value) and allowed.contains(quantity.value)):
        checker.error(
            f"a {what} of {quantity.text} is outside {allowed.render('%')}",
            quantity.pos,
            f"e.g. {'95 %' if what == 'confidence' else '0.1 %'}",
        )
        return math.nan
    return round(quantity.value / 100, 12)  # 99.9 % is 0.999, not 0.9990000000000001


def _compiles(checker: _Checker, formula: str, semantics: str, pos: ast.Pos) -> bool:
    """Compile the formula as :func:`rvmon.compile` will, so that a spec ``check`` accepts always compiles."""
    try:
        compile_formula(formula, semantics)
    except FormulaError as error:
        checker.error(f"the formula cannot be compiled: {error.message}", pos, error.expected)
        return False
    except (ValueError, OverflowError, RecursionError, MemoryError) as error:
        checker.error(f"the formula cannot be compiled: {error}", pos)
        return False
    return True


def _check_formula(checker: _Checker, text: str, pos: ast.Pos, names: _Names) -> str | None:
    """Parse a ``formula "..."`` escape; errors point into the quoted text."""
    try:
        tree = parse_formula(text)
    except FormulaError as error:
        checker.problems.append(Diagnostic(error.message, pos.line, pos.column + error.column, 1, error.expected))
        return None
    known = names.signals()
    ok = True

    def visit(node) -> None:
        nonlocal ok
        if isinstance(node, fast.Atom | fast.Compare):
            name = node.name if isinstance(node, fast.Atom) else node.signal
            column = pos.column + node.column
            kind = known.get(name)
            if kind is None:
                close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
                message = f"unknown signal '{name}'" + (f"; did you mean '{close[0]}'?" if close else "")
                checker.problems.append(Diagnostic(message, pos.line, column, len(name), ", ".join(sorted(known))))
                ok = False
            elif isinstance(node, fast.Atom) and kind == "number":
                checker.problems.append(Diagnostic(f"'{name}' is a number: compare it", pos.line, column, len(name), f"e.g. {name} > 0.5"))
                ok = False
            elif isinstance(node, fast.Compare) and kind == "bool":
                checker.problems.append(Diagnostic(f"'{name}' is true or false, not a number", pos.line, column, len(name), name))
                ok = False
            elif isinstance(node, fast.Compare) and not math.isfinite(node.value):
                checker.problems.append(Diagnostic(f"'{name}' is compared with a number that is not finite", pos.line, column, len(name)))
                ok = False
        for child in fast.children(node):
            visit(child)

    visit(tree)
    return fast.render(tree) if ok else None


def _check_modes(checker: _Checker, node: ast.ModeControl, names: _Names) -> ir.ModeControl | None:
    modes: list[str] = []
    for ref in node.modes:
        if ref.name in modes:
            checker.error(f"mode '{ref.name}' is declared twice", ref.pos)
        else:
            modes.append(ref.name)
    declared = bool(modes)
    if not declared:
        # Without a 'modes' line the modes are those the clauses name, in order of appearance.
        named = [r.name for r in node.initial] + [m for tr in node.transitions for m in (tr.source, tr.target) if m]
        modes = list(dict.fromkeys(named))
    if len(node.initial) != 1:
        where = node.initial[1].pos if len(node.initial) > 1 else node.pos
        checker.error("mode control needs exactly one initial mode", where, "'initially <mode>'")
        return None
    initial = node.initial[0]
    ok = True
    if initial.name not in modes:
        checker.unknown("mode", initial, modes)
        ok = False
    transitions: list[ir.Transition] = []
    for tr in node.transitions:
        for name, where in ((tr.source, tr.source_pos), (tr.target, tr.target_pos)):
            if name is not None and name not in modes:
                checker.unknown("mode", ast.Ref(name, where), modes)
                ok = False
        req, status = tr.condition.requirement, tr.condition.status
        allowed = CORE_STATUSES if req.name in names.core else TEMPORAL_STATUSES if req.name in names.temporal else None
        if allowed is None:
            checker.unknown("requirement", req, [*names.core, *names.temporal])
            ok = False
            continue
        if status not in allowed:
            kind = "a consistency" if req.name in names.core else "a temporal"
            checker.error(f"{req.name} is {kind} requirement: it is never '{status}'", tr.condition.pos, " or ".join(allowed))
            ok = False
            continue
        held = checker.si(tr.condition.held_for, Dimension.TIME, "duration") if tr.condition.held_for else None
        if held is not None and (held != held or not _compiles(checker, patterns.held(status, req.name, held), "points", tr.condition.pos)):
            ok = False
            continue
        if tr.priority is not None and not (tr.priority.is_integer() and 1 <= tr.priority <= MAX_COUNT):
            checker.error(
                f"priority {tr.priority_text} must be a whole number from 1 to {MAX_COUNT}",
                tr.priority_pos or tr.pos,
                "e.g. 'with priority 1'",
            )
            ok = False
            continue
        transitions.append(
            ir.build(
                ir.Transition,
                source=tr.source,
                target=tr.target,
                requirement=req.name,
                status=status,
                held_for=held,
                priority=None if tr.priority is None else int(tr.priority),
                line=tr.pos.line,
            )
        )
    if not ok:
        return None
    _check_conflicts(checker, node, transitions)
    _check_reachable(checker, node, modes, initial.name, transitions)
    if not any((tr.source is None or tr.source == initial.name) and tr.target != initial.name for tr in transitions):
        checker.warn(
            f"the initial mode '{initial.name}' can never be left: Mode Control never reacts",
            initial.pos,
            f"a transition 'from {initial.name} to <mode> when ...'",
        )
    return ir.build(ir.ModeControl, modes=tuple(modes), initial=initial.name, transitions=tuple(transitions), line=node.pos.line)


def _exclusive(a: ir.Transition, b: ir.Transition) -> bool:
    """Can the two conditions never hold at once? (the same requirement, two different verdicts)"""
    return a.requirement == b.requirement and a.held_for is None and b.held_for is None and a.status != b.status


def _check_conflicts(checker: _Checker, node: ast.ModeControl, transitions: list[ir.Transition]) -> None:
    """Report each transition that can fire at once with an earlier one from the same mode (the first such).

    Linear in the number of transitions: an earlier transition is remembered only
    as the first of its kind (source, priority, requirement, status, held), and
    only those of the same requirement can be exclusive, so each search stops
    after a handful of steps.
    """
    positions = {t.pos.line: t.pos for t in node.transitions}
    # source -> priority (None: no priority; "all": any) -> first transition of each kind, in spec order
    firsts: dict[str | None, dict[object, dict[tuple, ir.Transition]]] = {}

    def first_conflict(kinds: dict[tuple, ir.Transition], b: ir.Transition) -> ir.Transition | None:
        return next((t for t in kinds.values() if not _exclusive(t, b)), None)

    for b in transitions:
        buckets = firsts.setdefault(b.source, {})
        if b.priority is None:
            found = [first_conflict(buckets.get("all", {}), b)]
        else:
            found = [first_conflict(buckets.get(None, {}), b), first_conflict(buckets.get(b.priority, {}), b)]
        a = min((t for t in found if t is not None), key=lambda t: t.line, default=None)
        if a is not None:
            where = "any mode" if a.source is None else f"'{a.source}'"
            checker.error(
                f"the transitions on lines {a.line} and {b.line} leave {where} and can fire at once",
                positions.get(b.line, node.pos),
                "distinct priorities: '... with priority 1' (1 is tried first)",
            )
        kind = (b.requirement, b.status, b.held_for)
        buckets.setdefault(b.priority, {}).setdefault(kind, b)
        buckets.setdefault("all", {}).setdefault(kind, b)


def _check_reachable(checker: _Checker, node: ast.ModeControl, modes: list[str], initial: str, transitions: list[ir.Transition]) -> None:
    """Every mode must be reachable from the initial one (linear: one pass over an adjacency list)."""
    leaving: dict[str | None, list[str]] = {}
    for tr in transitions:
        leaving.setdefault(tr.source, []).append(tr.target)
    reached, frontier = {initial}, [initial]
    for target in leaving.get(None, []):  # from any mode: reachable as soon as any mode is
        if target not in reached:
            reached.add(target)
            frontier.append(target)
    while frontier:
        for target in leaving.get(frontier.pop(), []):
            if target not in reached:
                reached.add(target)
                frontier.append(target)
    mentions = list(node.modes) or [
        *node.initial,
        *(ast.Ref(name, pos) for tr in node.transitions for name, pos in ((tr.source, tr.source_pos), (tr.target, tr.target_pos)) if name),
    ]
    for ref in mentions:
        if ref.name not in reached:
            checker.error(f"mode '{ref.name}' can never be reached from '{initial}'", ref.pos, "a transition into it")
            reached.add(ref.name)


def check(tree: ast.SpecFile, text: str, path: str = "<spec>") -> ir.Spec:
    """Check an AST and build the IR, or raise :class:`SpecError` listing every problem."""
    return check_with_warnings(tree, text, path)[0]


def check_with_warnings(tree: ast.SpecFile, text: str, path: str = "<spec>") -> tuple[ir.Spec, list[Diagnostic]]:
    """:func:`check`, and the warnings of a spec that compiles (in line order)."""
    checker = _Checker(path)
    spec = checker.check(tree)
    if checker.problems or spec is None:
        raise SpecError(path, text, checker.problems or [Diagnostic("the spec is incomplete", 1, 1)])
    return spec, sorted(checker.warnings, key=lambda d: (d.line, d.column))
