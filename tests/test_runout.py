"""The reference run-out (sim.engine_pymunk.run_out): closed-form stops and sanity laws.

Every vehicle is built with the ``make_vehicle`` fixture (1000 kg, 2.5 m
wheelbase, CG 1.0 m behind the front axle, track 1.4 m) and set up with
``TyreSetup.from_vehicle``, as the forward model does.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from crashrecon.sim.engine_pymunk import run_out
from crashrecon.sim.impact import BodyState
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.tyres import TyreSetup, wheel_force
from crashrecon.sim.vehicle import WHEELS, G


def run_one(vehicle, start: BodyState, settings: RunoutSettings | None = None):
    return run_out([TyreSetup.from_vehicle(vehicle)], [start], settings or RunoutSettings())[0]


def kinetic_energy_per_step(setup: TyreSetup, result) -> np.ndarray:
    """[J] kinetic energy after every step, read from a trace sampled every step.

    For the "euler" integrator only: Chipmunk moves each body with the velocity of the previous step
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
                      0.0)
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
    """Golden check at tight tolerance.  The default trapezoid step is exact under a
    constant deceleration and second order on the ramp, so the stop lies within
    0.1 mm of the closed form; Chipmunk's Euler order (positions from the previous
    velocity) overshoots it by v0 dt / 2, as its first-order bias predicts."""
    settings = RunoutSettings(max_time=max_time)
    start = BodyState(0.0, 0.0, 0.0, speed, 0.0, 0.0)
    result = run_one(make_vehicle(**fields), start, settings)
    time, distance = regularised_stop(speed, coefficient, settings)
    assert result.at_rest
    assert result.time == pytest.approx(time, abs=settings.dt)
    assert result.x == pytest.approx(distance, abs=1e-4)
    euler = replace(settings, integrator="euler")
    result = run_one(make_vehicle(**fields), start, euler)
    assert result.x == pytest.approx(distance + speed * settings.dt / 2, abs=1e-3)


def test_sideways_slide_on_free_wheels_stops_at_v2_over_2_mu_g(make_vehicle):
    """Pure lateral velocity: slip angle 90 degrees on every free wheel, so the
    bilinear law is saturated at mu F_z (docs/model.md), no rolling resistance acts
    (v_long = 0), and the load-proportional forces have no yaw moment."""
    result = run_one(make_vehicle(), BodyState(0.0, 0.0, 0.0, 0.0, 8.0, 0.0))
    assert result.at_rest
    assert result.y == pytest.approx(8.0**2 / (2 * 0.8 * G), rel=0.01)
    assert abs(result.x) < 1e-12 and abs(result.yaw) < 1e-12


def test_braking_the_left_wheels_yaws_the_car_left(make_vehicle):
    """FL and RL locked at 10 m/s straight ahead: mu m g / 2 of braking at y = +track/2,
    against f_r m g / 2 of rolling resistance on the free right wheels (no slip yet, so
    no lateral force), gives the yaw moment (track/2)(mu - f_r) m g / 2 =
    0.7 * 0.79 * 4905 = 2712.5 N m, so omega' = 2712.5 / 1500 = 1.8083 rad/s2.
    The trapezoid step moves the pose with the mean of the old velocity and the one
    predicted from the start acceleration: the yaw after one step is omega' dt^2 / 2,
    the constant-acceleration answer.  In Chipmunk's Euler order positions move with
    the previous step's velocity: the yaw after two steps is omega' dt^2."""
    start = BodyState(0.0, 0.0, 0.0, 10.0, 0.0, 0.0)
    yaw_acceleration = 0.7 * (0.8 - 0.01) * 1000.0 * G / 2 / 1500.0
    settings = RunoutSettings(trace_every=1)
    result = run_one(make_vehicle(blocked=("FL", "RL")), start, settings)
    assert result.trace[1][3] == pytest.approx(yaw_acceleration * settings.dt**2 / 2, rel=1e-12)
    assert result.at_rest and result.yaw > 0.2  # it ends turned to the left
    euler = replace(settings, integrator="euler")
    result = run_one(make_vehicle(blocked=("FL", "RL")), start, euler)
    assert result.trace[2][3] == pytest.approx(yaw_acceleration * settings.dt**2, rel=1e-6)


def test_time_cap_flags_a_moving_vehicle_and_stops_where_it_is(make_vehicle):
    """10 m/s on locked wheels needs 1.27 s; capped at 0.5 s it is still moving,
    at x = v t - mu g t^2 / 2 (constant deceleration)."""
    vehicle = make_vehicle(blocked=WHEELS)
    settings = RunoutSettings(max_time=0.5)
    result = run_one(vehicle, BodyState(0.0, 0.0, 0.0, 10.0, 0.0, 0.0), settings)
    assert not result.at_rest
    assert result.time == 0.5
    assert result.x == pytest.approx(10.0 * 0.5 - 0.8 * G * 0.5**2 / 2, abs=0.01)


# --------------------------------------------------------------------------- tyre law and loads
# sim.tyres.wheel_force is the force law all three engines integrate (docs/model.md,
# "Post-impact vehicle"); load 3000 N, mu 0.8, f_r 0.01, alpha_max 10 deg, v_eps 0.2 m/s.

LOAD, MU, ROLLING, ALPHA_MAX, V_EPS = 3000.0, 0.8, 0.01, math.radians(10.0), 0.2


def free_wheel(vx, vy, steer=0.0):
    return wheel_force(vx, vy, math.cos(steer), math.sin(steer), LOAD, MU, ROLLING, ALPHA_MAX,
                       0.0, V_EPS)


def locked_wheel(vx, vy):
    return wheel_force(vx, vy, 1.0, 0.0, LOAD, MU, ROLLING, ALPHA_MAX, 1.0, V_EPS)


@pytest.mark.parametrize(
    "slip_deg, lateral",
    [(5.0, -1200.0), (-2.5, 600.0), (10.0, -2400.0), (30.0, -2400.0), (90.0, -2400.0)],
)
def test_free_wheel_lateral_force_is_bilinear_in_slip_angle(slip_deg, lateral):
    """F_lat = -mu F_z clip(alpha / alpha_max, -1, 1): 5 deg of 10 -> half of mu F_z = 2400 N."""
    alpha = math.radians(slip_deg)
    fx, fy = free_wheel(10.0 * math.cos(alpha), 10.0 * math.sin(alpha))
    assert fy == pytest.approx(lateral, rel=1e-12)
    expected_long = -ROLLING * LOAD if slip_deg < 90.0 else 0.0  # f_r F_z against v_long
    assert fx == pytest.approx(expected_long, abs=1e-9)


def test_free_wheel_rolling_backwards_pushes_forwards():
    fx, fy = free_wheel(-5.0, 0.0)
    assert (fx, fy) == (pytest.approx(ROLLING * LOAD), pytest.approx(0.0, abs=1e-12))


def test_steered_wheel_force_turns_with_the_wheel():
    """The law acts in the wheel frame: rotate velocity and steer together, the force follows."""
    steer = 0.3
    alpha = math.radians(4.0)
    c, s = math.cos(steer), math.sin(steer)
    v_wheel = (7.0 * math.cos(alpha), 7.0 * math.sin(alpha))
    body = (c * v_wheel[0] - s * v_wheel[1], s * v_wheel[0] + c * v_wheel[1])
    fx_w, fy_w = free_wheel(*v_wheel)
    fx, fy = free_wheel(*body, steer=steer)
    assert fx == pytest.approx(c * fx_w - s * fy_w, rel=1e-12)
    assert fy == pytest.approx(s * fx_w + c * fy_w, rel=1e-12)
    assert fy_w == pytest.approx(-MU * LOAD * 0.4, rel=1e-12)


@pytest.mark.parametrize("speed, magnitude", [(5.0, MU * LOAD), (0.1, MU * LOAD * 0.1 / V_EPS)])
def test_locked_wheel_slides_against_the_contact_velocity(speed, magnitude):
    """Coulomb mu F_z against v_c; below v_eps the regularised ramp mu F_z |v| / v_eps."""
    direction = math.radians(130.0)
    fx, fy = locked_wheel(speed * math.cos(direction), speed * math.sin(direction))
    assert math.hypot(fx, fy) == pytest.approx(magnitude, rel=1e-12)
    assert math.atan2(-fy, -fx) == pytest.approx(direction, abs=1e-12)


def test_a_wheel_at_rest_feels_no_force():
    assert free_wheel(0.0, 0.0) == (0.0, 0.0)
    assert locked_wheel(0.0, 0.0) == (0.0, 0.0)


def test_static_loads_carry_the_weight_and_balance_about_the_cg(make_vehicle):
    """docs/model.md: front m g (l - l_f)/l, rear m g l_f/l, with l_f of the actual CG; the
    loads' resultant acts at the CG (no moment) for any CG offset inside the track."""
    setup = TyreSetup.from_vehicle(make_vehicle(mass=1300.0, cg_offset=(0.2, -0.1)))
    loads = np.array(setup.load)
    assert loads.sum() == pytest.approx(1300.0 * G, rel=1e-12)
    assert np.dot(loads, setup.wheel_x) == pytest.approx(0.0, abs=1e-9)
    assert np.dot(loads, setup.wheel_y) == pytest.approx(0.0, abs=1e-9)
    # l_f of the actual CG = 1.0 - 0.2 = 0.8 m of 2.5: front axle 1.7/2.5 of the weight
    assert loads[0] + loads[1] == pytest.approx(1300.0 * G * 1.7 / 2.5, rel=1e-12)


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
    """The tyre law only dissipates.  Read through Chipmunk's Euler order, where each
    trace step is exactly one step's velocity (the trapezoid's trace steps are the
    mean of two velocities, not a state)."""
    vehicle = make_vehicle(**fields)
    setup = TyreSetup.from_vehicle(vehicle)
    settings = RunoutSettings(trace_every=1, max_time=12.0, integrator="euler")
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


def test_trace_times_strictly_increase_when_the_time_cap_is_hit(make_vehicle):
    settings = RunoutSettings(max_time=0.5)  # 500 steps, a multiple of trace_every = 20
    result = run_one(make_vehicle(blocked=WHEELS), BodyState(0, 0, 0, 10.0, 0, 0), settings)
    assert not result.at_rest
    times = [p[0] for p in result.trace]
    assert all(later > earlier for earlier, later in zip(times, times[1:], strict=False))
