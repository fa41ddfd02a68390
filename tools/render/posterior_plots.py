"""Pictures of a posterior: the corner plot, the speeds against each other, and the cloud of
rest poses over the measured ones.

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
# the parameters as the paper writes them (matplotlib's mathtext)
SYMBOLS = {"a_deg": "$a$", "e": "$e$", "lambda": r"$\lambda$", "K_A": "$K_A$", "K_B": "$K_B$",
           "f_A": "$f_A$", "f_B": "$f_B$", "V_A": "$V_A$", "V_B": "$V_B$",
           "dir_A_deg": r"$\mathrm{dir}_A$", "dir_B_deg": r"$\mathrm{dir}_B$",
           "omega_A": r"$\omega_A$", "omega_B": r"$\omega_B$"}  # fmt: skip
KMH = 3.6  # [km/h per m/s]
MEASURED_COLOUR = "#d35400"


def corner_order(free_names: tuple[str, ...]) -> list[str]:
    """The free parameters with the speeds first, then in the usual order."""
    return [n for n in SPEEDS_FIRST if n in free_names] + [
        n for n in free_names if n not in SPEEDS_FIRST]  # fmt: skip


def corner_figure(draws: np.ndarray, free_names: tuple[str, ...], *, title: str,
                  panel: float = 2.0):  # fmt: skip
    """Corner plot of the free parameters (speeds first), medians and 90 % intervals marked;
    ``panel`` [in] the side of one panel, the fonts sized to read at full size."""
    import corner

    names = corner_order(free_names)
    column = {name: i for i, name in enumerate(PARAMETER_NAMES)}
    data = draws[:, [column[n] for n in names]]
    labels = [f"{SYMBOLS.get(n, n)} [{PARAMETER_UNITS[n]}]" for n in names]
    size = panel * len(names)
    fig = plt.figure(figsize=(size, size))
    corner.corner(data, fig=fig, labels=labels, quantiles=[0.05, 0.5, 0.95], show_titles=True,
                  title_quantiles=[0.05, 0.5, 0.95], title_fmt=".3g", bins=30,
                  plot_datapoints=False, fill_contours=True, levels=(0.5, 0.9), smooth=1.0,
                  title_kwargs={"fontsize": 10}, label_kwargs={"fontsize": 12},
                  max_n_ticks=3, labelpad=0.08)  # fmt: skip
    for ax in fig.axes:
        ax.tick_params(labelsize=9)
    # the upper right triangle is empty: the title goes there, clear of the panels
    fig.text(0.97, 0.97, f"{title}\n\nmedian and 90 % interval (dashed)\nof each parameter; "
             "contours hold\n50 % and 90 % of the draws", ha="right", va="top",
             fontsize=11 if len(names) <= 3 else 13 if len(names) <= 6 else 18)  # fmt: skip
    return fig


def density_contours(ax, x: np.ndarray, y: np.ndarray, *, bins: int = 40, smooth: float = 1.0,
                     shares: tuple[float, float] = (0.5, 0.9)) -> None:  # fmt: skip
    """Each draw a dot, and the smoothed histogram's contours that hold ``shares`` of the
    draws, filled (corner.hist2d's picture, without importing corner: 4 s of arviz)."""
    from scipy.ndimage import gaussian_filter

    ax.plot(x, y, ".", ms=2.5, color="#34495e", alpha=0.25, zorder=1)
    counts, x_edges, y_edges = np.histogram2d(x, y, bins=bins)
    density = gaussian_filter(counts, smooth)
    flat = np.sort(density.ravel())[::-1]
    cumulative = np.cumsum(flat) / flat.sum()
    inner, outer = (flat[min(np.searchsorted(cumulative, s), flat.size - 1)] for s in shares)
    top = density.max()
    levels = [outer, max(inner, outer * (1 + 1e-9)), max(top, inner) * (1 + 1e-6)]
    if not (levels[0] < levels[1] < levels[2]):
        return  # a degenerate cloud (every draw alike): the dots say it
    x_mid, y_mid = 0.5 * (x_edges[1:] + x_edges[:-1]), 0.5 * (y_edges[1:] + y_edges[:-1])
    ax.contourf(x_mid, y_mid, density.T, levels=levels, colors=["#aeb6bf", "#34495e"],
                alpha=0.75, zorder=2)  # fmt: skip
    ax.contour(x_mid, y_mid, density.T, levels=levels[:2], colors="#1b2631", linewidths=1.0,
               zorder=3)  # fmt: skip


def _marks(ax, values: np.ndarray, *, vertical: bool, colour: str, label: str):
    """Median (solid) and 90 % interval (dashed) lines; the median's line for a legend."""
    line = ax.axvline if vertical else ax.axhline
    low, median, high = np.quantile(values, [0.05, 0.5, 0.95])
    handle = line(median, color=colour, lw=1.6, label=f"{SYMBOLS[label]} median {median:.2f} "
                  f"m/s, 90 % interval {low:.2f} - {high:.2f}")  # fmt: skip
    for bound in (low, high):
        line(bound, color=colour, lw=1.0, ls="--")
    return handle


def _kmh(axis, which: str):
    """A km/h scale beside an axis in m/s."""
    make = axis.secondary_xaxis if which == "top" else axis.secondary_yaxis
    scale = make(which, functions=(lambda v: v * KMH, lambda k: k / KMH))
    scale.tick_params(labelsize=9)
    (scale.set_xlabel if which == "top" else scale.set_ylabel)("[km/h]", fontsize=10)


def speeds_figure(v_a: np.ndarray, v_b: np.ndarray, *, title: str,
                  measured: dict[str, float] | None = None):  # fmt: skip
    """V_A against V_B of the posterior draws: each draw a dot, the density and the contours
    holding 50 % and 90 % of the draws, each speed's histogram with its median and 90 %
    interval (dashed), km/h beside m/s, and the measured speeds where the scenario has
    them (a line for one, a star for both)."""
    measured = measured or {}
    colours = {"A": COLOURS["A"], "B": COLOURS["B"]}
    fig = plt.figure(figsize=(10.0, 7.2))
    grid = fig.add_gridspec(2, 2, width_ratios=(4.4, 1.0), height_ratios=(1.0, 3.8),
                            hspace=0.05, wspace=0.05)  # fmt: skip
    ax = fig.add_subplot(grid[1, 0])
    top = fig.add_subplot(grid[0, 0], sharex=ax)
    side = fig.add_subplot(grid[1, 1], sharey=ax)
    density_contours(ax, v_a, v_b)
    top.hist(v_a, bins=40, color=colours["A"], alpha=0.5)
    side.hist(v_b, bins=40, color=colours["B"], alpha=0.5, orientation="horizontal")
    handles = [_marks(top, v_a, vertical=True, colour=colours["A"], label="V_A"),
               _marks(side, v_b, vertical=False, colour=colours["B"], label="V_B")]
    for axis in (top, side):
        axis.tick_params(labelleft=False, labelbottom=False, left=False, bottom=False)
        for edge in ("left", "right", "top", "bottom"):
            axis.spines[edge].set_visible(edge == ("bottom" if axis is top else "left"))
    _kmh(top, "top")
    _kmh(side, "right")
    if "V_A" in measured:
        for axis in (ax, top):
            handle = axis.axvline(measured["V_A"], color=MEASURED_COLOUR, lw=2.2, ls="-.",
                                  label=f"measured $V_A$ {measured['V_A']:.2f} m/s "
                                  f"({measured['V_A'] * KMH:.1f} km/h)")  # fmt: skip
        handles.append(handle)
    if "V_B" in measured:
        for axis in (ax, side):
            handle = axis.axhline(measured["V_B"], color=MEASURED_COLOUR, lw=2.2, ls=":",
                                  label=f"measured $V_B$ {measured['V_B']:.2f} m/s "
                                  f"({measured['V_B'] * KMH:.1f} km/h)")  # fmt: skip
        handles.append(handle)
    if "V_A" in measured and "V_B" in measured:
        handles.append(ax.plot([measured["V_A"]], [measured["V_B"]], marker="*", ms=18,
                               color=MEASURED_COLOUR, mec="black", ls="none",
                               label="measured speeds")[0])  # fmt: skip
    ax.set_xlabel("$V_A$, speed of A before the impact [m/s]", fontsize=12)
    ax.set_ylabel("$V_B$, speed of B before the impact [m/s]", fontsize=12)
    ax.tick_params(labelsize=10)
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.legend(handles=handles, loc="upper left", fontsize=9.5, framealpha=0.92)
    fig.suptitle(f"{title}\n{v_a.size} posterior draws (dots); the shaded contours hold 50 % "
                 "and 90 % of them", fontsize=12)  # fmt: skip
    fig.subplots_adjust(left=0.08, right=0.93, bottom=0.08, top=0.86)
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

