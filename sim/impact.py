"""Instantaneous impulse at the impact point O (paper Appendix 1, docs/model.md vector form).

Sign conventions (stated once, used everywhere):

* The impact surface passes through O at angle ``a`` from the ground x axis.
  Its normal ``n = (cos a, sin a)`` points from vehicle A into vehicle B and
  its tangent is ``t = (-sin a, cos a)``.
* The impulse on B is ``P = P_n (n + lambda_t t)`` and on A it is ``-P``.
* ``lambda >= 0`` is the impulse ratio (the paper's coefficient of friction and
  interlocking).  Its tangential part *opposes the pre-impact tangential
  sliding of B relative to A at O*, like friction:
  ``lambda_t = lambda * sign((w_A - w_B) . t)``, where ``w`` is the velocity of
  the material point at O on each body.  With no tangential sliding there is
  no tangential impulse.  In the paper's own frame (a = 0) this is its
  ``I_y = lambda I_x`` with the sign of lambda chosen by the sliding direction.
* Restitution acts on the normal relative velocity at O: ``g_n' = -e g_n``.

Every function works on numpy arrays (one entry per sample) as well as on
floats, so the identification's filter runs all samples at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BodyState:
    """Planar state of one vehicle's CG in the ground frame."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]
    vx: float  # [m/s]
    vy: float  # [m/s]
    omega: float  # [rad/s] yaw rate, counter-clockwise positive


@dataclass(frozen=True)
class ImpactArrays:
    """Impulse and post-impact velocities; every field an array (or float)."""

    normal: np.ndarray  # [-] (..., 2) unit normal, A into B
    approach_speed: np.ndarray  # [m/s] g_n = (w_A - w_B) . n before impact, > 0 to collide
    sliding_speed: np.ndarray  # [m/s] g_t = (w_A - w_B) . t before impact
    impulse_normal: np.ndarray  # [N s] P_n
    impulse_on_b: np.ndarray  # [N s] (..., 2) P
    v_a: np.ndarray  # [m/s] (..., 2) post-impact CG velocity of A
    omega_a: np.ndarray  # [rad/s]
    v_b: np.ndarray  # [m/s] (..., 2)
    omega_b: np.ndarray  # [rad/s]
    energy_before: np.ndarray  # [J] kinetic energy, both vehicles
    energy_after: np.ndarray  # [J]

    @property
    def energy_lost(self) -> np.ndarray:
        """[J] kinetic energy dissipated by the impact, paper eq. (2)."""
        return self.energy_before - self.energy_after


def cross(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """z component of the planar cross product p x q, over the last axis."""
    return p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]


def point_velocity(v: np.ndarray, omega: np.ndarray, r: np.ndarray) -> np.ndarray:
    """[m/s] velocity of the body point at lever arm r: v + omega x r (docs/model.md)."""
    perp = np.stack([-r[..., 1], r[..., 0]], axis=-1)
    return v + np.asarray(omega)[..., None] * perp


def kinetic_energy(mass, inertia, v, omega) -> np.ndarray:
    """[J] 1/2 m |v|^2 + 1/2 J omega^2, paper eq. (A2)."""
    return 0.5 * mass * np.sum(v * v, axis=-1) + 0.5 * inertia * omega * omega


def collide(
    *,
    r_a: np.ndarray,
    r_b: np.ndarray,
    v_a: np.ndarray,
    v_b: np.ndarray,
    omega_a,
    omega_b,
    mass_a,
    mass_b,
    inertia_a,
    inertia_b,
    angle,
    restitution,
    impulse_ratio,
) -> ImpactArrays:
    """Apply the impulse at O to two bodies.

    ``r_a = O - G_A`` and ``r_b = O - G_B`` are the lever arms [m] (..., 2);
    ``angle`` is the surface angle a [rad]; ``restitution`` e and
    ``impulse_ratio`` lambda as in the module docstring.
    """
    r_a, r_b = np.asarray(r_a, float), np.asarray(r_b, float)
    v_a, v_b = np.asarray(v_a, float), np.asarray(v_b, float)
    omega_a, omega_b = np.asarray(omega_a, float), np.asarray(omega_b, float)
    angle = np.asarray(angle, float)
    n = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    t = np.stack([-np.sin(angle), np.cos(angle)], axis=-1)

    relative = point_velocity(v_a, omega_a, r_a) - point_velocity(v_b, omega_b, r_b)
    g_n = np.sum(relative * n, axis=-1)
    g_t = np.sum(relative * t, axis=-1)
    lam = impulse_ratio * np.sign(g_t)  # friction-like: opposes B's sliding on A

    c_a, d_a = cross(r_a, n), cross(r_a, t)
    c_b, d_b = cross(r_b, n), cross(r_b, t)
    # docs/model.md: D = 1/m_A + 1/m_B + sum c (c + lambda d) / J; at a = 0 it is A - lambda B (A10)
    denom = (
        1.0 / mass_a
        + 1.0 / mass_b
        + c_a * (c_a + lam * d_a) / inertia_a
        + c_b * (c_b + lam * d_b) / inertia_b
    )
    p_n = (1.0 + restitution) * g_n / denom  # (A11) with g_n' = -e g_n (A5)
    p = p_n[..., None] * (n + lam[..., None] * t)

    # (A12), (A13): B receives +P, A receives -P, both at O
    v_a2 = v_a - p / np.asarray(mass_a)[..., None]
    v_b2 = v_b + p / np.asarray(mass_b)[..., None]
    omega_a2 = omega_a - cross(r_a, p) / inertia_a
    omega_b2 = omega_b + cross(r_b, p) / inertia_b

    before = kinetic_energy(mass_a, inertia_a, v_a, omega_a) + kinetic_energy(
        mass_b, inertia_b, v_b, omega_b
    )
    after = kinetic_energy(mass_a, inertia_a, v_a2, omega_a2) + kinetic_energy(
        mass_b, inertia_b, v_b2, omega_b2
    )
    return ImpactArrays(
        normal=n,
        approach_speed=g_n,
        sliding_speed=g_t,
        impulse_normal=p_n,
        impulse_on_b=p,
        v_a=v_a2,
        omega_a=omega_a2,
        v_b=v_b2,
        omega_b=omega_b2,
        energy_before=before,
        energy_after=after,
    )


def crush_energy(crush_modulus, crush_depth) -> np.ndarray:
    """[J] energy absorbed by permanent crush, paper eq. (1): 1/2 K s^2."""
    return 0.5 * np.asarray(crush_modulus) * np.asarray(crush_depth) ** 2
