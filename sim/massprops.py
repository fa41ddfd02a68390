"""Mass properties of an intact and a crashed vehicle (paper Section 5.1).

Pure functions, SI units throughout: masses in [kg], lengths in [m], yaw
inertias in [kg m2] about the vertical axis through the CG.  Offsets are in the
body frame of ``sim.vehicle``: x forward (rear to front), y to the left.

The three estimates of Section 5.1 (docs/model.md "Mass properties"):

* a uniform box ``L x W`` has the yaw inertia ``J = m (L^2 + W^2) / 12``
  (paper eq. (7); the extracted text's "L4 + W4" is an extraction error for
  ``L^2 + W^2``, as the paper's own 3000 kg m2 shows);
* crush shortens the box, so the crashed yaw inertia follows from the shorter
  length (the paper: 0.5 m of frontal crush takes 3000 to 2460 kg m2);
* a deforming part of mass ``m_d`` whose own CG moves by ``s_d`` moves the
  whole CG by ``m_d s_d / m`` (the paper: 500 kg, 0.3 m, 1550 kg, about 0.1 m
  backwards).

>>> round(box_yaw_inertia(1550.0, 4.489, 1.763), 1)
3004.3
>>> round(crush_cg_shift(1550.0, 500.0, 0.3), 4)
0.0968
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Literal

from crashrecon.sim.vehicle import MassProperties

__all__ = [
    "CRUSHED_ENDS",
    "CrushedEnd",
    "DEFAULT_SHIFT_PER_CRUSH",
    "box_yaw_inertia",
    "crashed_mass_properties",
    "crush_cg_shift",
    "parallel_axis_inertia",
]

CrushedEnd = Literal["front", "rear", "left", "right"]
CRUSHED_ENDS: tuple[str, ...] = ("front", "rear", "left", "right")

# [-] default s_d / crush: a deforming part compressed uniformly against the
# undeformed body keeps its far end fixed and loses `crush` at its free end, so
# its own CG moves by half the crush.  The paper's example (0.3 m for 0.5 m of
# crush, ratio 0.6) is close to this; give ``deformed_shift`` to use another.
DEFAULT_SHIFT_PER_CRUSH = 0.5

# unit vector [-] (body frame) along which the CG moves for each crushed end:
# away from the struck end, because the crushed material moves inwards
_SHIFT_DIRECTION: dict[str, tuple[float, float]] = {
    "front": (-1.0, 0.0),  # frontal crush: CG moves backwards
    "rear": (1.0, 0.0),
    "left": (0.0, -1.0),  # struck on the left (y > 0) side: CG moves to the right
    "right": (0.0, 1.0),
}


def _check_positive(name: str, value: float, unit: str) -> float:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} = {value!r} [{unit}]: must be a positive finite number")
    return float(value)


def _check_non_negative(name: str, value: float, unit: str) -> float:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} = {value!r} [{unit}]: must be a non-negative finite number")
    return float(value)


def box_yaw_inertia(mass: float, length: float, width: float) -> float:
    """[kg m2] yaw inertia of a uniform box of ``mass`` [kg], ``length`` x ``width`` [m].

    Paper eq. (7), ``k = m (L^2 + W^2) / 12``, about the vertical axis through
    the box centre.  Raises ``ValueError`` unless all three are positive.
    """
    mass = _check_positive("mass", mass, "kg")
    length = _check_positive("length", length, "m")
    width = _check_positive("width", width, "m")
    return mass * (length**2 + width**2) / 12.0  # paper eq. (7)


def crush_cg_shift(mass: float, deformed_mass: float, deformed_shift: float) -> float:
    """[m] distance the whole vehicle's CG moves when a part of it deforms.

    A part of ``deformed_mass`` [kg] whose own CG moves by ``deformed_shift``
    [m] moves the CG of the whole vehicle (``mass`` [kg], unchanged by the
    crash) by ``m_d s_d / m`` (paper Section 5.1).  The result is a
    non-negative *magnitude*: the direction is away from the crushed end
    (backwards for frontal crush), and ``crashed_mass_properties`` applies it
    along that direction.
    """
    mass = _check_positive("mass", mass, "kg")
    deformed_mass = _check_non_negative("deformed_mass", deformed_mass, "kg")
    deformed_shift = _check_non_negative("deformed_shift", deformed_shift, "m")
    if deformed_mass > mass:
        raise ValueError(
            f"deformed_mass = {deformed_mass!r} [kg]: must not exceed mass = {mass!r} [kg]"
        )
    return deformed_mass * deformed_shift / mass  # paper Section 5.1


def parallel_axis_inertia(yaw_inertia: float, mass: float, distance: float) -> float:
    """[kg m2] yaw inertia about an axis ``distance`` [m] from the CG (Steiner).

    ``J_P = J_G + m d^2`` for the inertia ``yaw_inertia`` [kg m2] about the
    parallel axis through the CG.  ``crashed_mass_properties`` does not apply
    it (see there); it is here to check and to document that choice.
    """
    yaw_inertia = _check_non_negative("yaw_inertia", yaw_inertia, "kg m2")
    mass = _check_positive("mass", mass, "kg")
    if not math.isfinite(distance):
        raise ValueError(f"distance = {distance!r} [m]: must be a finite number")
    return yaw_inertia + mass * distance**2


def crashed_mass_properties(
    intact: MassProperties,
    *,
    length: float,
    width: float,
    crush: float,
    crushed_end: CrushedEnd = "front",
    deformed_mass: float | None = None,
    deformed_shift: float | None = None,
) -> MassProperties:
    """Post-impact mass properties from the intact ones and the measured crush.

    ``length`` and ``width`` [m] are the intact vehicle's overall dimensions,
    ``crush`` [m] the (mean) crush depth at ``crushed_end``.

    * Mass: unchanged (no parts are lost in the model).
    * Yaw inertia: the intact value times the box-estimate ratio (paper
      eq. (7)), ``((L - c)^2 + W^2) / (L^2 + W^2)`` for front or rear crush
      and ``(L^2 + (W - c)^2) / (L^2 + W^2)`` for side crush.  A ratio rather
      than the raw box value of the crushed size, because the intact inertia
      may be measured (paper Section 6) or tabulated (Appendix tables) and
      then differs from the box estimate; with a box-estimated intact inertia
      the two agree.  No parallel-axis term is added for the CG shift: the
      scaled box value is already the inertia about the crushed body's own
      centre, and moving the axis from the old to the new CG would change it
      by ``m d^2`` (15 kg m2, 0.6 %, in the paper's example), well inside the
      box estimate's own error.
    * CG offset: moved by ``crush_cg_shift(mass, deformed_mass,
      deformed_shift)`` away from the crushed end (front crush: towards -x;
      left crush: towards -y).  Without ``deformed_mass`` the CG does not
      move (the shift is zero).  ``deformed_shift`` defaults to
      ``DEFAULT_SHIFT_PER_CRUSH * crush`` (half the crush: uniform
      compression) and may not exceed ``crush``, since no point of the
      deforming part moves further than the crushed surface.

    Raises ``ValueError`` naming the argument and its value for a bad input.
    """
    mass = _check_positive("intact.mass", intact.mass, "kg")
    yaw_inertia = _check_positive("intact.yaw_inertia", intact.yaw_inertia, "kg m2")
    length = _check_positive("length", length, "m")
    width = _check_positive("width", width, "m")
    crush = _check_non_negative("crush", crush, "m")
    if crushed_end not in _SHIFT_DIRECTION:
        raise ValueError(
            f"crushed_end = {crushed_end!r}: expected one of {', '.join(CRUSHED_ENDS)}"
        )

    if crushed_end in ("front", "rear"):
        if crush >= length:
            raise ValueError(f"crush = {crush!r} [m]: must be less than length = {length!r} [m]")
        crushed_length, crushed_width = length - crush, width
    else:
        if crush >= width:
            raise ValueError(f"crush = {crush!r} [m]: must be less than width = {width!r} [m]")
        crushed_length, crushed_width = length, width - crush
    # paper eq. (7) for both sizes; the mass and the 1/12 cancel in the ratio
    ratio = (crushed_length**2 + crushed_width**2) / (length**2 + width**2)

    if deformed_mass is None:
        if deformed_shift is not None:
            raise ValueError(f"deformed_shift = {deformed_shift!r} [m] given without deformed_mass")
        shift = 0.0
    else:
        if deformed_shift is None:
            deformed_shift = DEFAULT_SHIFT_PER_CRUSH * crush
        elif math.isfinite(deformed_shift) and deformed_shift > crush:
            raise ValueError(
                f"deformed_shift = {deformed_shift!r} [m]: must not exceed crush = {crush!r} [m]"
            )
        shift = crush_cg_shift(mass, deformed_mass, deformed_shift)

    ux, uy = _SHIFT_DIRECTION[crushed_end]
    x0, y0 = intact.cg_offset
    return replace(
        intact,
        yaw_inertia=yaw_inertia * ratio,
        cg_offset=(x0 + shift * ux, y0 + shift * uy),
    )
