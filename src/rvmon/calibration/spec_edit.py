"""``--write-spec``: the spec with the proposed limits, each changed line citing the calibration."""

from __future__ import annotations

import re

from rvmon.dsl import ir

_LIMIT = re.compile(r"(?P<head>\b(?P<attribute>distance|position|width|height)\s+may\s+differ\s+by\s+at\s+most\s+)(?P<value>\S+\s*[^\s#]+)")


def write_spec(text: str, spec: ir.Spec, proposals: dict[str, float | None], calibration_id: str, quantile: float, margin: float) -> str:
    """Every threshold line of an attribute with a proposal gets it (in m) and a comment with the old value."""
    lines = text.split("\n")
    for hazard in spec.hazards:
        for threshold in hazard.thresholds:
            proposal = proposals.get(threshold.attribute)
            if proposal is None:
                continue
            k = threshold.line - 1
            code = lines[k].partition("#")[0]
            match = _LIMIT.search(code)
            if match is None:
                continue
            old = match.group("value").strip()
            new = f"{proposal:g} m"
            code = code[: match.start("value")] + new + code[match.end("value") :]
            note = f"# {calibration_id}: the {quantile:g} quantile + {margin * 100:g} % (was {old})"
            lines[k] = code.rstrip() + "  " + note
    return "\n".join(lines)
