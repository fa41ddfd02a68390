"""Simulation-based calibration of the posterior (docs/posterior.md, "Calibration").

Talts, Betancourt, Simpson, Vehtari & Gelman (2018), "Validating Bayesian
inference algorithms with simulation-based calibration": draw a true theta from
the prior, simulate the data it gives, add noise from the likelihood's error
model, compute the posterior of that "twin" and note the rank of the true value
among L roughly independent posterior draws.  If prior, simulator, likelihood
and sampler agree, each rank is uniform on 0..L and each central interval of
level p covers the truth with probability p.

The same twins measure the paper's point method: the identification's answer
(``identify.search.driver.identify``) against the truth.

Pieces, pure (no file or terminal I/O):

* ``make_twin``: the twin of index ``i`` (randomness from ``(seed, i)`` alone);
* ``run_twin``: its posterior, ranks, interval coverage, fit verdict,
  convergence and the point identification's error, as a JSON-ready dict;
* ``summarise_calibration``: coverage per parameter and interval with the
  binomial band, rank-histogram counts and the error comparison.

The truth of a twin is drawn from the prior *conditioned on the physics*: a
draw the physics rejects (no approach at O, energy created, a vehicle that
never stops) has likelihood 0 for every data set, so the posterior never puts
mass there; redrawing it keeps the twins and the posterior on the same prior.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from crashrecon.identify.checks.evidence_twins import twin_evidence
from crashrecon.identify.posterior.options import EmceeOptions, NestedOptions
from crashrecon.identify.posterior.priors import JointPrior, Prior, TruncatedNormal
from crashrecon.identify.posterior.result import Posterior
from crashrecon.identify.posterior.run import sample_posterior
from crashrecon.identify.posterior.summary import INTERVALS, fit_check
from crashrecon.identify.search.driver import IdentifyOptions, identify
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import simulate_cases
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import SIDES, Pose, Scenario
from scipy.stats import binom, chisquare

# L: the rank of the truth is taken among this many posterior draws, spread evenly over the
# post-warm-up chain (Talts et al. 2018, section 4: thin to roughly independent draws).  99
# gives 100 possible ranks, 10 bins of 10; the draws are roughly independent when the chain's
# bulk ESS is at least L, which each twin records (ess_min).
RANK_DRAWS = 99
RANK_BINS = 10
BAND_LEVEL = 0.95  # the binomial band of the coverage count (docs/posterior.md)
MAX_REDRAWS = 10_000  # give up on a prior that (almost) never gives a consistent crash
ERROR_QUANTILES = (0.05, 0.5, 0.95)
POINT_OPTIONS = IdentifyOptions(workers=1)  # crashrecon identify's defaults, in one process

# coverage verdicts written in calibration.json (tools format them)
WITHIN_BAND = "within the band"
OVERCONFIDENT = "too many truths outside: overconfident"
TOO_WIDE = "too few truths outside: too wide"


class CalibrationError(ValueError):
    """The scenario cannot be calibrated (no error model, no consistent truth)."""


@dataclass(frozen=True)
class Twin:
    """A synthetic crash of known truth: the scenario with simulated, noisy rest poses."""

    index: int
    truth: np.ndarray  # (13,) parameter row, named units
    scenario: Scenario  # the original with measured_rest replaced
    exact_rest: dict[str, Pose]  # the simulated rest before the noise
    redraws: int  # truths drawn and rejected (inconsistent or not at rest) before this one


def twin_rng(seed: int, i: int, stream: int) -> np.random.Generator:
    """The generator of twin ``i``'s stream ``stream``: a function of (seed, i) alone."""
    return np.random.default_rng([seed, i, stream])


def derived_seed(seed: int, i: int) -> int:
    """The posterior's seed of twin ``i`` (any worker, any order: the same number)."""
    return int(np.random.SeedSequence([seed, i, 2]).generate_state(1, dtype=np.uint32)[0])


def make_twin(scenario: Scenario, i: int, seed: int) -> Twin:
    """Twin ``i``: truth from the prior on the scenario's bounds, rest simulated, noise added.

    Noise from the scenario's error model (docs/posterior.md): x, y ~ N(0, position_sd),
    yaw ~ N(0, yaw_sd), independent, on each vehicle's rest pose.  A scenario with an
    ``evidence:`` section gets evidence of the same kinds drawn from the truth
    (``evidence_twins``).
    """
    if scenario.uncertainty is None:
        raise CalibrationError(f"{scenario.path}: the scenario has no error model (uncertainty)")
    space = ParameterSpace.from_bounds(scenario.bounds)
    prior = JointPrior.from_specs(space, scenario.priors)
    rng = twin_rng(seed, i, 0)
    redraws = 0
    for _ in range(MAX_REDRAWS):
        truth = prior.draw(rng, 1)
        batch = simulate_cases(scenario, truth)
        if not batch.consistent[0] or batch.rest is None:
            redraws += 1
            continue
        rest = batch.rest
        if not (rest.at_rest["A"][0] and rest.at_rest["B"][0]):
            redraws += 1
            continue
        exact = {s: Pose(float(rest.x[s][0]), float(rest.y[s][0]), float(rest.yaw[s][0]))
                 for s in SIDES}
        break
    else:
        raise CalibrationError(f"{scenario.path}: {MAX_REDRAWS} draws of the prior gave no "
                               "physically consistent crash that comes to rest")
    noise = twin_rng(seed, i, 1)
    sd_p, sd_yaw = scenario.uncertainty.position_sd, scenario.uncertainty.yaw_sd
    measured = {}
    for s in SIDES:
        dx, dy = noise.normal(0.0, sd_p, 2)
        dyaw = noise.normal(0.0, sd_yaw)
        measured[s] = Pose(exact[s].x + dx, exact[s].y + dy, exact[s].yaw + dyaw)
    # the evidence beside the rest poses, drawn from this truth (a stream of its own)
    evidence = twin_evidence(scenario, truth[0], twin_rng(seed, i, 3))
    twin_scenario = dataclasses.replace(scenario, measured_rest=measured, evidence=evidence)
    return Twin(index=i, truth=truth[0], scenario=twin_scenario, exact_rest=exact,
                redraws=redraws)


def thinned(draws: np.ndarray, count: int = RANK_DRAWS) -> np.ndarray:
    """``count`` draws spread evenly over the kept draws (all of them if fewer)."""
    if draws.shape[0] <= count:
        return draws
    idx = np.floor(np.arange(count) * (draws.shape[0] / count)).astype(int)
    return draws[idx]


def ranks_of(truth: np.ndarray, draws: np.ndarray, free: Sequence[int]) -> dict[str, int]:
    """Rank of each free true value among ``draws``: the count of draws below it (0..L)."""
    return {PARAMETER_NAMES[k]: int(np.sum(draws[:, k] < truth[k])) for k in free}


def pose_dict(pose: Pose) -> dict[str, float]:
    return {"x_m": pose.x, "y_m": pose.y, "yaw_deg": math.degrees(pose.yaw)}


def run_twin(
    scenario: Scenario,
    i: int,
    seed: int,
    options: EmceeOptions | NestedOptions,
    identify_options: IdentifyOptions = POINT_OPTIONS,
    *,
    rank_draws: int = RANK_DRAWS,
    should_stop: Callable[[], bool] = lambda: False,
) -> dict[str, Any] | None:
    """Everything calibration.json keeps of twin ``i`` (JSON-ready; timings under "timings").

    None when ``should_stop`` cut the posterior short.
    """
    started = time.perf_counter()
    twin = make_twin(scenario, i, seed)
    posterior = sample_posterior(twin.scenario,
                                 dataclasses.replace(options, seed=derived_seed(seed, i)),
                                 bounds=scenario.bounds, should_stop=should_stop)
    posterior_s = time.perf_counter() - started
    if posterior.partial:
        return None  # stopped: a twin cut short is no result (the caller redoes it on resume)
    free = list(posterior.space.free)
    truth = twin.truth
    rank_sample = thinned(posterior.draws, rank_draws)
    summary: dict[str, Any] = {}
    covered: dict[str, dict[str, bool]] = {}
    for k in free:
        name = PARAMETER_NAMES[k]
        x = posterior.draws[:, k]
        entry: dict[str, Any] = {"median": float(np.median(x))}
        covered[name] = {}
        for level in INTERVALS:
            low, high = np.quantile(x, [(1 - level) / 2, (1 + level) / 2])
            label = str(round(level * 100))
            if level == 0.90:
                entry["interval_90"] = [float(low), float(high)]
            covered[name][label] = bool(low <= truth[k] <= high)
        summary[name] = entry
    fit = fit_check(posterior)
    identified_started = time.perf_counter()
    point = identify(twin.scenario, scenario.bounds, identify_options, should_stop=should_stop)
    identify_s = time.perf_counter() - identified_started
    return {
        "index": i,
        "redraws": twin.redraws,
        "truth": {PARAMETER_NAMES[k]: float(truth[k]) for k in range(len(PARAMETER_NAMES))},
        "exact_rest": {s: pose_dict(twin.exact_rest[s]) for s in SIDES},
        "measured_rest": {s: pose_dict(twin.scenario.measured_rest[s]) for s in SIDES},
        "posterior": summary,
        "ranks": ranks_of(truth, rank_sample, free),
        "rank_draws": int(rank_sample.shape[0]),
        "covered": covered,
        "fit": {"misfit": fit["misfit"], "fraction_admissible": fit["fraction_admissible"],
                "best_cost": fit["best_cost"],
                "error_model_consistent": fit["error_model_check"]["consistent"]},
        "convergence": _convergence_record(posterior),
        "posterior_partial": posterior.partial,
        "identification": {
            "parameters": {PARAMETER_NAMES[k]: float(point.best_row[k]) for k in free},
            "cost": point.best_cost,
            "partial": point.partial,
        },
        "timings": {"posterior_s": posterior_s, "identify_s": identify_s,
                    "total_s": time.perf_counter() - started},
        **_evidence_of(twin.scenario),
    }


def _evidence_of(scenario: Scenario) -> dict[str, Any]:
    """The twin's evidence items as made from its truth; nothing without evidence."""
    if scenario.evidence is None:
        return {}
    return {"evidence": [item.to_dict() for item in scenario.evidence.items()]}


def _convergence_record(posterior: Posterior) -> dict[str, Any]:
    conv = posterior.convergence
    record: dict[str, Any] = {
        "converged": bool(conv.converged) if conv else False,
        "ess_min": conv.ess_min if conv else None,
        "r_hat_max": conv.r_hat_max if conv else None,
    }
    if posterior.chain is not None:
        record["steps"] = posterior.chain.steps
    else:  # the nested sampler: its runs and evidence
        nested = posterior.sampler_record or {}
        record.update({key: nested.get(key) for key in ("runs", "log_evidence", "ess_kish")})
    record["evaluations"] = posterior.evaluations
    return record


# ---- the summary ------------------------------------------------------------------------------


def coverage_band(n: int, level: float) -> list[int]:
    """The central ``BAND_LEVEL`` range of the count of n twins covered at ``level``."""
    low, high = binom.interval(BAND_LEVEL, n, level)
    return [int(low), int(high)]


def chance_outside_band(n: int, level: float) -> float:
    """The probability that a *calibrated* count of n twins falls outside its band.

    The count is Binomial(n, level); the band is a discrete central range holding at least
    ``BAND_LEVEL``, so this is at most 1 - BAND_LEVEL and usually less. Summed over the
    cells of a coverage table it is the number of cells expected to be flagged by chance
    alone (an expectation: it needs no independence between the cells).
    """
    low, high = coverage_band(n, level)
    return float(binom.cdf(low - 1, n, level) + binom.sf(high, n, level))


def rank_counts(ranks: Sequence[int], draws: int, bins: int = RANK_BINS) -> list[int]:
    """Histogram of ranks 0..draws in ``bins`` equal bins (Talts et al. 2018, Fig. 1)."""
    edges = np.linspace(0, draws + 1, bins + 1)
    counts, _ = np.histogram(np.asarray(ranks, float), bins=edges)
    return [int(c) for c in counts]


def prior_coverage(priors: Mapping[str, Prior], twins: Sequence[dict[str, Any]]
                   ) -> dict[str, dict[str, int]]:
    """How many truths each central interval *of the prior itself* would have covered.

    The reference for a weakly identified parameter, whose posterior is close to its prior:
    the twins' truths are a finite sample of the prior, and when more of them than usual lie
    in its tails, even the prior used as the posterior (calibrated by construction) covers
    them less often than nominal. A posterior coverage near this count is that chance, not
    the sampler.
    """
    counts: dict[str, dict[str, int]] = {}
    for name, prior in priors.items():
        q = prior.cdf(np.array([t["truth"][name] for t in twins]))
        counts[name] = {str(round(level * 100)): int(np.sum((q >= (1 - level) / 2)
                                                            & (q <= (1 + level) / 2)))
                        for level in INTERVALS}
    return counts


def width_90(twin: dict[str, Any], name: str) -> float:
    """The width of a twin's 90 % posterior interval of ``name``."""
    low, high = twin["posterior"][name]["interval_90"]
    return float(high - low)


def normal_model_coverage(priors: Mapping[str, Prior], twins: Sequence[dict[str, Any]]
                          ) -> dict[str, dict[str, dict[str, Any]]]:
    """The coverage a calibrated posterior would have *on these twins' truths*: a normal model.

    For a parameter with a normal prior N(m, s): if the data alone say N(x, t^2) of it, with
    x ~ N(truth, t^2), the posterior is normal with sd r s, r^2 = t^2 / (s^2 + t^2), centred
    at m + (1 - r^2)(x - m), and its central interval at level l holds the truth with
    probability Phi((k - r z) / sqrt(1 - r^2)) - Phi((-k - r z) / sqrt(1 - r^2)), where
    z = (truth - m) / s and k = Phi^-1((1 + l) / 2). Over truths drawn from the prior that
    is l, whatever r; for a given set of truths it is not. r is read off each twin's
    posterior (its 90 % interval's width over the prior's). The sum of the probabilities is
    the count expected given these truths, and the Poisson-binomial law of the count gives
    its band. Uniform priors have no such closed form and are left out; the truncation of a
    normal prior to its bounds is ignored (the scenarios' bounds lie 5 sd or more out).
    """
    from scipy.stats import norm

    k90 = norm.ppf(0.95)
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for name, prior in priors.items():
        if not isinstance(prior, TruncatedNormal):
            continue
        z = np.array([(t["truth"][name] - prior.mean) / prior.sd for t in twins])
        widths = np.array([width_90(t, name) for t in twins])
        r = np.clip(widths / (2.0 * k90 * prior.sd), 0.0, 0.999)
        spread = np.sqrt(1.0 - r * r)
        out[name] = {}
        for level in INTERVALS:
            k = norm.ppf((1.0 + level) / 2.0)
            p = norm.cdf((k - r * z) / spread) - norm.cdf((-k - r * z) / spread)
            out[name][str(round(level * 100))] = {"expected": float(p.sum()),
                                                  "band": poisson_binomial_band(p)}
    return out


def width_scaled_error_spread(twins: Sequence[dict[str, Any]], name: str,
                              resamples: int = 2000) -> tuple[float, list[float]]:
    """How large the errors are against the widths: sd of (truth - median) / (w90 / 3.29).

    w90 / 3.29 is the posterior's sd when it is normal; a calibrated posterior's errors then
    have unit spread over twins, more than 1 when its intervals are narrower than its errors
    (for a non-normal posterior the reading is approximate). Returns the sd and its 95 %
    range from a bootstrap over twins (seeded: the same twins give the same range).
    """
    from scipy.stats import norm

    scale = 2.0 * norm.ppf(0.95)
    z = np.array([(t["truth"][name] - t["posterior"][name]["median"]) / (width_90(t, name) / scale)
                  for t in twins])
    rng = np.random.default_rng(0)
    boot = np.std(z[rng.integers(0, z.size, (resamples, z.size))], axis=1)
    low, high = np.quantile(boot, [(1 - BAND_LEVEL) / 2, (1 + BAND_LEVEL) / 2])
    return float(np.std(z)), [float(low), float(high)]


def poisson_binomial_band(p: np.ndarray, level: float = BAND_LEVEL) -> list[int]:
    """The central ``level`` range of a sum of independent Bernoulli(p_i) (as binom.interval)."""
    law = np.array([1.0])
    for pi in p:  # the count's distribution, one twin at a time
        law = np.convolve(law, [1.0 - pi, pi])
    cdf = np.cumsum(law)
    tail = (1.0 - level) / 2.0
    return [int(np.searchsorted(cdf, tail)), int(np.searchsorted(cdf, 1.0 - tail))]


def _error_stats(error: np.ndarray) -> dict[str, Any]:
    """Median, 90 % range (5th-95th percentiles) and median absolute value of signed errors."""
    low, middle, high = np.quantile(error, ERROR_QUANTILES)
    return {"median": float(middle), "range_90": [float(low), float(high)],
            "median_abs": float(np.median(np.abs(error)))}


def summarise_calibration(twins: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Coverage (with the binomial band), rank histograms and point-vs-posterior errors."""
    n = len(twins)
    if n == 0:
        return {"twins": 0, "parameters": {}}
    names = [name for name in PARAMETER_NAMES if name in twins[0]["ranks"]]
    draws = min(int(t["rank_draws"]) for t in twins)
    parameters: dict[str, Any] = {}
    for name in names:
        coverage = {}
        for level in INTERVALS:
            label = str(round(level * 100))
            count = sum(bool(t["covered"][name][label]) for t in twins)
            band = coverage_band(n, level)
            verdict = (OVERCONFIDENT if count < band[0] else TOO_WIDE if count > band[1]
                       else WITHIN_BAND)
            coverage[label] = {"nominal": level, "covered": count, "fraction": count / n,
                               "band": band, "verdict": verdict}
        ranks = [int(t["ranks"][name]) for t in twins]
        counts = rank_counts(ranks, draws)
        # chi-square test of uniform ranks; valid while the expected count per bin is >= 5
        uniform_p = float(chisquare(counts).pvalue) if n >= 5 * RANK_BINS else None
        truth = np.array([t["truth"][name] for t in twins])
        point = np.array([t["identification"]["parameters"][name] for t in twins]) - truth
        median = np.array([t["posterior"][name]["median"] for t in twins]) - truth
        parameters[name] = {
            "coverage": coverage,
            "rank_counts": counts,
            "rank_uniform_p": uniform_p,
            "point_error": _error_stats(point),  # identification's answer - truth
            "posterior_median_error": _error_stats(median),  # posterior median - truth
        }
    converged = sum(bool(t["convergence"]["converged"]) for t in twins)
    return {
        "twins": n,
        "rank_draws": draws,
        "rank_bins": RANK_BINS,
        "band_level": BAND_LEVEL,
        "converged": converged,
        "misfit": sum(bool(t["fit"]["misfit"]) for t in twins),
        # twins whose best draw the error model cannot explain (p < 0.01): false alarms, since
        # every twin's model is right
        "error_model_misfit": sum(not t["fit"].get("error_model_consistent", True) for t in twins),
        "redraws": sum(int(t["redraws"]) for t in twins),
        "parameters": parameters,
    }
