"""The posterior by adaptive importance sampling (``--sampler importance``).

In the sampler's unbounded coordinates u (``likelihood.BoxTransform``), the target is
pi(u) = prior(theta(u)) |d theta / d u| L(theta(u)).  Each of ``repeats`` independent runs:

* starts from a scrambled Sobol' pass over the prior (its points are prior draws, so
  their weight is the likelihood alone), as emcee's start does;
* searches for the modes from it (``modes``: Nelder-Mead from spread-out points of the pass,
  a Laplace approximation at each distinct end); the first round draws from a Student-t
  per mode, so a mode whose best prior points lie low is still proposed;
* then fits a Student-t mixture (``mixture.fit_mixture``) to the weights so far, annealed
  (prior x L^beta against the proposals so far, beta <= 1 the largest whose Kish size
  reaches FIT_ESS) so that an early, poor sample gives a wide proposal rather than a
  collapsed one (``mixture.widen`` can add wider copies of the components: off), EM started
  from the last proposal's means;
* draws a round of proposals from it; every round of every repeat is one batch call of
  ``RestLikelihood.evaluate``;
* weighs every draw so far against the mixture of *all* its proposals, the Sobol' pass's
  prior included (deterministic-mixture AMIS: Cornuet, Marin, Mira & Robert 2012,
  "Adaptive multiple importance sampling"; Owen & Zhou 2000): w_i = pi(u_i) /
  sum_t (N_t / N) q_t(u_i).  The prior stays a component ("defensive" sampling,
  Hesterberg 1995), so no weight exceeds L(u_i) N / N_0.

After each round the repeats are checked together (``check``); rounds are added until the
merged sample is converged at the target ESS, or ``max_rounds``.

Diagnostics (``ImportanceCheck``):

* Pareto-smoothed weights and k-hat (``psis``, Vehtari et al. 2024), of each repeat and of
  the merged weights: the largest is the verdict (<= KHAT_MAX);
* Kish's effective size of the merged smoothed weights;
* the ESS of each free parameter: the smaller of the bulk and tail sizes Var(h) /
  sum w_i^2 (h_i - mean)^2 (the delta-method variance of a self-normalised estimate,
  e.g. Elvira, Martino & Robert 2022), of the weighted-rank-normalised parameter and of
  its folded distance from the median, and never above Kish's;
* R-hat across the repeats, rank-normalised split R-hat on an equal-weight resample of
  each (as the nested sampler compares its runs);
* Monte Carlo errors from the spread over the repeats, sd / sqrt(repeats) of their
  medians, interval ends and log Z, never less than the estimate from the ESS (with two
  repeats the spread has one degree of freedom); for log Z also never less than its gap
  to the estimate from each round's own weights (``Repeat.log_evidence_by_rounds``).

Converged means k-hat <= 0.7, ESS >= the target for every free parameter and R-hat <= 1.01.
Otherwise, by default, the nested sampler runs instead, and its record says why
(``diagnostics.handover``).

The merged posterior gives each repeat the same total weight (each repeat's weights
normalised, divided by the repeats); the kept draws are an equal-weight resample, the
same number from each repeat.  log Z = log mean of the repeats' Z.

Randomness comes from numpy Generators seeded by (seed, stream, repeat) alone; the batch
kernel's threads do not change a result, so the draws do not depend on ``workers``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from crashrecon.identify.checkpoint import Checkpoint
from crashrecon.identify.ported.diagnostics import rhat_rank
from crashrecon.identify.posterior.importance import modes
from crashrecon.identify.posterior.importance.mixture import DF, Mixture, fit_mixture, widen
from crashrecon.identify.posterior.importance.psis import psis
from crashrecon.identify.posterior.likelihood import (
    BLOB_WIDTH,
    BoxTransform,
    Evaluation,
    PosteriorError,
    RestLikelihood,
    sampling_space,
)
from crashrecon.identify.posterior.mc_error import Replicates, weighted_quantiles
from crashrecon.identify.posterior.options import ImportanceOptions, NestedOptions
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.posterior.result import R_HAT_MAX, Convergence, Posterior
from crashrecon.sim.batch import kernel_threads, set_kernel_threads
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import Scenario
from scipy.special import logsumexp, ndtri
from scipy.stats import qmc

# What the sampler does beyond its options (stored results of another revision are refused).
# 2: quarter-size rounds while annealing, a crash budget, df 5, FIT_ESS 30; 3: budget 50,000;
# 4: the first proposal on the modes Nelder-Mead finds (modes.py), EM started from the last
IMPORTANCE_REVISION = 4
KHAT_MAX = 0.7  # Vehtari et al. 2024: above it the estimate is not to be trusted
# [-] Kish size of the annealed weights a mixture is fitted to: 30, not 100, takes larger
# annealing steps (JARI 1 twin 0: converged after 26,600 crashes, against not at 27,100)
FIT_ESS = 30.0
RHAT_DRAWS = 1000  # equal-weight resample of each repeat for R-hat
QUANTILE_EDGE = 1e-9  # Sobol' quantiles kept this far inside (0, 1): finite logits
# The full check (PSIS, every parameter's ESS, R-hat) costs up to a second of a large sample;
# it runs only once the raw weights' Kish size, which bounds every ESS, reaches this share
# of the target (smoothing raises it a little), and after the last round.
CHECK_FROM = 0.8

Evaluate = Callable[[np.ndarray], Evaluation]
DEFAULT_OPTIONS = ImportanceOptions()


@dataclass
class Repeat:
    """One independent run: every draw so far, its target density and its proposals."""

    u: np.ndarray  # (N, d)
    log_target: np.ndarray  # (N,) log prior(theta(u)) + log Jacobian + log L; -inf rejected
    log_prior_u: np.ndarray  # (N,) log prior + log Jacobian: the Sobol' pass's density
    blobs: np.ndarray  # (N, BLOB_WIDTH)
    log_q: np.ndarray  # (N, T) log density of every draw under every proposal t
    sizes: list[int]  # draws of each proposal
    mixtures: list[Mixture] = field(default_factory=list)  # proposals 1..T-1 (0 is the prior)

    def log_weights(self) -> np.ndarray:
        """Deterministic-mixture log weights of every draw so far."""
        sizes = np.asarray(self.sizes, float)
        log_mix = logsumexp(self.log_q + np.log(sizes / sizes.sum()), axis=1)
        with np.errstate(invalid="ignore"):
            return np.where(np.isfinite(self.log_target), self.log_target - log_mix, -np.inf)

    def log_evidence(self) -> tuple[float, float]:
        """log Z (the mean deterministic-mixture weight) and its delta-method standard error."""
        lw = self.log_weights()
        n = lw.size
        log_z = float(logsumexp(lw) - math.log(n))
        if not np.isfinite(log_z):
            return log_z, float("inf")
        ratio = np.exp(lw - log_z)  # w / mean w
        return log_z, float(math.sqrt(np.sum((ratio - 1.0) ** 2)) / n)

    def log_evidence_by_rounds(self) -> float:
        """log Z from each round's own weights pi / q_t, combined: the check of the above.

        The deterministic-mixture weights recycle every draw against proposals fitted to
        it, which can bias their mean low (on the closed-form box of tests/test_importance.py,
        by about two of its within-repeat standard errors).  A round's plain weights, q_t
        fixed before its draws, are unbiased for Z but noisier; the rounds' estimates are
        combined with weights Z_t^2 / Var(Z_t) (each round's effective size).
        """
        logs, sizes = [], []
        start = 0
        for t, size in enumerate(self.sizes):
            lw = self.log_target[start:start + size] - self.log_q[start:start + size, t]
            start += size
            finite = lw[np.isfinite(lw)]
            if finite.size == 0:
                continue
            w = np.exp(finite - finite.max())
            logs.append(float(logsumexp(lw) - math.log(size)))
            sizes.append(float(w.sum() ** 2 / np.sum(w * w)))
        if not logs:
            return float("-inf")
        lam = np.array(sizes) / np.sum(sizes)
        return float(logsumexp(np.array(logs), b=lam))


@dataclass(frozen=True)
class ImportanceCheck:
    """The merged repeats' diagnostics after a round."""

    convergence: Convergence
    khat: float  # the largest of the repeats' and the merged weights'
    khat_repeats: list[float]
    khat_merged: float
    ess_kish: float
    log_evidence: float
    log_evidence_error: float
    log_evidence_repeats: list[float]
    log_evidence_by_rounds: float
    smoothed: list[np.ndarray]  # per repeat: normalised smoothed weights (sum 1)
    target_ess: float
    replicates: Replicates  # the repeats, for the Monte Carlo errors (mc_error.py)

    @property
    def converged(self) -> bool:
        conv = self.convergence
        r_hat = conv.r_hat_max if len(self.khat_repeats) > 1 else float("nan")
        return bool(self.khat <= KHAT_MAX and conv.ess_min >= self.target_ess
                    and r_hat <= R_HAT_MAX)  # fmt: skip

    def reason(self) -> str:
        """Why not converged, in words ("" when converged)."""
        conv = self.convergence
        why = []
        if not self.khat <= KHAT_MAX:
            why.append(f"Pareto k-hat {self.khat:.2f} > {KHAT_MAX}")
        if not conv.ess_min >= self.target_ess:
            worst = min(conv.ess, key=lambda name: conv.ess[name])
            why.append(f"ESS {conv.ess_min:.0f} of {worst} < {self.target_ess:.0f}")
        if len(self.khat_repeats) < 2:
            why.append("one repeat: R-hat cannot compare repeats")
        elif not conv.r_hat_max <= R_HAT_MAX:
            worst = max(conv.r_hat, key=lambda name: conv.r_hat[name])
            why.append(f"R-hat {conv.r_hat_max:.3f} of {worst} > {R_HAT_MAX} across the repeats")
        return "; ".join(why)


@dataclass
class ImportancePosterior(Posterior):
    """The importance sampler's ``Posterior``: also each repeat's weighted draws."""

    repeat_rows: list[np.ndarray] = field(default_factory=list)  # per repeat (N_j, 13)
    repeat_weights: list[np.ndarray] = field(default_factory=list)  # per repeat, sum 1


def sample_importance(
    scenario: Scenario,
    options: ImportanceOptions = DEFAULT_OPTIONS,
    *,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    progress: Callable[[str, int, int], None] = lambda stage, done, total: None,
    checkpoint: Checkpoint | None = None,
) -> Posterior:
    """Sample p(theta | rest) of ``scenario``; hand over to the nested sampler if not converged.

    ``options.workers`` threads run the batch kernel (the draws do not depend on it).  The
    importance stage takes seconds and is not checkpointed; a handover's nested runs are.
    """
    started = time.perf_counter()
    space, prior, uncertainty = sampling_space(
        scenario, bounds, max(options.start_points, 2), "{count} start points for {d} free "
        "parameters: at least {need}")  # fmt: skip
    likelihood = RestLikelihood(scenario, uncertainty)
    previous = kernel_threads()
    set_kernel_threads(options.workers)
    try:
        posterior = importance_sample(likelihood.evaluate, prior, options,
                                      should_stop=should_stop, progress=progress)  # fmt: skip
    finally:
        set_kernel_threads(previous)
    posterior.uncertainty = uncertainty
    posterior.wall_s = time.perf_counter() - started
    record = posterior.sampler_record or {}
    if record.get("converged") or posterior.partial or not options.handover:
        return posterior
    return hand_over(scenario, options, posterior, bounds=bounds, should_stop=should_stop,
                     progress=progress, checkpoint=checkpoint, started=started)  # fmt: skip


def hand_over(scenario: Scenario, options: ImportanceOptions, importance: Posterior, *,
              bounds, should_stop, progress, checkpoint, started: float) -> Posterior:  # fmt: skip
    """The nested sampler's posterior, its record saying why and what importance found."""
    from crashrecon.identify.posterior.nested import sample_nested  # loads dynesty

    nested_options = NestedOptions(draws=options.draws, seed=options.seed,
                                   workers=options.workers, target_ess=options.target_ess)
    posterior = sample_nested(scenario, nested_options, bounds=bounds, should_stop=should_stop,
                              progress=progress, checkpoint=checkpoint)  # fmt: skip
    record = dict(posterior.sampler_record or {})
    own = importance.sampler_record or {}
    posterior.evaluations += importance.evaluations
    record["evaluations"] = posterior.evaluations
    record["evaluations_nested"] = posterior.evaluations - importance.evaluations
    record["handover"] = {"reason": own.get("reason") or "not converged", "from": "importance",
                          "importance": own}  # fmt: skip
    record["khat"] = None  # the draws are the nested sampler's: the importance stage's is above
    posterior.sampler_record = record
    posterior.wall_s = time.perf_counter() - started
    return posterior


def importance_sample(evaluate: Evaluate, prior: JointPrior, options: ImportanceOptions, *,
                      should_stop: Callable[[], bool] = lambda: False,
                      progress: Callable[[str, int, int], None] = lambda s, d, t: None,
                      ) -> ImportancePosterior:  # fmt: skip
    """The importance stage alone, on any ``evaluate(rows) -> Evaluation`` (tests pass fakes)."""
    if options.repeats < 1 or options.start_points < 2 or options.round_size < 1:
        raise PosteriorError("the importance sampler needs repeats >= 1, start_points >= 2 and "
                             "round_size >= 1")  # fmt: skip
    space = prior.space
    transform = BoxTransform(space)
    rngs = [np.random.default_rng([options.seed, 31, j]) for j in range(options.repeats)]
    progress("importance rounds", 0, options.max_rounds)
    repeats = _start(evaluate, prior, transform, options)
    evaluations = sum(r.u.shape[0] for r in repeats)
    first, mode_search = _mode_proposals(evaluate, prior, transform, repeats)
    evaluations += mode_search["evaluations"]
    check = _check(repeats, transform, options, 0)
    rounds, partial = 0, False
    annealing = False  # the first round draws from the modes' Laplace mixtures, full size
    while (rounds < options.max_rounds and not check.converged
           and evaluations + options.repeats * _round_size(options, annealing)
           <= options.max_evaluations):  # fmt: skip
        if should_stop():
            partial = True
            break
        if rounds == 0:
            mixtures = first
        else:
            fits = [_fit_sample(repeat) for repeat in repeats]
            annealing = any(beta < 1.0 for _, _, beta in fits)
            mixtures = [widen(fit_mixture(u_fit, w_fit, options.components, rng,
                                          centres=repeat.mixtures[-1].means))
                        for (u_fit, w_fit, _), rng, repeat in zip(fits, rngs, repeats,
                                                                  strict=True)]  # fmt: skip
        size = _round_size(options, annealing)
        proposals = [(mixture, mixture.draw(rng, size))
                     for mixture, rng in zip(mixtures, rngs, strict=True)]  # fmt: skip
        u_new = np.vstack([u for _, u in proposals])
        log_prior_u, log_l, blobs = _evaluate(evaluate, prior, transform, u_new)  # one batch
        evaluations += u_new.shape[0]
        for j, (repeat, (mixture, u)) in enumerate(zip(repeats, proposals, strict=True)):
            part = slice(j * size, (j + 1) * size)
            _add_round(repeat, mixture, u, log_prior_u[part], log_l[part], blobs[part])
        rounds += 1
        last = (rounds == options.max_rounds or evaluations + options.repeats
                * _round_size(options, False) > options.max_evaluations)  # fmt: skip
        if last or _raw_kish(repeats) >= CHECK_FROM * options.target_ess:
            check = _check(repeats, transform, options, rounds)
        progress("importance rounds", rounds, options.max_rounds)

    posterior = ImportancePosterior(options=options, space=space, prior=prior,
                                    uncertainty=None,  # type: ignore[arg-type]
                                    chain=None, convergence=check.convergence, start=None,
                                    evaluations=evaluations, wall_s=0.0, partial=partial)
    _keep_draws(posterior, repeats, check, transform, options)
    posterior.sampler_record = importance_diagnostics(posterior, repeats, check, rounds)
    posterior.sampler_record["mode_search"] = mode_search
    return posterior


def _round_size(options: ImportanceOptions, annealing: bool) -> int:
    """Proposals per repeat in a round: a quarter of round_size while annealing.

    While the sample is too poor for a fit to the posterior itself (beta < 1), each
    round's proposal aims at a flattened posterior, and a small round is enough to take
    the next step; the full rounds are spent once the proposals aim at the posterior."""
    return options.round_size if not annealing else max(1, options.round_size // 4)


def _start(evaluate: Evaluate, prior: JointPrior, transform: BoxTransform,
           options: ImportanceOptions) -> list[Repeat]:  # fmt: skip
    """Each repeat's own scrambled Sobol' pass over the prior, all in one batch."""
    d = prior.space.dimension
    quantiles = []
    for j in range(options.repeats):
        sobol = qmc.Sobol(d, scramble=True, rng=np.random.default_rng([options.seed, 30, j]))
        points = sobol.random_base2(int(math.ceil(math.log2(options.start_points))))
        quantiles.append(np.clip(points[: options.start_points], QUANTILE_EDGE,
                                 1.0 - QUANTILE_EDGE))  # fmt: skip
    rows = prior.rows_from_quantiles(np.vstack(quantiles))
    u_all = transform.unbounded(rows)
    log_prior_u, log_l, blobs = _evaluate(evaluate, prior, transform, u_all)
    n = options.start_points
    # every repeat needs a point of its own to search for the modes from (modes.pick_starts)
    if not all(np.isfinite(log_l[j * n:(j + 1) * n]).any() for j in range(options.repeats)):
        raise PosteriorError(f"none of {n} points of the prior (a repeat's Sobol' pass) is "
                             "physically consistent: widen the bounds or check the scenario "
                             "(approach at O, rest reachable)")  # fmt: skip
    repeats = []
    for j in range(options.repeats):
        part = slice(j * n, (j + 1) * n)
        repeats.append(Repeat(u=u_all[part], log_target=log_prior_u[part] + log_l[part],
                              log_prior_u=log_prior_u[part], blobs=blobs[part],
                              log_q=log_prior_u[part][:, None], sizes=[n]))  # fmt: skip
    return repeats


def _mode_proposals(evaluate: Evaluate, prior: JointPrior, transform: BoxTransform,
                    repeats: list[Repeat]) -> tuple[list[Mixture], dict[str, Any]]:  # fmt: skip
    """Each repeat's first proposal, a Laplace mixture on the modes its own searches found
    from its own prior pass (``modes``), and what the searches did (their crashes)."""

    def log_target(u: np.ndarray) -> np.ndarray:
        log_prior_u, log_l, _ = _evaluate(evaluate, prior, transform, u)
        return log_prior_u + log_l

    picked = [modes.pick_starts(r.u, r.log_target) for r in repeats]
    ends, used, calls = modes.search(log_target, [p[0] for p in picked], [p[1] for p in picked])
    mixtures, found_per_repeat = [], []
    for repeat_ends, (_, spread) in zip(ends, picked, strict=True):
        found, cost = modes.find_modes(log_target, repeat_ends, spread)
        used += cost
        calls += len(found)
        found_per_repeat.append(len(found))
        mixtures.append(modes.laplace_mixture(found))
    record = {"searches_per_repeat": modes.SEARCHES,
              "evaluations_per_search": modes.SEARCH_EVALUATIONS,
              "modes_per_repeat": found_per_repeat, "evaluations": used, "calls": calls}
    return mixtures, record


def _evaluate(evaluate: Evaluate, prior: JointPrior, transform: BoxTransform,
              u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """log prior + log Jacobian, log L and the blobs of points ``u``: one call of ``evaluate``."""
    rows = transform.rows(u)
    log_prior_u = prior.log_pdf(rows) + transform.log_jacobian(u)
    fit = evaluate(rows)
    blobs = np.column_stack([fit.errors, fit.log_likelihood, fit.cost])
    log_l = np.where(np.isfinite(log_prior_u), fit.log_likelihood, -np.inf)
    return log_prior_u, log_l, blobs


def _add_round(repeat: Repeat, mixture: Mixture, u: np.ndarray, log_prior_u: np.ndarray,
               log_l: np.ndarray, blobs: np.ndarray) -> None:  # fmt: skip
    """Append a round's draws and its proposal; every density filled in both ways."""
    old_under_new = mixture.log_pdf(repeat.u)
    new_under_old = [log_prior_u] + [m.log_pdf(u) for m in repeat.mixtures]
    new_under_new = mixture.log_pdf(u)
    top = np.column_stack([repeat.log_q, old_under_new])
    bottom = np.column_stack([*new_under_old, new_under_new])
    repeat.log_q = np.vstack([top, bottom])
    repeat.u = np.vstack([repeat.u, u])
    repeat.log_target = np.concatenate([repeat.log_target, log_prior_u + log_l])
    repeat.log_prior_u = np.concatenate([repeat.log_prior_u, log_prior_u])
    repeat.blobs = np.vstack([repeat.blobs, blobs])
    repeat.sizes.append(u.shape[0])
    repeat.mixtures.append(mixture)


def _fit_sample(repeat: Repeat) -> tuple[np.ndarray, np.ndarray, float]:
    """The points and annealed weights the next proposal is fitted to, and beta.

    The weights of prior x L^beta against the mixture of the proposals so far, beta in
    (0, 1] the largest whose Kish size reaches FIT_ESS (by bisection): while the sample
    is poor, the proposal aims at a flattened posterior that it can cover, and beta
    reaches 1 as the sample grows.
    """
    sizes = np.asarray(repeat.sizes, float)
    log_mix = logsumexp(repeat.log_q + np.log(sizes / sizes.sum()), axis=1)
    log_l = repeat.log_target - repeat.log_prior_u
    finite = np.flatnonzero(np.isfinite(repeat.log_target))
    base, log_l = repeat.log_prior_u[finite] - log_mix[finite], log_l[finite]
    wanted = min(FIT_ESS, finite.size)

    def weights(beta: float) -> np.ndarray:
        lw = base + beta * log_l
        return np.exp(lw - lw.max())

    def kish(w: np.ndarray) -> float:
        return float(w.sum() ** 2 / np.sum(w * w))

    if kish(weights(1.0)) >= wanted:
        return repeat.u[finite], weights(1.0), 1.0
    low, high = 0.0, 1.0
    for _ in range(40):
        middle = (low + high) / 2
        low, high = (middle, high) if kish(weights(middle)) >= wanted else (low, middle)
    return repeat.u[finite], weights(low), low


def _rank_normal(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Normal scores of the weighted ranks: Phi^-1 of each point's midpoint weighted CDF."""
    order = np.argsort(x, kind="stable")
    cdf = np.empty_like(w)
    cdf[order] = np.cumsum(w[order]) - 0.5 * w[order]
    return ndtri(np.clip(cdf / w.sum(), 1e-12, 1 - 1e-12))


def function_ess(h: np.ndarray, w: np.ndarray) -> float:
    """Var_w(h) / sum w^2 (h - mean)^2 for normalised weights w: the ESS of the mean of h."""
    mean = float(w @ h)
    spread = (h - mean) ** 2
    denominator = float(np.sum(w * w * spread))
    return float(w @ spread) / denominator if denominator > 0 else float("inf")


def _check(repeats: list[Repeat], transform: BoxTransform, options: ImportanceOptions,
           rounds: int) -> ImportanceCheck:  # fmt: skip
    """k-hat, Kish size, each parameter's ESS and R-hat, the Monte Carlo errors."""
    count = len(repeats)
    raw = [r.log_weights() for r in repeats]
    smoothed, khats = [], []
    for lw in raw:
        slw, k = psis(lw)
        smoothed.append(np.exp(slw))
        khats.append(k)
    # the merged weights: each repeat normalised and divided by the repeats
    merged_raw = np.concatenate([lw - logsumexp(lw) - math.log(count) for lw in raw])
    _, k_merged = psis(merged_raw)
    w = np.concatenate(smoothed) / count
    kish = float(1.0 / np.sum(w * w))
    rows = transform.rows(np.vstack([r.u for r in repeats]))
    sizes = [r.u.shape[0] for r in repeats]
    bounds = np.cumsum([0, *sizes])
    ess, r_hat = {}, {}
    resampled = [_resample(s, RHAT_DRAWS, np.random.default_rng([options.seed, 32, j, rounds]))
                 for j, s in enumerate(smoothed)]  # fmt: skip
    for i in transform.space.free:
        name = PARAMETER_NAMES[i]
        x = rows[:, i]
        live = w > 0
        xs, ws = x[live], w[live]
        z = _rank_normal(xs, ws)
        median = weighted_quantiles(xs, ws, [0.5])[0]
        folded = _rank_normal(np.abs(xs - median), ws)
        ess[name] = min(kish, function_ess(z, ws), function_ess(folded, ws))
        if count > 1:
            stacked = np.stack([x[bounds[j]:bounds[j + 1]][resampled[j]] for j in range(count)])
            r_hat[name] = rhat_rank(stacked)
        else:
            r_hat[name] = float("nan")
    replicates = Replicates.of_equal_shares(
        [rows[bounds[j]:bounds[j + 1]] for j in range(count)], smoothed,
        {i: ess[PARAMETER_NAMES[i]] for i in transform.space.free}, kept=options.draws)
    mcse = {PARAMETER_NAMES[i]: float(replicates.quantile_errors(i, [0.5])[0])
            for i in transform.space.free}
    evidence = [r.log_evidence() for r in repeats]
    log_zs = np.array([z for z, _ in evidence])
    log_z = float(logsumexp(log_zs) - math.log(count))
    within = math.sqrt(sum(e**2 * math.exp(2 * (z - log_z)) for z, e in evidence
                           if math.isfinite(z))) / count  # fmt: skip
    between = float(np.std(log_zs, ddof=1) / math.sqrt(count)) if count > 1 else 0.0
    by_rounds = float(logsumexp([r.log_evidence_by_rounds() for r in repeats]) - math.log(count))
    # the error: the largest of the within-repeat estimate, the spread over the repeats and
    # the gap to the unbiased (noisier) estimate from the rounds' own weights
    gap = abs(log_z - by_rounds) if math.isfinite(by_rounds) else float("inf")
    convergence = Convergence(burn_in=0, ess=ess, r_hat=r_hat, mc_se_median=mcse)
    return ImportanceCheck(convergence=convergence, khat=max([k_merged, *khats]),
                           khat_repeats=khats, khat_merged=k_merged, ess_kish=kish,
                           log_evidence=log_z, log_evidence_error=max(within, between, gap),
                           log_evidence_by_rounds=by_rounds,
                           log_evidence_repeats=[float(z) for z in log_zs], replicates=replicates,
                           smoothed=smoothed, target_ess=options.target_ess)  # fmt: skip


def _raw_kish(repeats: list[Repeat]) -> float:
    """Kish's size of the merged raw weights (each repeat normalised): the cheap check."""
    w = np.concatenate([np.exp(lw - logsumexp(lw)) for lw in (r.log_weights() for r in repeats)])
    return float(w.sum() ** 2 / np.sum(w * w))


def _resample(weights: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Systematic resampling: ``count`` indices with frequencies following ``weights``, shuffled."""
    cdf = np.cumsum(weights / weights.sum())
    cdf[-1] = 1.0
    positions = (np.arange(count) + rng.random()) / count
    index = np.searchsorted(cdf, positions, side="right")
    return rng.permutation(np.minimum(index, weights.size - 1))


def _keep_draws(posterior: ImportancePosterior, repeats: list[Repeat], check: ImportanceCheck,
                transform: BoxTransform, options: ImportanceOptions) -> None:  # fmt: skip
    """``draws`` rows, an equal-weight resample with the same share from every repeat."""
    count = len(repeats)
    share = [options.draws // count + (1 if j < options.draws % count else 0)
             for j in range(count)]  # fmt: skip
    rng = np.random.default_rng([options.seed, 33])
    rows, blobs = [], []
    for j, repeat in enumerate(repeats):
        index = _resample(check.smoothed[j], share[j], rng)
        rows.append(transform.rows(repeat.u[index]))
        blobs.append(repeat.blobs[index])
        posterior.repeat_rows.append(transform.rows(repeat.u))
        posterior.repeat_weights.append(check.smoothed[j])
    order = rng.permutation(options.draws)
    posterior.draws = np.vstack(rows)[order]
    posterior.draw_blobs = np.vstack(blobs).reshape(-1, BLOB_WIDTH)[order]
    posterior.mc_errors = check.replicates


def importance_diagnostics(posterior: ImportancePosterior, repeats: list[Repeat],
                           check: ImportanceCheck, rounds: int) -> dict[str, Any]:  # fmt: skip
    """What the importance stage did, for posterior.json's ``diagnostics``."""
    options = posterior.options
    assert isinstance(options, ImportanceOptions)
    conv = check.convergence
    converged = check.converged and not posterior.partial
    return {
        "sampler": f"adaptive importance sampling (deterministic-mixture AMIS) with Student-t "
                   f"mixtures of {options.components} components (df {DF:g}) on the unbounded "
                   f"coordinates, {options.repeats} independent repeats merged",  # fmt: skip
        "importance_revision": IMPORTANCE_REVISION,
        "repeats": len(repeats),
        "rounds": rounds,
        "start_points": options.start_points,
        "round_size": options.round_size,
        "components": options.components,
        "evaluations": posterior.evaluations,
        "evaluations_per_repeat": [int(r.u.shape[0]) for r in repeats],
        "kept_draws": int(posterior.draws.shape[0]),
        "khat": _finite(check.khat),
        "khat_repeats": [_finite(k) for k in check.khat_repeats],
        "khat_merged": _finite(check.khat_merged),
        "khat_max": KHAT_MAX,
        "ess_kish": check.ess_kish,
        "ess_min": conv.ess_min,
        "r_hat_max": conv.r_hat_max if len(repeats) > 1 else None,
        "log_evidence": _finite(check.log_evidence),
        "log_evidence_error": _finite(check.log_evidence_error),
        "log_evidence_repeats": [_finite(z) for z in check.log_evidence_repeats],
        "log_evidence_by_rounds": _finite(check.log_evidence_by_rounds),
        "target_ess": options.target_ess,
        "converged": converged,
        "reason": "" if converged else ("stopped" if posterior.partial else check.reason()),
        "proposal": repeats[0].mixtures[-1].to_dict() if repeats[0].mixtures else None,
        "rule": f"converged when the Pareto k-hat of the importance weights (each repeat's and "
                f"the merged) is <= {KHAT_MAX}, every free parameter's ESS (the smaller of the "
                "bulk and tail sizes of its self-normalised estimate, at most Kish's) >= the "
                f"target, and the rank-normalised split R-hat across the repeats <= {R_HAT_MAX}; "
                "rounds are added until then or max_rounds, and a posterior not converged is "
                "handed to the nested sampler (diagnostics.handover) unless --no-handover",
    }


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None
