"""The nested sampler (identify.posterior.nested) against a brute-force grid of the same posterior.

With every parameter but the two speeds fixed at the truth of test_posterior's noisy twin,
the posterior is 2-D, and a grid of crashes gives it, and its evidence Z, by plain
quadrature: the nested sampler's mean, sd and log Z must agree within their Monte Carlo
errors.  Also: each draw's fit equal to the likelihood's, a stopped run resumed on 2 worker
processes to the uninterrupted draws of one, and the command's files.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import yaml
from crashrecon.identify.posterior.likelihood import RestLikelihood
from crashrecon.identify.posterior.nested import sample_nested
from crashrecon.identify.posterior.options import NestedOptions
from crashrecon.identify.posterior.summary import summarise
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.tools.cli import main
from test_posterior import TRUTH, TWIN, noisy_twin

SPEEDS = {"V_A": (10.5, 13.5), "V_B": (5.0, 9.0)}  # [m/s] the 2-D prior: uniform on this box
SMALL = NestedOptions(live_points=12, walks=20, runs=2, max_runs=4, draws=2000, target_ess=1e9)


def speeds_only():
    """The noisy twin with every parameter but V_A and V_B fixed at its true value."""
    bounds = {name: (TRUTH[name], TRUTH[name]) for name in PARAMETER_NAMES}
    return dataclasses.replace(noisy_twin(), bounds={**bounds, **SPEEDS})


@pytest.fixture(scope="module")
def grid():
    """log L on a 41 x 49 grid of the box, and the quadrature of mean, sd and log Z."""
    scenario = speeds_only()
    va, vb = np.linspace(*SPEEDS["V_A"], 41), np.linspace(*SPEEDS["V_B"], 49)
    a, b = np.meshgrid(va, vb, indexing="ij")
    rows = np.tile([TRUTH[n] for n in PARAMETER_NAMES], (a.size, 1))
    rows[:, PARAMETER_NAMES.index("V_A")] = a.ravel()
    rows[:, PARAMETER_NAMES.index("V_B")] = b.ravel()
    log_l = RestLikelihood(scenario, scenario.uncertainty).evaluate(rows).log_likelihood
    peak = log_l.max()
    weight = np.exp(log_l - peak).reshape(a.shape)
    mass = np.trapezoid(np.trapezoid(weight, vb, axis=1), va)
    mean = {"V_A": np.trapezoid(np.trapezoid(weight * a, vb, axis=1), va) / mass,
            "V_B": np.trapezoid(np.trapezoid(weight * b, vb, axis=1), va) / mass}
    sd = {"V_A": math.sqrt(np.trapezoid(np.trapezoid(weight * (a - mean["V_A"]) ** 2, vb, axis=1),
                                        va) / mass),
          "V_B": math.sqrt(np.trapezoid(np.trapezoid(weight * (b - mean["V_B"]) ** 2, vb, axis=1),
                                        va) / mass)}
    area = (SPEEDS["V_A"][1] - SPEEDS["V_A"][0]) * (SPEEDS["V_B"][1] - SPEEDS["V_B"][0])
    return {"mean": mean, "sd": sd, "log_z": peak + math.log(mass / area)}


@pytest.fixture(scope="module")
def nested():
    return sample_nested(speeds_only(), SMALL)


def test_nested_posterior_and_evidence_equal_the_grids(nested, grid):
    summary = summarise(nested)
    d = summary["diagnostics"]
    assert d["runs"] >= SMALL.runs and d["evaluations"] == nested.evaluations
    for name in SPEEDS:
        x = nested.draws[:, PARAMETER_NAMES.index(name)]
        error = grid["sd"][name] / math.sqrt(d["ess_kish"])  # Monte Carlo error of the mean
        assert abs(x.mean() - grid["mean"][name]) < 4 * error + 0.01, name
        assert x.std() == pytest.approx(grid["sd"][name], rel=0.25), name
        low, high = summary["parameters"][name]["interval_90"]
        assert low < TRUTH[name] < high, (name, low, high)
    assert abs(d["log_evidence"] - grid["log_z"]) < 3 * d["log_evidence_error"] + 0.05



def test_a_slice_proposal_samples_the_same_grid_posterior(grid):
    # tools/studies/sampler_variants.py compares proposals; dynesty's slice sampler reaches the
    # engine through posterior.lockstep (threads), not walk_together: it must sample the same
    # posterior, and the default proposal given explicitly must be the default bit for bit
    from crashrecon.identify.posterior.nested import importance_weights, merge_runs, nested_run

    scenario = speeds_only()
    # this 2-D posterior is wide enough that dynesty would finish on draws from the whole unit
    # cube; first_update makes it start proposing (here, slicing) at once
    slicing = {"sample": "rslice", "first_update": {"min_ncall": 0, "min_eff": 100.0}}
    runs = [nested_run(scenario, scenario.bounds, seed, 24, proposal=slicing)
            for seed in (1, 2, 3)]
    assert all(np.max(r.results["ncall"]) > 1 for r in runs)  # points came from slices
    merged = merge_runs(runs)
    weights = importance_weights(merged)
    units = np.asarray(merged["samples_u"])
    kish = 1.0 / np.sum(weights**2)
    for k, name in enumerate(SPEEDS):  # the free parameters, in PARAMETER_NAMES order
        low, high = SPEEDS[name]
        x = low + units[:, k] * (high - low)
        mean = float(np.sum(weights * x))
        assert abs(mean - grid["mean"][name]) < 4 * grid["sd"][name] / math.sqrt(kish) + 0.01
    assert abs(merged["logz"][-1] - grid["log_z"]) < 3 * merged["logzerr"][-1] + 0.05
    default = nested_run(scenario, scenario.bounds, 5, 12, walks=20)
    explicit = nested_run(scenario, scenario.bounds, 5, 12,
                          proposal={"sample": "rwalk", "walks": 20})
    assert np.array_equal(default.results["samples_u"], explicit.results["samples_u"])

def test_each_draw_carries_its_own_fit(nested):
    scenario = speeds_only()
    fit = RestLikelihood(scenario, scenario.uncertainty).evaluate(nested.draws)
    assert np.array_equal(nested.draw_blobs[:, :6], fit.errors)
    assert np.array_equal(nested.draw_blobs[:, 6], fit.log_likelihood)
    assert np.array_equal(nested.draw_blobs[:, 7], fit.cost)


class MemoryCheckpoint:
    def __init__(self) -> None:
        self.saved: dict[str, dict] = {}

    def load(self, key: str):
        return self.saved.get(key)

    def save(self, key: str, value: dict) -> None:
        self.saved[key] = value


def test_stopped_and_resumed_on_two_workers_gives_the_straight_draws(nested):
    # the straight run (one process) has max_runs runs, the target ESS being out of reach;
    # this one is stopped once its first block is saved, then resumed on 2 worker processes
    store = MemoryCheckpoint()
    stopped = sample_nested(speeds_only(), SMALL, checkpoint=store,
                            should_stop=lambda: len(store.saved) >= SMALL.runs)
    assert stopped.partial and summarise(stopped)["diagnostics"]["runs"] == SMALL.runs
    resumed = sample_nested(speeds_only(), dataclasses.replace(SMALL, workers=2),
                            checkpoint=store)
    assert not resumed.partial and summarise(resumed)["diagnostics"]["runs"] == SMALL.max_runs
    assert np.array_equal(resumed.draws, nested.draws)
    assert np.array_equal(resumed.draw_blobs, nested.draw_blobs)


def test_a_run_stopped_inside_a_block_resumes_to_the_same_blocks(nested):
    # stopped with 3 runs saved (blocks are of 2): the resumed run must finish the block and
    # check the rule at 4 runs, as the uninterrupted one did, not at 3
    store = MemoryCheckpoint()
    stopped = sample_nested(speeds_only(), SMALL, checkpoint=store,
                            should_stop=lambda: len(store.saved) >= 3)
    assert stopped.partial and summarise(stopped)["diagnostics"]["runs"] == 3
    resumed = sample_nested(speeds_only(), SMALL, checkpoint=store)
    assert np.array_equal(resumed.draws, nested.draws)


def test_posterior_command_with_the_nested_sampler(tmp_path, capsys):
    scenario = speeds_only()
    document = yaml.safe_load(TWIN.read_text())
    document["rest"] = {s: {"x_m": p.x, "y_m": p.y, "yaw_deg": math.degrees(p.yaw)}
                        for s, p in scenario.measured_rest.items()}
    document["parameters"] = {name: (list(bounds) if bounds[0] < bounds[1] else bounds[0])
                              for name, bounds in scenario.bounds.items()}
    path = tmp_path / "speeds.yaml"
    path.write_text(yaml.safe_dump(document))
    out = tmp_path / "out"
    code = main(["posterior", str(path), "--sampler", "nested", "--live-points", "12",
                 "--walks", "20", "--max-runs", "4", "--draws", "500", "--workers", "1",
                 "--out", str(out), "--quiet"])
    printed = capsys.readouterr().out
    assert code == 0
    record = json.loads((out / "posterior.json").read_text())
    assert record["options"]["sampler"] == "nested"
    assert record["diagnostics"]["live_points_per_run"] == 12
    assert record["diagnostics"]["walks"] == record["options"]["walks"] == 20
    assert ("converged:" in printed) == record["diagnostics"]["converged"]
    assert "runs x 12 live points" in printed
    assert (out / "draws.csv").read_text().count("\n") == record["diagnostics"]["kept_draws"] + 1


@pytest.mark.parametrize("argv, message", [
    (("--sampler", "nested", "--from", "x.json"), "--from: an option of --sampler emcee"),
    (("--walkers", "32", "--max-steps", "80"), "--walkers, --max-steps: an option of --sampler "
     "emcee, not of --sampler nested; add --sampler emcee or drop them"),
    (("--sampler", "emcee", "--live-points", "12"), "--live-points: an option of --sampler "
     "nested"),
    (("--live-points", "1"), "at least 2"),
    (("--max-runs", "1"), "R-hat compares runs"),
    (("--walks", "0"), "--walks 0: must be at least 1"),
])
def test_bad_nested_options_exit_2_with_a_message(tmp_path, capsys, argv, message):
    code = main(["posterior", str(TWIN), "--out", str(tmp_path / "out"), *argv])
    stderr = capsys.readouterr().err
    assert code == 2 and message in stderr, stderr
    assert "Traceback" not in stderr and not (tmp_path / "out" / "posterior.json").exists()


def test_a_calibration_twin_with_the_nested_sampler():
    from crashrecon.identify.checks.calibration import run_twin
    from crashrecon.identify.search.driver import IdentifyOptions

    scenario = speeds_only()
    twin = run_twin(scenario, 0, 0, dataclasses.replace(SMALL, max_runs=2),
                    IdentifyOptions(samples=16, starts=1, max_evaluations=10, workers=1))
    assert twin is not None and set(twin["covered"]) == set(SPEEDS)
    assert twin["convergence"]["runs"] == 2 and twin["convergence"]["evaluations"] > 0
    assert "steps" not in twin["convergence"]  # emcee's budget; the nested sampler has runs
    for name, (low, high) in SPEEDS.items():
        assert low <= twin["truth"][name] <= high  # drawn from the 2-D prior


def test_walks_together_take_dynestys_own_steps():
    # walk_together batches the likelihood calls of the queued walks; each walk must still take
    # exactly the steps of dynesty's RWalkSampler.sample: near a corner most proposals leave the
    # unit cube, and a walk above the highest likelihood never moves (its start re-evaluated)
    from crashrecon.identify.ported.batched_walk import walk_together
    from dynesty.internal_samplers import RWalkSampler, SamplerArgument
    from dynesty.utils import LogLikelihood

    def gauss(x):
        return -0.5 * float(np.sum(((x - 0.3) / 0.1) ** 2))

    rng = np.random.default_rng(4)
    dimension, calls, rounds = 5, [], []
    log_l = LogLikelihood(lambda x: (calls.append(1), gauss(x))[1], dimension)
    arguments = []
    for k in range(7):
        start = rng.uniform(0.0, 0.05, dimension) if k % 2 else rng.uniform(0.2, 0.4, dimension)
        arguments.append(SamplerArgument(
            u=start, loglstar=1.0 if k == 3 else gauss(start) - 2.0,
            axes=np.diag(rng.uniform(0.05, 0.3, dimension)), scale=1.0 + k / 7,
            prior_transform=lambda u: u, loglikelihood=log_l, rseed=1000 + k,
            kwargs={"walks": 25}))
    alone = [RWalkSampler.sample(argument) for argument in arguments]
    alone_calls, calls[:] = len(calls), []
    together = walk_together(arguments, lambda points: rounds.append(len(points)))
    for one, other in zip(alone, together, strict=True):
        assert np.array_equal(one.u, other.u) and float(one.logl) == float(other.logl)
        assert one.ncalls == other.ncalls and one.tuning_info == other.tuning_info
        assert len(one.evaluation_history) == len(other.evaluation_history)
    assert together[3].tuning_info["accept"] == 0  # the stuck walk
    assert sum(r["reject"] for r in (w.tuning_info for w in together)) > 100  # outside the cube
    assert len(calls) == alone_calls == sum(rounds) and max(rounds) <= len(arguments)


def test_the_pools_cube_draws_are_dynestys_own_draws():
    # before its first bound dynesty samples the whole unit cube (UnitCubeSampler.sample);
    # the pool gathers those likelihood calls in lockstep (threads): each point must still get
    # exactly the draws and the likelihood it gets from dynesty alone
    from crashrecon.identify.posterior.nested import UnitCubePool
    from crashrecon.identify.posterior.priors import JointPrior
    from crashrecon.identify.space import ParameterSpace
    from dynesty.internal_samplers import SamplerArgument, UnitCubeSampler
    from dynesty.utils import LogLikelihood

    scenario = speeds_only()
    space = ParameterSpace.from_bounds(scenario.bounds)
    prior = JointPrior.from_specs(space, scenario.priors)

    def draws(together: bool) -> list:
        pool = UnitCubePool(RestLikelihood(scenario, scenario.uncertainty), prior)
        log_l = LogLikelihood(pool.log_likelihood, space.dimension, blob=True)
        arguments = [SamplerArgument(u=None, loglstar=-8.0 - k, axes=None, scale=1.0,
                                     prior_transform=lambda u: u, loglikelihood=log_l,
                                     rseed=2000 + k, kwargs={"ndim": space.dimension})
                     for k in range(6)]
        if together:
            return pool.map(UnitCubeSampler.sample, arguments)
        return [UnitCubeSampler.sample(argument) for argument in arguments]

    alone, together = draws(False), draws(True)
    for one, other in zip(alone, together, strict=True):
        assert np.array_equal(one.u, other.u) and float(one.logl) == float(other.logl)
        assert one.ncalls == other.ncalls and one.proposal_stats == other.proposal_stats
    assert max(r.ncalls for r in together) > 1  # the likelihood bounds rejected draws
