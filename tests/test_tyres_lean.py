"""sim.tyres.wheel_force_lean (run by pymunk and numba) against sim.tyres.wheel_force (the law).

The lean variant skips work whose result is known (the other wheel type, the
slip angle of a saturated tyre, the square root above v_eps); it must give
the same numbers to round-off.  Round-off, not bit for bit, only because
``math.atan2`` (libm) and ``numpy.arctan2`` (numpy's own) may differ by one
unit in the last place; the tolerance, 1e-14 of mu F_z, is a few such units.
The random inputs crowd the places where a shortcut could go wrong: slip
angles within a hair of alpha_max, contact speeds within a hair of v_eps,
zero velocity, and partly blocked wheels.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from crashrecon.sim.batch import numba_available
from crashrecon.sim.tyres import wheel_force, wheel_force_lean

N = 20000


def random_inputs(seed: int) -> list[tuple[float, ...]]:
    rng = np.random.default_rng(seed)
    cases: list[tuple[float, ...]] = []
    for k in range(N):
        alpha_max = math.radians(rng.choice([0.5, 6.0, 10.0, 14.0, 45.0, 89.0]))
        v_eps = rng.choice([0.05, 0.2, 1.0])
        steer = rng.choice([0.0, rng.uniform(-0.5, 0.5)])
        kind = k % 4
        if kind == 0:  # anywhere
            speed, slip = rng.uniform(0.0, 30.0), rng.uniform(-math.pi, math.pi)
        elif kind == 1:  # slip angle a hair from +-alpha_max, either side
            speed = rng.uniform(0.01, 30.0)
            slip = rng.choice([-1.0, 1.0]) * alpha_max * (1.0 + rng.choice([-1, 1]) * 10.0
                                                          ** rng.uniform(-15.0, -3.0))
            slip += rng.choice([0.0, math.pi])  # also rolling backwards
        elif kind == 2:  # contact speed a hair from v_eps
            speed = v_eps * (1.0 + rng.choice([-1, 1]) * 10.0 ** rng.uniform(-16.0, -3.0))
            slip = rng.uniform(-math.pi, math.pi)
        else:  # slow, or exactly still
            speed, slip = rng.choice([0.0, rng.uniform(0.0, 2.0 * v_eps)]), rng.uniform(-3, 3)
        # velocity in the wheel frame at this slip angle, turned into the body frame
        wx, wy = speed * math.cos(slip), speed * math.sin(slip)
        c, s = math.cos(steer), math.sin(steer)
        blocked = rng.choice([0.0, 1.0, 0.0, 1.0, 0.5])
        cases.append((c * wx - s * wy, s * wx + c * wy, c, s, rng.uniform(1000.0, 6000.0),
                      rng.uniform(0.3, 1.1), rng.uniform(0.0, 0.03), alpha_max, blocked,
                      v_eps))
    return cases


@pytest.fixture(scope="module")
def inputs():
    return random_inputs(11)


def tolerance(inputs) -> np.ndarray:
    """[N] a few units in the last place of the force scale mu F_z of each case."""
    return np.array([1e-14 * case[4] * case[5] for case in inputs])[:, None]


def assert_round_off(lean: np.ndarray, inputs) -> None:
    gap = np.abs(lean - reference(inputs))
    worst = np.unravel_index(np.argmax(gap / tolerance(inputs)), gap.shape)
    assert np.all(gap <= tolerance(inputs)), f"case {worst[0]}: {gap[worst]:.3g} N"


def reference(inputs) -> np.ndarray:
    columns = [np.array(column) for column in zip(*inputs, strict=True)]
    fx, fy = wheel_force(*columns)
    return np.stack([fx, fy], axis=-1)


def test_lean_law_gives_the_numbers_of_the_reference_law(inputs):
    lean = np.array([wheel_force_lean(*case) for case in inputs])
    assert_round_off(lean, inputs)


@pytest.mark.skipif(not numba_available(), reason="numba is not installed")
def test_compiled_lean_law_gives_the_numbers_of_the_reference_law(inputs):
    import numba

    compiled = numba.njit(wheel_force_lean)
    lean = np.array([compiled(*case) for case in inputs])
    assert_round_off(lean, inputs)


def test_the_random_inputs_take_every_shortcut_and_every_full_path(inputs):
    """Guard against a vacuous pass: saturated and unsaturated free wheels near the
    bound, speeds on both sides of v_eps, and every kind of wheel all occur."""
    free = [c for c in inputs if c[8] == 0.0]
    ratios = []
    for vcx, vcy, c, s, *_, alpha_max, _, _ in free:
        v_long, v_lat = c * vcx + s * vcy, c * vcy - s * vcx
        ratios.append(abs(math.atan2(v_lat, abs(v_long))) / alpha_max)
    ratios = np.array(ratios)
    assert np.sum((ratios > 1.0) & (ratios < 1.0 + 1e-9)) > 20
    assert np.sum((ratios < 1.0) & (ratios > 1.0 - 1e-9)) > 20
    assert {c[8] for c in inputs} == {0.0, 0.5, 1.0}
    speeds = np.array([math.hypot(c[0], c[1]) / c[9] for c in inputs])
    assert np.sum(np.abs(speeds - 1.0) < 1e-12) > 20 and np.sum(speeds == 0.0) > 20
