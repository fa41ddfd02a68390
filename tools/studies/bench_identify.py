"""Benchmark of the default identification: prints ``name: value`` lines.

    python tools/studies/bench_identify.py [SCENARIO] [--samples N] [--workers W] [--engine E]

Defaults: scenarios/jari1.yaml, 4096 samples, 10 starts, all cores, batch engine.
"""

from __future__ import annotations

import argparse
import os
import time

from crashrecon.identify.search.driver import IdentifyOptions, identify
from crashrecon.sim.case import row_to_named
from crashrecon.sim.scenario import load_scenario


def bench_identification(path: str, *, samples: int = 4096, starts: int = 10, workers: int = 0,
                         engine: str = "batch", seed: int = 0) -> dict[str, float]:
    scenario = load_scenario(path)
    options = IdentifyOptions(samples=samples, seed=seed, starts=starts,
                              workers=workers or os.cpu_count() or 1, engine=engine)
    started = time.perf_counter()
    found = identify(scenario, options=options)
    wall = time.perf_counter() - started
    simulations = found.sampling.simulations + found.refinement_evaluations
    best = row_to_named(found.best_row)
    return {
        "wall_s": wall,
        "samples": samples,
        "consistent": int(found.sampling.consistent.sum()),
        "simulations": simulations,
        "runouts_per_s": 2 * simulations / wall,  # two vehicles per simulated case
        "cost": found.best_cost,
        "V_A": best["V_A"],
        "V_B": best["V_B"],
        "workers": options.workers,
        **{f"{phase}_wall_s": seconds for phase, seconds in found.phase_wall_s.items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="scenarios/jari1.yaml")
    parser.add_argument("--samples", type=int, default=4096)
    parser.add_argument("--workers", type=int, default=0, help="0: all cores")
    parser.add_argument("--engine", default="batch", choices=("batch", "pymunk"))
    args = parser.parse_args()
    figures = bench_identification(args.scenario, samples=args.samples, workers=args.workers,
                                   engine=args.engine)
    print(f"scenario: {args.scenario}")
    print(f"engine: {args.engine}")
    for name, value in figures.items():
        print(f"{name}: {value:.6g}" if isinstance(value, float) else f"{name}: {value}")


if __name__ == "__main__":
    main()
