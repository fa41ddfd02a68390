"""The same posterior by nested sampling (dynesty): independent runs, merged, checked.

``identify.posterior.emcee_sampler`` samples p(theta | rest) with an emcee ensemble; this
module samples the same density (the scenario's priors, ``RestLikelihood``,
the batch engine) with dynesty's static nested sampler, which needs several times fewer
simulated crashes for the same medians and intervals (measured in docs/samplers.md) and
also gives the evidence Z.

* ``UnitCubePool``: dynesty samples the unit cube of the prior's quantiles
  (the identity as its prior transform); the pool is dynesty's ``pool``, whose
  ``map`` runs the queued random walks side by side (``identify.ported.batched_walk``)
  and any other proposal's searches in lockstep (``identify.posterior.lockstep``), so
  each round of their likelihood calls is one batch of the engine, and maps the
  round's points to parameter rows by the prior's quantiles at once (scipy's
  truncated-normal quantile has a fixed cost per call, which a round pays once).
* ``nested_run``: one run of ``live_points`` live points, random-walk
  proposals inside multi-ellipsoid bounds, until the remaining evidence is
  below ``DLOGZ``.
* ``sample_nested``: runs in blocks of ``runs``, each run seeded by (seed, its
  index) alone, so the draws do not depend on the number of worker processes.
  Runs of n1 and n2 live points merge into one run of n1 + n2 (Higson et al.
  2019, "Dynamic nested sampling", sec. 2), so splitting the live points costs
  nothing and buys the check one run lacks: R-hat across the runs.  After each
  block the merged run is checked, and sampling stops when converged at the
  target ESS or at ``max_runs``.

Convergence, in docs/posterior.md's terms: R-hat is the rank-normalised split
R-hat with the runs as chains, on an equal-weight resample of each run (as
many draws from every run).  The ESS of a parameter is the smaller of Kish's
effective size of the merged importance weights and the bulk ESS of those
resamples: Kish's number alone cannot see runs that disagree, the bulk ESS
(whose variance includes the between-run part) does.  Converged means R-hat <=
1.01 and ESS >= 400 for every free parameter, as for emcee.
"""

from __future__ import annotations

import json
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from crashrecon.identify.parallel import count_evaluation, run_ordered, stop_requested
from crashrecon.identify.ported.batched_walk import walk_together
from crashrecon.identify.ported.diagnostics import ess_bulk, rhat_rank
from crashrecon.identify.posterior.likelihood import BLOB_WIDTH, RestLikelihood, sampling_space
from crashrecon.identify.posterior.lockstep import run_lockstep
from crashrecon.identify.posterior.mc_error import Replicates
from crashrecon.identify.posterior.options import NestedOptions
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.posterior.result import ESS_MIN, R_HAT_MAX, Convergence, Posterior
from crashrecon.identify.search.driver import Checkpoint, NoCheckpoint
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.batch import kernel_threads, set_kernel_threads
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import Scenario

# What the nested sampler does beyond its options, as SAMPLER_REVISION is for emcee's.
NESTED_REVISION = 1
DLOGZ = 0.5  # stop a run when the live points could add less than this to log Z
QUEUE = 24  # random walks proposed together: a round of the engine holds up to this many
FINITE_FLOOR = -1e300  # dynesty needs finite log-likelihoods; a rejected case gets this


class UnitCubePool:
    """dynesty's pool: queued walks in lockstep, each round one batch through the engine.

    Every evaluated point's fit (the 6 rest errors, log L and the cost of eq. 6)
    is kept by its coordinates and handed to dynesty as the point's blob, so the
    draws come with their fit without being simulated again.
    """

    def __init__(self, likelihood: RestLikelihood, prior: JointPrior) -> None:
        self.likelihood, self.prior = likelihood, prior
        self.size = QUEUE
        self.calls = 0
        self._fits: dict[bytes, tuple[float, np.ndarray]] = {}
        self._prefetched: Counter[bytes] = Counter()  # a multiset: stuck walks share starts
        self._local = threading.local()

    def log_likelihood(self, unit: np.ndarray) -> tuple[float, np.ndarray]:
        unit = np.asarray(unit, dtype=float)
        key = unit.tobytes()
        ask = getattr(self._local, "ask", None)
        if self._prefetched[key] > 0:  # evaluated in walk_together's round: read it back
            self._prefetched[key] -= 1
            if not self._prefetched[key]:
                del self._prefetched[key]
        elif ask is None:  # outside map: a single call
            self.values(unit[None, :])
        else:
            ask(unit)
        return self._fits[key]

    def prefetch(self, units: np.ndarray) -> None:
        self.values(units)
        self._prefetched.update(u.tobytes() for u in np.asarray(units, dtype=float))

    def values(self, units: np.ndarray) -> np.ndarray:
        self.calls += units.shape[0]
        count_evaluation(units.shape[0])
        fit = self.likelihood.evaluate(self.prior.rows_from_quantiles(units))
        value = np.where(np.isfinite(fit.log_likelihood), fit.log_likelihood, FINITE_FLOOR)
        blobs = np.column_stack([fit.errors, fit.log_likelihood, fit.cost])
        for u, v, blob in zip(units, value, blobs, strict=True):
            self._fits[u.tobytes()] = (float(v), blob)
        return value

    def map(self, function, iterable):
        if _is_random_walk(function):
            return walk_together(list(iterable), self.prefetch)
        if _is_log_likelihood(function):  # the first live points, drawn by dynesty
            points = list(iterable)
            self.prefetch(np.array(points))
            return [function(point) for point in points]

        def task(item):
            def run(objective):
                self._local.ask = objective
                try:
                    return function(item)
                finally:
                    self._local.ask = None

            return run

        return run_lockstep([task(item) for item in iterable], self.values)


def _is_random_walk(function: Callable) -> bool:
    """Whether dynesty's pool was handed its random-walk sampler."""
    from dynesty.internal_samplers import RWalkSampler

    return function is RWalkSampler.sample


def _is_log_likelihood(function: Callable) -> bool:
    """Whether dynesty's pool was handed its likelihood wrapper itself (the first live points)."""
    from dynesty.utils import LogLikelihood

    return isinstance(function, LogLikelihood)


def _identity(unit: np.ndarray) -> np.ndarray:
    return unit


@dataclass(frozen=True)
class NestedRun:
    """One finished run: dynesty's results as plain arrays, and what it cost."""

    results: dict[str, Any]  # dynesty Results.asdict()
    evaluations: int
    wall_s: float

    def to_saved(self) -> dict[str, np.ndarray]:
        """Plain arrays (a checkpoint loads them without pickle); dynesty's per-iteration
        ``proposal_stats`` dicts, which its merge carries along, as JSON strings."""
        saved = {f"r_{k}": np.asarray(v) for k, v in self.results.items()
                 if k != "proposal_stats"}
        stats = self.results.get("proposal_stats")
        if stats is not None:
            saved["r_proposal_stats"] = np.array([json.dumps(s, sort_keys=True, default=_plain)
                                                  for s in stats])
        return {**saved, "evaluations": np.array(self.evaluations), "wall_s": np.array(self.wall_s)}

    @classmethod
    def from_saved(cls, saved: Mapping[str, np.ndarray]) -> NestedRun:
        results: dict[str, Any] = {}
        for key, value in saved.items():
            if key == "r_proposal_stats":
                results["proposal_stats"] = [json.loads(str(s)) for s in value]
            elif key.startswith("r_"):
                results[key[2:]] = value.item() if value.ndim == 0 else value
        return cls(results, int(saved["evaluations"]), float(saved["wall_s"]))

    def dynesty_results(self):
        from dynesty.results import Results

        return Results(dict(self.results))


def _plain(value: Any) -> Any:
    return value.item()  # a numpy scalar in dynesty's proposal_stats


def run_seed(seed: int, j: int) -> int:
    """The seed of run ``j``: a function of (seed, j) alone."""
    return int(np.random.SeedSequence([seed, 7, j]).generate_state(1, dtype=np.uint32)[0])


def nested_run(scenario: Scenario, bounds: Mapping[str, tuple[float, float]], seed: int,
               live_points: int, should_stop: Callable[[], bool] = lambda: False,
               walks: int | None = None,
               proposal: Mapping[str, Any] | None = None) -> NestedRun | None:
    """One static nested-sampling run; None when ``should_stop`` cut it short.

    ``walks``: steps of each random walk (dynesty's default, d + 20, when None).
    ``proposal``: dynesty's own proposal options instead (``sample`` and its ``walks``,
    ``facc`` or ``slices``), for studies of the sampler (tools/studies/sampler_variants.py).

    The loop is ``NestedSampler.run_nested``'s (its ``sample`` iterations, then the live
    points added), written out so that a stop ends it between two iterations: an exception
    raised inside the likelihood would be printed by every waiting walk.
    """
    import dynesty

    space = ParameterSpace.from_bounds(bounds)
    prior = JointPrior.from_specs(space, scenario.priors)
    assert scenario.uncertainty is not None  # checked by sample_nested
    pool = UnitCubePool(RestLikelihood(scenario, scenario.uncertainty), prior)
    started = time.perf_counter()
    moves = {"sample": "rwalk", "walks": walks} if proposal is None else dict(proposal)
    sampler = dynesty.NestedSampler(pool.log_likelihood, _identity, space.dimension,
                                    nlive=live_points, bound="multi", pool=pool,
                                    queue_size=pool.size, blob=True,
                                    rstate=np.random.default_rng(seed), **moves)
    for _ in sampler.sample(dlogz=DLOGZ, save_bounds=False):
        if should_stop():
            return None
    for _ in sampler.add_live_points():
        pass
    return NestedRun(sampler.results.asdict(), pool.calls, time.perf_counter() - started)


def _run_in_worker(task: tuple) -> NestedRun | None:
    scenario, bounds, seed, live_points, walks = task
    return nested_run(scenario, bounds, seed, live_points, should_stop=stop_requested,
                      walks=walks)


@dataclass(frozen=True)
class NestedRecord:
    """What the merged runs say about themselves (posterior.json's diagnostics)."""

    runs: list[NestedRun]
    log_evidence: float
    log_evidence_error: float
    ess_kish: float


def sample_nested(
    scenario: Scenario,
    options: NestedOptions = NestedOptions(),
    *,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    progress: Callable[[str, int, int], None] = lambda stage, done, total: None,
    checkpoint: Checkpoint | None = None,
) -> Posterior:
    """Sample p(theta | rest) of ``scenario`` by nested sampling until converged or out of runs.

    ``options.workers`` processes run the runs of a block side by side (each with the
    serial kernel); with one worker they run in this process, one after the other.
    Finished runs are checkpointed, so a resumed call only does the rest.
    """
    started = time.perf_counter()
    checkpoint = checkpoint or NoCheckpoint()
    bounds = dict(bounds or scenario.bounds)
    space, prior, uncertainty = sampling_space(
        scenario, bounds, options.live_points,
        "{count} live points for {d} free parameters: the ellipsoid bounds need at least {need} "
        "per run")

    runs: list[NestedRun] = []
    while (saved := checkpoint.load(f"nested-run-{len(runs):03d}")) is not None:
        runs.append(NestedRun.from_saved(saved))
    # blocks end at multiples of options.runs whatever a stop left behind, and the rule is
    # checked only there: a resumed run stops where the uninterrupted one would have
    def block_end(count: int) -> int:
        return min((count // options.runs + 1) * options.runs, options.max_runs)

    partial, convergence, merged, replicates = False, None, None, None
    if runs and (len(runs) % options.runs == 0 or len(runs) >= options.max_runs):
        convergence, merged, replicates = _check(runs, prior, options.seed, options.draws)
    while len(runs) < options.max_runs and not _done(convergence, options):
        todo = range(len(runs), block_end(len(runs)))
        progress("nested runs", len(runs), options.max_runs)
        finished = _run_block(scenario, bounds, options, list(todo), should_stop, checkpoint)
        for run in finished:
            if run is None:
                break
            runs.append(run)
        if len(runs) < todo.stop:  # stopped: keep what finished (checkpointed) and end here
            partial = True
            break
        convergence, merged, replicates = _check(runs, prior, options.seed, options.draws)
    progress("nested runs", len(runs), options.max_runs)
    if partial and runs:  # the diagnostics of every finished run, between two checks
        convergence, merged, replicates = _check(runs, prior, options.seed, options.draws)

    posterior = Posterior(options=options, space=space, prior=prior,
                          uncertainty=uncertainty, chain=None, convergence=convergence,
                          start=None, evaluations=sum(r.evaluations for r in runs), wall_s=0.0,
                          partial=partial, mc_errors=replicates)
    if runs:
        assert merged is not None  # every way out of the loop above checked the final runs
        record = _keep_draws(posterior, runs, merged, options)
        posterior.sampler_record = nested_diagnostics(posterior, record)
    else:
        posterior.sampler_record = nested_diagnostics(posterior, None)
    posterior.wall_s = time.perf_counter() - started
    return posterior


def _run_block(scenario, bounds, options: NestedOptions, todo: list[int], should_stop,
               checkpoint: Checkpoint) -> list[NestedRun | None]:
    def keep(i: int, run: NestedRun | None) -> None:
        if run is not None:
            checkpoint.save(f"nested-run-{todo[i]:03d}", run.to_saved())

    if options.workers <= 1:
        done: list[NestedRun | None] = []
        previous = kernel_threads()
        set_kernel_threads(1)
        try:
            for i, j in enumerate(todo):
                run = nested_run(scenario, bounds, run_seed(options.seed, j), options.live_points,
                                 should_stop=should_stop, walks=options.walks)
                done.append(run)
                keep(i, run)
                if run is None:
                    break
        finally:
            set_kernel_threads(previous)
        return done
    tasks = [(scenario, bounds, run_seed(options.seed, j), options.live_points, options.walks)
             for j in todo]
    return run_ordered(_run_in_worker, tasks, workers=options.workers, should_stop=should_stop,
                       on_result=keep)


def _done(convergence: Convergence | None, options: NestedOptions) -> bool:
    return (convergence is not None and convergence.converged
            and convergence.ess_min >= options.target_ess)


def merge_runs(runs: list[NestedRun]):
    """The runs as one run of all their live points (dynesty's merge; one run as it is)."""
    import dynesty.utils

    results = [r.dynesty_results() for r in runs]
    return results[0] if len(results) == 1 else dynesty.utils.merge_runs(results,
                                                                         print_progress=False)


def importance_weights(results) -> np.ndarray:
    """The posterior weights of a (merged) run's dead points, summing to 1."""
    w = np.exp(np.asarray(results["logwt"]) - np.asarray(results["logz"])[-1])
    return w / w.sum()


def _check(runs: list[NestedRun], prior: JointPrior, seed: int,
           draws: int) -> tuple[Convergence, Any, Replicates]:  # fmt: skip
    """R-hat across the runs and ESS (the smaller of Kish's and the resamples' bulk ESS).

    Also returns the merged run it built, which the draws are then kept from (so that the
    runs are merged once rather than twice), and the runs as the replicates the Monte
    Carlo errors are measured from (``mc_error.Replicates``; ``draws`` kept).
    """
    from dynesty.utils import resample_equal

    space = prior.space
    merged = merge_runs(runs)
    weights = importance_weights(merged)
    kish = float(1.0 / np.sum(weights**2))
    per_run, run_rows, run_weights = [], [], []
    for j, run in enumerate(runs):
        res = run.results
        rows = prior.rows_from_quantiles(np.asarray(res["samples_u"]))
        w = importance_weights(res)
        run_rows.append(rows)
        run_weights.append(w)
        per_run.append(rows[resample_equal(np.arange(w.size), w,
                                           rstate=np.random.default_rng([seed, 8, j]))])
    size = min(len(rows) for rows in per_run)
    stacked = np.stack([rows[:size] for rows in per_run])  # (runs, draws, 13); resamples shuffled
    rows = prior.rows_from_quantiles(np.asarray(merged["samples_u"]))
    ess, r_hat = {}, {}
    for i in space.free:
        name = PARAMETER_NAMES[i]
        column = stacked[:, :, i]
        r_hat[name] = rhat_rank(column) if len(runs) > 1 else float("nan")
        ess[name] = min(kish, ess_bulk(column)) if len(runs) > 1 else kish
    replicates = Replicates(rows=tuple(run_rows), weights=tuple(run_weights), merged_rows=rows,
                            merged_weights=weights,
                            ess={i: ess[PARAMETER_NAMES[i]] for i in space.free},
                            kept=min(draws, weights.size), population=weights.size)  # fmt: skip
    mcse = {PARAMETER_NAMES[i]: float(replicates.quantile_errors(i, [0.5])[0])
            for i in space.free}
    return Convergence(burn_in=0, ess=ess, r_hat=r_hat, mc_se_median=mcse), merged, replicates


def _keep_draws(posterior: Posterior, runs: list[NestedRun], merged,
                options: NestedOptions) -> NestedRecord:
    """``draws`` rows resampled with equal weights from ``merged`` (``runs`` merged), with fit."""
    from dynesty.utils import resample_equal

    weights = importance_weights(merged)
    rng = np.random.default_rng([options.seed, 9])
    index = resample_equal(np.arange(weights.size), weights, rstate=rng)[: options.draws]
    units = np.asarray(merged["samples_u"])[index]
    posterior.draws = posterior.prior.rows_from_quantiles(units)
    blobs = np.asarray([np.asarray(b, dtype=float) for b in np.asarray(merged["blob"])[index]])
    posterior.draw_blobs = blobs.reshape(-1, BLOB_WIDTH)
    return NestedRecord(runs=runs, log_evidence=float(np.asarray(merged["logz"])[-1]),
                        log_evidence_error=float(np.asarray(merged["logzerr"])[-1]),
                        ess_kish=float(1.0 / np.sum(weights**2)))


def nested_diagnostics(posterior: Posterior, record: NestedRecord | None) -> dict[str, Any]:
    import dynesty

    options, conv = posterior.options, posterior.convergence
    assert isinstance(options, NestedOptions)
    runs = record.runs if record else []
    return {
        "sampler": f"dynesty {dynesty.__version__} NestedSampler (static; random walks of "
                   f"{options.walks} steps in multi-ellipsoid bounds, {QUEUE} at a time), "
                   "independent runs merged",
        "runs": len(runs),
        "live_points_per_run": options.live_points,
        "walks": options.walks,
        "dlogz": DLOGZ,
        "evaluations": posterior.evaluations,
        "evaluations_per_run": [r.evaluations for r in runs],
        "kept_draws": int(posterior.draws.shape[0]),
        "ess_kish": record.ess_kish if record else None,
        "ess_min": conv.ess_min if conv else None,
        "r_hat_max": conv.r_hat_max if conv and len(runs) > 1 else None,
        "log_evidence": record.log_evidence if record else None,
        "log_evidence_error": record.log_evidence_error if record else None,
        "log_evidence_runs": [float(np.asarray(r.results["logz"])[-1]) for r in runs],
        "target_ess": options.target_ess,
        "converged": bool(conv.converged) if conv and len(runs) > 1 else False,
        "rule": f"converged when every free parameter has rank-normalised split R-hat <= "
                f"{R_HAT_MAX} across the runs (equal-weight resamples of each) and ESS >= "
                f"{ESS_MIN} (the smaller of Kish's effective size of the merged weights and the "
                "resamples' bulk ESS); runs are added in blocks to the target ESS or "
                "max_runs",
    }
