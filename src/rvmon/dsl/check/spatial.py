"""The driver of the checker and its spatial checks: vehicle, sources, zones, hazards, thresholds, requirements."""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable

import msgspec

from rvmon.diagnostics import Diagnostic
from rvmon.dsl import ast, ir
from rvmon.dsl.check.acceptance import check_acceptance
from rvmon.dsl.check.modes import check_modes
from rvmon.dsl.check.names import Names
from rvmon.dsl.check.ranges import Range
from rvmon.dsl.check.temporal import check_temporal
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


class Checker:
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
        names = Names(requirements, temporal, singles.get(ast.Sources))
        checked_temporal = tuple(t for t in (check_temporal(self, t, hazards, names) for t in temporal) if t)
        modes = check_modes(self, singles[ast.ModeControl], names) if ast.ModeControl in singles else None
        self.traceability(hazards, requirements, temporal)
        domain = self.domain(singles[ast.OperatingDomain], vehicle, safe_zone) if ast.OperatingDomain in singles else None
        acceptance = check_acceptance(self, singles[ast.Acceptance], names) if ast.Acceptance in singles else ()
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

