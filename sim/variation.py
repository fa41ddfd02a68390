"""One changed mass property of one vehicle: the variations of the paper's Section 5.

The paper moves the CG of one vehicle by up to +/-150 mm along its
longitudinal or lateral axis and changes its yaw moment of inertia by up to
+/-50 % (Tables 4-8).  ``vary_mass_property`` makes such a variation of a
``Scenario``; nothing else changes, so the pre-impact conditions of a
solution can be re-run in the varied scenario (Tables 4, 5, 7) or identified
again (Tables 6, 8).

Values come in the paper's units, the one place they are converted to SI:

* ``cg_x`` [mm], positive forward:   ``cg_offset += (value / 1000, 0)``
* ``cg_y`` [mm], positive to the left: ``cg_offset += (0, value / 1000)``
* ``yaw_inertia`` [%]:               ``yaw_inertia *= 1 + value / 100``

``phase`` says which mass properties change: ``"both"`` (default: the
impulse's and the run-out's alike, the paper's study of an estimate that is
wrong for the vehicle), ``"pre"`` (impulse only) or ``"post"`` (run-out only:
a crashed-vehicle estimate the impulse does not see).

The CG moves inside the body, not the body: positions at impact and at rest
stay those of the reference point R (``sim.vehicle``), the measured point the
cost of eq. (6) compares.

>>> from sim.vehicle import MassProperties
>>> intact = MassProperties(mass=1200.0, yaw_inertia=1900.0)
>>> vary_mass_properties(intact, "cg_x", 100.0).cg_offset
(0.1, 0.0)
>>> vary_mass_properties(intact, "cg_y", -50.0).cg_offset
(0.0, -0.05)
>>> round(vary_mass_properties(intact, "yaw_inertia", -20.0).yaw_inertia, 6)
1520.0
"""

from __future__ import annotations

import math
from dataclasses import replace

from crashrecon.sim.scenario import SIDES, Scenario
from crashrecon.sim.vehicle import MassProperties, Vehicle

__all__ = [
    "PARAMETERS",
    "PHASES",
    "UNITS",
    "format_variation",
    "vary_mass_properties",
    "vary_mass_property",
    "vary_vehicle",
]

PARAMETERS = ("cg_x", "cg_y", "yaw_inertia")
UNITS = {"cg_x": "mm", "cg_y": "mm", "yaw_inertia": "%"}
PHASES = ("both", "pre", "post")

_MM = 1e-3  # [m/mm]
_PERCENT = 1e-2  # [-/%]


def _check(param: str, value: float, phase: str) -> float:
    if param not in PARAMETERS:
        raise ValueError(f"param {param!r}: expected one of {', '.join(PARAMETERS)}")
    if phase not in PHASES:
        raise ValueError(f"phase {phase!r}: expected one of {', '.join(PHASES)}")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{param} = {value!r} [{UNITS[param]}]: must be a finite number")
    return float(value)


def vary_mass_properties(props: MassProperties, param: str, value: float) -> MassProperties:
    """``props`` with one property changed (``value`` in ``UNITS[param]``).

    Only the arithmetic; ``vary_vehicle`` checks the result against the vehicle.
    """
    value = _check(param, value, "both")
    dx, dy = props.cg_offset
    if param == "cg_x":
        return replace(props, cg_offset=(dx + value * _MM, dy))
    if param == "cg_y":
        return replace(props, cg_offset=(dx, dy + value * _MM))
    return replace(props, yaw_inertia=props.yaw_inertia * (1.0 + value * _PERCENT))


def _check_result(vehicle: Vehicle, props: MassProperties, param: str, value: float,
                  which: str) -> None:
    """The varied CG stays between the axles and inside the track (positive wheel loads,
    ``sim.vehicle.wheel_loads``); the varied inertia stays positive."""
    shown = f"{param} = {value:+g} {UNITS[param]}"
    if param == "yaw_inertia":
        if not props.yaw_inertia > 0.0:
            raise ValueError(f"{shown}: the {which} yaw inertia becomes {props.yaw_inertia:g} "
                             "kg m2; it must stay positive (value > -100 %)")
        return
    behind_front = vehicle.cg_to_front_axle - props.cg_offset[0]  # [m] CG behind the front axle
    if not 0.0 < behind_front < vehicle.wheelbase:
        raise ValueError(f"{shown} moves the {which} CG outside the wheelbase: {behind_front:.3f} "
                         f"m behind the front axle, wheelbase {vehicle.wheelbase:g} m")
    half = 0.5 * vehicle.track
    if not abs(props.cg_offset[1]) < half:
        raise ValueError(f"{shown} moves the {which} CG outside the track: "
                         f"{props.cg_offset[1]:+.3f} m from R, half track {half:g} m")


def vary_vehicle(vehicle: Vehicle, param: str, value: float, *, phase: str = "both") -> Vehicle:
    """``vehicle`` with one mass property changed in ``phase`` (module docstring).

    Raises ``ValueError`` naming the broken condition and its numbers for an
    unknown ``param`` or ``phase``, a non-finite value, a CG moved outside the
    wheelbase or the track, or a yaw inertia that would not stay positive.
    """
    value = _check(param, value, phase)
    pre, post = vehicle.pre, vehicle.post
    if phase in ("both", "pre"):
        pre = vary_mass_properties(pre, param, value)
        _check_result(vehicle, pre, param, value, "pre-impact")
    if phase in ("both", "post"):
        post = vary_mass_properties(post, param, value)
        _check_result(vehicle, post, param, value, "post-impact")
    return replace(vehicle, pre=pre, post=post)


def vary_mass_property(scenario: Scenario, vehicle: str, param: str, value: float, *,
                       phase: str = "both") -> Scenario:
    """``scenario`` with one mass property of ``vehicle`` ("A" or "B") changed.

    ``value`` is in ``UNITS[param]``: millimetres for ``cg_x`` (positive
    forward) and ``cg_y`` (positive to the left), per cent for
    ``yaw_inertia``.  A value of 0 returns a scenario equal to ``scenario``.
    Everything but the vehicle's mass properties is kept, the rest positions
    included: they are those of the reference point R.
    """
    if vehicle not in SIDES:
        raise ValueError(f"vehicle {vehicle!r}: expected one of {', '.join(SIDES)}")
    varied = vary_vehicle(scenario.vehicles[vehicle], param, value, phase=phase)
    return replace(scenario, vehicles={**scenario.vehicles, vehicle: varied})


def format_variation(param: str, value: float) -> str:
    """The paper's row label: ``reference`` for 0, else ``+50 mm`` or ``-10 %``."""
    if value == 0.0:
        return "reference"
    return f"{value:+g} {UNITS[param]}"
