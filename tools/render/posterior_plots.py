"""Pictures of a posterior: the corner plot and the cloud of rest poses over the measured ones.

Off-screen (Agg, set by ``tools.render.plots``).  The corner plot is the
``corner`` package's (Foreman-Mackey 2016), the convention of the field.
"""

from __future__ import annotations

import numpy as np
from crashrecon.sim.conditions import PARAMETER_NAMES, PARAMETER_UNITS
from crashrecon.sim.scenario import SIDES, Scenario
from crashrecon.tools.render.plots import COLOURS, finish_axes, outline_world, plt
from matplotlib.patches import Polygon

SPEEDS_FIRST = ("V_A", "V_B")
CLOUD_DRAWS = 300  # [-] rest poses drawn in the cloud picture


def corner_order(free_names: tuple[str, ...]) -> list[str]:
    """The free parameters with the speeds first, then in the usual order."""
    return [n for n in SPEEDS_FIRST if n in free_names] + [
        n for n in free_names if n not in SPEEDS_FIRST]  # fmt: skip


def corner_figure(draws: np.ndarray, free_names: tuple[str, ...], *, title: str):
    """Corner plot of the free parameters (speeds first), medians and 90 % intervals marked."""
    import corner

    names = corner_order(free_names)
    column = {name: i for i, name in enumerate(PARAMETER_NAMES)}
    data = draws[:, [column[n] for n in names]]
    labels = [f"{n} [{PARAMETER_UNITS[n]}]" for n in names]
    size = 1.55 * len(names)
    fig = plt.figure(figsize=(size, size))
    corner.corner(data, fig=fig, labels=labels, quantiles=[0.05, 0.5, 0.95], show_titles=True,
                  title_quantiles=[0.05, 0.5, 0.95], title_fmt=".3g", bins=30,
                  plot_datapoints=False, fill_contours=True, levels=(0.5, 0.9), smooth=1.0,
                  title_kwargs={"fontsize": 7}, label_kwargs={"fontsize": 8},
                  max_n_ticks=3)  # fmt: skip
    for ax in fig.axes:
        ax.tick_params(labelsize=6)
    fig.suptitle(title + "\nmedian and 90 % interval (dashed) of each parameter; contours hold "
                 "50 % and 90 % of the draws", fontsize=10)  # fmt: skip
    return fig


def rest_cloud_figure(scenario: Scenario, errors: np.ndarray, *, title: str,
                      seed: int = 0):  # fmt: skip
    """Rest poses of up to CLOUD_DRAWS posterior draws over the measured poses and tolerances.

    ``errors`` (N, 6) are eq. (5) errors, measured minus computed, so each
    draw's computed rest is the measured pose minus its error.
    """
    fig, ax = plt.subplots(figsize=(7.6, 6.6))
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(errors.shape[0], min(CLOUD_DRAWS, errors.shape[0]), replace=False))
    tol = scenario.admissible_position
    for k, side in enumerate(SIDES):
        vehicle = scenario.vehicles[side]
        colour = COLOURS[side]
        start = scenario.at_impact[side]
        ax.add_patch(Polygon(outline_world(vehicle, start.x, start.y, start.yaw), closed=True,
                             fill=True, alpha=0.2, color=colour, lw=1.0,
                             label=f"{side} at impact"))  # fmt: skip
        measured = scenario.measured_rest[side]
        e = errors[pick, 3 * k : 3 * k + 3]
        x, y = measured.x - e[:, 0], measured.y - e[:, 1]
        yaw = measured.yaw - np.radians(e[:, 2])
        for i in range(x.size):
            ax.add_patch(Polygon(outline_world(vehicle, x[i], y[i], yaw[i]), closed=True,
                                 fill=False, color=colour, lw=0.4, alpha=0.08))  # fmt: skip
        ax.plot(x, y, ".", color=colour, ms=2.5, alpha=0.6,
                label=f"{side} rest of {x.size} posterior draws")  # fmt: skip
        ax.add_patch(Polygon(outline_world(vehicle, measured.x, measured.y, measured.yaw),
                             closed=True, fill=False, color="black", lw=1.6, ls="--",
                             label="measured rest" if k == 0 else None))  # fmt: skip
        ax.add_patch(Polygon(outline_world(vehicle, measured.x, measured.y, measured.yaw, tol),
                             closed=True, fill=False, color="0.35", lw=0.8,
                             label="tolerance E_t_adm" if k == 0 else None))  # fmt: skip
        ax.annotate(side, (measured.x, measured.y), fontsize=11, weight="bold", color=colour,
                    ha="center", va="center")  # fmt: skip
    finish_axes(ax, scenario, title)
    ax.legend(loc="best", fontsize=7, framealpha=0.85)
    fig.tight_layout()
    return fig

