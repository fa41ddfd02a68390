"""identify.posterior.mc_error: the reported Monte Carlo errors hold over seeds.

Closed-form cases: replicates of a known distribution, many times over, so that the
spread of the figure over the repetitions (the truth the error must tell) is measured
and set against the mean reported error.  The JARI 1 study over 30 seeds is
docs/reproducibility.md's table (tools/studies/mc_error.py), too slow for a test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from crashrecon.identify.posterior.mc_error import (
    ChainErrors,
    Replicates,
    c4,
    weighted_quantiles,
)
from crashrecon.tools.render.quantities import error_places, parameter
from scipy import stats

LEVELS = (0.05, 0.5, 0.95)


def equal_weight_replicates(rng, runs: int, size: int, kept: int = 0) -> Replicates:
    rows = [rng.normal(size=(size, 1)) for _ in range(runs)]
    weights = [np.full(size, 1.0 / size) for _ in range(runs)]
    return Replicates.of_equal_shares(rows, weights, {0: runs * size}, kept=kept)


@pytest.mark.parametrize("runs", [2, 4, 8])
def test_replicate_errors_match_the_spread_over_repetitions(runs):
    rng = np.random.default_rng(11)
    figures, errors, probabilities, probability_errors = [], [], [], []
    for _ in range(400):
        r = equal_weight_replicates(rng, runs, 300)
        x, w = r.merged_rows[:, 0], r.merged_weights
        figures.append(weighted_quantiles(x, w, LEVELS))
        errors.append(r.quantile_errors(0, LEVELS))
        probabilities.append(float(w @ (x > 1.0)))
        probability_errors.append(r.exceedance_error(0, 1.0))
    spread = np.std(figures, axis=0, ddof=1)
    reported = np.mean(errors, axis=0)
    # independent draws: the truth is the ideal sample's error, and the floor is that error,
    # so the reported error is at least the spread and (the max of two estimates) at most
    # about a third more with two replicates, less with more
    ratio = spread / reported
    assert np.all(ratio > 0.7) and np.all(ratio < 1.1), ratio
    exact = np.sqrt(np.array(LEVELS) * (1 - np.array(LEVELS)) / (runs * 300)) / stats.norm.pdf(
        stats.norm.ppf(LEVELS))
    np.testing.assert_allclose(spread, exact, rtol=0.15)
    p_ratio = np.std(probabilities, ddof=1) / np.mean(probability_errors)
    assert 0.7 < p_ratio < 1.1, p_ratio


def test_replicates_that_disagree_report_their_spread_not_the_ideal_error():
    # each replicate shifted by its own offset (sd 0.2): a sampler whose runs disagree more
    # than their sizes say; the merged median's error is the offsets' sd / sqrt(runs)
    rng = np.random.default_rng(5)
    runs, size = 8, 2000
    figures, errors = [], []
    for _ in range(300):
        rows = [rng.normal(size=(size, 1)) + rng.normal(0.0, 0.2) for _ in range(runs)]
        weights = [np.full(size, 1.0 / size)] * runs
        r = Replicates.of_equal_shares(rows, weights, {0: runs * size}, kept=0)
        figures.append(weighted_quantiles(r.merged_rows[:, 0], r.merged_weights, [0.5])[0])
        errors.append(r.quantile_errors(0, [0.5])[0])
    ideal = math.sqrt(0.25 / (runs * size)) / stats.norm.pdf(0.0)
    truth = math.sqrt(0.2**2 / runs + ideal**2)
    assert np.std(figures, ddof=1) == pytest.approx(truth, rel=0.12)
    assert np.mean(errors) == pytest.approx(truth, rel=0.12)
    assert np.mean(errors) > 4 * ideal  # what an ESS-only error would have said


def test_a_resample_adds_its_error_unless_it_is_the_whole_sample():
    rng = np.random.default_rng(2)
    r = equal_weight_replicates(rng, 4, 500)
    with_resample = Replicates(r.rows, r.weights, r.merged_rows, r.merged_weights, r.ess,
                               kept=2000)
    whole = Replicates(r.rows, r.weights, r.merged_rows, r.merged_weights, r.ess, kept=2000,
                       population=2000)
    base = r.quantile_errors(0, [0.5])[0]
    added = math.sqrt(0.25 / 2000) / stats.norm.pdf(0.0)  # the multinomial resample's error
    assert with_resample.quantile_errors(0, [0.5])[0] == pytest.approx(
        math.hypot(base, added), rel=0.1)
    assert whole.quantile_errors(0, [0.5])[0] == pytest.approx(base)


def indicator_time(phi: float, threshold: float) -> float:
    """Integrated autocorrelation time of 1[x > threshold] for a unit AR(1) chain: the lag-k
    correlation of x is phi^k, its indicator's from the bivariate normal (median: 2/pi asin)."""
    p = stats.norm.sf(threshold)
    total = 1.0
    for k in range(1, 200):
        rho = phi**k
        both = stats.multivariate_normal([0, 0], [[1, rho], [rho, 1]]).cdf([-threshold] * 2)
        total += 2 * (both - p * p) / (p * (1 - p))
    return total


def test_chain_errors_are_the_autocorrelated_errors_of_an_ar1_chain():
    rng = np.random.default_rng(9)
    phi, walkers, steps = 0.8, 16, 4000
    x = np.zeros((walkers, steps))
    x[:, 0] = rng.normal(size=walkers)
    for t in range(1, steps):
        x[:, t] = phi * x[:, t - 1] + math.sqrt(1 - phi**2) * rng.normal(size=walkers)
    chain = ChainErrors(x[:, :, None])
    # the median: an iid sample's error, times sqrt of the indicator's autocorrelation time
    # (1 + 2 sum (2/pi) asin(phi^k), smaller than AR(1)'s own (1 + phi) / (1 - phi))
    tau = 1 + 2 * sum(2 / math.pi * math.asin(phi**k) for k in range(1, 200))
    assert indicator_time(phi, 0.0) == pytest.approx(tau, rel=1e-3)
    iid = math.sqrt(0.25 / x.size) / stats.norm.pdf(0.0)
    assert chain.quantile_errors(0, [0.5])[0] == pytest.approx(iid * math.sqrt(tau), rel=0.15)
    p = stats.norm.sf(0.5)
    expected = math.sqrt(p * (1 - p) / x.size * indicator_time(phi, 0.5))
    assert chain.exceedance_error(0, 0.5) == pytest.approx(expected, rel=0.15)


def test_c4_and_the_precision_a_monte_carlo_error_allows():
    assert c4(2) == pytest.approx(math.sqrt(2 / math.pi))  # 0.798
    assert c4(4) == pytest.approx(0.9213, abs=1e-4)
    assert [error_places(e) for e in (0.056, 0.012, 0.4, 3.2, 0.1, 12.0)] == [2, 3, 1, 0, 2, 0]
    v_a = parameter("V_A")  # m/s, two decimals at most
    assert v_a.text(13.2467, places=v_a.places_allowed(13.2467, errors=[0.056])) == "13.25"
    assert v_a.text(13.2467, places=v_a.places_allowed(13.2467, errors=[0.3])) == "13.2"
    assert v_a.text(13.2467, places=v_a.places_allowed(13.2467, errors=[0.004])) == "13.25"
    assert v_a.error_text(0.056) == "0.06" and v_a.error_text(0.012) == "0.012"



def shifted_by_its_own_noise(rows: np.ndarray, seed: int) -> np.ndarray:
    """A derived quantity as the pre-impact answer's: the draw's value plus a draw of its own,
    a function of the row (as pre_impact.row_uniforms; here splitmix64 of the row's bits, the
    faster hash a test of many repetitions needs), and two indicators of it."""
    with np.errstate(over="ignore"):
        z = np.ascontiguousarray(rows[:, 0]).view(np.uint64) + np.uint64(seed) * np.uint64(
            0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    u = ((z >> np.uint64(11)).astype(float) + 0.5) * 2.0**-53
    y = rows[:, 0] + stats.norm.ppf(u)
    return np.column_stack([y, (y > 1.0).astype(float), (y > 0.0).astype(float)])


@pytest.mark.parametrize("runs", [2, 4])
def test_derived_errors_hold_for_figures_of_the_points_own_draws(runs):
    # the figures come from kept draws (a resample with replacement of the merged sample),
    # each with its point's own draw: their spread over repetitions against the error
    # ``derived`` reports, for the median, the interval ends and P(y > 1 | y > 0)
    rng = np.random.default_rng(17)
    kept = 1000
    figures, errors, ratios, ratio_errors = [], [], [], []
    for rep in range(300):
        r = equal_weight_replicates(rng, runs, 300, kept=kept)
        picked = r.merged_rows[rng.choice(r.merged_rows.shape[0], kept, p=r.merged_weights)]
        y = shifted_by_its_own_noise(picked, rep)
        figures.append(np.quantile(y[:, 0], LEVELS))
        ratios.append(float(np.mean(y[y[:, 2] > 0, 1])))
        d = r.derived(lambda rows, rep=rep: shifted_by_its_own_noise(rows, rep),
                      size=runs * 300)
        errors.append(d.quantile_errors(0, LEVELS))
        ratio_errors.append(d.probability_error(1, given=2))
    ratio = np.std(figures, axis=0, ddof=1) / np.mean(errors, axis=0)
    assert np.all(ratio > 0.7) and np.all(ratio < 1.15), ratio
    p_ratio = np.std(ratios, ddof=1) / np.mean(ratio_errors)
    assert 0.7 < p_ratio < 1.15, p_ratio


def test_a_probability_of_zero_does_not_claim_an_error_of_zero():
    rng = np.random.default_rng(3)
    r = equal_weight_replicates(rng, 4, 500, kept=2000)
    d = r.derived(lambda rows: np.zeros((rows.shape[0], 1)), size=2000)
    assert 0 < d.probability_error(0) < 2e-3  # Laplace: sqrt(q (1 - q) / n), q = 1 / (n + 2)
    chain = ChainErrors(rng.normal(size=(8, 500, 1))).derived(
        lambda rows: np.zeros((rows.shape[0], 1)), size=0)
    assert 0 < chain.probability_error(0) < 2e-3


def test_derived_chain_probability_error_holds_over_repetitions():
    # an AR(1) chain (rho 0.8, eight walkers), P(y > 1 | y > 0) of y = x + its own noise:
    # the delta method's error of the ratio against its spread over repetitions
    rng = np.random.default_rng(23)
    walkers, steps, rho = 8, 400, 0.8
    ratios, errors = [], []
    for rep in range(200):
        x = np.empty((walkers, steps))
        x[:, 0] = rng.normal(size=walkers)
        for t in range(1, steps):
            x[:, t] = rho * x[:, t - 1] + math.sqrt(1 - rho**2) * rng.normal(size=walkers)
        d = ChainErrors(x[:, :, None]).derived(
            lambda rows, rep=rep: shifted_by_its_own_noise(rows, rep), size=0)
        y = d.rows.reshape(-1, 3)
        ratios.append(float(np.mean(y[y[:, 2] > 0, 1])))
        errors.append(d.probability_error(1, given=2))
    ratio = np.std(ratios, ddof=1) / np.mean(errors)
    assert 0.75 < ratio < 1.25, ratio
