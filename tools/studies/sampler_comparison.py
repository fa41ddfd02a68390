"""emcee against dynesty on the same posterior: which sampler the project uses, measured.

    python tools/studies/sampler_comparison.py [--case scenarios/jari1.yaml] [--nlive 250]

Both sample p(theta | rest) of identify.posterior (the same priors, likelihood
and batch engine).  emcee is run as ``crashrecon posterior`` runs it; dynesty
as a static nested sampler (random-walk proposals, multi-ellipsoid bounds),
whose equal-weight resample gives the medians and intervals and whose Kish
effective sample size of the importance weights stands in for its ESS.
Prints ``name: value`` lines per sampler: evaluations, wall time, ESS of V_A
and V_B, their medians and 90 % intervals, and dynesty's log-evidence.

dynesty's random walks are sequential, one likelihood call at a time; it gets
``queue_size`` walks at once through a pool whose ``map`` runs them in lockstep
threads (``identify.lockstep``), so each round of their calls is one batch of
the engine, as emcee's half-ensembles are.  The evaluations count is the fair
comparison, the wall time the practical one.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from identify.diagnostics import rhat_rank
from identify.lockstep import run_lockstep
from identify.posterior import PosteriorOptions, RestLikelihood, sample_posterior, summarise
from identify.priors import JointPrior
from identify.space import ParameterSpace
from sim.case import simulate_case
from sim.conditions import PARAMETER_NAMES
from sim.scenario import Scenario, load_scenario

SPEEDS = ("V_A", "V_B")
# the twin: tests/data/twin.yaml driven straight, its rest poses shifted as by measurement error
TWIN = "tests/data/twin.yaml"
TWIN_TRUTH = {"a_deg": 4.0, "e": 0.2, "lambda": 0.4, "K_A": 0.0, "K_B": 0.0, "f_A": 0.8,
              "f_B": 0.8, "V_A": 12.0, "V_B": 7.0, "dir_A_deg": 0.0, "dir_B_deg": -90.0,
              "omega_A": 0.0, "omega_B": 0.0}  # fmt: skip
TWIN_NOISE = {"A": (0.3, -0.2, 5.0), "B": (-0.25, 0.3, -4.0)}  # [m, m, deg]


def write_twin(folder: Path) -> str:
    """The twin as a scenario file (true V_A 12.0, V_B 7.0 m/s), for both samplers."""
    base = load_scenario(TWIN)
    case = simulate_case(base, TWIN_TRUTH, engine="pymunk")
    document = yaml.safe_load(Path(TWIN).read_text())
    document["rest"] = {s: {"x_m": case.rest[s]["x"] + TWIN_NOISE[s][0],
                            "y_m": case.rest[s]["y"] + TWIN_NOISE[s][1],
                            "yaw_deg": case.rest[s]["yaw_deg"] + TWIN_NOISE[s][2]}
                        for s in "AB"}  # fmt: skip
    path = folder / "twin_noisy.yaml"
    path.write_text(yaml.safe_dump(document))
    return str(path)


def run_emcee(path: str, seed: int) -> dict[str, float]:
    scenario = load_scenario(path)
    started = time.perf_counter()
    posterior = sample_posterior(scenario, PosteriorOptions(seed=seed))
    wall = time.perf_counter() - started
    summary = summarise(posterior)
    figures = {"evaluations": posterior.evaluations, "wall_s": wall,
               "converged": float(summary["diagnostics"]["converged"])}  # fmt: skip
    for name in SPEEDS:
        p = summary["parameters"][name]
        figures.update({f"{name}_median": p["median"], f"{name}_low90": p["interval_90"][0],
                        f"{name}_high90": p["interval_90"][1], f"{name}_ess": p["ess"]})
    return figures


class LockstepPool:
    """A dynesty pool whose ``map`` batches the likelihood calls of all its tasks.

    Each task (a random walk, a live point's evaluation) runs in its own thread;
    its calls of ``log_likelihood`` meet the other tasks' in rounds, and each
    round is one ``RestLikelihood.evaluate`` of all their rows.

    dynesty samples the unit cube with the identity as its prior transform, and
    the pool maps each round's points to parameter rows by the prior's quantiles,
    all at once: the transform is called for every proposal, and scipy's
    truncated-normal quantile costs about 1 ms per call on one point, against
    about 1 ms for the crash itself (JARI 1, 7154 evaluations: 54 s with the
    transform point by point, 12.5 s batched, the same draws).
    """

    def __init__(self, likelihood: RestLikelihood, prior: JointPrior, size: int) -> None:
        self.likelihood, self.prior, self.size = likelihood, prior, size
        self.calls = 0
        self._local = threading.local()

    def log_likelihood(self, unit: np.ndarray) -> float:
        ask = getattr(self._local, "ask", None)
        if ask is None:  # outside map: a single call
            return float(self.values(np.asarray(unit)[None, :])[0])
        return ask(unit)

    def values(self, units: np.ndarray) -> np.ndarray:
        self.calls += units.shape[0]
        value = self.likelihood.evaluate(self.prior.rows_from_quantiles(units)).log_likelihood
        return np.where(np.isfinite(value), value, -1e300)  # dynesty wants finite values

    def map(self, function, iterable):
        def task(item):
            def run(objective):
                self._local.ask = objective
                try:
                    return function(item)
                finally:
                    self._local.ask = None

            return run

        return run_lockstep([task(item) for item in iterable], self.values)


def _identity(unit: np.ndarray) -> np.ndarray:
    return unit


def nested_run(scenario: Scenario | str, seed: int, nlive: int):
    """One static nested-sampling run on the unit cube of the prior's quantiles."""
    import dynesty

    if isinstance(scenario, str):
        scenario = load_scenario(scenario)
    space = ParameterSpace.from_bounds(scenario.bounds)
    prior = JointPrior.from_specs(space, scenario.priors)
    assert scenario.uncertainty is not None  # the loader always sets it
    pool = LockstepPool(RestLikelihood(scenario, scenario.uncertainty), prior, size=24)
    started = time.perf_counter()
    sampler = dynesty.NestedSampler(pool.log_likelihood, _identity, space.dimension,
                                    nlive=nlive, bound="multi", sample="rwalk", pool=pool,
                                    queue_size=pool.size, rstate=np.random.default_rng(seed))
    sampler.run_nested(dlogz=0.5, print_progress=False)
    return sampler.results, pool.calls, time.perf_counter() - started


def run_dynesty(path: str, seed: int, nlive: int, runs: int = 1) -> dict[str, float]:
    """``runs`` independent runs of ``nlive`` live points each, merged into one.

    Runs of n1 and n2 live points merge into one of n1 + n2 (Higson et al. 2019),
    so splitting the live points costs nothing, and the runs' agreement is the
    check a single run lacks: R-hat across the runs (rank-normalised, on an
    equal-weight resample of each, as many draws from every run).
    """
    from concurrent.futures import ProcessPoolExecutor

    import dynesty.utils

    scenario = load_scenario(path)
    space = ParameterSpace.from_bounds(scenario.bounds)
    prior = JointPrior.from_specs(space, scenario.priors)
    started = time.perf_counter()
    streams = np.random.SeedSequence(seed).generate_state(runs)
    seeds = [seed] if runs == 1 else [int(v) for v in streams]
    with ProcessPoolExecutor(max_workers=min(runs, os.cpu_count() or 1)) as executor:
        done = list(executor.map(nested_run, [path] * runs, seeds, [nlive] * runs))
    wall = time.perf_counter() - started
    results = [r for r, _, _ in done]
    merged = results[0] if runs == 1 else dynesty.utils.merge_runs(results, print_progress=False)
    weights = np.exp(merged.logwt - merged.logz[-1])
    weights /= weights.sum()
    kish = 1.0 / np.sum(weights**2)
    rng = np.random.default_rng(seed)
    draws = prior.rows_from_quantiles(merged.samples_equal(rstate=rng))[:, space.free]
    figures = {"runs": runs, "evaluations": sum(c for _, c, _ in done), "wall_s": wall,
               "run_wall_s_sum": sum(w for _, _, w in done),
               "log_evidence": float(merged.logz[-1]),
               "log_evidence_error": float(merged.logzerr[-1])}  # fmt: skip
    free_names = [PARAMETER_NAMES[i] for i in space.free]
    if runs > 1:
        per_run = [prior.rows_from_quantiles(r.samples_equal(rstate=rng))[:, space.free]
                   for r in results]
        size = min(len(d) for d in per_run)
        stacked = np.stack([d[:size] for d in per_run])  # (runs, draws, d); resamples are shuffled
        r_hat = {name: rhat_rank(stacked[:, :, k]) for k, name in enumerate(free_names)}
        figures["r_hat_max_across_runs"] = max(r_hat.values())
        figures["r_hat_worst"] = max(r_hat, key=r_hat.get)
        figures["log_evidence_runs_sd"] = float(np.std([r.logz[-1] for r in results], ddof=1))
    for name in SPEEDS:
        x = draws[:, free_names.index(name)]
        low, median, high = np.quantile(x, [0.05, 0.5, 0.95])
        figures.update({f"{name}_median": median, f"{name}_low90": low, f"{name}_high90": high,
                        f"{name}_ess": kish})  # fmt: skip
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", action="append", default=None,
                        help="scenario file (repeatable; default JARI 1)")  # fmt: skip
    parser.add_argument("--nlive", type=int, default=250, help="dynesty live points")
    parser.add_argument("--runs", type=int, default=1,
                        help="independent dynesty runs of --nlive each, merged (R-hat across them)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--twin", action="store_true", help="also the noisy twin of twin.yaml")
    parser.add_argument("--skip-emcee", action="store_true")
    args = parser.parse_args()
    cases = args.case or ["scenarios/jari1.yaml"]
    if args.twin:
        cases.append(write_twin(Path(tempfile.mkdtemp())))
    for path in cases:
        runs = {"dynesty": lambda p=path: run_dynesty(p, args.seed, args.nlive, args.runs)}
        if not args.skip_emcee:
            runs = {"emcee": lambda p=path: run_emcee(p, args.seed), **runs}
        for sampler, run in runs.items():
            for name, value in run().items():
                shown = value if isinstance(value, str) else f"{value:.6g}"
                print(f"{path} {sampler} {name}: {shown}", flush=True)


if __name__ == "__main__":
    main()
