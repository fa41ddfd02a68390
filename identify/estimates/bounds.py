"""Identification bounds centred on a first estimate (paper Section 3, Step 3).

``auto_bounds`` takes either estimate, the straight one (``momentum``) or the run-out
one (``runout``, the default); it lives apart from both so that neither method imports
the other's caller.
"""

from __future__ import annotations

import math

from crashrecon.identify.estimates.momentum import (
    DIRECTION_SPREAD_DEG,
    SPEED_SPREAD,
    YAW_RATE_SPREAD,
    MomentumError,
    MomentumEstimate,
)
from crashrecon.identify.estimates.runout import RunoutEstimate, estimate_runout
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import SIDES, Scenario


def auto_bounds(
    scenario: Scenario, estimate: MomentumEstimate | RunoutEstimate | None = None
) -> tuple[dict[str, tuple[float, float]], dict[str, str]]:
    """Identification bounds centred on the momentum estimate, and where each came from.

    The estimate is the ``runout`` one (``identify.estimates.runout``) unless
    one is given: it reads the post-impact velocities off the run-out model
    instead of a straight line, the better centre for a vehicle that spins
    (compared in docs/runout_seeding.md).  Either kind works: only ``speed``,
    ``directions`` and ``direction_sources`` are read.

    * V_A, V_B: nominal +/-20 % (paper Section 3, Step 3), widened to cover
      the low / high values of the friction range, never below 0.
    * dir_A_deg, dir_B_deg: the direction the estimate used (normally the yaw
      at impact) +/-10 deg.
    * omega_A, omega_B: +/-0.2 rad/s, intersected with the scenario's bounds:
      a scenario range already inside that band is kept, and so is one that
      excludes zero (the scenario says the vehicle was already yawing).
    * A parameter the scenario fixes (low == high) stays fixed (except a
      direction given to ``estimate_momentum`` explicitly, which wins), and
      every other parameter keeps the scenario's bounds.

    Raises ``MomentumError`` when a nominal speed is not positive: bounds
    cannot be centred on it.
    """
    if estimate is None:
        estimate = estimate_runout(scenario)
    bounds = dict(scenario.bounds)
    origin = {name: "scenario" for name in PARAMETER_NAMES}
    for s in SIDES:
        _speed_bounds(scenario, estimate, s, bounds, origin)
        _direction_bounds(scenario, estimate, s, bounds, origin)
        _yaw_rate_bounds(scenario, s, bounds, origin)
    return bounds, origin


def _speed_bounds(scenario: Scenario, estimate: MomentumEstimate | RunoutEstimate, side: str,
                  bounds: dict, origin: dict) -> None:
    name = f"V_{side}"
    lo, hi = scenario.bounds[name]
    if lo == hi:
        origin[name] = "scenario (fixed)"
        return
    r = estimate.speed[side]
    if not r.nominal > 0.0:
        raise MomentumError(
            f"{scenario.path}: the momentum estimate gives {name} = {r.nominal:.3g} m/s, not "
            "positive: speed bounds cannot be centred on it (check the directions and yaw "
            "readings, or set the bounds in the scenario)"
        )
    low = max(0.0, min((1.0 - SPEED_SPREAD) * r.nominal, r.low))
    high = max((1.0 + SPEED_SPREAD) * r.nominal, r.high)
    bounds[name] = (low, high)
    widened = low < (1.0 - SPEED_SPREAD) * r.nominal or high > (1.0 + SPEED_SPREAD) * r.nominal
    method = "straight" if isinstance(estimate, MomentumEstimate) else "run-out"
    origin[name] = (f"momentum estimate ({method}) {r.nominal:.3f} m/s "
                    f"+/-{100 * SPEED_SPREAD:g} %") + (
        f", widened to the friction range's {r.low:.3f}-{r.high:.3f} m/s" if widened else ""
    )


def _direction_bounds(scenario: Scenario, estimate: MomentumEstimate | RunoutEstimate, side: str,
                      bounds: dict, origin: dict) -> None:
    name = f"dir_{side}_deg"
    lo, hi = scenario.bounds[name]
    source = estimate.direction_sources[side]
    if lo == hi and source == "scenario (fixed)":
        origin[name] = "scenario (fixed)"
        return
    centre = math.degrees(estimate.directions[side])
    bounds[name] = (centre - DIRECTION_SPREAD_DEG, centre + DIRECTION_SPREAD_DEG)
    label = "yaw at impact" if source == "yaw at impact" else "given direction"
    origin[name] = f"{label} {centre:.1f} deg +/-{DIRECTION_SPREAD_DEG:g} deg"


def _yaw_rate_bounds(scenario: Scenario, side: str, bounds: dict, origin: dict) -> None:
    name = f"omega_{side}"
    lo, hi = scenario.bounds[name]
    if lo == hi:
        origin[name] = "scenario (fixed)"
    elif lo > 0.0 or hi < 0.0:
        origin[name] = "scenario (excludes zero: the scenario states a yaw rate)"
    elif -YAW_RATE_SPREAD <= lo and hi <= YAW_RATE_SPREAD:
        origin[name] = f"scenario (within +/-{YAW_RATE_SPREAD:g} rad/s)"
    else:
        bounds[name] = (max(lo, -YAW_RATE_SPREAD), min(hi, YAW_RATE_SPREAD))
        origin[name] = f"near zero: +/-{YAW_RATE_SPREAD:g} rad/s within the scenario's bounds"
