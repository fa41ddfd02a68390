"""Vehicle description: small frozen dataclasses, SI units on every field.

Body frame: origin at the vehicle's *reference point* R, x forward (rear to
front), y to the left.  R is the intact vehicle's centre of gravity as the
scenario states it (``cg_to_front_axle`` behind the front axle, on the
centreline).  Positions given or reported in the ground frame (at impact, at
rest) are positions of R, so that a change of mass properties (a crushed
vehicle, a sensitivity study) moves the CG inside the body, not the body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

WHEELS = ("FL", "FR", "RL", "RR")
G = 9.81  # [m/s2] gravity, docs/model.md "Post-impact vehicle"


@dataclass(frozen=True)
class MassProperties:
    """Mass, yaw inertia and CG position of one vehicle in one state."""

    mass: float  # [kg]
    yaw_inertia: float  # [kg m2] about the vertical axis through the CG
    cg_offset: tuple[float, float] = (0.0, 0.0)  # [m] CG from R, body frame (x fwd, y left)


@dataclass(frozen=True)
class Vehicle:
    """One vehicle: geometry, tyres and its pre- and post-impact mass properties."""

    wheelbase: float  # [m]
    track: float  # [m]
    cg_to_front_axle: float  # [m] from R to the front axle (the paper's "CG location")
    length: float  # [m] overall, for drawing and contact geometry
    width: float  # [m] overall
    pre: MassProperties  # used by the impulse
    post: MassProperties  # used by the run-out
    friction: float  # [-] tyre-road friction coefficient mu
    rolling_resistance: float  # [-] f_r
    max_slip_angle: float  # [rad] slip angle where the bilinear lateral force saturates
    steer: tuple[float, float] = (0.0, 0.0)  # [rad] front (left, right), positive to the left
    blocked: frozenset[str] = field(default_factory=frozenset)  # subset of WHEELS
    front_overhang: float | None = None  # [m] front axle to front bumper; None: centred body

    @property
    def overhang_front(self) -> float:
        """[m] front axle to front bumper (body centred on the wheelbase by default)."""
        if self.front_overhang is not None:
            return self.front_overhang
        return 0.5 * (self.length - self.wheelbase)

    def wheel_positions(self) -> tuple[tuple[float, float], ...]:
        """[m] wheel centres relative to R in the body frame, in WHEELS order."""
        front = self.cg_to_front_axle
        rear = front - self.wheelbase
        half = 0.5 * self.track
        return ((front, half), (front, -half), (rear, half), (rear, -half))

    def outline(self) -> tuple[tuple[float, float], ...]:
        """[m] body rectangle corners relative to R, body frame, counter-clockwise."""
        x_front = self.cg_to_front_axle + self.overhang_front
        x_rear = x_front - self.length
        half = 0.5 * self.width
        return ((x_front, half), (x_rear, half), (x_rear, -half), (x_front, -half))

    def with_post(self, post: MassProperties) -> Vehicle:
        return replace(self, post=post)

    def with_friction(self, friction: float) -> Vehicle:
        return replace(self, friction=friction)


def wheel_loads(vehicle: Vehicle, props: MassProperties) -> tuple[float, ...]:
    """[N] static normal load of each wheel (WHEELS order), no load transfer.

    docs/model.md: front axle m g (l - l_f)/l, rear m g l_f/l, where l_f is the
    actual CG's distance behind the front axle; a lateral CG offset shifts the
    split between left and right in proportion (moment balance on each axle).
    """
    wheelbase = vehicle.wheelbase
    l_f = vehicle.cg_to_front_axle - props.cg_offset[0]
    front = props.mass * G * (wheelbase - l_f) / wheelbase
    rear = props.mass * G * l_f / wheelbase
    left_share = 0.5 + props.cg_offset[1] / vehicle.track
    return (
        front * left_share,
        front * (1.0 - left_share),
        rear * left_share,
        rear * (1.0 - left_share),
    )


def cg_world(x: float, y: float, yaw: float, props: MassProperties) -> tuple[float, float]:
    """[m] ground position of the CG from the ground position of R and the yaw [rad]."""
    dx, dy = props.cg_offset
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * dx - s * dy, y + s * dx + c * dy)


def reference_from_cg(x: float, y: float, yaw: float, props: MassProperties) -> tuple[float, float]:
    """[m] ground position of R from the ground position of the CG (inverse of cg_world)."""
    dx, dy = props.cg_offset
    c, s = math.cos(yaw), math.sin(yaw)
    return (x - (c * dx - s * dy), y - (s * dx + c * dy))
