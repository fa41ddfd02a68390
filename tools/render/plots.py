"""Pictures of a reconstruction, in the style of the paper's Figures 3-8 and 11-16.

Off-screen only (matplotlib's Agg backend), so it runs on machines with no display.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from crashrecon.sim.scenario import SIDES, Scenario  # noqa: E402
from crashrecon.sim.vehicle import Vehicle  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

COLOURS = {"A": "#1f5fbf", "B": "#c0392b"}
INTERMEDIATE_OUTLINES = 4


def outline_world(vehicle: Vehicle, x: float, y: float, yaw: float, grow: float = 0.0):
    """Corners [m] of the vehicle rectangle at pose (x, y, yaw) of its reference point,
    grown outwards by ``grow`` [m] on every side (the tolerance rectangles)."""
    c, s = math.cos(yaw), math.sin(yaw)
    # Vehicle.outline() runs front-left, rear-left, rear-right, front-right
    outward = ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))
    corners = []
    for (bx, by), (sx, sy) in zip(vehicle.outline(), outward, strict=True):
        bx, by = bx + sx * grow, by + sy * grow
        corners.append((x + c * bx - s * by, y + s * bx + c * by))
    return corners


def _front_mark(vehicle: Vehicle, x: float, y: float, yaw: float):
    """A short line across the front bumper, so the heading reads at a glance."""
    corners = outline_world(vehicle, x, y, yaw)
    return [corners[0], corners[3]]


def finish_axes(ax, scenario: Scenario, title: str) -> None:
    """Impact point, equal metric axes, grid, labels and title: every ground-plane panel."""
    ax.plot([scenario.impact_point[0]], [scenario.impact_point[1]], marker="x", color="black",
            ms=8, ls="none", label="impact point O")  # fmt: skip
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)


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
    finish_axes(ax, scenario, title)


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


def variation_figure(scenario: Scenario, cases: list[tuple[str, dict, dict]], *, title: str,
                     reference: str | None = "reference"):  # fmt: skip
    """Rest positions of several variations of one case over the tolerance rectangles
    (the paper's Figures 11-16): one panel, both vehicles.

    ``cases``: (label, traces, rest) per variation, ``traces`` and ``rest`` as for
    ``draw_case``; the case labelled ``reference`` is drawn in grey, the others in
    the colours of a colour map in their given order.  Outlines are of the
    reference point R, so a case's mass properties do not change its outline.
    """
    fig, ax = plt.subplots(figsize=(8.0, 6.8))
    tol = scenario.admissible_position
    others = [c for c in cases if c[0] != reference]
    cmap = matplotlib.colormaps["viridis"]
    colour: dict[str, object] = {label: cmap(k / max(len(others) - 1, 1) * 0.9)
                                 for k, (label, _, _) in enumerate(others)}  # fmt: skip
    if reference is not None:
        colour[reference] = "0.45"
    for side in SIDES:
        vehicle = scenario.vehicles[side]
        start = scenario.at_impact[side]
        ax.add_patch(Polygon(outline_world(vehicle, start.x, start.y, start.yaw), closed=True,
                             fill=True, alpha=0.2, color=COLOURS[side], lw=1.0,
                             label=f"{side} at impact"))  # fmt: skip
        measured = scenario.measured_rest[side]
        ax.add_patch(Polygon(outline_world(vehicle, measured.x, measured.y, measured.yaw),
                             closed=True, fill=False, hatch="///", alpha=0.5,
                             color=COLOURS[side], lw=1.5, ls="--",
                             label=f"{side} measured rest"))  # fmt: skip
        ax.add_patch(Polygon(outline_world(vehicle, measured.x, measured.y, measured.yaw, tol),
                             closed=True, fill=False, color="black", lw=1.0,
                             label="tolerance E_t_adm" if side == "A" else None))  # fmt: skip
        ax.annotate(side, (measured.x, measured.y), fontsize=11, weight="bold",
                    color=COLOURS[side], ha="center", va="center")  # fmt: skip
        # the reference last, on top of the variations
        for label, traces, rest in sorted(cases, key=lambda case: case[0] == reference):
            is_reference = label == reference
            trace = traces.get(side) or []
            if trace:
                ax.plot([p[1] for p in trace], [p[2] for p in trace], color=colour[label],
                        lw=1.4 if is_reference else 0.8, alpha=0.8)  # fmt: skip
            computed = rest[side]
            yaw = math.radians(computed["yaw_deg"])
            ax.add_patch(Polygon(outline_world(vehicle, computed["x"], computed["y"], yaw),
                                 closed=True, fill=False, color=colour[label],
                                 lw=2.2 if is_reference else 1.4, zorder=3 if is_reference else 2,
                                 label=label if side == "A" else None))  # fmt: skip
            front = _front_mark(vehicle, computed["x"], computed["y"], yaw)
            ax.plot(*zip(*front, strict=True), color=colour[label],
                    lw=3.0 if is_reference else 2.0)  # fmt: skip
    finish_axes(ax, scenario, title)
    ax.legend(loc="best", fontsize=7, framealpha=0.85)
    fig.tight_layout()
    return fig


def sensitivity_cost_figure(series: list[tuple[str, list[float], list[float]]], *,
                            xlabel: str, title: str):  # fmt: skip
    """Normalised cost (cost / reference cost) against the variation, one line per series
    (label, values, ratios); a log scale when the ratios span more than a decade."""
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    finite = [r for _, _, ratios in series for r in ratios if math.isfinite(r) and r > 0.0]
    for label, values, ratios in series:
        pairs = sorted((v, r) for v, r in zip(values, ratios, strict=True) if math.isfinite(r))
        if pairs:
            ax.plot([p[0] for p in pairs], [p[1] for p in pairs], marker="o", lw=1.4, label=label)
    ax.axhline(1.0, color="black", lw=0.8, ls=":")
    ax.axvline(0.0, color="black", lw=0.5, alpha=0.5)
    if finite and max(finite) / min(finite) > 10.0:
        ax.set_yscale("log")
    ax.grid(True, which="both", lw=0.3, alpha=0.6)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("cost (eq. 6) / reference cost [-]")
    ax.set_title(title, fontsize=10)
    if series:
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def close(fig) -> None:
    plt.close(fig)
