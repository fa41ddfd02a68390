"""Pictures of a calibration: rank histograms and coverage against nominal.

Talts et al. (2018) read calibration off rank histograms: flat when the
posterior is right, U-shaped when it is too narrow (truths fall in its tails),
a hump when too wide, tilted when biased.  The grey band is the 95 % range of
one bin's count for uniform ranks (binomial), as in their Fig. 1.
"""

from __future__ import annotations

import numpy as np
from crashrecon.sim.conditions import PARAMETER_UNITS
from crashrecon.tools.render.plots import plt
from scipy.stats import binom

HISTOGRAM_PARAMETERS = ("V_A", "V_B", "dir_A_deg", "f_A")  # the speeds and two more


def histogram_names(parameters: dict) -> list[str]:
    """The four parameters shown: V_A, V_B and two more, the first free ones otherwise."""
    chosen = [n for n in HISTOGRAM_PARAMETERS if n in parameters]
    chosen += [n for n in parameters if n not in chosen]
    return chosen[:4]


def calibration_figure(summary: dict, *, title: str):
    """Four rank histograms and one coverage panel (every parameter, 50/90/95 %)."""
    parameters = summary["parameters"]
    n, bins = summary["twins"], summary["rank_bins"]
    fig = plt.figure(figsize=(12, 6.2))
    grid = fig.add_gridspec(2, 3, width_ratios=(1, 1, 1.35))
    low, high = binom.interval(0.95, n, 1.0 / bins)
    for k, name in enumerate(histogram_names(parameters)):
        ax = fig.add_subplot(grid[k // 2, k % 2])
        counts = parameters[name]["rank_counts"]
        ax.axhspan(low, high, color="0.85", zorder=0, label="95 % range, uniform ranks")
        ax.axhline(n / bins, color="0.5", lw=0.8, zorder=1)
        ax.bar(np.arange(bins), counts, width=0.9, color="tab:blue", zorder=2)
        ax.set_title(f"{name} [{PARAMETER_UNITS[name]}]: rank of the truth", fontsize=9)
        ax.set_xticks([0, bins - 1], ["lowest", "highest"])
        ax.set_ylabel("twins", fontsize=8)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.legend(fontsize=7, loc="upper right")
    ax = fig.add_subplot(grid[:, 2])
    names = list(parameters)
    offsets = {"50": -0.22, "90": 0.0, "95": 0.22}
    colours = {"50": "tab:green", "90": "tab:blue", "95": "tab:purple"}
    for label, dy in offsets.items():
        y = np.arange(len(names)) + dy
        fractions = [parameters[p]["coverage"][label]["fraction"] for p in names]
        band = parameters[names[0]]["coverage"][label]["band"]
        nominal = parameters[names[0]]["coverage"][label]["nominal"]
        # the band drawn on each row, so the three levels' bands do not hide each other
        ax.hlines(y, band[0] / n, band[1] / n, color=colours[label], alpha=0.25, lw=6)
        ax.axvline(nominal, color=colours[label], lw=0.8, ls="--")
        ax.plot(fractions, y, "o", color=colours[label], ms=5, label=f"{label} % interval")
    ax.set_yticks(np.arange(len(names)), names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0.0, 1.02)
    ax.set_xlabel("share of twins whose interval holds the truth", fontsize=8)
    ax.set_title("coverage vs nominal (dashed), 95 % binomial band (bars)", fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    ax.tick_params(labelsize=7)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig
