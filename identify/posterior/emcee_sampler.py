"""The posterior by emcee's ensemble sampler (``--sampler emcee``).

* ``initial_walkers``: a scrambled Sobol' pass over the prior, and walkers
  drawn without replacement from it with tempered likelihood weights: spread
  over the whole admissible region, never started from one point.
* ``sample_emcee``: emcee's ensemble sampler with differential-evolution
  moves (80 % DE, 20 % DE snooker: ter Braak & Vrugt 2008; these mix across
  separate modes, which the default stretch move does poorly here), in blocks
  of steps until every free parameter reaches the target ESS with R-hat <=
  1.01, or the step budget runs out.  The first quarter of the chain is
  warm-up and discarded (``WARM_UP_FRACTION``).  During the warm-up a walker
  stranded far below the rest of the ensemble is moved next to another walker
  (``stranded_walkers``); the kept draws start after the last such move.
* ``emcee_diagnostics``: what the run did, for posterior.json's ``diagnostics``.

Randomness comes from the seed alone (the Sobol' scramble, the walker choice,
emcee's generator), and every row's likelihood is a pure function of the row,
so the same seed gives the same draws whatever the number of workers.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import emcee
import numpy as np
from crashrecon.identify.checkpoint import Checkpoint, NoCheckpoint
from crashrecon.identify.ported.diagnostics import ess_bulk, mcse_median, rhat_rank
from crashrecon.identify.posterior.likelihood import (
    BLOB_WIDTH,
    BoxTransform,
    LogPosterior,
    PosteriorError,
    RestLikelihood,
    sampling_space,
)
from crashrecon.identify.posterior.mc_error import ChainErrors
from crashrecon.identify.posterior.options import EmceeOptions
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.posterior.result import ESS_MIN, R_HAT_MAX, Convergence, Posterior
from crashrecon.identify.search.evidence import ADMISSIBLE_COST
from crashrecon.sim.batch import kernel_threads, set_kernel_threads
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import Scenario
from scipy.stats import qmc

SAMPLER = "emcee"
# What the sampler does beyond its options, numbered so that stored results (a posterior's
# checkpoint, the calibration's twins) made by another revision are refused on resume:
# 1 = DE 80 % + snooker 20 %, warm-up a quarter; 2 = 1 with stranded walkers moved in the warm-up.
SAMPLER_REVISION = 2
# The warm-up discarded from the start of the chain.  The walkers start in the typical set
# (a tempered Sobol' pass), so the transient is short: a quarter is enough if the R-hat over
# the last three quarters stays below the one over the last half, which a transient left in
# the kept part would reverse (checked on JARI 1: docs/performance.md, "Where the figures in
# the code went").  BDA3's rule, a half, is safe but doubles the cost of the convergence rule.
WARM_UP_FRACTION = 0.25
# The whole chain is saved at most this often (and when sampling ends): a long chain is tens
# of megabytes, and writing it after every block would cost a noticeable share of the run.
# A resume continues from the last save exactly as the run would have (the generator's
# state is saved with the chain), so only the time since then is lost.
CHECKPOINT_EVERY_S = 20.0
# Stranded walkers.  An ensemble walker that reaches a secondary mode of far lower density
# from its start may stay there for thousands of steps: the differential-evolution moves
# scale with the spread of the other walkers, so no single proposal carries it back, and
# R-hat (rightly) stays high (seen on calibration twins: docs/calibration_emcee.md,
# "Stranded walkers").  Such a walker is a left-over of the start, not a sample: during the
# warm-up it is moved next to a walker of the bulk (Hogg & Foreman-Mackey 2018, "Data analysis
# recipes: using Markov chain Monte Carlo", sec. 8), and the warm-up then lasts at least to
# the last move, so no kept draw comes from before it.  A walker is stranded when over the
# last STRANDED_WINDOW steps its median log-density lies more than d / 2 below the median
# walker's (d / 2 is how far the typical set of a d-dimensional posterior lies below its
# peak) and even its best value stays below that median.  Checked after each block from
# STRANDED_FROM steps (the start's own transient has passed by then) to the first quarter
# of the step budget.  A run in which no walker is stranded keeps revision 1's chain.
STRANDED_WINDOW = 200  # [steps]
STRANDED_FROM = 1000  # [steps]
STRANDED_JITTER = 1e-3  # [-] of the bulk's sd: how far from its new neighbour a moved walker lands
QUANTILE_EDGE = 1e-9  # Sobol' quantiles kept this far inside (0, 1): finite logits


@dataclass(frozen=True)
class InitialWalkers:
    u: np.ndarray  # (W, d) unbounded coordinates
    sobol_evaluations: int
    temperature: float  # of the weights the walkers were drawn with
    admissible_in_pass: int  # Sobol' points with cost <= 1

    def to_saved(self) -> dict[str, np.ndarray]:
        return {"u": self.u, "sobol_evaluations": np.array(self.sobol_evaluations),
                "temperature": np.array(self.temperature),
                "admissible_in_pass": np.array(self.admissible_in_pass)}

    @classmethod
    def from_saved(cls, saved: Mapping[str, np.ndarray] | None) -> InitialWalkers | None:
        if saved is None:
            return None
        return cls(u=np.asarray(saved["u"], float),
                   sobol_evaluations=int(saved["sobol_evaluations"]),
                   temperature=float(saved["temperature"]),
                   admissible_in_pass=int(saved["admissible_in_pass"]))


def initial_walkers(likelihood: RestLikelihood, prior: JointPrior, transform: BoxTransform,
                    options: EmceeOptions,
                    seed_rows: np.ndarray | None = None) -> InitialWalkers:
    """Walkers spread over the region the evidence allows, drawn from a Sobol' pass.

    The pass follows the prior (inverse-CDF of scrambled Sobol' points), so the
    likelihood alone weights its points.  Weights exp(log L / T) with T chosen
    so that their effective number is twice the walkers: wide enough to cover
    every region that fits, narrow enough to start near the posterior.
    ``seed_rows`` (a previous identification's answers) join the pass.
    """
    space = prior.space
    rng = np.random.default_rng([options.seed, 1])
    sobol = qmc.Sobol(space.dimension, scramble=True, rng=np.random.default_rng([options.seed, 0]))
    quantiles = np.clip(sobol.random_base2(int(math.log2(options.sobol_points))),
                        QUANTILE_EDGE, 1.0 - QUANTILE_EDGE)
    rows = prior.rows_from_quantiles(quantiles)
    if seed_rows is not None and len(seed_rows):
        inside = np.all((seed_rows > space.low) & (seed_rows < space.high) | (space.low
                        == space.high), axis=1)
        rows = np.vstack([rows, seed_rows[inside]])
    fit = likelihood.evaluate(rows)
    log_l = fit.log_likelihood
    usable = np.flatnonzero(np.isfinite(log_l))
    if usable.size < options.walkers:
        raise PosteriorError(
            f"only {usable.size} of {rows.shape[0]} points of the prior are physically "
            f"consistent; {options.walkers} walkers need as many: widen the bounds or check the "
            "scenario (approach at O, rest reachable)"
        )
    temperature = _temperature(log_l[usable], 2 * options.walkers)
    weights = np.exp((log_l[usable] - log_l[usable].max()) / temperature)
    chosen = rng.choice(usable, options.walkers, replace=False, p=weights / weights.sum())
    chosen.sort()  # the order of the walkers follows the pass, not the draw
    return InitialWalkers(u=transform.unbounded(rows[chosen]), sobol_evaluations=rows.shape[0],
                          temperature=temperature,
                          admissible_in_pass=int(np.sum(fit.cost <= ADMISSIBLE_COST)))


def _temperature(log_l: np.ndarray, wanted: float) -> float:
    """The smallest T (>= 1, by factors of 1.25) whose weights exp(log L / T) have Kish
    effective size >= ``wanted``."""
    temperature = 1.0
    while True:
        w = np.exp((log_l - log_l.max()) / temperature)
        if w.sum() ** 2 / np.sum(w * w) >= min(wanted, log_l.size) or temperature > 1e12:
            return temperature
        temperature *= 1.25


@dataclass
class Chain:
    """The whole chain so far: (steps, walkers, d) positions, log-probabilities and blobs."""

    u: np.ndarray
    log_prob: np.ndarray
    blobs: np.ndarray
    accepted: np.ndarray  # (walkers,) accepted proposals
    # (k, 2) rows (step, walker): stranded walkers moved next to another walker after that step
    moved: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))

    @property
    def steps(self) -> int:
        return int(self.u.shape[0])

    @property
    def warm_up(self) -> int:
        """Steps discarded from the start: a quarter, and at least up to the last move."""
        last_move = int(self.moved[:, 0].max()) if len(self.moved) else 0
        return max(int(self.steps * WARM_UP_FRACTION), last_move)

    def extend(self, sampler: emcee.EnsembleSampler) -> None:
        self.u = np.concatenate([self.u, sampler.get_chain()])
        self.log_prob = np.concatenate([self.log_prob, sampler.get_log_prob()])
        self.blobs = np.concatenate([self.blobs, sampler.get_blobs()])
        self.accepted = self.accepted + sampler.backend.accepted

    def to_saved(self, state: emcee.State) -> dict[str, np.ndarray]:
        name, keys, pos, has_gauss, gauss = state.random_state
        return {"u": self.u, "log_prob": self.log_prob, "blobs": self.blobs,
                "accepted": self.accepted, "moved": self.moved, "state_coords": state.coords,
                "state_log_prob": state.log_prob, "state_blobs": state.blobs,
                "rng_name": np.array(name), "rng_keys": keys, "rng_pos": np.array(pos),
                "rng_has_gauss": np.array(has_gauss), "rng_gauss": np.array(gauss)}

    @classmethod
    def from_saved(cls, saved: Mapping[str, np.ndarray]) -> tuple[Chain, emcee.State]:
        random_state = (str(saved["rng_name"]), saved["rng_keys"], int(saved["rng_pos"]),
                        int(saved["rng_has_gauss"]), float(saved["rng_gauss"]))
        state = emcee.State(saved["state_coords"], log_prob=saved["state_log_prob"],
                            blobs=saved["state_blobs"], random_state=random_state)
        chain = cls(u=saved["u"], log_prob=saved["log_prob"], blobs=saved["blobs"],
                    accepted=saved["accepted"],
                    moved=np.asarray(saved.get("moved", np.zeros((0, 2))),
                                     dtype=np.int64).reshape(-1, 2))
        return chain, state


def stranded_walkers(log_prob: np.ndarray, dimension: int) -> np.ndarray:
    """Walkers stranded over a (steps, walkers) window of log-densities (see STRANDED_WINDOW)."""
    medians = np.median(log_prob, axis=0)
    centre = np.median(medians)
    return np.flatnonzero((medians < centre - dimension / 2) & (log_prob.max(axis=0) < centre))


def move_stranded_walkers(chain: Chain, state: emcee.State, seed: int,
                          log_posterior: Callable[[np.ndarray], list]) -> emcee.State:
    """``state`` with each stranded walker moved next to a walker of the bulk, drawn at random.

    Next to, not onto: two walkers at one point would make the snooker move's direction
    0 / 0.  The offset is STRANDED_JITTER of the bulk's spread in each coordinate, and the
    moved walkers' log-densities are evaluated there.  The draws depend on the seed and the
    step alone, so a resumed run moves the same walkers to the same points.
    """
    stranded = stranded_walkers(chain.log_prob[-STRANDED_WINDOW:], chain.u.shape[2])
    if stranded.size == 0:
        return state
    bulk = np.setdiff1d(np.arange(chain.u.shape[1]), stranded)
    rng = np.random.default_rng([seed, 3, chain.steps])
    donors = rng.choice(bulk, stranded.size)
    spread = np.std(state.coords[bulk], axis=0)
    offsets = STRANDED_JITTER * spread * rng.normal(size=(donors.size, spread.size))
    moved_to = state.coords[donors] + offsets
    evaluated = log_posterior(moved_to)
    new_log_prob = np.array([value for value, _ in evaluated])
    new_blobs = np.array([blob for _, blob in evaluated])
    usable = np.isfinite(new_log_prob)  # (a point next to a finite one is, but never assume)
    stranded = stranded[usable]
    coords, log_prob, blobs = state.coords.copy(), state.log_prob.copy(), state.blobs.copy()
    coords[stranded] = moved_to[usable]
    log_prob[stranded], blobs[stranded] = new_log_prob[usable], new_blobs[usable]
    moved = np.column_stack([np.full(stranded.size, chain.steps), stranded])
    chain.moved = np.vstack([chain.moved, moved]).astype(np.int64)
    return emcee.State(coords, log_prob=log_prob, blobs=blobs, random_state=state.random_state)


def check_convergence(chain: Chain, transform: BoxTransform) -> Convergence:
    """Diagnostics of every free parameter over the chain after its warm-up.

    Computed on the parameters themselves (not the unbounded coordinates): the
    rank-based diagnostics do not change under a monotone map, except the
    median's Monte Carlo error, which must be in the parameter's units.
    """
    burn_in = chain.warm_up
    kept = chain.u[burn_in:]
    rows = transform.rows(kept.reshape(-1, kept.shape[2])).reshape(kept.shape[0], kept.shape[1],
                                                                   -1)
    ess, r_hat, mcse = {}, {}, {}
    for i in transform.space.free:
        name = PARAMETER_NAMES[i]
        walkers_as_chains = rows[:, :, i].T  # (walkers, steps)
        ess[name] = ess_bulk(walkers_as_chains)
        r_hat[name] = rhat_rank(walkers_as_chains)
        mcse[name] = mcse_median(walkers_as_chains)
    return Convergence(burn_in, ess, r_hat, mcse)


def chain_errors(chain: Chain, transform: BoxTransform) -> ChainErrors:
    """The chain after its warm-up as parameters, walkers as chains (mc_error.ChainErrors)."""
    kept = chain.u[chain.warm_up:]
    rows = transform.rows(kept.reshape(-1, kept.shape[2])).reshape(kept.shape[0], kept.shape[1],
                                                                   -1)
    return ChainErrors(rows.transpose(1, 0, 2))


def _new_sampler(log_posterior: LogPosterior, options: EmceeOptions,
                 dimension: int) -> emcee.EnsembleSampler:
    moves = [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]
    return emcee.EnsembleSampler(options.walkers, dimension, log_posterior, moves=moves,
                                 vectorize=True)


def sample_emcee(
    scenario: Scenario,
    options: EmceeOptions = EmceeOptions(),
    *,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    seed_rows: np.ndarray | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    progress: Callable[[str, int, int], None] = lambda stage, done, total: None,
    checkpoint: Checkpoint | None = None,
) -> Posterior:
    """Sample p(theta | rest) of ``scenario`` until converged or out of steps.

    ``options.workers`` threads run the batch kernel for this call (the draws do
    not depend on it); the process's setting is restored afterwards.
    """
    previous = kernel_threads()
    set_kernel_threads(options.workers)
    try:
        return _sample(scenario, options, bounds=bounds, seed_rows=seed_rows,
                       should_stop=should_stop, progress=progress, checkpoint=checkpoint)
    finally:
        set_kernel_threads(previous)


def _sample(scenario: Scenario, options: EmceeOptions, *, bounds, seed_rows, should_stop,
            progress, checkpoint) -> Posterior:
    started = time.perf_counter()
    checkpoint = checkpoint or NoCheckpoint()
    space, prior, uncertainty = sampling_space(
        scenario, bounds, options.walkers,
        "{count} walkers for {d} free parameters: an ensemble sampler needs at least {need}")
    likelihood = RestLikelihood(scenario, uncertainty)
    transform = BoxTransform(space)
    log_posterior = LogPosterior(likelihood, prior, transform)
    sampler = _new_sampler(log_posterior, options, space.dimension)

    progress("start", 0, options.sobol_points)
    start = InitialWalkers.from_saved(checkpoint.load("posterior-start"))
    if start is None:  # a resume takes the start it was made from (the Sobol' pass is long)
        start = initial_walkers(likelihood, prior, transform, options, seed_rows)
        checkpoint.save("posterior-start", start.to_saved())
    saved = checkpoint.load("posterior-chain")
    if saved is not None:
        chain, state = Chain.from_saved(saved)
    else:
        dimension = space.dimension
        chain = Chain(u=np.zeros((0, options.walkers, dimension)),
                      log_prob=np.zeros((0, options.walkers)),
                      blobs=np.zeros((0, options.walkers, BLOB_WIDTH)),
                      accepted=np.zeros(options.walkers))
        # emcee's own generator (numpy's legacy RandomState), seeded: the seed alone decides
        sampler.random_state = np.random.RandomState(options.seed).get_state()
        state = emcee.State(start.u, random_state=sampler.random_state)
    progress("start", options.sobol_points, options.sobol_points)

    stopping = StoppingRule(transform, options)
    partial, saved_steps, saved_at = False, chain.steps, time.perf_counter()
    while chain.steps < options.max_steps and not stopping.done(chain):
        if should_stop():
            partial = True
            break
        steps = min(options.block, options.max_steps - chain.steps)
        state = sampler.run_mcmc(state, steps, progress=False)
        chain.extend(sampler)
        sampler.reset()
        if STRANDED_FROM <= chain.steps <= options.max_steps * WARM_UP_FRACTION:
            state = move_stranded_walkers(chain, state, options.seed, log_posterior)
        if time.perf_counter() - saved_at >= CHECKPOINT_EVERY_S:
            checkpoint.save("posterior-chain", chain.to_saved(state))
            saved_steps, saved_at = chain.steps, time.perf_counter()
        progress("sampling", chain.steps, options.max_steps)
    if chain.steps > saved_steps:  # stopped, out of steps or converged: the chain as it ends
        checkpoint.save("posterior-chain", chain.to_saved(state))
    convergence = check_convergence(chain, transform) if chain.steps >= 8 else None

    posterior = Posterior(options=options, space=space, prior=prior,
                          uncertainty=uncertainty, chain=chain, convergence=convergence,
                          start=start,
                          evaluations=start.sobol_evaluations + log_posterior.evaluations,
                          wall_s=0.0, partial=partial,
                          mc_errors=chain_errors(chain, transform) if convergence else None)
    keep_draws(posterior, transform)
    posterior.sampler_record = emcee_diagnostics(posterior)
    posterior.wall_s = time.perf_counter() - started
    return posterior


class StoppingRule:
    """Converged (R-hat and ESS of every free parameter) and at the target ESS?

    The same decision as a full ``check_convergence`` after every block, for
    less: the diagnostics of a long chain cost more as it grows, parameter by parameter,
    and while any R-hat is above 1.01 nothing else matters.  So the parameter that failed
    last is tried first, and the first failure ends the check.
    """

    def __init__(self, transform: BoxTransform, options: EmceeOptions) -> None:
        self.transform, self.options = transform, options
        self.order = list(range(transform.space.dimension))  # columns of the coordinates

    def done(self, chain: Chain) -> bool:
        if chain.steps < 8:
            return False
        kept = chain.u[chain.warm_up :]
        for k, j in enumerate(self.order):
            column = self.transform.parameter(kept[:, :, j], j)  # (steps, walkers)
            if not rhat_rank(column.T) <= R_HAT_MAX:  # NaN fails too
                self.order.insert(0, self.order.pop(k))
                return False
        convergence = check_convergence(chain, self.transform)
        return convergence.converged and convergence.ess_min >= self.options.target_ess


def keep_draws(posterior: Posterior, transform: BoxTransform) -> None:
    """The post-warm-up chain, flattened step by step and thinned to about ``draws`` rows."""
    chain = posterior.chain
    assert chain is not None
    burn_in = chain.warm_up
    u = chain.u[burn_in:].reshape(-1, chain.u.shape[2])
    blobs = chain.blobs[burn_in:].reshape(-1, BLOB_WIDTH)
    thin = max(1, u.shape[0] // max(posterior.options.draws, 1))
    posterior.thin = thin
    posterior.draws = transform.rows(u[::thin][: posterior.options.draws])
    posterior.draw_blobs = blobs[::thin][: posterior.options.draws]


def emcee_diagnostics(posterior: Posterior) -> dict[str, Any]:
    """What the ensemble run did, for posterior.json's ``diagnostics`` (nested makes its own)."""
    chain, conv, start = posterior.chain, posterior.convergence, posterior.start
    assert chain is not None and start is not None and isinstance(posterior.options,
                                                                   EmceeOptions)
    steps = chain.steps
    autocorr = {}
    if steps >= 16:
        # quiet=True still logs "the chain is shorter than 50 tau"; the ESS and R-hat
        # above are the verdict, this is only reported
        autocorr_log = logging.getLogger("emcee.autocorr")
        level = autocorr_log.level
        autocorr_log.setLevel(logging.ERROR)
        try:
            with np.errstate(invalid="ignore"):  # a walker that never moved: tau is NaN (null)
                tau = emcee.autocorr.integrated_time(chain.u[chain.warm_up :], quiet=True)
        finally:
            autocorr_log.setLevel(level)
        autocorr = {PARAMETER_NAMES[i]: float(t) for i, t in zip(posterior.space.free, tau,
                                                                  strict=True)}
    acceptance = chain.accepted / max(steps, 1)
    return {
        "sampler": f"emcee {emcee.__version__} EnsembleSampler, moves 0.8 DEMove + 0.2 "
                   "DESnookerMove, vectorised",
        "walkers": posterior.options.walkers,
        "steps": steps,
        "burn_in": chain.warm_up,
        "walkers_moved": [{"step": int(step), "walker": int(walker)}
                          for step, walker in chain.moved],
        "thin": posterior.thin,
        "kept_draws": int(posterior.draws.shape[0]),
        "evaluations": posterior.evaluations,
        "start_evaluations": start.sobol_evaluations,
        "start_temperature": start.temperature,
        "acceptance": float(np.mean(acceptance)) if steps else None,
        "autocorr_time": autocorr,
        "ess_min": conv.ess_min if conv else None,
        "r_hat_max": conv.r_hat_max if conv else None,
        "target_ess": posterior.options.target_ess,
        "converged": bool(conv.converged) if conv else False,
        "rule": f"converged when every free parameter has rank-normalised split R-hat <= "
                f"{R_HAT_MAX} and bulk ESS >= {ESS_MIN} (walkers as chains, after a warm-up of "
                f"{WARM_UP_FRACTION:.0%} of the steps, and at least to the last move of a stranded "
                "walker); sampling continues to the target ESS or the step budget",
    }
