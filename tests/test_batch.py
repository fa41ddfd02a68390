"""Batch run-out engines (sim.batch) against the pymunk reference (sim.engine_pymunk).

The batch kernels repeat the pymunk engine's step (the default trapezoid
scheme, and Chipmunk's Euler order) and the same tyre arithmetic, so the rest
of every vehicle must agree with pymunk's to round-off; the test allows 1e-6 m
and 1e-6 degrees.  The random cases mix locked and free wheels,
steered fronts, CG offsets and post-impact mass changes; speeds of 2-6 m/s keep
the run-outs around 1-2 s (pymunk costs ~40 us per body step, so the 400
reference run-outs take ~15-25 s, computed once per module).  The time cap is 3 s,
so a few free-rolling vehicles are still moving at the cap, and the flags and
positions at the cap are compared too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from crashrecon.sim.batch import BatchSetups, BatchStarts, numba_available, run_out_batch
from crashrecon.sim.case import named_to_row, simulate_cases
from crashrecon.sim.engine_pymunk import run_out
from crashrecon.sim.impact import BodyState
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.tyres import TyreSetup
from crashrecon.sim.vehicle import WHEELS, MassProperties, Vehicle

SEED = 7
N_CASES = 200  # two vehicles each
SETTINGS = RunoutSettings(max_time=3.0)

KERNELS = [
    "numpy",
    pytest.param("numba", marks=pytest.mark.skipif(not numba_available(),
                                                   reason="numba is not installed")),
]


def random_vehicle(rng: np.random.Generator) -> Vehicle:
    wheelbase = rng.uniform(2.3, 3.0)
    track = rng.uniform(1.3, 1.6)
    mass = rng.uniform(800.0, 2000.0)
    pre = MassProperties(mass, mass * rng.uniform(1.0, 2.0))
    post = MassProperties(
        mass * rng.uniform(0.95, 1.0),
        pre.yaw_inertia * rng.uniform(0.8, 1.2),
        (rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1)),
    )
    return Vehicle(
        wheelbase=wheelbase,
        track=track,
        cg_to_front_axle=wheelbase * rng.uniform(0.35, 0.6),
        length=wheelbase + 1.5,
        width=track + 0.25,
        pre=pre,
        post=post,
        friction=rng.uniform(0.5, 1.0),
        rolling_resistance=rng.uniform(0.005, 0.02),
        max_slip_angle=math.radians(rng.uniform(6.0, 14.0)),
        steer=(rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4)),
        blocked=frozenset(w for w in WHEELS if rng.random() < 0.5),
    )


def random_start(rng: np.random.Generator) -> BodyState:
    speed, direction = rng.uniform(2.0, 6.0), rng.uniform(-math.pi, math.pi)
    return BodyState(
        rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), rng.uniform(-math.pi, math.pi),
        speed * math.cos(direction), speed * math.sin(direction), rng.uniform(-2.0, 2.0),
    )


@pytest.fixture(scope="module")
def cases():
    """(setups, starts, pymunk results): 2 * N_CASES vehicles, pymunk run pairwise."""
    rng = np.random.default_rng(SEED)
    setups = [TyreSetup.from_vehicle(random_vehicle(rng)) for _ in range(2 * N_CASES)]
    starts = [random_start(rng) for _ in range(2 * N_CASES)]
    reference = []
    for i in range(0, 2 * N_CASES, 2):  # both vehicles of a case in one pymunk space
        reference += run_out(setups[i : i + 2], starts[i : i + 2], SETTINGS)
    return setups, starts, reference


def stack_starts(starts: list[BodyState]) -> BatchStarts:
    return BatchStarts(*(np.array([getattr(s, f) for s in starts])
                         for f in ("x", "y", "yaw", "vx", "vy", "omega")))


def test_random_cases_cover_locked_free_and_capped_vehicles(cases):
    setups, _, reference = cases
    blocked = np.array([s.blocked for s in setups])
    assert np.any(blocked.sum(axis=1) == 0) and np.any(blocked.sum(axis=1) == 4)
    assert np.any(np.array([s.sin_steer for s in setups]) != 0.0)
    at_rest = np.array([r.at_rest for r in reference])
    assert at_rest.mean() > 0.9 and not at_rest.all()


@pytest.mark.parametrize("kernel", KERNELS)
def test_batch_rest_positions_match_pymunk(cases, kernel):
    setups, starts, reference = cases
    out = run_out_batch(BatchSetups.stack(setups), stack_starts(starts), SETTINGS, kernel=kernel)
    x = np.array([r.x for r in reference])
    y = np.array([r.y for r in reference])
    yaw = np.array([r.yaw for r in reference])
    distance = np.hypot(out.x - x, out.y - y)
    assert distance.max() <= 1e-6, f"worst vehicle {distance.argmax()}: {distance.max():.3g} m"
    yaw_error = np.degrees(np.abs(out.yaw - yaw))
    assert yaw_error.max() <= 1e-6, f"worst vehicle {yaw_error.argmax()}: {yaw_error.max():.3g} deg"
    np.testing.assert_array_equal(out.at_rest, [r.at_rest for r in reference])
    np.testing.assert_allclose(out.time, [r.time for r in reference], rtol=0,
                               atol=SETTINGS.dt / 2)


@pytest.mark.parametrize("kernel", KERNELS)
def test_batch_matches_pymunk_with_the_euler_step_too(cases, kernel):
    setups, starts, _ = cases
    euler = RunoutSettings(max_time=3.0, integrator="euler")
    picked = range(0, 40)
    reference = [run_out([setups[i]], [starts[i]], euler)[0] for i in picked]
    out = run_out_batch(BatchSetups.stack([setups[i] for i in picked]),
                        stack_starts([starts[i] for i in picked]), euler,
                        kernel=kernel)
    distance = np.hypot(out.x - [r.x for r in reference], out.y - [r.y for r in reference])
    assert distance.max() <= 1e-6
    np.testing.assert_array_equal(out.at_rest, [r.at_rest for r in reference])


@pytest.mark.parametrize("kernel", KERNELS)
def test_batch_does_not_depend_on_batch_size_or_order(cases, kernel):
    setups, starts, _ = cases
    whole = run_out_batch(BatchSetups.stack(setups), stack_starts(starts), SETTINGS, kernel=kernel)
    order = np.random.default_rng(SEED + 1).permutation(len(setups))[:37]
    part = run_out_batch(BatchSetups.stack([setups[i] for i in order]),
                         stack_starts([starts[i] for i in order]), SETTINGS,
                         kernel=kernel)
    np.testing.assert_array_equal(part.x, whole.x[order])
    np.testing.assert_array_equal(part.y, whole.y[order])
    np.testing.assert_array_equal(part.yaw, whole.yaw[order])
    np.testing.assert_array_equal(part.at_rest, whole.at_rest[order])


@pytest.mark.parametrize("kernel", KERNELS)
def test_batch_stops_at_the_closed_form_distance(make_vehicle, kernel):
    """Four locked wheels, 10 m/s, mu 0.8: v^2 / (2 mu g) = 6.37 m within 1 %."""
    setup = TyreSetup.from_vehicle(make_vehicle(blocked=WHEELS))
    out = run_out_batch(BatchSetups.stack([setup]), stack_starts([BodyState(0, 0, 0, 10.0, 0, 0)]),
                        RunoutSettings(), kernel=kernel)
    assert out.at_rest[0]
    assert out.x[0] == pytest.approx(100.0 / (2 * 0.8 * 9.81), rel=0.01)


@pytest.mark.parametrize("kernel", KERNELS)
def test_batch_time_cap_reports_max_time_and_not_at_rest(make_vehicle, kernel):
    setup = TyreSetup.from_vehicle(make_vehicle(blocked=WHEELS))
    settings = RunoutSettings(max_time=0.5)
    starts = [BodyState(0, 0, 0, 10.0, 0, 0), BodyState(0, 0, 0, 1.0, 0, 0)]
    out = run_out_batch(BatchSetups.stack([setup, setup]), stack_starts(starts), settings,
                        kernel=kernel)
    np.testing.assert_array_equal(out.at_rest, [False, True])
    assert out.time[0] == 0.5 and out.time[1] < 0.5
    assert out.x[0] == pytest.approx(10.0 * 0.5 - 0.8 * 9.81 * 0.5**2 / 2, abs=0.01)


def test_auto_kernel_is_numba_when_installed(cases):
    setups, starts, _ = cases
    batch, start = BatchSetups.stack(setups[:20]), stack_starts(starts[:20])
    auto = run_out_batch(batch, start, SETTINGS, kernel="auto")
    chosen = run_out_batch(batch, start, SETTINGS,
                           kernel="numba" if numba_available() else "numpy")
    np.testing.assert_array_equal(auto.x, chosen.x)
    np.testing.assert_array_equal(auto.yaw, chosen.yaw)


def test_unknown_kernel_is_refused(cases):
    setups, starts, _ = cases
    with pytest.raises(ValueError, match=r"unknown batch kernel 'cuda': expected 'auto', "
                                         r"'numba' or 'numpy'"):
        run_out_batch(BatchSetups.stack(setups[:2]), stack_starts(starts[:2]), SETTINGS,
                      kernel="cuda")


def test_forward_model_gives_the_same_rest_with_either_engine(twin):
    """sim.case.simulate_cases on twin.yaml: batch and pymunk engines, the same rows."""
    rng = np.random.default_rng(SEED + 2)
    middle = named_to_row(twin.middle())
    rows = []
    for _ in range(8):
        values = dict(twin.middle())
        for name, (lo, hi) in twin.bounds.items():
            values[name] = rng.uniform(lo, hi) if hi > lo else lo
        rows.append(named_to_row(values))
    params = np.vstack([middle, *rows])
    batch = simulate_cases(twin, params, engine="batch")
    reference = simulate_cases(twin, params, engine="pymunk")
    np.testing.assert_array_equal(batch.consistent, reference.consistent)
    assert batch.consistent.sum() >= 5
    for side in ("A", "B"):
        np.testing.assert_allclose(batch.rest.x[side], reference.rest.x[side], rtol=0, atol=1e-6)
        np.testing.assert_allclose(batch.rest.y[side], reference.rest.y[side], rtol=0, atol=1e-6)
        np.testing.assert_allclose(np.degrees(batch.rest.yaw[side]),
                                   np.degrees(reference.rest.yaw[side]), rtol=0,
                                   atol=1e-6)
    np.testing.assert_allclose(batch.cost, reference.cost, rtol=1e-9)
