"""What ``rvmon check`` prints: a spec in plain words, as it compiles (zones, sources, rules, formulas, modes)."""

from __future__ import annotations

import functools
import json
import math

from rvmon.dsl.ir import ATTRIBUTES, Spec
from rvmon.monitor.plan import plan_requirements


def describe_spec(spec: Spec) -> str:
    """A plain-language summary of what a spec compiles to."""
    lines = [f'{spec.path}: ok - spec "{spec.name}" version {spec.version}']
    v = spec.vehicle
    lines.append(
        f'  vehicle "{v.name}": length {v.length:g} m, width {v.width:g} m, wheelbase {v.wheelbase:g} m, '
        f"front bumper at x = {v.front_overhang:g} m, rear bumper at x = {v.rear_bumper_x:g} m"
    )
    lines.append(f"  stopping distance = |v| * {v.reaction_time:g} s + v^2 / (2 * {v.max_deceleration:g} m/s^2)")
    z = spec.safe_zone
    lines.append(f"  clear zone: stopping distance + {z.clear.length:g} m, half-width {v.width / 2 + z.clear.lateral_margin:g} m")
    lines.append(f"  focus zone: {z.focus.length:g} m beyond, half-width {v.width / 2 + z.focus.lateral_margin:g} m")
    for c in spec.cameras:
        lines.append(
            f"  camera {c.name}: f = {c.fx:g} x {c.fy:g} px, principal point ({c.cx:g}, {c.cy:g}) px, "
            f"image {c.width:g} x {c.height:g} px, at ({c.x:g}, {c.y:g}, {c.z:g}) m, "
            f"yaw {math.degrees(c.yaw):g} deg, pitch {math.degrees(c.pitch):g} deg, roll {math.degrees(c.roll):g} deg"
        )
    for s in spec.sources:
        label = "ego state" if s.kind == "ego" else f"{s.name} object list"
        if s.camera is not None:
            label = f"{s.name} image boxes with depth from camera {s.camera}"
        elif s.projected_into is not None:
            label = f"{s.name} object list, projected into camera {s.projected_into} for image-plane thresholds"
        limit = f", at most {s.max_objects} objects per list" if s.kind == "objects" else ""
        lines.append(f"  source {label}: stale after {s.stale_after * 1000:g} ms{limit}")
    if spec.time_alignment:
        lines.append(
            f"  time alignment (line {spec.time_alignment_line}): every list is moved from its stamp to the evaluation time "
            "by the ego motion (constant turn rate between ego states)"
        )
    lines.append(_describe_classes(spec.class_synonyms))
    for req in plan_requirements(spec):
        rule = req.rule
        parts = ["class equal"] if rule.class_equal_line is not None else []
        parts += [f"{a} within {lim:g} m" for a, lim in zip(ATTRIBUTES, rule.limits, strict=True) if lim != float("inf")]
        if rule.iou_floor is not None:
            parts.append(f"image boxes of one camera with IoU >= {rule.iou_floor:g}")
        floor = f", ignoring confidence < {rule.confidence_floor:g}" if rule.confidence_floor is not None else ""
        hazards = ", ".join(f"{h} ASIL {spec.hazard(h).asil}" for h in req.hazards)
        sources = " and ".join(req.sources)
        lines.append(f"  requirement {req.id} ({hazards}): {sources} must match one-to-one inside the ROI: {', '.join(parts)}{floor}")
    for t in spec.temporal:
        semantics = "" if t.semantics == "points" else f" [{t.semantics} semantics]"
        lines.append(f"  requirement {t.id} (line {t.line}): {t.formula}{semantics}")
    if spec.modes is not None:
        m = spec.modes
        lines.append(f"  mode control: modes {', '.join(m.modes)}; initially {m.initial}")
        for tr in m.transitions:
            held = f" for {tr.held_for:g} s" if tr.held_for else ""
            prio = f" (priority {tr.priority})" if tr.priority is not None else ""
            lines.append(f"    from {tr.source or 'any mode'} to {tr.target} when {tr.requirement} is {tr.status}{held}{prio}")
    if spec.domain is not None:
        d = spec.domain
        steering = f", |steering| <= {math.degrees(d.max_steering_angle):g} deg" if d.max_steering_angle is not None else ""
        lines.append(f"  operating domain (line {d.line}): |speed| <= {d.max_speed:g} m/s{steering}; outside it every verdict is no_data")
    for criterion in spec.acceptance:
        lines.append(f"  acceptance (line {criterion.line}): {criterion.text}")
    return "\n".join(lines)


def _describe_classes(synonyms: dict[str, str]) -> str:
    """How class names compare: by name, and the synonym groups the spec declares (each called by its first name)."""
    if not synonyms:
        return "  classes: compared by name (case-insensitively); no synonyms declared"
    groups: dict[str, list[str]] = {}
    for name, canonical in synonyms.items():
        groups.setdefault(canonical, [canonical]).append(name)
    quoted = functools.partial(json.dumps, ensure_ascii=False)  # as the spec writes a text
    said = "; ".join(f"{' = '.join(map(quoted, names))} (one class, called {quoted(root)})" for root, names in groups.items())
    return f"  classes: compared by name (case-insensitively), with synonyms: {said}"
