"""emcee against dynesty on the same posterior: which sampler the project uses, measured.

    python -m tools.studies.sampler_comparison [--case scenarios/jari1.yaml] [--nlive 250]

Both sample p(theta | rest) of identify.posterior (the same priors, likelihood
and batch engine).  emcee is run as ``crashrecon posterior`` runs it; dynesty
as a static nested sampler (random-walk proposals, multi-ellipsoid bounds),
whose equal-weight resample gives the medians and intervals and whose Kish
effective sample size of the importance weights stands in for its ESS.
Prints ``name: value`` lines per sampler: evaluations, wall time, ESS of V_A
and V_B, their medians and 90 % intervals, and dynesty's log-evidence.  docs/samplers.md's
run is data/sampler_comparison.txt (``... --twin > data/sampler_comparison.txt``).

dynesty runs as ``crashrecon posterior --sampler nested`` runs each of its runs
(``identify.posterior.nested.nested_run``: 24 random walks in lockstep, each round one batch
of the engine); ``--runs K`` merges K independent runs of ``--nlive`` live points and
prints the R-hat across them.  The evaluations count is the fair comparison, the
wall time the practical one.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from crashrecon.identify.ported.diagnostics import rhat_rank
from crashrecon.identify.posterior.nested import nested_run
from crashrecon.identify.posterior.options import EmceeOptions
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.posterior.run import sample_posterior
from crashrecon.identify.posterior.summary import summarise
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import simulate_case
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario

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
    posterior = sample_posterior(scenario, EmceeOptions(seed=seed))
    wall = time.perf_counter() - started
    summary = summarise(posterior)
    figures = {"evaluations": posterior.evaluations, "wall_s": wall,
               "converged": float(summary["diagnostics"]["converged"])}  # fmt: skip
    for name in SPEEDS:
        p = summary["parameters"][name]
        figures.update({f"{name}_median": p["median"], f"{name}_low90": p["interval_90"][0],
                        f"{name}_high90": p["interval_90"][1], f"{name}_ess": p["ess"]})
    return figures


def _never() -> bool:
    return False


def run_dynesty(path: str, seed: int, nlive: int, runs: int = 1,
                walks: int | None = None) -> dict[str, float]:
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
        done = list(executor.map(nested_run, [scenario] * runs, [scenario.bounds] * runs, seeds,
                                 [nlive] * runs, [_never] * runs, [walks] * runs))  # fmt: skip
    wall = time.perf_counter() - started
    results = [r.dynesty_results() for r in done]
    merged = results[0] if runs == 1 else dynesty.utils.merge_runs(results, print_progress=False)
    weights = np.exp(merged.logwt - merged.logz[-1])
    weights /= weights.sum()
    kish = 1.0 / np.sum(weights**2)
    rng = np.random.default_rng(seed)
    draws = prior.rows_from_quantiles(merged.samples_equal(rstate=rng))[:, space.free]
    figures = {"runs": runs, "evaluations": sum(r.evaluations for r in done), "wall_s": wall,
               "run_wall_s_sum": sum(r.wall_s for r in done),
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
    parser.add_argument("--walks", type=int, default=None,
                        help="steps of each random walk (default dynesty's, d + 20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--twin", action="store_true", help="also the noisy twin of twin.yaml")
    parser.add_argument("--skip-emcee", action="store_true")
    args = parser.parse_args()
    cases = args.case or ["scenarios/jari1.yaml"]
    if args.twin:
        cases.append(write_twin(Path(tempfile.mkdtemp())))
    for path in cases:
        runs = {"dynesty": lambda p=path: run_dynesty(p, args.seed, args.nlive, args.runs,
                                                      args.walks)}
        if not args.skip_emcee:
            runs = {"emcee": lambda p=path: run_emcee(p, args.seed), **runs}
        for sampler, run in runs.items():
            for name, value in run().items():
                shown = value if isinstance(value, str) else f"{value:.6g}"
                print(f"{path} {sampler} {name}: {shown}", flush=True)


if __name__ == "__main__":
    main()
