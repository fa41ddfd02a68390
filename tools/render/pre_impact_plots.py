"""The report's time-distance diagram of the approach (docs/pre_impact.md).

Distance to O against the time since the driver perceived the danger, for the reconstructed
approach (constant V0 for the reaction time, then braking down to V at O) and for the same
driver at the limit from the same point; each as the median and the 5-95 % band over the
posterior draws.
"""

from __future__ import annotations

import numpy as np
from crashrecon.identify.posterior.pre_impact import distance_to_o
from crashrecon.tools.render import plots

BAND_DRAWS = 400  # draws the band is computed over (spread evenly over the kept draws)
TIME_STEPS = 200
APPROACH_COLOUR, LIMIT_COLOUR = "#1f5fbf", "#2e8b57"
KMH = 3.6


def time_distance_figure(columns: dict[str, np.ndarray], side: str, limit: float, *, title: str):
    """``columns``: draws.csv's columns (V_<side>, V0_<side>, braking_distance_<side>_m,
    drag_factor_<side>, reaction_time_<side>_s, perception_distance_<side>_m); ``limit`` [m/s]."""
    pick = np.unique(np.linspace(0, columns[f"V0_{side}"].size - 1, BAND_DRAWS).astype(int))
    v, v0 = columns[f"V_{side}"][pick], columns[f"V0_{side}"][pick]
    mu, t_r = columns[f"drag_factor_{side}"][pick], columns[f"reaction_time_{side}_s"][pick]
    d_perceived = columns[f"perception_distance_{side}_m"][pick]
    arrival = t_r + (v0 - v) / (mu * 9.81)  # [s] at O
    stop = t_r + limit / (mu * 9.81)  # [s] at rest, at the limit
    t = np.linspace(0.0, 1.05 * float(np.quantile(np.maximum(arrival, stop), 0.95)), TIME_STEPS)
    approach = distance_to_o(t, d_perceived, v0, t_r, mu, v)
    at_limit = distance_to_o(t, d_perceived, limit, t_r, mu, 0.0)
    fig, ax = plots.plt.subplots(figsize=(10.0, 5.2))
    for curves, colour, label in ((approach, APPROACH_COLOUR, "reconstructed approach"),
                                  (at_limit, LIMIT_COLOUR,
                                   f"at the limit, {limit * KMH:.0f} km/h, same perception "
                                   "point")):
        low, median, high = np.quantile(curves, [0.05, 0.5, 0.95], axis=0)
        ax.fill_between(t, low, high, color=colour, alpha=0.2, lw=0)
        ax.plot(t, median, color=colour, lw=2.2, label=f"{label}: median, 5-95 % band")
    ax.axhline(0.0, color="black", lw=1.0)
    ax.text(0.02 * t[-1], 0.0, "O, the point of impact; below it: past O", va="top",
            ha="left", fontsize=9)
    ax.axvspan(0.0, float(np.median(t_r)), color="#999999", alpha=0.12,
               label="median reaction time (no braking yet)")
    ax.set_xlabel("time since the driver perceived the danger [s]")
    ax.set_ylabel(f"distance of {side} before O [m]")
    ax.set_title(title)
    ax.set_xlim(0.0, t[-1])
    ax.legend(loc="upper right", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
