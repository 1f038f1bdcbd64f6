"""Bindings: which ROS 2 topic is which spec source, and how to read it.

A binding is a small YAML file next to the spec (``model_car.binding.yaml``
beside ``model_car.rv``) or given with ``--binding``. It is loaded with
``yaml.safe_load`` semantics (a composed node tree, never Python objects) and
validated by pydantic; every error points at the YAML line and column it is
about, in the same ``file:line:col`` form as spec errors. Quantities carry
units, as in the spec: ``reorder window: 50 ms``.

    vehicle frame: base_link
    reorder window: 50 ms
    topics:
      /perception/camera/detections:
        source: camera
        type: vision_msgs/msg/Detection3DArray
      /localization/kinematic_state:
        source: ego
        type: nav_msgs/msg/Odometry
    transforms:
      camera_link: {x: 0.12 m, y: 0 m, yaw: 0 deg}
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from rvmon.diagnostics import Diagnostic, SpecError
from rvmon.dsl import ir
from rvmon.io.config import Angle, Duration, Length, load_located, read_config, validation_diagnostics


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class Transform(_Model):
    """A static transform from a sensor frame into the vehicle frame (planar: x, y, yaw)."""

    x: Length = 0.0
    y: Length = 0.0
    yaw: Angle = 0.0


class TopicBinding(_Model):
    """One topic: the spec source it feeds (an object list's name, or ``ego``)."""

    source: str = Field(min_length=1)
    type: str | None = Field(None, description="the expected message type; checked against the recording")
    labels: dict[str, str] = Field(default_factory=dict, description="class label or id -> spec class name")
    fields: dict[str, str] = Field(default_factory=dict, description="ego quantity -> field path in the message")
    depth: str | None = Field(None, min_length=1, description="Detection2DArray: the field path of a detection's depth")


class Binding(_Model):
    """How a ROS 2 stack's topics feed a spec's sources."""

    vehicle_frame: str = Field("base_link", alias="vehicle frame", min_length=1)
    reorder_window: Duration = Field(0.05, alias="reorder window")
    domain: int = Field(0, ge=0, le=232, description="ROS_DOMAIN_ID, for live topics")
    topics: dict[str, TopicBinding] = Field(min_length=1)
    transforms: dict[str, Transform] = Field(default_factory=dict)

    @property
    def reorder_window_ns(self) -> int:
        return round(self.reorder_window * 1e9)

    def topics_of(self, source: str) -> list[str]:
        return [topic for topic, b in self.topics.items() if b.source == source]


@dataclass(frozen=True)
class LoadedBinding:
    """A validated binding with the YAML positions of its keys, for later located errors."""

    binding: Binding
    path: str
    text: str
    marks: dict[tuple, tuple[int, int]]

    def error(self, where: tuple, message: str, expected: str | None = None) -> Diagnostic:
        line, column = self.marks.get(where, self.marks.get(where[:1], (0, 0)))
        return Diagnostic(message, line, column, expected=expected)

    def fail(self, diagnostics: list[Diagnostic]) -> SpecError:
        return SpecError(self.path, self.text, diagnostics)


_ALIASES = {"vehicle_frame": "vehicle frame", "reorder_window": "reorder window"}


def parse_binding(text: str, path: str = "<binding>") -> LoadedBinding:
    """Validate binding YAML; raise :class:`SpecError` with located messages."""
    data, marks = load_located(text, path)
    if data is None:
        raise SpecError(path, text, [Diagnostic("the binding is empty; it needs at least 'topics:'", 0, 0)])
    if not isinstance(data, dict):
        raise SpecError(path, text, [Diagnostic("a binding is a YAML mapping with 'topics:'", *marks[()])])
    for key in list(data):  # both spellings: 'reorder window' and 'reorder_window'
        if key in _ALIASES:
            data[_ALIASES[key]] = data.pop(key)
            for suffix in ((), ("<key>",)):
                if (key, *suffix) in marks:
                    marks[(_ALIASES[key], *suffix)] = marks[(key, *suffix)]
    try:
        binding = Binding.model_validate(data)
    except ValidationError as error:
        raise SpecError(path, text, list(validation_diagnostics(error, marks))) from None
    return LoadedBinding(binding, path, text, marks)


def load_binding(path: str | Path) -> LoadedBinding:
    """Read and validate a binding file."""
    return parse_binding(read_config(path, "binding"), str(path))


def default_binding_path(spec_path: str | Path) -> Path:
    """Where a spec's binding lives when none is given: ``<spec stem>.binding.yaml`` beside it."""
    spec_path = Path(spec_path)
    return spec_path.with_name(spec_path.stem + ".binding.yaml")


def check_against_spec(loaded: LoadedBinding, spec: ir.Spec) -> None:
    """Every topic feeds a declared source; every object source and the ego state are fed."""
    binding = loaded.binding
    names = [s.name for s in spec.object_sources]
    problems = []
    for topic, entry in binding.topics.items():
        if entry.source != "ego" and entry.source not in names:
            problems.append(
                loaded.error(
                    ("topics", topic, "source"),
                    f"topic {topic} feeds '{entry.source}', which the spec does not declare",
                    f"one of: {', '.join([*names, 'ego'])}",
                )
            )
    for name in [*names, "ego"]:
        if not binding.topics_of(name):
            problems.append(loaded.error(("topics",), f"no topic feeds the spec's source '{name}'", f"a topic with 'source: {name}'"))
    if problems:
        raise loaded.fail(problems)
