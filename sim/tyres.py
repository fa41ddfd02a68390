"""Tyre-road forces of the post-impact run-out (docs/model.md, "Post-impact vehicle").

The force law is written once, in ``wheel_force``, with numpy ufuncs and no
branches, so the very same function runs on floats (the pymunk callback), on
numpy arrays of many vehicles (the numpy batch engine) and inside a numba
kernel (the compiled batch engine).  Keep it that way: a branch or a Python
``if`` on a value would break the array and compiled paths.

``wheel_force_lean`` is the same law for one wheel in plain floats, with
branches that skip work whose result is known in advance (the free-wheel
terms of a locked wheel, the slip angle of a saturated tyre, the square root
of a contact faster than ``v_eps``).  It is what the pymunk callback and the
numba kernel run; tests/test_tyres_lean.py proves it gives the very numbers of
``wheel_force`` over random inputs, so ``wheel_force`` stays the definition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from crashrecon.sim.vehicle import WHEELS, MassProperties, Vehicle, wheel_loads


def wheel_force(vcx, vcy, cos_steer, sin_steer, load, mu, rolling, alpha_max, blocked, v_eps):
    """[N] force of the road on one wheel, body frame (x forward, y left).

    ``vcx, vcy`` [m/s]: velocity of the contact point in the body frame;
    ``cos_steer, sin_steer``: of the wheel's steer angle; ``load`` [N] static
    normal load; ``mu`` friction; ``rolling`` rolling resistance coefficient;
    ``alpha_max`` [rad] saturation slip angle; ``blocked`` 1.0 for a locked
    wheel, 0.0 for a free-rolling one; ``v_eps`` [m/s] regularisation speed.
    """
    speed = np.sqrt(vcx * vcx + vcy * vcy)
    # Locked wheel: full sliding friction against the contact velocity.  Dividing
    # by max(|v|, v_eps) turns Coulomb's sign into a viscous ramp below v_eps,
    # which stops the explicit integration from chattering about zero speed.
    slide = mu * load / np.maximum(speed, v_eps)
    fx_locked = -slide * vcx
    fy_locked = -slide * vcy
    # Free-rolling wheel, in the wheel frame.
    v_long = cos_steer * vcx + sin_steer * vcy
    v_lat = cos_steer * vcy - sin_steer * vcx
    alpha = np.arctan2(v_lat, np.abs(v_long))  # slip angle
    fade = np.minimum(speed / v_eps, 1.0)  # same ramp as the locked wheel
    f_lat = -mu * load * np.minimum(np.maximum(alpha / alpha_max, -1.0), 1.0) * fade  # bilinear
    f_long = -rolling * load * np.minimum(np.maximum(v_long / v_eps, -1.0), 1.0)  # f_r sign(v)
    fx_free = cos_steer * f_long - sin_steer * f_lat
    fy_free = sin_steer * f_long + cos_steer * f_lat
    free = 1.0 - blocked
    return blocked * fx_locked + free * fx_free, blocked * fy_locked + free * fy_free


# margin on the saturation and speed shortcuts of wheel_force_lean: a shortcut is taken
# only when the exact test is passed by far more than any rounding error
_SHORTCUT_MARGIN = 1.0 + 1e-9  # [-]
_PI2 = math.pi * math.pi


def wheel_force_lean(vcx, vcy, cos_steer, sin_steer, load, mu, rolling, alpha_max, blocked,
                     v_eps):
    """``wheel_force`` for floats, equal to it value for value, with fewer operations.

    * a locked wheel (``blocked == 1``) skips the free-rolling terms, a free one
      (``blocked == 0``) the sliding ones; ``1 * a + 0 * b`` is ``a`` exactly;
    * a free wheel whose slip is certainly beyond ``alpha_max`` skips ``atan2``:
      ``tan(x) < pi^2 x / (pi^2 - 4 x^2)`` on (0, pi/2) (Becker-Stark), so
      ``|v_lat| > |v_long| * that bound`` means ``clip(alpha / alpha_max) = +-1``;
    * a free wheel faster than ``v_eps`` skips the square root: ``fade`` is 1.
    """
    # locked: sliding friction, the operations of wheel_force in its order
    if blocked == 1.0:
        speed = math.sqrt(vcx * vcx + vcy * vcy)
        slide = mu * load / (speed if speed > v_eps else v_eps)
        return -slide * vcx, -slide * vcy
    v_long = cos_steer * vcx + sin_steer * vcy
    v_lat = cos_steer * vcy - sin_steer * vcx
    speed2 = vcx * vcx + vcy * vcy
    if speed2 > v_eps * v_eps * _SHORTCUT_MARGIN:
        fade = 1.0
    else:
        fade = math.sqrt(speed2) / v_eps
        fade = fade if fade < 1.0 else 1.0
    a_long = abs(v_long)
    if alpha_max < 1.5 and abs(v_lat) > a_long * (
        _PI2 * alpha_max / (_PI2 - 4.0 * alpha_max * alpha_max)
    ) * _SHORTCUT_MARGIN:
        ratio = 1.0 if v_lat > 0.0 else -1.0
    else:
        ratio = math.atan2(v_lat, a_long) / alpha_max
        ratio = -1.0 if ratio < -1.0 else (1.0 if ratio > 1.0 else ratio)
    f_lat = -mu * load * ratio * fade
    ramp = v_long / v_eps
    ramp = -1.0 if ramp < -1.0 else (1.0 if ramp > 1.0 else ramp)
    f_long = -rolling * load * ramp
    fx_free = cos_steer * f_long - sin_steer * f_lat
    fy_free = sin_steer * f_long + cos_steer * f_lat
    if blocked == 0.0:
        return fx_free, fy_free
    speed = math.sqrt(speed2)
    slide = mu * load / (speed if speed > v_eps else v_eps)  # partly blocked: the full blend
    free = 1.0 - blocked
    return (blocked * (-slide * vcx) + free * fx_free,
            blocked * (-slide * vcy) + free * fy_free)


@dataclass(frozen=True)
class TyreSetup:
    """Everything the run-out needs of one vehicle, precomputed; SI units.

    Wheel positions are relative to the *actual* CG of the post-impact
    vehicle, which is what the rigid body rotates about.
    """

    mass: float  # [kg]
    yaw_inertia: float  # [kg m2]
    wheel_x: tuple[float, float, float, float]  # [m] body frame, WHEELS order
    wheel_y: tuple[float, float, float, float]  # [m]
    cos_steer: tuple[float, float, float, float]  # [-]
    sin_steer: tuple[float, float, float, float]  # [-]
    load: tuple[float, float, float, float]  # [N]
    blocked: tuple[float, float, float, float]  # 1.0 locked, 0.0 free
    mu: float  # [-]
    rolling: float  # [-]
    alpha_max: float  # [rad]

    @classmethod
    def from_vehicle(cls, vehicle: Vehicle, props: MassProperties | None = None) -> TyreSetup:
        """Set up the run-out of ``vehicle`` with mass properties ``props`` (default: post)."""
        props = vehicle.post if props is None else props
        dx, dy = props.cg_offset
        positions = vehicle.wheel_positions()
        steer = (vehicle.steer[0], vehicle.steer[1], 0.0, 0.0)  # only the front wheels steer
        return cls(
            mass=props.mass,
            yaw_inertia=props.yaw_inertia,
            wheel_x=tuple(px - dx for px, _ in positions),  # type: ignore[arg-type]
            wheel_y=tuple(py - dy for _, py in positions),  # type: ignore[arg-type]
            cos_steer=tuple(math.cos(s) for s in steer),  # type: ignore[arg-type]
            sin_steer=tuple(math.sin(s) for s in steer),  # type: ignore[arg-type]
            load=wheel_loads(vehicle, props),  # type: ignore[arg-type]
            blocked=tuple(1.0 if w in vehicle.blocked else 0.0 for w in WHEELS),  # type: ignore[arg-type]
            mu=vehicle.friction,
            rolling=vehicle.rolling_resistance,
            alpha_max=vehicle.max_slip_angle,
        )


def body_force(setup: TyreSetup, yaw, vx, vy, omega, v_eps):
    """Total tyre force [N] (ground frame) and yaw moment [N m] on one vehicle.

    Scalar version for the pymunk callback: a plain loop over the four wheels,
    each through ``wheel_force_lean`` (the numbers of ``wheel_force``).  The
    batch kernels repeat these sums in this order.
    """
    return wheels_force(wheel_rows(setup), setup.mu, setup.rolling, setup.alpha_max, yaw, vx, vy,
                        omega, v_eps)


def wheel_rows(setup: TyreSetup) -> tuple[tuple[float, ...], ...]:
    """(x, y, cos_steer, sin_steer, load, blocked) of each wheel: ``wheels_force``'s input."""
    return tuple(zip(setup.wheel_x, setup.wheel_y, setup.cos_steer, setup.sin_steer, setup.load,
                     setup.blocked, strict=True))


def wheels_force(wheels, mu, rolling, alpha_max, yaw, vx, vy, omega, v_eps):
    """``body_force`` on precomputed ``wheel_rows`` (what the pymunk callback calls)."""
    c, s = math.cos(yaw), math.sin(yaw)
    vbx = c * vx + s * vy  # CG velocity in the body frame
    vby = c * vy - s * vx
    fx = fy = mz = 0.0
    for rx, ry, cos_steer, sin_steer, load, blocked in wheels:
        wfx, wfy = wheel_force_lean(vbx - omega * ry, vby + omega * rx, cos_steer, sin_steer,
                                    load, mu, rolling, alpha_max, blocked, v_eps)
        fx += wfx
        fy += wfy
        mz += rx * wfy - ry * wfx
    return c * fx - s * fy, s * fx + c * fy, mz
