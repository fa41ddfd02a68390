"""The linear-momentum first estimates (identify.estimates: ``momentum``, the straight method;
``runout``) and ``crashrecon momentum``."""

from __future__ import annotations

import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from crashrecon.identify.estimates.bounds import auto_bounds
from crashrecon.identify.estimates.momentum import (
    DIRECTION_SPREAD_DEG,
    SPEED_SPREAD,
    YAW_RATE_SPREAD,
    MomentumError,
    RunOut,
    condition_number,
    estimate_momentum,
    friction_work,
    implied_yaw_rate,
    post_impact_velocity,
    runout_geometry,
    solve_momentum,
    wrap_angle,
)
from crashrecon.identify.estimates.runout import estimate_runout
from crashrecon.sim.case import PreImpact, post_impact, simulate_case
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.impact import ImpactArrays, collide
from crashrecon.sim.scenario import SIDES, Scenario, load_scenario
from crashrecon.sim.vehicle import WHEELS, G, wheel_loads
from crashrecon.tools.cli import main
from twins import TWIN_CASES, replay_twin

TWIN = Path(__file__).parent / "data" / "twin.yaml"


def twin_document() -> dict:
    return yaml.safe_load(TWIN.read_text())


def write_scenario(tmp_path: Path, document: dict, name: str = "case.yaml") -> Scenario:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return load_scenario(path)


def with_friction(document: dict, low: float, high: float) -> dict:
    document["parameters"]["f_A"] = [low, high]
    document["parameters"]["f_B"] = [low, high]
    return document


# --- a synthetic case whose post-impact velocities are known exactly ---------------------------
#
# A central impact (lambda = 0, O on the line through both CGs, normal along it) leaves both yaw
# rates at zero; with all four wheels locked and no rotation the run-out is a straight skid, whose
# length is exactly v^2 / (2 mu g).  Placing the rest positions there makes the estimate's
# post-impact velocities exact, so momentum must return the pre-impact speeds to round-off.

MU = 0.8  # [-]
PRE = {"A": (12.0, 0.0), "B": (8.0, -90.0)}  # [m/s], [deg] speed and direction = yaw at impact
CG = {"A": (-2.0, 0.0), "B": (0.8, 0.0)}  # [m] both on the x axis through O = (0, 0)


def central_impact(masses: dict[str, float], inertias: dict[str, float]) -> ImpactArrays:
    v = {s: [PRE[s][0] * math.cos(math.radians(PRE[s][1])),
             PRE[s][0] * math.sin(math.radians(PRE[s][1]))] for s in SIDES}
    return collide(
        r_a=-np.array(CG["A"]), r_b=-np.array(CG["B"]),
        v_a=np.array(v["A"]), v_b=np.array(v["B"]), omega_a=0.0, omega_b=0.0,
        mass_a=masses["A"], mass_b=masses["B"], inertia_a=inertias["A"], inertia_b=inertias["B"],
        angle=0.0, restitution=0.2, impulse_ratio=0.0,
    )


def exact_document(*, yaw_b_deg: float | None = None) -> tuple[dict, ImpactArrays]:
    doc = twin_document()
    for s in SIDES:
        doc["vehicles"][s]["blocked_wheels"] = list(WHEELS)
    masses = {s: float(doc["vehicles"][s]["mass_kg"]) for s in SIDES}
    inertias = {s: float(doc["vehicles"][s]["yaw_inertia_kgm2"]) for s in SIDES}
    impact = central_impact(masses, inertias)
    post = {"A": impact.v_a, "B": impact.v_b}
    for s in SIDES:
        yaw = PRE[s][1] if s == "A" or yaw_b_deg is None else yaw_b_deg
        speed = float(np.hypot(*post[s]))
        skid = speed**2 / (2.0 * MU * G)  # [m] locked wheels, no rotation
        x = CG[s][0] + skid * float(post[s][0]) / speed
        y = CG[s][1] + skid * float(post[s][1]) / speed
        doc["impact"][s] = {"x_m": CG[s][0], "y_m": CG[s][1], "yaw_deg": yaw}
        doc["rest"][s] = {"x_m": x, "y_m": y, "yaw_deg": yaw}
    with_friction(doc, MU, MU)
    return doc, impact


def test_exact_post_impact_velocities_recover_pre_impact_speeds(tmp_path):
    doc, impact = exact_document()
    scenario = write_scenario(tmp_path, doc)
    estimate = estimate_momentum(scenario)
    assert float(impact.omega_a) == pytest.approx(0.0, abs=1e-12)  # central impact: no spin
    for s, v in (("A", impact.v_a), ("B", impact.v_b)):
        assert estimate.post_speed[s].nominal == pytest.approx(float(np.hypot(*v)), rel=1e-12)
        assert estimate.post_velocity[s] == pytest.approx(tuple(v), rel=1e-12, abs=1e-12)
        assert estimate.post_yaw_rate[s].nominal == 0.0
        assert estimate.mu_eff[s] == pytest.approx(MU, rel=1e-12)  # all wheels locked
        r = estimate.speed[s]
        assert r.low == r.nominal == r.high  # fixed friction: no spread
        assert r.nominal == pytest.approx(PRE[s][0], rel=1e-12)
        # angular momentum about O: no yaw rate before, none after
        assert estimate.implied_yaw_rate[s] == pytest.approx(0.0, abs=1e-9)
    assert estimate.condition_number == pytest.approx(1.0)
    assert estimate.energy_before == pytest.approx(float(impact.energy_before), rel=1e-12)
    assert estimate.energy_after == pytest.approx(float(impact.energy_after), rel=1e-12)
    assert estimate.energy_lost > 0.0 and estimate.energy_consistent
    assert estimate.warnings == ()


@pytest.mark.parametrize(
    ("angle_deg", "restitution", "ratio", "omega"),
    [(0.0, 0.2, 0.0, (0.0, 0.0)), (15.0, 0.1, 0.5, (0.3, -0.2)), (-30.0, 0.6, 0.9, (-1.0, 0.5))],
)
def test_solve_momentum_inverts_the_impulse(angle_deg, restitution, ratio, omega):
    masses = {"A": 1200.0, "B": 950.0}
    directions = {"A": math.radians(10.0), "B": math.radians(-75.0)}
    speeds = {"A": 13.0, "B": 9.0}
    v = {s: np.array([speeds[s] * math.cos(directions[s]), speeds[s] * math.sin(directions[s])])
         for s in SIDES}
    impact = collide(
        r_a=np.array([1.9, -0.2]), r_b=np.array([-0.3, 1.1]), v_a=v["A"], v_b=v["B"],
        omega_a=omega[0], omega_b=omega[1], mass_a=masses["A"], mass_b=masses["B"],
        inertia_a=1900.0, inertia_b=1500.0, angle=math.radians(angle_deg),
        restitution=restitution, impulse_ratio=ratio,
    )
    momentum = tuple(masses["A"] * impact.v_a + masses["B"] * impact.v_b)
    solved, cond = solve_momentum(masses, directions, momentum)
    assert solved["A"] == pytest.approx(speeds["A"], rel=1e-12)
    assert solved["B"] == pytest.approx(speeds["B"], rel=1e-12)
    assert cond == pytest.approx(condition_number(directions["A"], directions["B"]))
    u = np.array([[math.cos(directions["A"]), math.cos(directions["B"])],
                  [math.sin(directions["A"]), math.sin(directions["B"])]])
    assert cond == pytest.approx(np.linalg.cond(u))


def test_implied_yaw_rate_inverts_the_impulse():
    """Angular momentum about O of each vehicle survives the impulse at O (docs/model.md)."""
    r_a, r_b = np.array([1.9, -0.2]), np.array([-0.3, 1.1])  # O - G
    v_a, v_b = np.array([13.0, 1.0]), np.array([2.0, -9.0])
    impact = collide(
        r_a=r_a, r_b=r_b, v_a=v_a, v_b=v_b, omega_a=0.3, omega_b=-0.4, mass_a=1200.0,
        mass_b=950.0, inertia_a=1900.0, inertia_b=1500.0, angle=math.radians(20.0),
        restitution=0.3, impulse_ratio=0.5,
    )
    assert abs(float(impact.omega_a) - 0.3) > 0.5  # the impulse does spin A
    cases = (("A", -r_a, v_a, impact.v_a, impact.omega_a, 1200.0, 1900.0, 0.3),
             ("B", -r_b, v_b, impact.v_b, impact.omega_b, 950.0, 1500.0, -0.4))
    for _side, lever, v1, v2, w2, mass, inertia, w1 in cases:
        got = implied_yaw_rate(mass, inertia, tuple(lever), tuple(v1), tuple(v2), float(w2))
        assert got == pytest.approx(w1, rel=1e-12)


# --- collinear directions -------------------------------------------------------------------------


@pytest.mark.parametrize("yaw_b", [0.0, 180.0, 3.0, 182.0])
def test_collinear_directions_raise_a_clear_error(tmp_path, yaw_b):
    doc = twin_document()
    doc["impact"]["B"]["yaw_deg"] = yaw_b
    scenario = write_scenario(tmp_path, doc, "collinear.yaml")
    with pytest.raises(MomentumError, match=r"collinear.yaml: the approach directions of A "
                       r"\(0\.0 deg\) and B \(.*\) are nearly collinear.*condition number "
                       r"(inf|[0-9.e+]+) > 10\).*cannot be separated"):
        estimate_momentum(scenario)


def test_condition_number_of_the_directions():
    assert condition_number(0.0, math.pi / 2) == pytest.approx(1.0)
    # two unit vectors 60 deg apart: sqrt((1 + 1/2) / (1 - 1/2)) = sqrt(3)
    assert condition_number(0.0, math.radians(60.0)) == pytest.approx(math.sqrt(3.0))
    assert condition_number(0.0, math.radians(120.0)) == pytest.approx(math.sqrt(3.0))
    assert condition_number(0.3, 0.3) == math.inf
    assert condition_number(0.3, 0.3 + math.pi) == math.inf


def test_max_condition_is_a_setting(tmp_path):
    doc = twin_document()
    doc["impact"]["B"]["yaw_deg"] = 20.0  # cond = cot(10 deg) = 5.67
    scenario = write_scenario(tmp_path, doc)
    estimate = estimate_momentum(scenario)
    assert estimate.condition_number == pytest.approx(1.0 / math.tan(math.radians(10.0)))
    with pytest.raises(MomentumError, match=r"condition number 5\.67 > 5\)"):
        estimate_momentum(scenario, max_condition=5.0)


def test_given_directions_override_the_yaw(tmp_path):
    scenario = load_scenario(TWIN)
    with pytest.raises(MomentumError, match="cannot be separated"):
        estimate_momentum(scenario, directions_deg={"B": 0.0})
    estimate = estimate_momentum(scenario, directions_deg={"B": -80.0})
    assert math.degrees(estimate.directions["B"]) == pytest.approx(-80.0)
    assert estimate.direction_sources == {"A": "yaw at impact", "B": "given"}
    doc = twin_document()
    doc["parameters"]["dir_A_deg"] = 5.0  # fixed in the scenario
    fixed = estimate_momentum(write_scenario(tmp_path, doc))
    assert math.degrees(fixed.directions["A"]) == pytest.approx(5.0)
    assert fixed.direction_sources["A"] == "scenario (fixed)"


# --- friction range -------------------------------------------------------------------------------


def test_friction_range_widens_the_estimate_monotonically(tmp_path):
    ranges = [(0.8, 0.8), (0.75, 0.85), (0.7, 0.9), (0.5, 1.1)]
    estimates = [
        estimate_momentum(write_scenario(tmp_path, with_friction(twin_document(), lo, hi),
                                         f"f{i}.yaml"))
        for i, (lo, hi) in enumerate(ranges)
    ]
    for field in ("speed", "post_speed"):
        for s in SIDES:
            intervals = [getattr(e, field)[s] for e in estimates]
            assert intervals[0].low == intervals[0].nominal == intervals[0].high
            for r in intervals:
                assert r.low <= r.nominal <= r.high
                assert r.nominal == pytest.approx(intervals[0].nominal, rel=0.02)
            for narrow, wide in zip(intervals, intervals[1:], strict=False):
                assert wide.low < narrow.low and wide.high > narrow.high


def test_post_impact_speed_grows_with_friction():
    scenario = load_scenario(TWIN)
    for s in SIDES:
        speeds = [post_impact_velocity(scenario, s, mu).speed for mu in (0.3, 0.5, 0.7, 0.9, 1.2)]
        assert all(b > a for a, b in zip(speeds, speeds[1:], strict=False))


# --- the friction work of the run-out: closed forms -----------------------------------------------


def twin_vehicle(blocked):
    return replace(load_scenario(TWIN).vehicles["A"], blocked=frozenset(blocked))


def straight(distance, direction_deg, yaw_deg, turn_deg=0.0) -> RunOut:
    return RunOut(start=(0.0, 0.0), end=(0.0, 0.0), distance=distance,
                  direction=math.radians(direction_deg), yaw_start=math.radians(yaw_deg),
                  yaw_change=math.radians(turn_deg))


def test_locked_skid_works_mu_m_g_d():
    vehicle = twin_vehicle(WHEELS)
    work, mu_eff = friction_work(vehicle, straight(7.0, 30.0, -40.0), 0.8)
    assert work == pytest.approx(0.8 * 1200.0 * G * 7.0, rel=1e-12)  # W = mu m g d
    assert mu_eff == pytest.approx(0.8, rel=1e-12)


def test_free_rolling_wheels_roll_lengthways_and_slide_sideways():
    vehicle = twin_vehicle(())
    rolling, mu_rolling = friction_work(vehicle, straight(5.0, 20.0, 20.0), 0.8)
    assert rolling == pytest.approx(0.01 * 1200.0 * G * 5.0, rel=1e-9)  # f_r m g d
    assert mu_rolling == pytest.approx(0.01, rel=1e-9)
    sideways, mu_sideways = friction_work(vehicle, straight(5.0, 110.0, 20.0), 0.8)
    assert sideways == pytest.approx(0.8 * 1200.0 * G * 5.0, rel=1e-9)  # slip 90 deg: full mu
    assert mu_sideways == pytest.approx(0.8, rel=1e-9)


def test_locked_spin_works_mu_g_sum_m_r_dpsi_and_stores_rotation_energy():
    vehicle = twin_vehicle(WHEELS)
    loads = wheel_loads(vehicle, vehicle.post)
    radii = [math.hypot(x, y) for x, y in vehicle.wheel_positions()]
    turn = math.radians(90.0)
    expected = 0.8 * sum(f * r for f, r in zip(loads, radii, strict=True)) * turn
    work, _ = friction_work(vehicle, straight(0.0, 0.0, 0.0, 90.0), 0.8)
    assert work == pytest.approx(expected, rel=1e-12)


def test_rotation_and_translation_combine_below_their_sum():
    vehicle = twin_vehicle(WHEELS)
    both, _ = friction_work(vehicle, straight(4.0, 0.0, 0.0, 60.0), 0.8)
    slide, _ = friction_work(vehicle, straight(4.0, 0.0, 0.0), 0.8)
    spin, _ = friction_work(vehicle, straight(0.0, 0.0, 0.0, 60.0), 0.8)
    assert slide < both < slide + spin  # vector sum per wheel (triangle inequality)


def test_pure_spin_gives_the_yaw_rate_from_rotation_energy(tmp_path):
    doc = twin_document()
    doc["vehicles"]["A"]["blocked_wheels"] = list(WHEELS)
    doc["rest"]["A"] = {"x_m": -1.8, "y_m": 0.3, "yaw_deg": 90.0}  # turns in place
    scenario = write_scenario(tmp_path, doc)
    state = post_impact_velocity(scenario, "A", 0.8)
    vehicle = scenario.vehicles["A"]
    work, _ = friction_work(vehicle, runout_geometry(scenario, "A"), 0.8)
    assert state.speed == 0.0
    assert state.yaw_rate == pytest.approx(math.sqrt(2.0 * work / 1900.0), rel=1e-12)


def test_energy_of_a_spinning_slide_is_shared_between_translation_and_rotation():
    scenario = load_scenario(TWIN)
    for s in SIDES:
        state = post_impact_velocity(scenario, s, 0.8)
        props = scenario.vehicles[s].post
        kinetic = 0.5 * props.mass * state.speed**2 + 0.5 * props.yaw_inertia * state.yaw_rate**2
        assert kinetic == pytest.approx(state.work, rel=1e-12)
        runout = runout_geometry(scenario, s)
        assert state.yaw_rate / state.speed == pytest.approx(runout.yaw_change / runout.distance)


def test_intact_cg_velocity_is_the_inverse_of_the_run_out_start(tmp_path):
    doc = twin_document()
    doc["vehicles"]["A"]["post_impact"] = {"cg_offset_m": [-0.15, 0.08]}
    scenario = write_scenario(tmp_path, doc)
    state = post_impact_velocity(scenario, "A", 0.8)
    runout = runout_geometry(scenario, "A")
    pose = scenario.at_impact["A"]
    one = np.ones(1)
    pre = PreImpact(
        cg={s: np.array([[pose.x, pose.y]]) for s in SIDES},
        yaw={s: pose.yaw * one for s in SIDES},
        velocity={s: np.zeros((1, 2)) for s in SIDES},
        omega={s: 0.0 * one for s in SIDES},
    )
    zeros = np.zeros(1)
    impact = ImpactArrays(
        normal=np.zeros((1, 2)), approach_speed=zeros, sliding_speed=zeros,
        impulse_normal=zeros, impulse_on_b=np.zeros((1, 2)), v_a=np.array([state.velocity]),
        omega_a=state.yaw_rate * one, v_b=np.zeros((1, 2)), omega_b=zeros,
        energy_before=zeros, energy_after=zeros,
    )
    start = post_impact(scenario, pre, impact).states["A"]  # what the forward model runs out
    assert float(start.vx[0]) == pytest.approx(state.speed * math.cos(runout.direction))
    assert float(start.vy[0]) == pytest.approx(state.speed * math.sin(runout.direction))


def test_yaw_change_is_wrapped():
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(math.radians(190.0)) == pytest.approx(math.radians(-170.0))
    assert wrap_angle(math.radians(-350.0)) == pytest.approx(math.radians(10.0))


def test_rest_yaw_given_across_the_wrap(tmp_path):
    doc = twin_document()
    doc["impact"]["A"]["yaw_deg"] = -5.0
    doc["rest"]["A"]["yaw_deg"] = 350.0  # the same heading as -10 deg
    runout = runout_geometry(write_scenario(tmp_path, doc), "A")
    assert math.degrees(runout.yaw_change) == pytest.approx(-5.0)


# --- agreement with the forward model (the approximations' accuracy, not exactness) ---------------


FORWARD_CASES = [(12.0, 7.0, 0.0), (10.0, 8.0, 10.0), (14.0, 6.0, -10.0)]  # V_A, V_B, a_deg


@pytest.mark.parametrize(("speed_a", "speed_b", "angle_deg"), FORWARD_CASES)
def test_estimate_is_close_to_the_forward_model(tmp_path, speed_a, speed_b, angle_deg):
    """Rest positions simulated by the run-out model: the straight-line, proportional-yaw run-out
    gives the post-impact speeds within 15 % and the pre-impact speeds within 30 % on these
    cases (observed: 0.5-11 % and 3-28 %)."""
    scenario = load_scenario(TWIN)
    parameters = scenario.middle()
    parameters.update(V_A=speed_a, V_B=speed_b, a_deg=angle_deg, omega_A=0.0, omega_B=0.0)
    case = simulate_case(scenario, parameters, engine="pymunk")
    doc = twin_document()
    for s in SIDES:
        rest = case.rest[s]
        doc["rest"][s] = {"x_m": rest["x"], "y_m": rest["y"], "yaw_deg": rest["yaw_deg"]}
    estimate = estimate_momentum(write_scenario(tmp_path, doc))
    for s in SIDES:
        true_post = math.hypot(*case.impact["post"][s]["v"])
        assert estimate.post_speed[s].nominal == pytest.approx(true_post, rel=0.15)
        assert estimate.speed[s].nominal == pytest.approx(parameters[f"V_{s}"], rel=0.30)


# --- the runout method on twins made by replay ---------------------------------------------------


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("replayed")
    return {k: replay_twin(folder, case, f"twin{i}.yaml")
            for i, (k, case) in enumerate(TWIN_CASES.items())}


@pytest.mark.parametrize("name", list(TWIN_CASES))
def test_runout_method_recovers_the_replayed_pre_impact_speeds(replayed, name):
    """Known friction and a straight approach: the run-out method gives the pre-impact speeds
    within 1 % (in fact to round-off: the inverse run-out is exact, momentum linear), no
    pre-impact yaw, and at the true surface angle the true restitution and impulse ratio."""
    scenario, record = replayed[name]
    speed_a, speed_b, angle, restitution, ratio, _, _ = TWIN_CASES[name]
    estimate = estimate_runout(scenario)
    for s, speed in (("A", speed_a), ("B", speed_b)):
        assert estimate.speed[s].nominal == pytest.approx(speed, rel=0.01)
        assert estimate.speed[s].nominal == pytest.approx(speed, rel=1e-6)
        assert estimate.implied_yaw_rate[s] == pytest.approx(0.0, abs=1e-6)
        post = record.impact["post"][s]
        assert estimate.post_yaw_rate[s].nominal == pytest.approx(post["omega"], rel=1e-6)
    assert estimate.impulse_on_b == pytest.approx(tuple(record.impact["impulse_on_B"]), rel=1e-6)
    if angle == 0.0:  # the middle of the twin's a_deg bounds
        implied = estimate.impact["nominal"]
        assert implied.restitution == pytest.approx(restitution, rel=1e-6)
        assert implied.impulse_ratio == pytest.approx(ratio, rel=1e-6)
        assert implied.opposes_sliding
    assert not any("yaw at" in f for f in estimate.flags)  # nothing says the approach is off
    assert estimate.energy_lost == pytest.approx(float(record.impact["energy_lost"]), rel=1e-6)


def test_runout_flags_where_the_straight_run_out_disagrees(replayed):
    scenario, _ = replayed["slow, oblique surface"]  # the straight run-out: V_B 9.1, true 7.0
    estimate = estimate_runout(scenario)
    off = (estimate.straight.speed["B"].nominal - 7.0) / 7.0
    assert off > SPEED_SPREAD
    assert any(f.startswith("the straight run-out puts V_B at") and f"{100 * off:+.0f} %" in f
               for f in estimate.flags)


def test_runout_flags_a_pre_impact_yaw_rate(tmp_path):
    """B yawing at 0.8 rad/s before impact: the run-out method finds that yaw rate from
    angular momentum about O and says a straight approach does not fit."""
    scenario, _ = replay_twin(tmp_path, (12.0, 7.0, 0.0, 0.2, 0.4, 0.8, 0.8), omega_b=0.8)
    estimate = estimate_runout(scenario)
    assert estimate.implied_yaw_rate["B"] == pytest.approx(0.8, rel=1e-6)
    assert estimate.speed["B"].nominal == pytest.approx(7.0, rel=1e-6)
    flag = next(f for f in estimate.flags if f.startswith("the rest poses need B to yaw"))
    assert "+0.80 rad/s before impact" in flag and "deg off its heading" in flag
    assert not any(f.startswith("the rest poses need A") for f in estimate.flags)
    # with no yaw before impact B's velocity would have to point off its heading instead
    speed, direction = estimate.zero_yaw_approach["B"]
    assert abs(math.degrees(direction) + 90.0) > 1.0


def test_runout_of_the_exact_skid_matches_the_closed_form(tmp_path):
    """Central impact, all wheels locked, no spin (the straight method's exact case): the run-out
    method agrees with v^2 = 2 mu g d up to the low-speed ramp and rest thresholds."""
    doc, impact = exact_document()
    estimate = estimate_runout(write_scenario(tmp_path, doc))
    for s, v in (("A", impact.v_a), ("B", impact.v_b)):
        assert estimate.post_velocity[s] == pytest.approx(tuple(v), rel=2e-3, abs=1e-4)
        assert estimate.speed[s].nominal == pytest.approx(PRE[s][0], rel=2e-3)


def test_runout_reports_an_unreachable_rest_pose_and_still_estimates(tmp_path, capsys):
    """A's rest pose 150 m away with a 3 s time cap: no run-out of A stops there (A, with two
    wheels locked, cannot even get that far in 3 s), so the command says so and goes on with
    the closest reach; exit 0, no traceback."""
    doc = twin_document()
    doc["rest"]["A"] = {"x_m": 150.0, "y_m": 0.3, "yaw_deg": 0.0}
    doc["settings"] = {"max_time_s": 3.0}
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    estimate = estimate_runout(load_scenario(path))
    assert not estimate.reachable["A"]
    flag = estimate.flags[0]
    assert flag.startswith("A: the rest pose cannot be reached by this run-out")
    assert "closest reach" in flag
    assert main(["momentum", str(path)]) == 0
    captured = capsys.readouterr()
    assert "cannot be reached" in captured.out and "Traceback" not in captured.err
    assert main(["momentum", str(path), "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["inverse_runout"]["A"]["nominal"]["reachable"] is False


# --- plausibility ---------------------------------------------------------------------------------


def test_backwards_speed_is_flagged_and_refused_as_a_bound_centre(tmp_path):
    doc, _ = exact_document(yaw_b_deg=90.0)  # B's heading reversed: momentum needs V_B = -8
    scenario = write_scenario(tmp_path, doc, "reversed.yaml")
    estimate = estimate_momentum(scenario)
    assert estimate.speed["B"].nominal == pytest.approx(-8.0, rel=1e-12)
    assert any("V_B comes out negative" in w for w in estimate.warnings)
    with pytest.raises(MomentumError, match=r"reversed.yaml: .*V_B = -8 m/s, not positive"):
        auto_bounds(scenario, estimate)


def test_crush_energy_enters_the_plausibility_check(tmp_path):
    doc, _ = exact_document()
    for s in SIDES:
        doc["vehicles"][s]["crush_m"] = 0.3
    doc["parameters"]["K_A"] = [1e5, 2e5]
    doc["parameters"]["K_B"] = [1e5, 2e5]
    estimate = estimate_momentum(write_scenario(tmp_path, doc))
    assert estimate.crush_energy == pytest.approx((2 * 0.5 * 1e5 * 0.09, 2 * 0.5 * 2e5 * 0.09))
    assert estimate.energy_consistent == (estimate.energy_lost >= 9000.0)
    doc["parameters"]["K_A"] = [1e8, 2e8]  # far more crush energy than the impact loses
    heavy = estimate_momentum(write_scenario(tmp_path, doc, "heavy.yaml"))
    assert not heavy.energy_consistent
    assert any("paper eq. (4)" in w for w in heavy.warnings)


def test_reference_speeds_are_not_read(tmp_path):
    doc = twin_document()
    doc["reference"] = {"V_A": 99.0, "V_B": 1.0}
    with_reference = estimate_momentum(write_scenario(tmp_path, doc, "ref.yaml")).to_dict()
    without = estimate_momentum(load_scenario(TWIN)).to_dict()
    for record in (with_reference, without):
        del record["scenario"]
    assert with_reference == without


def test_to_dict_is_json_and_matches_the_fields():
    estimate = estimate_momentum(load_scenario(TWIN))
    record = json.loads(json.dumps(estimate.to_dict(), allow_nan=False))
    assert record["pre_impact_speed_mps"]["A"]["nominal"] == estimate.speed["A"].nominal
    assert record["post_impact_speed_mps"]["B"]["high"] == estimate.post_speed["B"].high
    assert record["condition_number"] == estimate.condition_number
    assert record["energy_J"]["lost"] == pytest.approx(estimate.energy_lost)
    assert record["directions_deg"] == {"A": 0.0, "B": -90.0}


def test_estimate_takes_milliseconds():
    scenario = load_scenario(TWIN)
    estimate_momentum(scenario)
    start = time.perf_counter()
    estimate_momentum(scenario)
    assert time.perf_counter() - start < 0.1


# --- automatic bounds -----------------------------------------------------------------------------


def test_auto_bounds_centre_on_the_estimate():
    scenario = load_scenario(TWIN)
    estimate = estimate_momentum(scenario)
    bounds, origin = auto_bounds(scenario, estimate)
    assert set(bounds) == set(origin) == set(PARAMETER_NAMES)
    for s in SIDES:
        r = estimate.speed[s]
        lo, hi = bounds[f"V_{s}"]
        assert lo <= min(r.low, (1 - SPEED_SPREAD) * r.nominal)
        assert hi >= max(r.high, (1 + SPEED_SPREAD) * r.nominal)
        assert (lo, hi) == pytest.approx(((1 - SPEED_SPREAD) * r.nominal,
                                          (1 + SPEED_SPREAD) * r.nominal))
        assert origin[f"V_{s}"].startswith("momentum estimate")
        yaw = math.degrees(scenario.at_impact[s].yaw)
        assert bounds[f"dir_{s}_deg"] == pytest.approx((yaw - DIRECTION_SPREAD_DEG,
                                                        yaw + DIRECTION_SPREAD_DEG))
        assert origin[f"dir_{s}_deg"].startswith("yaw at impact")
        assert origin[f"dir_{s}_deg"].endswith("+/-10 deg")
        assert bounds[f"omega_{s}"] == (-YAW_RATE_SPREAD, YAW_RATE_SPREAD)  # twin: +/-0.5
        assert origin[f"omega_{s}"].startswith("near zero")
    for name in ("a_deg", "e", "lambda", "K_A", "K_B", "f_A", "f_B"):
        assert bounds[name] == scenario.bounds[name] and origin[name] == "scenario"
    assert estimate_momentum(scenario) == estimate


def test_auto_bounds_centre_on_the_runout_estimate_by_default():
    scenario = load_scenario(TWIN)
    runout = estimate_runout(scenario)
    bounds, origin = auto_bounds(scenario)
    assert (bounds, origin) == auto_bounds(scenario, runout)
    for s in SIDES:
        r = runout.speed[s]
        assert bounds[f"V_{s}"] == pytest.approx((min(r.low, 0.8 * r.nominal),
                                                  max(r.high, 1.2 * r.nominal)))
        assert origin[f"V_{s}"].startswith(f"momentum estimate (run-out) {r.nominal:.3f} m/s")


def test_auto_bounds_widen_to_a_wide_friction_range(tmp_path):
    scenario = write_scenario(tmp_path, with_friction(twin_document(), 0.3, 1.5))
    estimate = estimate_momentum(scenario)
    bounds, origin = auto_bounds(scenario, estimate)
    for s in SIDES:
        r = estimate.speed[s]
        assert r.low < (1 - SPEED_SPREAD) * r.nominal  # the friction spread exceeds 20 %
        assert bounds[f"V_{s}"] == pytest.approx((r.low, max(r.high, 1.2 * r.nominal)))
        assert "widened" in origin[f"V_{s}"]


@pytest.mark.parametrize(
    ("scenario_bounds", "expected", "origin_start"),
    [
        ([-0.5, 0.5], (-0.2, 0.2), "near zero"),
        ([-0.5, 0.1], (-0.2, 0.1), "near zero"),
        ([-0.1, 0.1], (-0.1, 0.1), "scenario (within"),
        ([0.3, 0.8], (0.3, 0.8), "scenario (excludes zero"),
        (0.4, (0.4, 0.4), "scenario (fixed)"),
    ],
)
def test_auto_bounds_yaw_rates(tmp_path, scenario_bounds, expected, origin_start):
    doc = twin_document()
    doc["parameters"]["omega_B"] = scenario_bounds
    scenario = write_scenario(tmp_path, doc)
    bounds, origin = auto_bounds(scenario)
    assert bounds["omega_B"] == pytest.approx(expected)
    assert origin["omega_B"].startswith(origin_start)


def test_auto_bounds_keep_what_the_scenario_fixes(tmp_path):
    doc = twin_document()
    doc["parameters"]["V_A"] = 11.0
    doc["parameters"]["dir_B_deg"] = -85.0
    scenario = write_scenario(tmp_path, doc)
    bounds, origin = auto_bounds(scenario)
    assert bounds["V_A"] == (11.0, 11.0) and origin["V_A"] == "scenario (fixed)"
    assert bounds["dir_B_deg"] == (-85.0, -85.0) and origin["dir_B_deg"] == "scenario (fixed)"
    given = estimate_momentum(scenario, directions_deg={"A": 4.0})
    bounds, origin = auto_bounds(scenario, given)
    assert bounds["dir_A_deg"] == pytest.approx((-6.0, 14.0))
    assert origin["dir_A_deg"].startswith("given direction 4.0 deg")


# --- the command ----------------------------------------------------------------------------------


def test_command_prints_a_table(capsys):
    assert main(["momentum", str(TWIN), "--method", "straight"]) == 0
    out = capsys.readouterr().out
    estimate = estimate_momentum(load_scenario(TWIN))
    assert "condition number 1" in out
    for s in SIDES:
        r = estimate.speed[s]
        assert f"V_{s} [m/s]" in out and f"{r.nominal:.2f}" in out
        assert f"V_{s} [km/h]" in out and f"{3.6 * r.nominal:.1f}" in out
    assert "plausible" in out


@pytest.mark.parametrize("method", ["straight", "runout"])
def test_command_json_has_the_same_fields(capsys, method):
    assert main(["momentum", str(TWIN), "--json", "--method", method]) == 0
    record = json.loads(capsys.readouterr().out)
    scenario = load_scenario(TWIN)
    straight = estimate_momentum(scenario)
    expected = (straight if method == "straight" else estimate_runout(scenario)).to_dict()
    assert record.pop("scenario_sha256") == scenario.sha256
    assert record.pop("scenario_document") == json.loads(json.dumps(scenario.document))
    # the provenance block every JSON output carries (tools.output.provenance)
    assert record.pop("command_line") == ["crashrecon", "momentum", str(TWIN), "--json",
                                          "--method", method]
    for key in ("version", "versions", "seed", "reproducibility"):
        record.pop(key)
    # warnings in the {code, message, value} form of every JSON output (identify.checks.findings)
    warnings = record.pop("warnings")
    assert all(set(w) == {"code", "message", "value"} for w in warnings)
    expected.pop("warnings", None)
    assert record == json.loads(json.dumps(expected))
    if method == "runout":  # both side by side
        assert record["straight"] == json.loads(json.dumps(straight.to_dict()))


def test_command_prints_both_methods_and_the_flags(capsys):
    assert main(["momentum", str(TWIN)]) == 0
    out = capsys.readouterr().out
    runout = estimate_runout(load_scenario(TWIN))
    assert "method runout (straight beside it)" in out
    for s in SIDES:
        line = next(x for x in out.splitlines() if x.startswith(f"V_{s} [m/s]"))
        values = [float(v) for v in line.split()[2:]]
        assert values == pytest.approx([*runout.speed[s].to_dict().values(),
                                        *runout.straight.speed[s].to_dict().values()],
                                       abs=0.006)
    assert "impulse on B" in out and "restitution" in out
    assert ("flags (where the evidence" in out) == bool(runout.flags)
    for flag in runout.flags:
        assert flag in out


def test_command_rejects_an_unknown_method(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["momentum", str(TWIN), "--method", "curved"])
    assert stop.value.code == 2
    assert "--method" in capsys.readouterr().err


def test_command_refuses_collinear_directions_with_exit_2(capsys):
    assert main(["momentum", str(TWIN), "--dir-B", "180"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {TWIN}: the approach directions")
    assert "cannot be separated" in err and "Traceback" not in err


@pytest.mark.parametrize("option", [["--max-condition", "0.5"], ["--max-condition", "nan"],
                                    ["--dir-A", "inf"]])
def test_command_rejects_bad_options(capsys, option):
    assert main(["momentum", str(TWIN), *option]) == 2
    assert capsys.readouterr().err.startswith("error: --")


def test_command_reports_a_bad_scenario(tmp_path, capsys):
    assert main(["momentum", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml" in capsys.readouterr().err
