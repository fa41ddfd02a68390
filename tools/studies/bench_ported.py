"""What each port of identify/ported saves against its library: prints ``name: value`` lines.

    python -m tools.studies.bench_ported [--rounds 3] [--scenario scenarios/jari1.yaml]

Each comparison runs the same work both ways, alternately (the machine's speed drifts
from one minute to the next), checks that both ways give the same numbers, and prints
the wall and CPU seconds of every round:

* ``nelder_mead``: the default identification's ten Nelder-Mead starts, one batch call
  per round, advanced as generators (the port) or as ``scipy.optimize.minimize`` calls,
  one thread each, gathered by ``identify.posterior.lockstep``;
* ``batched_walk``: one nested-sampling run of 64 live points (walks of 100 steps), the
  random walks side by side (the port) or dynesty's ``RWalkSampler.sample`` in lockstep
  threads;
* ``truncnorm``: the same run, the truncated-normal quantiles from the port or from
  ``scipy.stats.truncnorm.ppf``;
* ``diagnostics``: importing arviz in a fresh interpreter (the port imports nothing new),
  and one R-hat and one bulk ESS of (4, 1000) draws each way.

identify/ported/README.md quotes these figures.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import timeit
from collections.abc import Callable

import numpy as np
from crashrecon.identify.ported import truncnorm as ported_truncnorm
from crashrecon.identify.ported.diagnostics import ess_bulk, rhat_rank
from crashrecon.identify.posterior import nested
from crashrecon.identify.posterior.lockstep import run_lockstep
from crashrecon.identify.search.driver import IdentifyOptions, identify
from crashrecon.identify.search.refine import initial_simplex, penalised_costs, refine_lockstep
from crashrecon.sim.batch import set_kernel_threads
from crashrecon.sim.case import simulate_cases
from crashrecon.sim.scenario import load_scenario
from scipy.optimize import minimize
from scipy.stats import truncnorm


def timed(work: Callable[[], object]) -> tuple[object, float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    out = work()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def alternate(name: str, ways: dict[str, Callable[[], object]], rounds: int,
              same: Callable[[object, object], bool]) -> None:
    """Each way once per round, the order swapped every round; a line per run."""
    reference = None
    names = list(ways)
    for k in range(rounds):
        for way in names if k % 2 == 0 else names[::-1]:
            out, wall, cpu = timed(ways[way])
            reference = out if reference is None else reference
            print(f"{name}_{way}_round{k}_wall_s: {wall:.3f}")
            print(f"{name}_{way}_round{k}_cpu_s: {cpu:.3f}")
            print(f"{name}_{way}_round{k}_same: {same(out, reference)}", flush=True)


def nelder_mead_ways(scenario) -> dict[str, Callable[[], object]]:
    found = identify(scenario, options=IdentifyOptions(workers=1))
    space, budget = found.space, IdentifyOptions().max_evaluations
    starts = [(found.sampling.rows[i], float(found.sampling.costs[i]))
              for i in found.start_indices]

    def generators():
        results = refine_lockstep(scenario, space, starts, max_evaluations=budget)
        return np.array([r.cost for r in results])

    def threads():
        def search(row, cost):
            def run(objective):
                best = [cost]  # the best value seen, as refine keeps it

                def seen(unit):
                    value = objective(unit)
                    best[0] = min(best[0], value)
                    return value

                x0 = space.to_unit(row[None, :])[0]
                minimize(seen, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * space.dimension,
                         options={"initial_simplex": initial_simplex(x0), "maxfev": budget,
                                  "xatol": 1e-4, "fatol": 1e-4, "adaptive": True})
                return best[0]

            return run

        def evaluate(units):
            rows = space.from_unit(units)
            return penalised_costs(scenario, simulate_cases(scenario, rows))

        return np.array(run_lockstep([search(row, cost) for row, cost in starts], evaluate))

    return {"port": generators, "scipy_threads": threads}


def nested_ways(scenario, patch: Callable[[bool], None]) -> dict[str, Callable[[], object]]:
    def run(ported: bool):
        patch(ported)
        try:
            done = nested.nested_run(scenario, scenario.bounds, nested.run_seed(0, 0), 64,
                                     walks=100)
        finally:
            patch(True)
        assert done is not None
        return np.asarray(done.results["samples_u"])

    return {"port": lambda: run(True), "library": lambda: run(False)}


def walk_patch(ported: bool, _original=nested._is_random_walk) -> None:
    nested._is_random_walk = _original if ported else (lambda function: False)


def quantile_patch(ported: bool, _original=ported_truncnorm.TruncatedNormalColumns.ppf) -> None:
    def scipys(self, q):
        return truncnorm.ppf(q, self.a, self.b, loc=self.loc, scale=self.scale)

    ported_truncnorm.TruncatedNormalColumns.ppf = _original if ported else scipys


def diagnostics() -> None:
    code = ("import time; t = time.perf_counter(); c = time.process_time(); import arviz; "
            "print(time.perf_counter() - t, time.process_time() - c)")
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                         text=True, check=True).stdout.split()
    print(f"arviz_import_wall_s: {float(out[0]):.3f}")
    print(f"arviz_import_cpu_s: {float(out[1]):.3f}")
    import arviz

    x = np.random.default_rng(0).normal(size=(4, 1000))
    for name, ours, theirs in (("rhat", rhat_rank, lambda a: arviz.rhat(a, method="rank")),
                               ("ess", ess_bulk, lambda a: arviz.ess(a, method="bulk"))):
        print(f"{name}_port_ms: {timeit.timeit(lambda f=ours: f(x), number=100) * 10:.3f}")
        print(f"{name}_arviz_ms: {timeit.timeit(lambda f=theirs: f(x), number=100) * 10:.3f}")
        print(f"{name}_same: {ours(x) == float(theirs(x))}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--scenario", default="scenarios/jari1.yaml")
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    set_kernel_threads(1)  # one core for the work, the other for the machine's other load
    print(f"scenario: {args.scenario}")
    alternate("nelder_mead", nelder_mead_ways(scenario), args.rounds,
              lambda a, b: bool(np.array_equal(a, b)))
    same = lambda a, b: bool(np.array_equal(a, b))  # noqa: E731
    alternate("batched_walk", nested_ways(scenario, walk_patch), args.rounds, same)
    alternate("truncnorm", nested_ways(scenario, quantile_patch), args.rounds, same)
    diagnostics()


if __name__ == "__main__":
    main()
