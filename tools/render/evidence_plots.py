"""The mark points on the rest-cloud picture, with posterior paths of the marked wheels."""

from __future__ import annotations

import numpy as np
from crashrecon.sim.mark_paths import wheel_paths
from crashrecon.sim.scenario import Scenario
from crashrecon.tools.render.plots import COLOURS

PATH_DRAWS = 200  # [-] posterior paths drawn per marked wheel (a pymunk run-out each)


def draw_marks(ax, scenario: Scenario, draws: np.ndarray, *, seed: int = 0) -> None:
    """Each mark point with its sd circle, and PATH_DRAWS posterior paths of its wheel."""
    evidence = scenario.evidence
    if evidence is None or not evidence.has_marks() or draws.shape[0] == 0:
        return
    from matplotlib.patches import Circle

    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(draws.shape[0], min(PATH_DRAWS, draws.shape[0]), replace=False))
    wheels = list(dict.fromkeys((m.vehicle, m.wheel) for m in evidence.marks))
    paths = wheel_paths(scenario, draws[pick], wheels)
    for (side, wheel), lines in paths.items():
        for k, line in enumerate(lines):
            ax.plot(line[:, 0], line[:, 1], color=COLOURS[side], lw=0.5, alpha=0.06,
                    label=f"{side} {wheel} path, {len(lines)} draws" if k == 0 else None)
    for i, mark in enumerate(evidence.marks):
        ax.add_patch(Circle(mark.point, mark.sd, fill=False, color="black", lw=0.8, ls=":"))
        ax.plot(*mark.point, marker="+", color="black", ms=9, mew=1.6,
                label="mark point (circle: sd)" if i == 0 else None)
        ax.annotate(f"{mark.vehicle} {mark.wheel}", mark.point, xytext=(4, 4),
                    textcoords="offset points", fontsize=7)
    ax.relim()
    ax.autoscale_view()
    ax.legend(loc="best", fontsize=7, framealpha=0.85)
