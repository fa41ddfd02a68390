"""Identification: its steps on hand-checkable inputs, and twin experiments end to end.

A twin experiment makes "measured" rest positions with the forward model from
known conditions, then identifies them from bounds that do not centre on the
truth (the paper's protocol: about +/-20 % around a nominal value).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from crashrecon.identify.posterior.lockstep import run_lockstep
from crashrecon.identify.search.driver import IdentifyOptions, identify
from crashrecon.identify.search.evidence import EvidenceSet
from crashrecon.identify.search.pareto import nearest_to_utopia, pareto_front
from crashrecon.identify.search.refine import refine, refine_lockstep
from crashrecon.identify.search.sample import check_sample_count, sobol_samples
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import row_to_named, simulate_case
from crashrecon.sim.scenario import Pose, load_scenario

TWIN = "tests/data/twin.yaml"

TRUTH = {
    "a_deg": 6.0, "e": 0.18, "lambda": 0.42, "K_A": 0.0, "K_B": 0.0, "f_A": 0.78, "f_B": 0.84,
    "V_A": 12.5, "V_B": 6.4, "dir_A_deg": 2.0, "dir_B_deg": -93.0, "omega_A": 0.10,
    "omega_B": -0.20,
}


def twin_scenario(truth: dict[str, float], bounds: dict[str, tuple[float, float]]):
    """tests/data/twin.yaml with its rest positions made by the forward model from ``truth``."""
    base = load_scenario(TWIN)
    case = simulate_case(base, truth, engine="pymunk")
    rest = {s: Pose(case.rest[s]["x"], case.rest[s]["y"], math.radians(case.rest[s]["yaw_deg"]))
            for s in "AB"}
    return dataclasses.replace(base, measured_rest=rest, bounds=bounds)


def paper_protocol_bounds(truth: dict[str, float]) -> dict[str, tuple[float, float]]:
    """+/-20 % around nominal speeds that are off the truth by +8 % (A) and -7 % (B);
    directions +/-10 deg around an off-centre nominal; the rest as a user would set them."""
    nominal_a, nominal_b = 1.08 * truth["V_A"], 0.93 * truth["V_B"]
    return {
        "a_deg": (-10.0, 20.0), "e": (0.1, 0.3), "lambda": (0.3, 0.6), "K_A": (0.0, 0.0),
        "K_B": (0.0, 0.0), "f_A": (0.7, 0.9), "f_B": (0.75, 0.9),
        "V_A": (0.8 * nominal_a, 1.2 * nominal_a), "V_B": (0.8 * nominal_b, 1.2 * nominal_b),
        "dir_A_deg": (-6.0, 14.0), "dir_B_deg": (-101.0, -81.0),
        "omega_A": (-0.3, 0.4), "omega_B": (-0.5, 0.2),
    }


# ---- steps ------------------------------------------------------------------------------------


def test_pareto_front_of_a_hand_made_set():
    points = np.array([[1, 5], [2, 2], [5, 1], [3, 3], [2, 2], [6, 6], [1, 6]], float)
    # [3,3] is dominated by [2,2]; [6,6] by everything; [1,6] by [1,5]; duplicates both kept
    assert pareto_front(points).tolist() == [0, 1, 2, 4]


def test_nearest_to_utopia_orders_by_distance_and_breaks_ties_by_index():
    points = np.array([[0.0, 4.0], [1.0, 1.0], [4.0, 0.0], [1.0, 1.0]])
    front = pareto_front(points)
    # utopia (0, 0): distances 4, sqrt 2, 4, sqrt 2
    assert nearest_to_utopia(points, front, 3).tolist() == [1, 3, 0]


def test_pareto_front_equals_the_all_pairs_definition():
    rng = np.random.default_rng(4)
    points = np.round(rng.random((3000, 6)), 2)  # coarse: many ties and some duplicates
    points[::97] = np.inf  # rows never run out
    le = np.all(points[None, :, :] <= points[:, None, :], axis=2)
    lt = np.any(points[None, :, :] < points[:, None, :], axis=2)
    brute = np.flatnonzero(~np.any(le & lt, axis=1))
    assert pareto_front(points).tolist() == brute.tolist()


def test_sample_count_must_be_a_power_of_two():
    assert check_sample_count(4096) == 12
    with pytest.raises(ValueError, match=r"power of two .* got 1000; nearest: 1024"):
        check_sample_count(1000)
    # A count too large for a float (found by the CLI fuzz) is refused, not overflowed.
    with pytest.raises(ValueError, match=r"got 9{25}; nearest: 16777216"):
        check_sample_count(int("9" * 25))
    with pytest.raises(ValueError, match=r"at most 2\*\*24"):
        check_sample_count(2**30)


def test_sobol_samples_fill_the_box_and_respect_fixed_values():
    bounds = load_scenario(TWIN).bounds
    space = ParameterSpace.from_bounds(bounds)
    rows = sobol_samples(space, 256, seed=3)
    assert rows.shape == (256, 13)
    assert np.all(rows >= space.low) and np.all(rows <= space.high)
    assert np.all(rows[:, 3] == 0.0) and np.all(rows[:, 4] == 0.0)  # K_A, K_B fixed
    # balanced: each free coordinate's mean is near the middle of its range
    unit = space.to_unit(rows)
    assert np.all(np.abs(unit.mean(axis=0) - 0.5) < 0.02)
    assert np.array_equal(rows, sobol_samples(space, 256, seed=3))
    assert not np.array_equal(rows, sobol_samples(space, 256, seed=4))


def test_evidence_set_keeps_ranges_of_admissible_cases_only():
    evidence = EvidenceSet()
    rows = np.array([[1.0] * 13, [3.0] * 13, [10.0] * 13])
    evidence.add(rows, np.array([0.5, 1.0, 1.5]))
    other = EvidenceSet()
    other.add(np.array([[-2.0] * 13]), np.array([0.1]))
    evidence.merge(other)
    out = evidence.to_dict()
    assert out["count"] == 3
    assert out["ranges"]["V_A"] == {"min": -2.0, "max": 3.0}


# ---- twin experiments -------------------------------------------------------------------------


def known_impact_bounds(truth: dict[str, float]) -> dict[str, tuple[float, float]]:
    """The paper's protocol where the impact and road parameters are known (fixed at the
    truth): only the six running conditions are searched, and the six rest coordinates
    determine them."""
    bounds = paper_protocol_bounds(truth)
    for name in ("a_deg", "e", "lambda", "f_A", "f_B"):
        bounds[name] = (truth[name], truth[name])
    return bounds


@pytest.fixture(scope="module")
def determined_twin():
    scenario = twin_scenario(TRUTH, known_impact_bounds(TRUTH))
    options = IdentifyOptions(samples=512, seed=11, starts=4, workers=1, max_evaluations=500)
    return identify(scenario, options=options)


@pytest.fixture(scope="module")
def open_twin():
    scenario = twin_scenario(TRUTH, paper_protocol_bounds(TRUTH))
    options = IdentifyOptions(samples=512, seed=11, starts=4, workers=1, max_evaluations=500)
    return identify(scenario, options=options)


def test_twin_paper_protocol_recovers_speeds_within_3_percent(determined_twin):
    best = row_to_named(determined_twin.best_row)
    assert determined_twin.best_cost < 0.05
    assert best["V_A"] == pytest.approx(TRUTH["V_A"], rel=0.03)
    assert best["V_B"] == pytest.approx(TRUTH["V_B"], rel=0.03)


@pytest.mark.parametrize("twin", ["determined_twin", "open_twin"])
def test_twin_evidence_set_contains_the_truth(twin, request):
    found = request.getfixturevalue(twin)
    ranges = found.evidence.to_dict()["ranges"]
    for name in ("V_A", "V_B", "dir_A_deg", "dir_B_deg", "omega_A", "omega_B", "f_A", "f_B"):
        assert ranges[name]["min"] <= TRUTH[name] <= ranges[name]["max"], name


def test_open_twin_fits_the_rest_positions_but_not_uniquely(open_twin):
    """With all 11 unknowns free the rest positions are fitted to within centimetres, and
    the evidence set shows how far the speeds can still move: the honest answer."""
    assert open_twin.best_cost < 0.1
    ranges = open_twin.evidence.to_dict()["ranges"]
    best = row_to_named(open_twin.best_row)
    for name in ("V_A", "V_B"):
        assert ranges[name]["min"] <= best[name] <= ranges[name]["max"]


def test_twin_refinement_improves_on_sampling(open_twin):
    assert open_twin.best_cost <= open_twin.sampling_best_cost
    assert open_twin.sampling.consistent.sum() > 0
    assert len(open_twin.refinements) == 4


def test_result_does_not_depend_on_the_number_of_workers():
    scenario = twin_scenario(TRUTH, paper_protocol_bounds(TRUTH))
    runs = [identify(scenario, options=IdentifyOptions(samples=256, seed=5, starts=2, workers=w,
                                                       max_evaluations=80))
            for w in (1, 2)]
    one, two = runs
    assert np.array_equal(one.best_row, two.best_row)
    assert one.best_cost == two.best_cost
    assert np.array_equal(one.sampling.costs, two.sampling.costs)
    assert one.evidence.to_dict() == two.evidence.to_dict()


def test_lockstep_refinement_gives_each_start_its_own_sequential_answer():
    scenario = load_scenario(TWIN)
    space = ParameterSpace.from_bounds(scenario.bounds)
    rows = sobol_samples(space, 8, seed=1)
    starts = [(rows[i], 1e9) for i in range(3)]
    alone = [refine(scenario, space, row, c, max_evaluations=40) for row, c in starts]
    together = refine_lockstep(scenario, space, starts, max_evaluations=40)
    for a, b in zip(alone, together, strict=True):
        assert (a.nfev, a.nit, a.message, a.evidence.count) == (b.nfev, b.nit, b.message,
                                                                b.evidence.count)
        assert a.cost == b.cost and np.array_equal(a.row, b.row)  # bit for bit


def test_lockstep_stops_every_search_and_hands_on_a_failed_evaluation():
    scenario = load_scenario(TWIN)
    space = ParameterSpace.from_bounds(scenario.bounds)
    rows = sobol_samples(space, 4, seed=2)
    calls = [0]

    def stop_after_ten() -> bool:
        calls[0] += 1
        return calls[0] > 10

    stopped = refine_lockstep(scenario, space, [(rows[0], 1e9), (rows[1], 1e9)],
                              max_evaluations=500, should_stop=stop_after_ten)
    assert all(r.stopped and r.nfev < 500 for r in stopped)

    def broken(batch):
        raise RuntimeError("engine failed")

    with pytest.raises(RuntimeError, match="engine failed"):
        run_lockstep([lambda objective: objective(rows[0]), lambda objective: objective(rows[1])],
                     broken)
