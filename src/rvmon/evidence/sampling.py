"""What the report draws, collected while the monitor runs: verdict runs and a few bird's-eye scenes.

Scenes are taken right after their verdict, from the monitor's own state (so
the picture is what the monitor saw): at the start of each violation episode
(up to ``episodes``) and at instants spread evenly over the input (a
deterministic decimation: keep every k-th evaluation, double k when too many
are kept). Verdict runs are run-length encoded per requirement.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rvmon.monitor.engine import Monitor
from rvmon.monitor.records import ModeChange, Record, Verdict
from rvmon.views.scene import Scene, build_scene

VIOLATING = ("inconsistent", "violated")


@dataclass
class Runs:
    """Run-length encoded verdicts (or modes): [start, value] pairs, each run until the next."""

    starts: list[float] = field(default_factory=list)
    values: list[str] = field(default_factory=list)

    def add(self, t: float, value: str) -> None:
        if not self.values or self.values[-1] != value:
            self.starts.append(t)
            self.values.append(value)


class Sampler:
    """Observer: verdict runs per requirement, mode runs, and scenes to draw."""

    def __init__(self, label: str, episodes: int = 8, samples: int = 4):
        self.label = label
        self.runs: dict[str, Runs] = {}
        self.modes = Runs()
        self.episode_scenes: list[Scene] = []
        self.sample_scenes: list[tuple[int, Scene]] = []
        self._max_episodes = episodes
        self._max_samples = samples
        self._stride = 1
        self._evaluations = 0
        self._latest: dict[str, str] = {}
        self._sources: dict[str, tuple[str, ...]] | None = None  # consistency requirement -> its sources

    def __call__(self, record: Record, monitor: Monitor) -> None:
        if isinstance(record, ModeChange):
            if not self.modes.values and monitor.modes is not None:
                self.modes.add(record.t, record.source)  # the mode before the first change
            self.modes.add(record.t, record.target)
            return
        if not isinstance(record, Verdict):
            return
        value = record.verdict.value
        self.runs.setdefault(record.requirement, Runs()).add(record.t, value)
        previous = self._latest.get(record.requirement)
        self._latest[record.requirement] = value
        if self._sources is None:
            self._sources = {r.id: r.sources for r in monitor.requirements}
        sources = self._sources.get(record.requirement)
        if sources is None:  # a temporal requirement: nothing to draw
            return
        if value in VIOLATING and previous not in VIOLATING and len(self.episode_scenes) < self._max_episodes:
            self.episode_scenes.append(build_scene(record, monitor.spec.vehicle, sources))
        n = self._evaluations
        self._evaluations += 1
        if n % self._stride == 0:
            self.sample_scenes.append((n, build_scene(record, monitor.spec.vehicle, sources)))
            if len(self.sample_scenes) > 2 * self._max_samples:
                self._stride *= 2
                self.sample_scenes = [(k, s) for k, s in self.sample_scenes if k % self._stride == 0]

    def samples(self) -> list[Scene]:
        """At most ``samples`` scenes, evenly spread over the evaluations."""
        kept = self.sample_scenes
        step = max(1, -(-len(kept) // self._max_samples))
        return [scene for _, scene in kept[::step]][: self._max_samples]
