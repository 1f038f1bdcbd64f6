"""Mode Control: the fail-operational reaction driven by requirement verdicts.

At each instant, after all verdicts, at most one transition fires. The
"from any mode" transitions are tried first (they are the emergency ones),
then those from the current mode; within each group by declared priority
(1 first), then in spec order. A transition into the current mode is no change.
"""

from __future__ import annotations

from rvmon.dsl import ir
from rvmon.monitor.records import ModeChange
from rvmon.temporal import FormulaMonitor, compile_formula, patterns


class ModeController:
    def __init__(self, control: ir.ModeControl):
        self.control = control
        ordered = sorted(
            enumerate(control.transitions),
            key=lambda item: (item[1].source is not None, item[1].priority if item[1].priority is not None else 1 << 30, item[0]),
        )
        self._order = [tr for _, tr in ordered]
        self._held: dict[int, FormulaMonitor] = {
            id(tr): compile_formula(patterns.held(tr.status, tr.requirement, tr.held_for)) for tr in control.transitions if tr.held_for
        }
        self.reset()

    def reset(self) -> None:
        self.mode = self.control.initial
        for monitor in self._held.values():
            monitor.reset()

    def state_key(self) -> tuple:
        """The current mode and the held transitions' automata, in spec order (Monitor.state_key)."""
        held = self._held
        return (self.mode, tuple(held[id(tr)].state_key() for tr in self.control.transitions if id(tr) in held))

    def step(self, t_ns: int, statuses: dict[str, str], witnesses: dict[str, str]) -> ModeChange | None:
        """Advance to instant ``t_ns`` with every requirement's latest verdict; return the change, if any."""
        t = t_ns / 1e9
        values = {f"{status}({req})": statuses.get(req) == status for req in statuses for status in _STATUSES}
        held_now = {key: monitor.update_ns(t_ns, values) for key, monitor in self._held.items()}
        for tr in self._order:
            if tr.source is not None and tr.source != self.mode:
                continue
            if tr.held_for:
                fires = held_now[id(tr)]
            else:
                fires = statuses.get(tr.requirement) == tr.status
            if not fires or tr.target == self.mode:
                continue
            because = {"requirement": tr.requirement, "verdict": tr.status, "spec_line": tr.line}
            if tr.held_for:
                since = self._held[id(tr)].explain().get("witness", {})
                start = since.get("from", t)
                because["witness"] = f"{tr.status} continuously since {start:.4f} s, {t - start:.4f} s >= {tr.held_for:g} s"
            elif tr.requirement in witnesses:
                because["witness"] = witnesses[tr.requirement]
            change = ModeChange(t, self.mode, tr.target, because, t_ns)
            self.mode = tr.target
            return change
        return None


_STATUSES = ("consistent", "inconsistent", "no_data", "satisfied", "violated")
