"""The impulse at O (sim.impact.collide): invariants, the paper's A10-A13, hand cases.

Notation as in sim.impact and docs/model.md: ``r = O - G`` is the lever arm of each
body, ``n = (cos a, sin a)`` the normal from A into B, ``t = (-sin a, cos a)``,
``g = w_A - w_B`` the relative velocity of the two material points at O, and
the impulse on B is ``P`` (on A ``-P``).  Everything the tests compare against
(point velocities, momenta, the paper's scalar formulae) is written out here,
independently of the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from crashrecon.sim.impact import collide

SEED = 20240611
N_RANDOM = 5000


# --------------------------------------------------------------------------- helpers


def velocity_at(v: np.ndarray, omega: np.ndarray, r: np.ndarray) -> np.ndarray:
    """[m/s] velocity of the body point at lever arm r from the CG: v + omega z x r."""
    return np.stack([v[..., 0] - omega * r[..., 1], v[..., 1] + omega * r[..., 0]], axis=-1)


def random_cases(rng: np.random.Generator, n: int, *, max_ratio: float = 1.0) -> dict:
    """n random impacts with car-like numbers: keyword arguments of ``collide``.

    Lever arms up to 2.5 m, masses 800-2500 kg, radii of gyration^2 1-2.5 m^2,
    speeds up to 25 m/s, yaw rates up to 3 rad/s, any surface angle,
    e in [0, 1], lambda in [0, max_ratio].
    """
    mass_a = rng.uniform(800.0, 2500.0, n)
    mass_b = rng.uniform(800.0, 2500.0, n)
    return {
        "r_a": rng.uniform(-2.5, 2.5, (n, 2)),
        "r_b": rng.uniform(-2.5, 2.5, (n, 2)),
        "v_a": rng.uniform(-25.0, 25.0, (n, 2)),
        "v_b": rng.uniform(-25.0, 25.0, (n, 2)),
        "omega_a": rng.uniform(-3.0, 3.0, n),
        "omega_b": rng.uniform(-3.0, 3.0, n),
        "mass_a": mass_a,
        "mass_b": mass_b,
        "inertia_a": mass_a * rng.uniform(1.0, 2.5, n),
        "inertia_b": mass_b * rng.uniform(1.0, 2.5, n),
        "angle": rng.uniform(-math.pi, math.pi, n),
        "restitution": rng.uniform(0.0, 1.0, n),
        "impulse_ratio": rng.uniform(0.0, max_ratio, n),
    }


def relative_velocities(case: dict, result) -> tuple[np.ndarray, np.ndarray]:
    """g = w_A - w_B at O before and after the impulse, (N, 2) each."""
    before = velocity_at(case["v_a"], case["omega_a"], case["r_a"]) - velocity_at(
        case["v_b"], case["omega_b"], case["r_b"]
    )
    after = velocity_at(result.v_a, result.omega_a, case["r_a"]) - velocity_at(
        result.v_b, result.omega_b, case["r_b"]
    )
    return before, after


def frame(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    t = np.stack([-np.sin(angle), np.cos(angle)], axis=-1)
    return n, t


@pytest.fixture(scope="module")
def cases() -> dict:
    return random_cases(np.random.default_rng(SEED), N_RANDOM)


@pytest.fixture(scope="module")
def results(cases: dict):
    return collide(**cases)


# --------------------------------------------------------------------------- invariants


def test_linear_momentum_is_conserved(cases, results):
    before = cases["mass_a"][:, None] * cases["v_a"] + cases["mass_b"][:, None] * cases["v_b"]
    after = cases["mass_a"][:, None] * results.v_a + cases["mass_b"][:, None] * results.v_b
    # relative to the size of the terms summed (round-off scale)
    scale = (
        cases["mass_a"] * (np.hypot(*cases["v_a"].T) + np.hypot(*results.v_a.T))
        + cases["mass_b"] * (np.hypot(*cases["v_b"].T) + np.hypot(*results.v_b.T))
    )
    assert np.all(np.hypot(*(after - before).T) <= 1e-9 * scale)


def test_angular_momentum_about_o_is_conserved(cases, results):
    def about_o(mass, inertia, r, v, omega):
        # position of G from O is -r: L_O = m (-r) x v + J omega
        arm = -r
        return mass * (arm[:, 0] * v[:, 1] - arm[:, 1] * v[:, 0]) + inertia * omega

    before = about_o(cases["mass_a"], cases["inertia_a"], cases["r_a"], cases["v_a"],
                     cases["omega_a"]) + about_o(cases["mass_b"], cases["inertia_b"],
                                                 cases["r_b"], cases["v_b"], cases["omega_b"])
    after = about_o(cases["mass_a"], cases["inertia_a"], cases["r_a"], results.v_a,
                    results.omega_a) + about_o(cases["mass_b"], cases["inertia_b"],
                                               cases["r_b"], results.v_b, results.omega_b)
    scale = sum(
        cases[f"mass_{s}"] * np.hypot(*cases[f"r_{s}"].T)
        * (np.hypot(*cases[f"v_{s}"].T) + np.hypot(*getattr(results, f"v_{s}").T))
        + cases[f"inertia_{s}"] * (np.abs(cases[f"omega_{s}"])
                                   + np.abs(getattr(results, f"omega_{s}")))
        for s in ("a", "b")
    )
    assert np.all(np.abs(after - before) <= 1e-9 * scale)


def test_normal_relative_velocity_at_o_is_reversed_and_scaled_by_e(cases, results):
    before, after = relative_velocities(cases, results)
    n, _ = frame(cases["angle"])
    g_n = np.sum(before * n, axis=-1)
    g_n_after = np.sum(after * n, axis=-1)
    scale = np.hypot(*before.T) + np.hypot(*after.T)
    assert np.all(np.abs(g_n_after + cases["restitution"] * g_n) <= 1e-9 * scale)
    # the result reports the same approach speed we computed
    np.testing.assert_allclose(results.approach_speed, g_n, rtol=0, atol=1e-12 * scale.max())


def test_impulse_has_the_stated_direction(cases, results):
    """P = P_n (n + lambda_t t) with |lambda_t| = lambda, opposing the sliding of B on A."""
    before, _ = relative_velocities(cases, results)
    n, t = frame(cases["angle"])
    p = results.impulse_on_b
    np.testing.assert_allclose(np.sum(p * n, axis=-1), results.impulse_normal, rtol=1e-12)
    g_t = np.sum(before * t, axis=-1)
    expected_t = results.impulse_normal * cases["impulse_ratio"] * np.sign(g_t)
    np.testing.assert_allclose(np.sum(p * t, axis=-1), expected_t, rtol=1e-12,
                               atol=1e-12 * np.abs(results.impulse_normal).max())


def test_energy_lost_equals_impulse_times_mean_relative_velocity(cases, results):
    """Exact identity for an impulse at a point: E_before - E_after = P . (g + g') / 2.

    (Equivalently dE = E_after - E_before = -P . (g_before + g_after) / 2.)
    """
    before, after = relative_velocities(cases, results)
    expected = np.sum(results.impulse_on_b * (before + after), axis=-1) / 2.0
    scale = results.energy_before + results.energy_after
    assert np.all(np.abs(results.energy_lost - expected) <= 1e-9 * scale)


def test_energies_are_the_kinetic_energies_of_both_bodies(cases, results):
    def energy(mass, inertia, v, omega):
        return 0.5 * mass * np.sum(v * v, axis=-1) + 0.5 * inertia * omega**2

    before = energy(cases["mass_a"], cases["inertia_a"], cases["v_a"], cases["omega_a"]) + energy(
        cases["mass_b"], cases["inertia_b"], cases["v_b"], cases["omega_b"])
    after = energy(cases["mass_a"], cases["inertia_a"], results.v_a, results.omega_a) + energy(
        cases["mass_b"], cases["inertia_b"], results.v_b, results.omega_b)
    np.testing.assert_allclose(results.energy_before, before, rtol=1e-12)
    np.testing.assert_allclose(results.energy_after, after, rtol=1e-12)


def test_no_energy_is_gained_in_the_admissible_range():
    """e in [0, 1], approach at O, a compressive impulse (P_n > 0) and a tangential
    relative velocity at O that is not reversed: then the impact loses energy.

    From the identity above, E_lost = P_n (1 - e) g_n / 2 + P_n lambda_t (g_t + g_t') / 2,
    and lambda_t (g_t + g_t') >= 0 exactly when g_t is not reversed.  P_n > 0 is
    part of the range: a large lambda can make D < 0 and the impulse tensile, which
    always creates energy (next test).
    """
    case = random_cases(np.random.default_rng(SEED + 1), 50_000, max_ratio=1.5)
    result = collide(**case)
    before, after = relative_velocities(case, result)
    _, t = frame(case["angle"])
    g_t, g_t_after = np.sum(before * t, axis=-1), np.sum(after * t, axis=-1)
    admissible = (result.approach_speed > 0) & (result.impulse_normal > 0) & (g_t * g_t_after >= 0)
    assert admissible.sum() > 5000  # the test covers a large set, not a handful
    lost = result.energy_lost[admissible]
    assert np.all(lost >= -1e-12 * result.energy_before[admissible])
    # and the range is the real boundary: a reversed sliding velocity can gain energy
    reversed_ = (result.approach_speed > 0) & (result.impulse_normal > 0) & (g_t * g_t_after < 0)
    assert np.any(result.energy_lost[reversed_] < -1e-6 * result.energy_before[reversed_])


def test_a_tensile_impulse_always_creates_energy():
    """D < 0 (P_n < 0 while approaching): E_lost = P_n u.g - P_n^2 u.M u / 2 < 0, with
    u = n + lambda_t t, u.g = g_n + lambda |g_t| > 0 and M positive definite.  So the
    energy filter of the identification rejects every such sample."""
    case = random_cases(np.random.default_rng(SEED + 2), 50_000, max_ratio=2.0)
    result = collide(**case)
    tensile = (result.approach_speed > 0) & (result.impulse_normal < 0)
    assert tensile.sum() > 100
    assert np.all(result.energy_lost[tensile] < 0.0)


def test_elastic_frictionless_impact_conserves_energy(cases):
    elastic = dict(cases, restitution=np.ones(N_RANDOM), impulse_ratio=np.zeros(N_RANDOM))
    result = collide(**elastic)
    np.testing.assert_allclose(result.energy_after, result.energy_before, rtol=1e-9)


# --------------------------------------------------------------------------- the paper's form


def paper_a10_a13(*, xa, ya, xb, yb, va, ua, wa, vb, ub, wb, ma, mb, ka, kb, e, lam):
    """Paper Appendix 1, eqs. (A10)-(A13), scalar form, frame with x normal to the surface.

    (x, y): CG coordinates relative to O; (v, u): x and y velocity of the CG;
    w: yaw rate; k: radius of gyration; lam: the paper's *signed* lambda.
    The text copy's A10 prints y_A^2 / (m_B k_B^2) for the B term; it is y_B^2.
    Returns (vA2, uA2, wA2, vB2, uB2, wB2, I_x).
    """
    # relative approach velocity at O (x components of A's and B's point O), A4
    v_r1 = (va + wa * ya) - (vb + wb * yb)
    big_a = 1 / ma + 1 / mb + ya**2 / (ma * ka**2) + yb**2 / (mb * kb**2)  # A10
    big_b = xa * ya / (ma * ka**2) + xb * yb / (mb * kb**2)  # A10
    i_x = (1 + e) * v_r1 / (big_a - lam * big_b)  # A11
    return (
        va - i_x / ma,  # A12
        ua - lam * i_x / ma,
        wa - i_x * (ya - lam * xa) / (ma * ka**2),
        vb + i_x / mb,  # A13
        ub + lam * i_x / mb,
        wb + i_x * (yb - lam * xb) / (mb * kb**2),
        i_x,
    )


def test_equals_paper_a10_to_a13_when_a_is_zero(cases):
    """At a = 0 the vector form is the paper's scalar form.

    Sign mapping: the code's lambda >= 0 is friction-signed, lambda_t = lambda *
    sign(g_t) with g_t the y component of w_A - w_B at O; the paper's lambda is a
    signed number in its own frame.  So the paper's lambda is lambda * sign(g_t).
    """
    case = dict(cases, angle=np.zeros(N_RANDOM))
    result = collide(**case)
    xa, ya = -case["r_a"][:, 0], -case["r_a"][:, 1]  # CG relative to O
    xb, yb = -case["r_b"][:, 0], -case["r_b"][:, 1]
    va, ua, wa = case["v_a"][:, 0], case["v_a"][:, 1], case["omega_a"]
    vb, ub, wb = case["v_b"][:, 0], case["v_b"][:, 1], case["omega_b"]
    u_r1 = (ua - wa * xa) - (ub - wb * xb)  # y component of w_A - w_B at O
    lam_paper = case["impulse_ratio"] * np.sign(u_r1)
    va2, ua2, wa2, vb2, ub2, wb2, i_x = paper_a10_a13(
        xa=xa, ya=ya, xb=xb, yb=yb, va=va, ua=ua, wa=wa, vb=vb, ub=ub, wb=wb,
        ma=case["mass_a"], mb=case["mass_b"], ka=np.sqrt(case["inertia_a"] / case["mass_a"]),
        kb=np.sqrt(case["inertia_b"] / case["mass_b"]), e=case["restitution"], lam=lam_paper,
    )
    speed = np.abs(va) + np.abs(ua) + np.abs(vb) + np.abs(ub) + np.abs(i_x) / 800.0

    def close(actual, expected, scale):
        assert np.all(np.abs(actual - expected) <= 1e-9 * scale)

    close(result.impulse_normal, i_x, np.abs(i_x))
    close(result.v_a[:, 0], va2, speed)
    close(result.v_a[:, 1], ua2, speed)
    close(result.v_b[:, 0], vb2, speed)
    close(result.v_b[:, 1], ub2, speed)
    spin = np.abs(wa) + np.abs(wb) + np.abs(i_x) * 5.0 / 800.0
    close(result.omega_a, wa2, spin)
    close(result.omega_b, wb2, spin)


def test_rotating_the_whole_scene_rotates_the_result(cases, results):
    """Frame independence: turn positions, velocities and the surface by phi."""
    phi = 0.7
    c, s = math.cos(phi), math.sin(phi)

    def turn(p):
        return np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], axis=-1)

    rotated = dict(cases, angle=cases["angle"] + phi,
                   **{k: turn(cases[k]) for k in ("r_a", "r_b", "v_a", "v_b")})
    turned = collide(**rotated)
    np.testing.assert_allclose(turned.v_a, turn(results.v_a), atol=1e-9 * 25)
    np.testing.assert_allclose(turned.v_b, turn(results.v_b), atol=1e-9 * 25)
    np.testing.assert_allclose(turned.omega_a, results.omega_a, atol=1e-9 * 25)
    np.testing.assert_allclose(turned.omega_b, results.omega_b, atol=1e-9 * 25)
    np.testing.assert_allclose(turned.energy_lost, results.energy_lost,
                               atol=1e-9 * results.energy_before.max())


def test_one_case_as_floats_equals_its_row_in_a_batch(cases, results):
    i = 17
    single = collide(**{k: (v[i] if np.ndim(v) else v) for k, v in cases.items()})
    np.testing.assert_allclose(single.v_a, results.v_a[i], rtol=1e-15, atol=0)
    np.testing.assert_allclose(single.v_b, results.v_b[i], rtol=1e-15, atol=0)
    assert single.omega_a == pytest.approx(results.omega_a[i], rel=1e-15)
    assert single.omega_b == pytest.approx(results.omega_b[i], rel=1e-15)


# --------------------------------------------------------------------------- hand-checked cases


def central(*, v_a, v_b, mass_a, mass_b, e, lam=0.0, inertia_a=1500.0, inertia_b=1500.0):
    """A at (-1, 0), B at (1, 0), O at the origin, surface normal along x: a central impact."""
    return collide(
        r_a=np.array([1.0, 0.0]), r_b=np.array([-1.0, 0.0]),
        v_a=np.asarray(v_a, float), v_b=np.asarray(v_b, float), omega_a=0.0, omega_b=0.0,
        mass_a=mass_a, mass_b=mass_b, inertia_a=inertia_a, inertia_b=inertia_b,
        angle=0.0, restitution=e, impulse_ratio=lam,
    )


def test_head_on_equal_masses_elastic_swap_velocities():
    # lambda = 0.5, but nothing slides at O: no tangential impulse either
    result = central(v_a=[10.0, 0.0], v_b=[-4.0, 0.0], mass_a=1200.0, mass_b=1200.0, e=1.0,
                     lam=0.5)
    np.testing.assert_allclose(result.v_a, [-4.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(result.v_b, [10.0, 0.0], atol=1e-12)
    assert result.omega_a == 0.0 and result.omega_b == 0.0
    assert result.impulse_normal == pytest.approx(1200.0 * 14.0)  # m * (10 - (-4))
    assert result.energy_lost == pytest.approx(0.0, abs=1e-9)


def test_head_on_plastic_gives_the_common_velocity_and_known_loss():
    # 1500 kg at 10 m/s, 1000 kg at -5 m/s: (15000 - 5000) / 2500 = 4 m/s
    result = central(v_a=[10.0, 0.0], v_b=[-5.0, 0.0], mass_a=1500.0, mass_b=1000.0, e=0.0)
    np.testing.assert_allclose(result.v_a, [4.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(result.v_b, [4.0, 0.0], atol=1e-12)
    # loss 1/2 mu g^2, reduced mass mu = 600 kg, closing speed 15 m/s: 67 500 J
    assert result.energy_lost == pytest.approx(67_500.0, rel=1e-12)


def test_eccentric_impulse_gives_the_lever_arm_yaw_rate():
    """B at rest with its CG 1 m to the left of O's normal line: G_B = (0, 1), r_B = (0, -1).

    m_A = m_B = 1000 kg, J_B = 1000 kg m2, A hits centrally at 6 m/s, e = 0.5:
    D = 1/1000 + 1/1000 + 1^2/1000 = 0.003, P_n = 1.5 * 6 / 0.003 = 3000 N s,
    so B gets 3 m/s and r x P = (0)(0) - (-1)(3000) = +3000 N m s, i.e. +3 rad/s.
    """
    result = collide(
        r_a=np.array([1.0, 0.0]), r_b=np.array([0.0, -1.0]),
        v_a=np.array([6.0, 0.0]), v_b=np.array([0.0, 0.0]), omega_a=0.0, omega_b=0.0,
        mass_a=1000.0, mass_b=1000.0, inertia_a=1000.0, inertia_b=1000.0,
        angle=0.0, restitution=0.5, impulse_ratio=0.4,  # nothing slides: lambda is idle
    )
    assert result.impulse_normal == pytest.approx(3000.0, rel=1e-12)
    np.testing.assert_allclose(result.impulse_on_b, [3000.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(result.v_b, [3.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(result.v_a, [3.0, 0.0], atol=1e-12)
    assert result.omega_b == pytest.approx(3.0, rel=1e-12)
    assert result.omega_a == pytest.approx(0.0, abs=1e-12)  # A's lever arm is along n


@pytest.mark.parametrize("side_speed, sign", [(2.0, 1.0), (-2.0, -1.0)])
def test_friction_impulse_opposes_sliding_and_spins_both_cars(side_speed, sign):
    """A (1000 kg, J 1500) at (-1, 0) drives (10, +-2) into B (1000 kg, J 1200) at rest
    at (1, 0); e = 0.2, lambda = 0.3.  Central in n: P_n = 1.2 * 10 * 500 = 6000 N s.
    A slides along +-y on B, so B is dragged along +-y: P_t = +-0.3 * 6000 = +-1800 N s.
    Yaw: B's lever arm (-1, 0) gives -(+-1800)/1200 = -+1.5 rad/s; A's (1, 0) gives
    -(+-1800)/1500 = -+1.2 rad/s.
    """
    result = collide(
        r_a=np.array([1.0, 0.0]), r_b=np.array([-1.0, 0.0]),
        v_a=np.array([10.0, side_speed]), v_b=np.array([0.0, 0.0]), omega_a=0.0, omega_b=0.0,
        mass_a=1000.0, mass_b=1000.0, inertia_a=1500.0, inertia_b=1200.0,
        angle=0.0, restitution=0.2, impulse_ratio=0.3,
    )
    np.testing.assert_allclose(result.impulse_on_b, [6000.0, sign * 1800.0], rtol=1e-12)
    np.testing.assert_allclose(result.v_b, [6.0, sign * 1.8], rtol=1e-12)
    np.testing.assert_allclose(result.v_a, [4.0, side_speed - sign * 1.8], rtol=1e-12)
    assert result.omega_b == pytest.approx(-sign * 1.5, rel=1e-12)
    assert result.omega_a == pytest.approx(-sign * 1.2, rel=1e-12)
    assert result.energy_lost > 0.0


def test_separating_bodies_report_a_negative_approach_speed():
    result = central(v_a=[-3.0, 0.0], v_b=[2.0, 0.0], mass_a=1000.0, mass_b=1000.0, e=0.3)
    assert result.approach_speed == pytest.approx(-5.0)
