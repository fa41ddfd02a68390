"""Pictures of a reconstruction, in the style of the paper's Figures 3-8 and 11-16.

Off-screen only (matplotlib's Agg backend), so it runs on machines with no display.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from sim.scenario import SIDES, Scenario  # noqa: E402
from sim.vehicle import Vehicle  # noqa: E402

COLOURS = {"A": "#1f5fbf", "B": "#c0392b"}
INTERMEDIATE_OUTLINES = 4


def outline_world(vehicle: Vehicle, x: float, y: float, yaw: float, grow: float = 0.0):
    """Corners [m] of the vehicle rectangle at pose (x, y, yaw) of its reference point."""
    c, s = math.cos(yaw), math.sin(yaw)
    corners = []
    for bx, by in vehicle.outline():
        bx += math.copysign(grow, bx - (vehicle.cg_to_front_axle + vehicle.overhang_front
                                        - 0.5 * vehicle.length))  # fmt: skip
        by += math.copysign(grow, by)
        corners.append((x + c * bx - s * by, y + s * bx + c * by))
    return corners


def _front_mark(vehicle: Vehicle, x: float, y: float, yaw: float):
    """A short line across the front bumper, so the heading reads at a glance."""
    corners = outline_world(vehicle, x, y, yaw)
    return [corners[0], corners[3]]


def draw_case(ax, scenario: Scenario, traces: dict, rest: dict, *, title: str) -> None:
    """One panel: impact, trajectories, computed rest, measured rest and tolerance.

    ``traces``: side -> [(t, x, y, yaw [rad])] of the reference point;
    ``rest``: side -> {"x", "y", "yaw_deg"} computed rest.
    """
    tol = scenario.admissible_position
    for side in SIDES:
        vehicle = scenario.vehicles[side]
        colour = COLOURS[side]
        start = scenario.at_impact[side]
        ax.add_patch(Polygon(outline_world(vehicle, start.x, start.y, start.yaw), closed=True,
                             fill=True, alpha=0.25, color=colour, lw=1.5,
                             label=f"{side} at impact"))  # fmt: skip
        trace = traces.get(side) or []
        if trace:
            ax.plot([p[1] for p in trace], [p[2] for p in trace], color=colour, lw=1.2,
                    label=f"{side} CG path")  # fmt: skip
            for k in range(1, INTERMEDIATE_OUTLINES + 1):
                _, x, y, yaw = trace[k * (len(trace) - 1) // (INTERMEDIATE_OUTLINES + 1)]
                ax.add_patch(Polygon(outline_world(vehicle, x, y, yaw), closed=True, fill=False,
                                     color=colour, lw=0.6, alpha=0.45))  # fmt: skip
        computed = rest[side]
        yaw = math.radians(computed["yaw_deg"])
        ax.add_patch(Polygon(outline_world(vehicle, computed["x"], computed["y"], yaw),
                             closed=True, fill=False, color=colour, lw=2.0,
                             label=f"{side} computed rest"))  # fmt: skip
        front = _front_mark(vehicle, computed["x"], computed["y"], yaw)
        ax.plot(*zip(*front, strict=True), color=colour, lw=3.0)
        measured = scenario.measured_rest[side]
        ax.add_patch(Polygon(outline_world(vehicle, measured.x, measured.y, measured.yaw),
                             closed=True, fill=False, color=colour, lw=1.5, ls="--",
                             label=f"{side} measured rest"))  # fmt: skip
        front = _front_mark(vehicle, measured.x, measured.y, measured.yaw)
        ax.plot(*zip(*front, strict=True), color=colour, lw=1.5, ls="--")
        ax.add_patch(Polygon(outline_world(vehicle, measured.x, measured.y, measured.yaw, tol),
                             closed=True, fill=False, color="black", lw=0.8,
                             label="tolerance E_t_adm" if side == "A" else None))  # fmt: skip
    ax.plot([scenario.impact_point[0]], [scenario.impact_point[1]], marker="x", color="black",
            ms=8, ls="none", label="impact point O")  # fmt: skip
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)


def case_figure(scenario: Scenario, panels: list[tuple[dict, dict, str]], *, suptitle: str):
    """A figure of one or more panels, each (traces, rest, title)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(6.4 * len(panels), 6.0), squeeze=False)
    for ax, (traces, rest, title) in zip(axes[0], panels, strict=True):
        draw_case(ax, scenario, traces, rest, title=title)
    # the same extent on every panel, so they compare at a glance
    xs = [lim for ax in axes[0] for lim in ax.get_xlim()]
    ys = [lim for ax in axes[0] for lim in ax.get_ylim()]
    for ax in axes[0]:
        ax.set_xlim(min(xs) - 0.5, max(xs) + 0.5)
        ax.set_ylim(min(ys) - 0.5, max(ys) + 0.5)
    axes[0][-1].legend(loc="best", fontsize=7, framealpha=0.85)
    fig.suptitle(suptitle, fontsize=12)
    fig.tight_layout()
    return fig


def close(fig) -> None:
    plt.close(fig)
