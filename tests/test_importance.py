"""The importance sampler (identify.posterior.importance) against closed forms.

A Gaussian likelihood in a box (a fake ``evaluate``) has a truncated-normal posterior and
a closed-form evidence: the sampler's mean, 90 % interval and log Z must match them
within its own stated Monte Carlo errors.  Also: PSIS equal to arviz, k-hat small for a
good proposal and above 0.7 for a bad one, a case that cannot converge saying why and
handing over, the same draws for the same seed whatever the workers, and the command's
posterior.json against its schema.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from crashrecon.identify.posterior.importance import importance_sample, sample_importance
from crashrecon.identify.posterior.importance.mixture import Mixture, fit_mixture
from crashrecon.identify.posterior.importance.psis import psis
from crashrecon.identify.posterior.likelihood import Evaluation
from crashrecon.identify.posterior.options import ImportanceOptions
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.posterior.result import Posterior
from crashrecon.identify.posterior.summary import summarise
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import simulate_case
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import Pose, load_scenario
from crashrecon.tools.cli import main
from scipy.stats import norm, truncnorm

TWIN = Path(__file__).resolve().parent / "data" / "twin.yaml"
# test_posterior's straight T-bone-like case of twin.yaml, and its "measurement" errors
TRUTH = {"a_deg": 4.0, "e": 0.2, "lambda": 0.4, "K_A": 0.0, "K_B": 0.0, "f_A": 0.8, "f_B": 0.8,
         "V_A": 12.0, "V_B": 7.0, "dir_A_deg": 0.0, "dir_B_deg": -90.0, "omega_A": 0.0,
         "omega_B": 0.0}
NOISE = {"A": (0.3, -0.2, 5.0), "B": (-0.25, 0.3, -4.0)}  # [m, m, deg]
SPEEDS = {"V_A": (10.5, 13.5), "V_B": (5.0, 9.0)}


def speeds_only():
    """The noisy twin with every parameter but V_A and V_B fixed at the truth (as
    test_nested's)."""
    base = load_scenario(TWIN)
    case = simulate_case(base, TRUTH, engine="pymunk")
    rest = {s: Pose(case.rest[s]["x"] + NOISE[s][0], case.rest[s]["y"] + NOISE[s][1],
                    math.radians(case.rest[s]["yaw_deg"] + NOISE[s][2])) for s in "AB"}
    bounds = {name: (TRUTH[name], TRUTH[name]) for name in PARAMETER_NAMES}
    return dataclasses.replace(base, measured_rest=rest, bounds={**bounds, **SPEEDS})

# the box and the Gaussian likelihood in it: V_A's peak lies near its upper bound
BOX = {"V_A": (5.0, 15.0), "V_B": (0.0, 20.0), "a_deg": (-30.0, 30.0)}
PEAK = {"V_A": 14.0, "V_B": 8.0, "a_deg": -5.0}
SD = {"V_A": 1.0, "V_B": 0.8, "a_deg": 4.0}
REQUIRED = ("sampler", "khat", "ess_min", "r_hat_max", "evaluations", "converged",
            "log_evidence", "log_evidence_error")


def gaussian_box():
    """The prior (uniform on BOX, everything else fixed) and a fake evaluate of log L."""
    bounds = {name: (1.0, 1.0) for name in PARAMETER_NAMES}
    bounds.update(BOX)
    space = ParameterSpace.from_bounds(bounds)
    prior = JointPrior.from_specs(space, {})
    calls = []

    def evaluate(rows: np.ndarray) -> Evaluation:
        calls.append(rows.shape[0])
        log_l = np.zeros(rows.shape[0])
        for name in BOX:
            x = rows[:, PARAMETER_NAMES.index(name)]
            log_l += norm.logpdf(x, PEAK[name], SD[name])
        return Evaluation(log_l, np.zeros((rows.shape[0], 6)), np.zeros(rows.shape[0]))

    return prior, evaluate, calls


def closed_form(name: str):
    low, high = BOX[name]
    a, b = (low - PEAK[name]) / SD[name], (high - PEAK[name]) / SD[name]
    return truncnorm(a, b, loc=PEAK[name], scale=SD[name])


def closed_log_z() -> float:
    total = 0.0
    for name, (low, high) in BOX.items():
        mass = norm.cdf(high, PEAK[name], SD[name]) - norm.cdf(low, PEAK[name], SD[name])
        total += math.log(mass / (high - low))
    return total


SMALL = ImportanceOptions(repeats=2, start_points=256, round_size=400, max_rounds=20,
                          target_ess=1000.0, draws=4000)


@pytest.fixture(scope="module")
def box_posterior():
    prior, evaluate, calls = gaussian_box()
    return importance_sample(evaluate, prior, SMALL), calls


def test_the_gaussian_box_posterior_and_evidence_match_the_closed_form(box_posterior):
    posterior, calls = box_posterior
    d = posterior.sampler_record
    assert d["converged"] and d["reason"] == "" and d["khat"] <= 0.7
    assert d["ess_min"] >= SMALL.target_ess and d["r_hat_max"] <= 1.01
    # every step of evaluate is one call: the Sobol' passes, each step of the mode searches
    # (all searches of both repeats together), each mode's Hessian, then each round
    search = d["mode_search"]
    assert len(calls) == 1 + search["calls"] + d["rounds"] and sum(calls) == d["evaluations"]
    assert all(size == SMALL.repeats * SMALL.round_size for size in calls[-d["rounds"]:])
    for name in BOX:
        i = PARAMETER_NAMES.index(name)
        exact = closed_form(name)
        x = np.concatenate(posterior.repeat_rows)[:, i]
        w = np.concatenate(posterior.repeat_weights) / len(posterior.repeat_weights)
        mean_error = exact.std() / math.sqrt(posterior.convergence.ess[name])
        assert abs(float(w @ x) - exact.mean()) < 4 * mean_error, name
        summary = summarise(posterior)["parameters"][name]
        # the errors of the kept draws' figures (the merged estimate's and the resample's)
        errors = summary["mc_se"]
        assert abs(summary["median"] - exact.median()) < 4 * errors["median"] + 0.01 * SD[name]
        for end, level, error in zip(summary["interval_90"], (0.05, 0.95), errors["interval_90"],
                                     strict=True):
            assert abs(end - exact.ppf(level)) < 4 * error + 0.01 * SD[name], name
    assert abs(d["log_evidence"] - closed_log_z()) < 4 * d["log_evidence_error"] + 0.01


# Two Gaussian modes in 11 dimensions, the second holding 30 % of the mass with a peak 4.5
# times lower (1.4 times wider in V_A and V_B), as JARI 1 calibration twin 29's speed modes.
# Started from the best prior point alone (modes.SEARCHES = 1), the sampler says converged
# with 0.1 % or 99 % in the second mode, depending on the seed; from 16 spread-out starts,
# 24-39 % in each repeat (seeds 0-2).
FREE = [name for name in PARAMETER_NAMES if name not in ("K_A", "K_B")]
SECOND_MASS = 0.3
MODE_CENTRES = ({"V_A": 6.5, "V_B": 3.5}, {"V_A": 3.0, "V_B": 6.0})  # others at 5
MODE_SD = (0.5, 0.7)  # V_A and V_B of each mode; the other parameters 0.5 in both


def test_a_second_mode_with_a_lower_peak_gets_its_share_of_the_posterior():
    bounds = {name: (0.0, 10.0) for name in FREE} | {"K_A": (0.0, 0.0), "K_B": (0.0, 0.0)}
    prior = JointPrior.from_specs(ParameterSpace.from_bounds(bounds), {})

    def evaluate(rows: np.ndarray) -> Evaluation:
        parts = []
        for share, centre, sd in zip((1 - SECOND_MASS, SECOND_MASS), MODE_CENTRES, MODE_SD,
                                     strict=True):  # fmt: skip
            log_l = np.full(rows.shape[0], math.log(share))
            for name in FREE:
                log_l += norm.logpdf(rows[:, PARAMETER_NAMES.index(name)], centre.get(name, 5.0),
                                     sd if name in centre else 0.5)  # fmt: skip
            parts.append(log_l)
        log_l = np.logaddexp(*parts)
        return Evaluation(log_l, np.zeros((rows.shape[0], 6)), np.zeros(rows.shape[0]))

    options = ImportanceOptions(repeats=2, start_points=1024, round_size=500, max_rounds=30,
                                target_ess=1000.0, draws=2000)  # fmt: skip
    posterior = importance_sample(evaluate, prior, options)
    d = posterior.sampler_record
    assert d["converged"], d["reason"]
    assert min(d["mode_search"]["modes_per_repeat"]) >= 2  # each repeat found both
    i = PARAMETER_NAMES.index("V_A")
    second = [float(w[rows[:, i] < 4.75].sum())  # the modes are 5 sd apart in V_A
              for rows, w in zip(posterior.repeat_rows, posterior.repeat_weights, strict=True)]
    assert all(0.15 < share < 0.45 for share in second), second
    assert abs(np.mean(second) - SECOND_MASS) < 0.08, second
    # the box holds both modes whole: log Z = -log(box volume)
    log_z = -len(FREE) * math.log(10.0)
    assert abs(d["log_evidence"] - log_z) < 4 * d["log_evidence_error"] + 0.01


def test_psis_equals_arviz_and_k_hat_tells_a_good_proposal_from_a_bad_one():
    az = pytest.importorskip("arviz")
    rng = np.random.default_rng(3)
    target = norm(0.0, 1.0)
    for sd, good in ((1.5, True), (0.4, False)):  # a wider proposal, and a too narrow one
        x = rng.normal(0.0, sd, 4000)
        log_w = target.logpdf(x) - norm.logpdf(x, 0.0, sd)
        smoothed, k = psis(log_w)
        reference, k_reference = az.psislw(log_w.copy())
        assert k == pytest.approx(float(k_reference), abs=1e-12)
        np.testing.assert_allclose(smoothed, reference, atol=1e-12)
        assert (k < 0.3) if good else (k > 0.7), (sd, k)
    log_w = np.array([0.0, -np.inf, 1.0, -np.inf] * 50)
    smoothed, _ = psis(log_w)  # rejected points keep weight 0
    assert np.all(np.isneginf(smoothed[1::2])) and np.isclose(np.exp(smoothed).sum(), 1.0)


def test_a_t_mixture_fitted_to_two_clusters_finds_both():
    rng = np.random.default_rng(1)
    u = np.vstack([rng.normal(-3, 0.5, (600, 2)), rng.normal(2, 1.0, (400, 2))])
    mixture = fit_mixture(u, np.ones(len(u)), 2, np.random.default_rng(0))
    order = np.argsort(mixture.means[:, 0])
    np.testing.assert_allclose(mixture.shares[order], [0.6, 0.4], atol=0.03)
    np.testing.assert_allclose(mixture.means[order], [[-3, -3], [2, 2]], atol=0.15)
    draws = mixture.draw(np.random.default_rng(2), 20000)
    assert np.mean(draws[:, 0] < -0.5) == pytest.approx(0.6, abs=0.02)
    # the density integrates to 1 (a grid over the plane)
    one = Mixture(np.array([1.0]), np.zeros((1, 2)), np.eye(2)[None])
    g = np.linspace(-60, 60, 601)
    a, b = np.meshgrid(g, g)
    mass = np.exp(one.log_pdf(np.column_stack([a.ravel(), b.ravel()]))).sum() * (g[1] - g[0]) ** 2
    assert mass == pytest.approx(1.0, abs=2e-3)


def test_a_posterior_that_cannot_converge_says_why_and_hands_over(monkeypatch):
    prior, evaluate, _ = gaussian_box()
    tiny = dataclasses.replace(SMALL, max_rounds=1, round_size=40, handover=False)
    posterior = importance_sample(evaluate, prior, tiny)
    d = posterior.sampler_record
    assert not d["converged"] and "ESS" in d["reason"] and d["rounds"] == 1
    # handed over: the nested sampler's posterior, its record saying why (sampler stubbed)
    import crashrecon.identify.posterior.nested as nested

    def fake_nested(scenario, options, **kwargs):
        p = Posterior(options=options, space=posterior.space, prior=posterior.prior,
                      uncertainty=None, chain=None, convergence=None, start=None,
                      evaluations=1000, wall_s=0.0, partial=False)
        p.sampler_record = {"sampler": "dynesty (stub)", "evaluations": 1000, "converged": True}
        return p

    monkeypatch.setattr(nested, "sample_nested", fake_nested)
    handed = sample_importance(speeds_only(), dataclasses.replace(tiny, handover=True))
    record = handed.sampler_record
    assert record["sampler"] == "dynesty (stub)" and record["handover"]["from"] == "importance"
    assert record["handover"]["reason"] and not record["handover"]["importance"]["converged"]
    assert record["khat"] is None and record["handover"]["importance"]["khat"] is not None
    first = record["handover"]["importance"]["evaluations"]
    assert record["evaluations"] == handed.evaluations == first + 1000


def test_the_same_seed_gives_the_same_draws_whatever_the_workers():
    small = ImportanceOptions(repeats=2, start_points=128, round_size=120, max_rounds=3,
                              draws=500, handover=False)
    scenario = speeds_only()
    one = sample_importance(scenario, small)
    two = sample_importance(scenario, dataclasses.replace(small, workers=2))
    np.testing.assert_array_equal(one.draws, two.draws)
    np.testing.assert_array_equal(one.draw_blobs, two.draw_blobs)
    assert one.sampler_record["log_evidence"] == two.sampler_record["log_evidence"]
    other = sample_importance(scenario, dataclasses.replace(small, seed=1))
    assert not np.array_equal(one.draws, other.draws)
    # each kept draw's fit is the likelihood's own
    from crashrecon.identify.posterior.likelihood import RestLikelihood

    fit = RestLikelihood(scenario, scenario.uncertainty).evaluate(one.draws[:20])
    np.testing.assert_allclose(one.draw_blobs[:20, 6], fit.log_likelihood)


def test_posterior_command_with_the_importance_sampler(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["posterior", str(TWIN), "--sampler", "importance", "--out", str(out),
                 "--workers", "2", "--quiet", "--exceed", "V_A=10", "--target-ess", "400"])
    printed = capsys.readouterr().out
    assert code == 0
    record = json.loads((out / "posterior.json").read_text())  # the schema: conftest checks it
    d = record["diagnostics"]
    assert all(key in d for key in REQUIRED), [key for key in REQUIRED if key not in d]
    assert record["options"]["sampler"] == "importance" and "handover" not in d
    assert d["converged"] and d["khat"] <= 0.7 and d["ess_min"] >= 400
    assert math.isfinite(d["log_evidence"]) and d["log_evidence_error"] > 0
    errors = record["exceedance_mc_se"]
    assert set(errors) == {"V_A>10"} and errors["V_A>10"] > 0
    assert "converged:" in printed


@pytest.mark.parametrize("argv, message", [
    (("--repeats", "3"), "--repeats: an option of --sampler importance, not of --sampler "
     "nested"),
    (("--sampler", "importance", "--live-points", "12"), "--live-points: an option of "
     "--sampler nested"),
    (("--sampler", "importance", "--repeats", "0"), "--repeats 0: must be at least 1"),
])
def test_bad_importance_options_exit_2_with_a_message(tmp_path, capsys, argv, message):
    code = main(["posterior", str(TWIN), "--out", str(tmp_path / "out"), *argv])
    stderr = capsys.readouterr().err
    assert code == 2 and message in stderr, stderr


def test_a_calibration_twin_with_the_importance_sampler():
    from crashrecon.identify.checks.calibration import run_twin
    from crashrecon.identify.search.driver import IdentifyOptions

    small = ImportanceOptions(repeats=2, start_points=128, round_size=120, max_rounds=2,
                              draws=500, handover=False)
    twin = run_twin(speeds_only(), 0, 0, small,
                    IdentifyOptions(samples=16, starts=1, max_evaluations=10, workers=1))
    assert twin is not None and set(twin["covered"]) == {"V_A", "V_B"}
    assert twin["convergence"]["runs"] is None  # no nested runs: the importance sampler's own
    # the prior passes, the mode searches (at most SEARCHES x SEARCH_EVALUATIONS a repeat, and
    # a Hessian of 2 + 2 + 4 points a mode in 2 dimensions), the first round on the modes
    # (full size), then one more of a quarter to full size
    from crashrecon.identify.posterior.importance import modes

    searches = modes.SEARCHES * modes.SEARCH_EVALUATIONS + modes.MAX_MODES * 9
    assert (2 * (128 + 120 + 30) < twin["convergence"]["evaluations"]
            <= 2 * (128 + 120 + 120 + searches))  # fmt: skip
