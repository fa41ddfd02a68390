"""The paths of the marked wheels, for pictures: pymunk traces of some cases' run-outs.

The likelihood needs only each mark's nearest distance (``sim.marks``, kept by the
engines as they step); a picture of the marks shows the paths themselves, so a few
hundred posterior draws are run out again through the reference engine, with traces.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from crashrecon.sim import engine_pymunk
from crashrecon.sim.case import COLUMN, apply_impact, post_impact, pre_impact, runout_vehicle
from crashrecon.sim.impact import BodyState
from crashrecon.sim.marks import body_point
from crashrecon.sim.scenario import Scenario
from crashrecon.sim.tyres import TyreSetup


def wheel_paths(scenario: Scenario, rows: np.ndarray, wheels: Sequence[tuple[str, str]]
                ) -> dict[tuple[str, str], list[np.ndarray]]:
    """(side, wheel) -> one (K, 2) ground path [m] per row, every ``trace_every`` steps.

    ``wheels`` are (side, wheel or "cg") pairs; each side is run out once per row.
    """
    rows = np.atleast_2d(rows)
    pre = pre_impact(scenario, rows)
    post = post_impact(scenario, pre, apply_impact(scenario, rows, pre))
    paths: dict[tuple[str, str], list[np.ndarray]] = {pair: [] for pair in wheels}
    for side in dict.fromkeys(side for side, _ in wheels):
        start = post.states[side]
        for i in range(rows.shape[0]):
            vehicle = runout_vehicle(scenario, side, rows[i, COLUMN[f"f_{side}"]])
            state = BodyState(*(float(getattr(start, name)[i])
                                for name in ("x", "y", "yaw", "vx", "vy", "omega")))
            trace = np.array(engine_pymunk.run_out([TyreSetup.from_vehicle(vehicle)], [state],
                                                   scenario.settings)[0].trace)
            c, s = np.cos(trace[:, 3]), np.sin(trace[:, 3])
            for pair in wheels:
                if pair[0] == side:
                    bx, by = body_point(vehicle, pair[1])
                    paths[pair].append(np.column_stack([trace[:, 1] + c * bx - s * by,
                                                        trace[:, 2] + s * bx + c * by]))
    return paths
