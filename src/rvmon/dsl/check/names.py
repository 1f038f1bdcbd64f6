"""What a temporal sentence or a mode transition may refer to."""

from __future__ import annotations

from rvmon.dsl import ast
from rvmon.dsl.signals import signal_types


class Names:
    """What a temporal sentence or a mode transition may refer to."""

    def __init__(self, requirements: list[ast.Requirement], temporal: list[ast.TemporalRequirement], sources: ast.Sources | None):
        # ordered sets (dicts): membership in O(1), the declared order for messages
        self.core = dict.fromkeys(r.id for r in requirements)
        self.temporal = dict.fromkeys(t.id for t in temporal)
        self.object_sources = dict.fromkeys(d.name for d in sources.decls if d.kind == "objects") if sources else {}

    def signals(self) -> dict[str, str]:
        """Signal name -> 'bool' or 'number', as formulas may read them (rvmon.dsl.signals)."""
        return signal_types(self.core, self.object_sources)

