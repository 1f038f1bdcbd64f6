"""The clear and focus zones of a spec for several ego states, drawn in the vehicle frame (matplotlib).

x (forward, ISO 8855) to the right, y (left) up, both in metres, equal scale;
the vehicle's outline at the origin (the rear-axle centre); one colour per ego
state, the clear zone filled and the focus zone outlined. The polygons drawn
are the zones' exact shapely geometry (rvmon.monitor.safe_zone), returned
beside the figure so that tests compare them with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rvmon.dsl import ir

COLOURS = ("#1f6fd1", "#e07b00", "#1faa4d", "#9467bd", "#d62728", "#8c564b", "#17becf", "#7f7f7f")


@dataclass(frozen=True)
class DrawnZone:
    speed: float
    steering_angle: float
    zone: str  # "clear" | "focus"
    rings: list[list[tuple[float, float]]]


def default_speeds(spec: ir.Spec) -> list[float]:
    """0, half and all of the speed at which braking alone (no reaction) takes the zones' whole length."""
    v = spec.vehicle
    reach = spec.safe_zone.clear.length + spec.safe_zone.focus.length
    top = math.sqrt(2 * v.max_deceleration * max(reach, 1e-9))
    return [0.0, round(top / 2, 2), round(top, 2)]


def roi_figure(spec: ir.Spec, states: list[tuple[float, float]]):
    """(figure, drawn zones) for the given (speed m/s, steering angle rad) states."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import shapely
    from matplotlib.patches import Polygon, Rectangle

    from rvmon.monitor.safe_zone import SafeZone

    zones = SafeZone(spec.vehicle, spec.safe_zone)
    figure, axis = plt.subplots(figsize=(8, 4.5))
    drawn: list[DrawnZone] = []
    for k, (speed, steering) in enumerate(states):
        roi = zones.region(speed, steering)
        colour = COLOURS[k % len(COLOURS)]
        label = f"v = {speed:g} m/s, steering {math.degrees(steering):g} deg"
        for zone, geometry in (("clear", roi.clear), ("focus", roi.focus)):
            rings = [
                list(part.exterior.coords) for part in shapely.get_parts(geometry) if part.geom_type == "Polygon" and not part.is_empty
            ]
            drawn.append(DrawnZone(speed, steering, zone, rings))
            for n, ring in enumerate(rings):
                filled = zone == "clear"
                axis.add_patch(
                    Polygon(
                        ring,
                        closed=True,
                        facecolor=colour if filled else "none",
                        alpha=0.35 if filled else 1.0,
                        edgecolor=colour,
                        linewidth=1.2,
                        linestyle="-" if filled else "--",
                        label=f"{label}: {zone}" if n == 0 else None,
                    )
                )
    v = spec.vehicle
    axis.add_patch(Rectangle((v.rear_bumper_x, -v.width / 2), v.length, v.width, facecolor="#444", edgecolor="black", label=f"{v.name}"))
    axis.plot([0], [0], marker="+", color="white", markersize=8)
    axis.set_aspect("equal")
    axis.autoscale_view()
    axis.set_xlabel("x, forward (m)")
    axis.set_ylabel("y, left (m)")
    axis.set_title(f"{spec.name}: clear zones (filled) and focus zones (dashed)", fontsize=9)
    axis.grid(True, linewidth=0.3)
    axis.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    figure.tight_layout()
    return figure, drawn


def save(figure, path) -> None:
    import matplotlib.pyplot as plt

    if str(path).endswith(".svg"):
        plt.rcParams["svg.hashsalt"] = "rvmon"
        figure.savefig(path, format="svg", metadata={"Date": None, "Creator": "rvmon"}, bbox_inches="tight")
    else:
        figure.savefig(path, dpi=150, metadata={"Software": "rvmon"}, bbox_inches="tight")
    plt.close(figure)
