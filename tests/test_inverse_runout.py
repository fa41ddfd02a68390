"""The inverse run-out (identify.estimates.inverse_runout): twins made by replay, both spin senses,
an unreachable rest pose."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from crashrecon.identify.estimates.inverse_runout import (
    POSITION_TOLERANCE,
    YAW_TOLERANCE,
    RunoutProblem,
    default_starts,
    solve_runout,
    solve_runouts,
)
from crashrecon.sim import engine_pymunk
from crashrecon.sim.case import CaseRecord
from crashrecon.sim.impact import BodyState
from crashrecon.sim.scenario import SIDES, Pose, Scenario, load_scenario
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.tyres import TyreSetup
from crashrecon.sim.vehicle import WHEELS, G
from twins import TWIN, TWIN_CASES, replay_twin


def problem(scenario: Scenario, side: str) -> RunoutProblem:
    friction = scenario.bounds[f"f_{side}"][0]
    return RunoutProblem(scenario.vehicles[side].with_friction(friction), scenario.at_impact[side],
                         scenario.measured_rest[side], side)


def truth(record: CaseRecord, side: str) -> np.ndarray:
    post = record.impact["post"][side]
    return np.array([*post["v"], post["omega"]])


@pytest.fixture(scope="module")
def twins(tmp_path_factory) -> dict[str, tuple[Scenario, CaseRecord]]:
    folder = tmp_path_factory.mktemp("twins")
    return {k: replay_twin(folder, case, f"twin{i}.yaml")
            for i, (k, case) in enumerate(TWIN_CASES.items())}


@pytest.mark.parametrize("name", list(TWIN_CASES))
def test_inverse_reproduces_the_replayed_post_impact_velocities(twins, name):
    scenario, record = twins[name]
    results = solve_runouts([problem(scenario, s) for s in SIDES], scenario.settings)
    for side, result in zip(SIDES, results, strict=True):
        assert result.reachable, result.message
        expected = truth(record, side)
        gaps = [np.linalg.norm(np.array([*s.velocity, s.yaw_rate]) - expected)
                / np.linalg.norm(expected) for s in result.solutions]
        assert min(gaps) <= 1e-6, (side, gaps)
        for s in result.solutions:  # every solution returned reaches the pose
            assert s.at_rest and s.position_error <= POSITION_TOLERANCE
            assert abs(s.yaw_error) <= YAW_TOLERANCE


def test_both_spin_senses_are_found_and_each_reaches_the_pose_in_pymunk(twins):
    """A turns about 170 deg one way or 190 deg the other: both reach the same rest pose, and
    pymunk (the other engine) confirms each to the tolerances."""
    scenario, record = twins["T-bone, both spin past 180 deg"]
    for side in SIDES:
        p = problem(scenario, side)
        result = solve_runout(p, scenario.settings)
        turns = [s.turn for s in result.solutions]
        assert any(t > 0 for t in turns) and any(t < 0 for t in turns), turns
        assert all(abs(t) < 2 * math.pi for t in turns)
        setup = TyreSetup.from_vehicle(p.vehicle)
        (x0, y0), (x1, y1) = p.start_cg, p.rest_cg
        for s in result.solutions:
            start = BodyState(x0, y0, p.start.yaw, *s.velocity, s.yaw_rate)
            rest = engine_pymunk.run_out([setup], [start], scenario.settings)[0]
            assert rest.at_rest
            assert math.hypot(rest.x - x1, rest.y - y1) <= POSITION_TOLERANCE
            assert abs(math.remainder(rest.yaw - p.rest.yaw, 2 * math.pi)) <= YAW_TOLERANCE
            assert rest.yaw - p.start.yaw == pytest.approx(s.turn, abs=1e-9)


def locked_problem(distance: float) -> RunoutProblem:
    vehicle = load_scenario(TWIN).vehicles["A"]
    from dataclasses import replace

    vehicle = replace(vehicle, blocked=frozenset(WHEELS)).with_friction(0.8)
    return RunoutProblem(vehicle, Pose(0.0, 0.0, 0.0), Pose(distance, 0.0, 0.0), "A")


def test_a_locked_skid_is_inverted_to_v_squared_over_two_mu_g():
    """All wheels locked, no turn: v = sqrt(2 mu g d) up to the low-speed ramp and the rest
    thresholds (a few millimetres of 12 m, sim/settings.py)."""
    result = solve_runout(locked_problem(12.0), RunoutSettings())
    assert result.reachable
    s = result.solutions[0]
    assert s.velocity[0] == pytest.approx(math.sqrt(2 * 0.8 * G * 12.0), rel=2e-3)
    assert s.velocity[1] == pytest.approx(0.0, abs=1e-6)
    assert s.yaw_rate == pytest.approx(0.0, abs=1e-6)


def test_an_unreachable_rest_pose_is_reported_with_the_closest_reach():
    """With all wheels locked a vehicle stops within mu g T^2 / 2 = 98 m in T = 5 s, whatever
    its start; a rest pose 150 m away cannot be reached before the time cap."""
    settings = RunoutSettings(max_time=5.0)
    result = solve_runout(locked_problem(150.0), settings)  # no exception
    assert not result.reachable and result.solutions == ()
    assert "cannot be reached" in result.message and "closest reach" in result.message
    reach = 0.5 * 0.8 * G * settings.max_time**2  # [m]
    assert result.closest.position_error >= 150.0 - reach - 0.05
    record = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert record["reachable"] is False and record["solutions"] == []


def test_default_starts_try_both_senses_of_turn(twins):
    scenario, _ = twins["T-bone, both spin past 180 deg"]
    for side in SIDES:
        starts = default_starts(problem(scenario, side))
        assert (starts[:, 2] > 0).any() and (starts[:, 2] < 0).any()


def test_results_serialise_and_say_what_was_found(twins):
    scenario, _ = twins["slow, oblique surface"]
    result = solve_runout(problem(scenario, "B"), scenario.settings)
    record = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert record["reachable"] and len(record["solutions"]) == len(result.solutions)
    assert result.message.startswith("B: rest pose reached by")
    assert result.evaluations > 0 and result.starts == len(default_starts(problem(scenario, "B")))
