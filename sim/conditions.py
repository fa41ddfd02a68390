"""The 13 unknowns of a reconstruction (paper Table 2) and their one conversion to SI.

Names are the user-facing ones, used by every command and file; angles carry
``_deg`` and are in degrees there.  Inside the code everything is SI/radians:
``Conditions`` is the only place where degrees become radians.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

PARAMETER_NAMES = (
    "a_deg",  # [deg] impact-surface angle from the ground x axis
    "e",  # [-] coefficient of restitution
    "lambda",  # [-] impulse ratio, >= 0 (sim.impact for the sign convention)
    "K_A",  # [N/m] crush modulus of A, paper eq. (1)
    "K_B",  # [N/m]
    "f_A",  # [-] tyre-road friction of A
    "f_B",  # [-]
    "V_A",  # [m/s] speed of A's CG just before impact
    "V_B",  # [m/s]
    "dir_A_deg",  # [deg] direction of A's CG velocity from the ground x axis
    "dir_B_deg",  # [deg]
    "omega_A",  # [rad/s] yaw rate of A just before impact
    "omega_B",  # [rad/s]
)

PARAMETER_UNITS = {
    "a_deg": "deg",
    "e": "-",
    "lambda": "-",
    "K_A": "N/m",
    "K_B": "N/m",
    "f_A": "-",
    "f_B": "-",
    "V_A": "m/s",
    "V_B": "m/s",
    "dir_A_deg": "deg",
    "dir_B_deg": "deg",
    "omega_A": "rad/s",
    "omega_B": "rad/s",
}


@dataclass(frozen=True)
class Conditions:
    """One candidate reconstruction, SI units."""

    surface_angle: float  # [rad] a
    restitution: float  # [-] e
    impulse_ratio: float  # [-] lambda
    crush_modulus_a: float  # [N/m] K_A
    crush_modulus_b: float  # [N/m] K_B
    friction_a: float  # [-] f_A
    friction_b: float  # [-] f_B
    speed_a: float  # [m/s] V_A
    speed_b: float  # [m/s] V_B
    direction_a: float  # [rad]
    direction_b: float  # [rad]
    yaw_rate_a: float  # [rad/s]
    yaw_rate_b: float  # [rad/s]

    @classmethod
    def from_named(cls, values: Mapping[str, float]) -> Conditions:
        """From the user-facing names (degrees where the name says so)."""
        v = values
        return cls(
            surface_angle=math.radians(v["a_deg"]),
            restitution=v["e"],
            impulse_ratio=v["lambda"],
            crush_modulus_a=v["K_A"],
            crush_modulus_b=v["K_B"],
            friction_a=v["f_A"],
            friction_b=v["f_B"],
            speed_a=v["V_A"],
            speed_b=v["V_B"],
            direction_a=math.radians(v["dir_A_deg"]),
            direction_b=math.radians(v["dir_B_deg"]),
            yaw_rate_a=v["omega_A"],
            yaw_rate_b=v["omega_B"],
        )

    def to_named(self) -> dict[str, float]:
        return {
            "a_deg": math.degrees(self.surface_angle),
            "e": self.restitution,
            "lambda": self.impulse_ratio,
            "K_A": self.crush_modulus_a,
            "K_B": self.crush_modulus_b,
            "f_A": self.friction_a,
            "f_B": self.friction_b,
            "V_A": self.speed_a,
            "V_B": self.speed_b,
            "dir_A_deg": math.degrees(self.direction_a),
            "dir_B_deg": math.degrees(self.direction_b),
            "omega_A": self.yaw_rate_a,
            "omega_B": self.yaw_rate_b,
        }
