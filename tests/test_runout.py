"""The reference run-out (sim.engine_pymunk.run_out): closed-form stops and sanity laws.

Every vehicle is built with the ``make_vehicle`` fixture (1000 kg, 2.5 m
wheelbase, CG 1.0 m behind the front axle, track 1.4 m) and set up with
``TyreSetup.from_vehicle``, as the forward model does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.engine_pymunk import run_out
from sim.impact import BodyState
from sim.settings import RunoutSettings
from sim.tyres import TyreSetup
from sim.vehicle import G, WHEELS


def run_one(vehicle, start: BodyState, settings: RunoutSettings | None = None):
    return run_out([TyreSetup.from_vehicle(vehicle)], [start], settings or RunoutSettings())[0]


def kinetic_energy_per_step(setup: TyreSetup, result) -> np.ndarray:
    """[J] kinetic energy after every step, read from a trace sampled every step.

    Chipmunk moves each body with the velocity of the previous step
    (x_k = x_{k-1} + v_{k-1} dt, likewise the angle), so consecutive trace
    samples give each step's velocity, and no engine internals are needed.
    """
    trace = np.asarray(result.trace)
    dt = np.diff(trace[:, 0])
    velocity = np.diff(trace[:, 1:], axis=0) / dt[:, None]  # vx, vy, omega
    return 0.5 * setup.mass * (velocity[:, 0] ** 2 + velocity[:, 1] ** 2) + (
        0.5 * setup.yaw_inertia * velocity[:, 2] ** 2
    )


# --------------------------------------------------------------------------- closed-form stops


@pytest.mark.parametrize("speed, mu", [(10.0, 0.8), (15.0, 0.5), (6.0, 1.0)])
def test_straight_slide_on_four_locked_wheels_stops_at_v2_over_2_mu_g(make_vehicle, speed, mu):
    vehicle = make_vehicle(blocked=WHEELS, friction=mu)
    result = run_one(vehicle, BodyState(0.0, 0.0, 0.0, speed, 0.0, 0.0))
    assert result.at_rest
    assert result.x == pytest.approx(speed**2 / (2 * mu * G), rel=0.01)
    assert abs(result.y) < 1e-12 and abs(result.yaw) < 1e-12  # symmetric: stays on its line


def test_locked_slide_stays_straight_whatever_the_cg_offset(make_vehicle):
    """With all four wheels locked the friction forces are parallel and proportional
    to the static loads, whose resultant acts at the CG (moment balance of
    sim.vehicle.wheel_loads): no yaw moment, a straight line, the same distance."""
    vehicle = make_vehicle(blocked=WHEELS, cg_offset=(0.3, -0.2))
    heading = 0.6  # [rad] sliding obliquely, along the heading
    speed = 10.0
    start = BodyState(1.0, -2.0, heading, speed * math.cos(heading), speed * math.sin(heading),
                      0.0)  # fmt: skip
    result = run_one(vehicle, start)
    distance = math.hypot(result.x - 1.0, result.y + 2.0)
    assert distance == pytest.approx(speed**2 / (2 * 0.8 * G), rel=0.01)
    assert math.atan2(result.y + 2.0, result.x - 1.0) == pytest.approx(heading, abs=1e-9)
    assert result.yaw == pytest.approx(heading, abs=1e-9)


@pytest.mark.parametrize("speed, rolling", [(3.0, 0.02), (2.5, 0.015)])
def test_free_rolling_car_stops_at_v2_over_2_fr_g(make_vehicle, speed, rolling):
    vehicle = make_vehicle(rolling_resistance=rolling)
    settings = RunoutSettings(max_time=40.0)
    result = run_one(vehicle, BodyState(0.0, 0.0, 0.0, speed, 0.0, 0.0), settings)
    assert result.at_rest
    assert result.x == pytest.approx(speed**2 / (2 * rolling * G), rel=0.01)
    assert abs(result.y) < 1e-12 and abs(result.yaw) < 1e-12


def regularised_stop(speed: float, deceleration_coefficient: float, settings: RunoutSettings):
    """(time [s], distance [m]) of a straight stop under the regularised tyre law.

    Above v_eps the deceleration is c g (c = mu locked, f_r rolling); below it the
    force ramps linearly (sim.tyres), v' = -c g v / v_eps, an exponential decay
    with tau = v_eps / (c g), until the rest test at v_rest.
    """
    v_eps, v_rest = settings.regularisation_speed, settings.rest_speed
    a = deceleration_coefficient * G
    tau = v_eps / a
    time = (speed - v_eps) / a + tau * math.log(v_eps / v_rest)
    distance = (speed**2 - v_eps**2) / (2 * a) + tau * (v_eps - v_rest)
    return time, distance


@pytest.mark.parametrize(
    "speed, fields, coefficient, max_time",
    [
        (10.0, {"blocked": WHEELS, "friction": 0.8}, 0.8, 30.0),
        (15.0, {"blocked": WHEELS, "friction": 0.5}, 0.5, 30.0),
        (3.0, {"rolling_resistance": 0.02}, 0.02, 40.0),
    ],
    ids=["locked-0.8", "locked-0.5", "rolling-0.02"],
)
def test_straight_stop_matches_the_regularised_closed_form(
    make_vehicle, speed, fields, coefficient, max_time
):
    """Golden check at tight tolerance: explicit Euler with positions updated from the
    previous velocity overshoots the integral by v0 dt / 2; the rest is round-off."""
    settings = RunoutSettings(max_time=max_time)
    result = run_one(make_vehicle(**fields), BodyState(0.0, 0.0, 0.0, speed, 0.0, 0.0), settings)
    time, distance = regularised_stop(speed, coefficient, settings)
    assert result.at_rest
    assert result.time == pytest.approx(time, abs=settings.dt)
    assert result.x == pytest.approx(distance + speed * settings.dt / 2, abs=1e-3)


def test_time_cap_flags_a_moving_vehicle_and_stops_where_it_is(make_vehicle):
    """10 m/s on locked wheels needs 1.27 s; capped at 0.5 s it is still moving,
    at x = v t - mu g t^2 / 2 (constant deceleration)."""
    vehicle = make_vehicle(blocked=WHEELS)
    settings = RunoutSettings(max_time=0.5)
    result = run_one(vehicle, BodyState(0.0, 0.0, 0.0, 10.0, 0.0, 0.0), settings)
    assert not result.at_rest
    assert result.time == 0.5
    assert result.x == pytest.approx(10.0 * 0.5 - 0.8 * G * 0.5**2 / 2, abs=0.01)


# --------------------------------------------------------------------------- rest and energy


@pytest.mark.parametrize(
    "blocked, start",
    [
        ((), BodyState(0.0, 0.0, 0.0, 0.0, 0.0, 5.0)),  # spinning on the spot, free wheels
        (WHEELS, BodyState(0.0, 0.0, 0.3, 8.0, 3.0, 4.0)),  # sliding and spinning, locked
        (("RL", "RR"), BodyState(2.0, 1.0, -0.5, 6.0, -2.0, -3.0)),  # rear locked
    ],
    ids=["spin-free", "spin-locked", "spin-rear-locked"],
)
def test_spinning_car_comes_to_rest(make_vehicle, blocked, start):
    result = run_one(make_vehicle(blocked=blocked), start)
    assert result.at_rest
    assert result.time < RunoutSettings().max_time
    assert abs(result.yaw - start.yaw) > 0.5  # it did turn while stopping


@pytest.mark.parametrize(
    "fields, start",
    [
        ({"blocked": WHEELS}, BodyState(0.0, 0.0, 0.3, 10.0, 2.0, 0.0)),
        ({}, BodyState(0.0, 0.0, 0.0, 0.0, 0.0, 5.0)),
        ({"blocked": ("FL", "FR"), "cg_offset": (0.1, 0.05)}, BodyState(1, 2, 0.5, 6, 3, -2)),
        ({"blocked": ("RL",), "steer": (0.3, 0.25)}, BodyState(1, 2, 0.5, 7, -3, 1.5)),
        ({"blocked": ("RL", "RR"), "steer": (-0.2, -0.2)}, BodyState(0, 0, 0, 5, 1, 3)),
    ],
    ids=["locked", "spin-free", "front-locked-offset", "one-locked-steered", "rear-locked"],
)
def test_kinetic_energy_never_rises_from_step_to_step(make_vehicle, fields, start):
    vehicle = make_vehicle(**fields)
    setup = TyreSetup.from_vehicle(vehicle)
    settings = RunoutSettings(trace_every=1, max_time=12.0)
    result = run_out([setup], [start], settings)[0]
    assert result.at_rest
    energy = kinetic_energy_per_step(setup, result)
    speed2 = start.vx**2 + start.vy**2
    initial = 0.5 * setup.mass * speed2 + 0.5 * setup.yaw_inertia * start.omega**2
    # the first step moves with the initial velocity: the read-out is faithful
    assert energy[0] == pytest.approx(initial, rel=1e-9)
    assert len(energy) == round(result.time / settings.dt)
    rises = np.diff(energy)
    assert np.all(rises <= 1e-9 * initial), f"largest rise {rises.max():.3g} J"


def test_two_bodies_in_one_space_do_not_interact(make_vehicle):
    a = TyreSetup.from_vehicle(make_vehicle(blocked=("FL", "FR")))
    b = TyreSetup.from_vehicle(make_vehicle(mass=1400.0, yaw_inertia=2200.0, blocked=("RL",)))
    start_a = BodyState(0.0, 0.0, 0.0, 7.0, 1.0, 1.0)
    start_b = BodyState(0.5, 0.0, 1.0, -3.0, 5.0, -2.0)  # overlapping: no shapes, no contact
    together = run_out([a, b], [start_a, start_b], RunoutSettings())
    alone_a = run_out([a], [start_a], RunoutSettings())[0]
    alone_b = run_out([b], [start_b], RunoutSettings())[0]
    assert (together[0].x, together[0].y, together[0].yaw) == (alone_a.x, alone_a.y, alone_a.yaw)
    assert (together[1].x, together[1].y, together[1].yaw) == (alone_b.x, alone_b.y, alone_b.yaw)
    assert together[0].time == alone_a.time and together[1].time == alone_b.time


# --------------------------------------------------------------------------- time step


@pytest.mark.parametrize(
    "start",
    [
        BodyState(0.0, 0.0, 0.0, 7.0, 1.0, 1.0),
        BodyState(0.0, 0.0, 0.4, 6.0, -2.0, -1.5),
        BodyState(0.0, 0.0, -1.0, 8.0, 0.0, 0.5),
    ],
)
def test_halving_the_time_step_moves_a_jari_like_rest_by_under_2_cm(make_vehicle, start):
    """JARI-like: 1000 kg, 2.5 m wheelbase, front wheels locked, 6-8 m/s, some yaw rate."""
    vehicle = make_vehicle(blocked=("FL", "FR"))
    coarse = run_one(vehicle, start, RunoutSettings(dt=1e-3))
    fine = run_one(vehicle, start, RunoutSettings(dt=5e-4))
    assert coarse.at_rest and fine.at_rest
    assert math.hypot(coarse.x - fine.x, coarse.y - fine.y) < 0.02
    assert abs(math.degrees(coarse.yaw - fine.yaw)) < 0.1
    assert math.hypot(coarse.x - start.x, coarse.y - start.y) > 3.0  # a real run-out


# --------------------------------------------------------------------------- trace


def test_trace_starts_at_the_start_and_ends_at_rest(make_vehicle):
    start = BodyState(1.0, 2.0, 0.3, 6.0, 1.0, 1.0)
    result = run_one(make_vehicle(blocked=("FL", "FR")), start)
    assert result.trace[0] == (0.0, 1.0, 2.0, 0.3)
    assert result.trace[-1] == (result.time, result.x, result.y, result.yaw)
    times = [p[0] for p in result.trace]
    assert all(later > earlier for earlier, later in zip(times, times[1:], strict=False))


@pytest.mark.xfail(
    reason="sim/engine_pymunk.py run_out: for a vehicle still moving at the time cap, the "
    "final trace sample is appended twice when max_steps is a multiple of trace_every "
    "(once in the loop, once after it), so the trace has a repeated time",
    strict=True,
)
def test_trace_times_strictly_increase_when_the_time_cap_is_hit(make_vehicle):
    settings = RunoutSettings(max_time=0.5)  # 500 steps, a multiple of trace_every = 20
    result = run_one(make_vehicle(blocked=WHEELS), BodyState(0, 0, 0, 10.0, 0, 0), settings)
    assert not result.at_rest
    times = [p[0] for p in result.trace]
    assert all(later > earlier for earlier, later in zip(times, times[1:], strict=False))
