"""Speed of the run-out engines and of the identification: prints ``name: value`` lines.

    python tools/studies/bench.py [--scenario scenarios/jari1.yaml] [--quick]

Measures, in one run on this machine: pymunk and batch milliseconds per vehicle
run-out (the same JARI-like post-impact states for both) and their ratio; the
full default identification (4096 samples, 10 starts, all cores) with each
engine and the agreement of their costs; and the batch identification's wall
time for 1024, 4096 and 16384 samples.  ``--quick`` skips the pymunk-engine
identification, which takes many minutes.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from identify.sample import sobol_samples
from identify.space import ParameterSpace
from sim import engine_pymunk
from sim.batch import BatchSetups, BatchStarts, numba_available, run_out_batch
from sim.case import apply_impact, is_consistent, post_impact, pre_impact, runout_vehicle
from sim.impact import BodyState
from sim.scenario import load_scenario
from sim.tyres import TyreSetup
from tools.studies.bench_identify import bench_identification


def runout_cases(path: str, count: int):
    """Post-impact states of vehicle A for ``count`` consistent Sobol' samples."""
    scenario = load_scenario(path)
    drawn = 1 << (4 * count - 1).bit_length()  # a power of two with room for the filter
    rows = sobol_samples(ParameterSpace.from_bounds(scenario.bounds), drawn, seed=1)
    pre = pre_impact(scenario, rows)
    impact = apply_impact(scenario, rows, pre)
    keep = np.flatnonzero(is_consistent(scenario, rows, impact))[:count]
    rows = rows[keep]
    pre = pre_impact(scenario, rows)
    post = post_impact(scenario, pre, apply_impact(scenario, rows, pre)).states["A"]
    setups = [TyreSetup.from_vehicle(runout_vehicle(scenario, "A", f)) for f in rows[:, 5]]
    return setups, post


def time_engines(path: str, count: int) -> dict[str, float]:
    setups, post = runout_cases(path, count)
    settings = load_scenario(path).settings
    started = time.perf_counter()
    reference = [
        engine_pymunk.run_out([s], [BodyState(post.x[i], post.y[i], post.yaw[i], post.vx[i],
                                              post.vy[i], post.omega[i])], settings)[0]
        for i, s in enumerate(setups)
    ]  # fmt: skip
    pymunk_ms = 1e3 * (time.perf_counter() - started) / len(setups)
    stacked = BatchSetups.stack(setups)
    starts = BatchStarts(post.x, post.y, post.yaw, post.vx, post.vy, post.omega)
    kernel = "numba" if numba_available() else "numpy"
    run_out_batch(stacked, starts, settings, kernel=kernel)  # compile / warm the cache
    started = time.perf_counter()
    batch = run_out_batch(stacked, starts, settings, kernel=kernel)
    batch_ms = 1e3 * (time.perf_counter() - started) / len(setups)
    started = time.perf_counter()
    run_out_batch(stacked, starts, settings, kernel="numpy")
    numpy_ms = 1e3 * (time.perf_counter() - started) / len(setups)
    gap = max(max(abs(batch.x[i] - r.x), abs(batch.y[i] - r.y)) for i, r in enumerate(reference))
    return {
        "runouts_timed": len(setups),
        "mean_runout_s": float(np.mean([r.time for r in reference])),
        "pymunk_ms_per_runout": pymunk_ms,
        f"batch_{kernel}_ms_per_runout": batch_ms,
        "batch_numpy_ms_per_runout": numpy_ms,
        "speedup_batch_over_pymunk": pymunk_ms / batch_ms,
        "max_rest_gap_m": gap,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenarios/jari1.yaml")
    parser.add_argument("--runouts", type=int, default=200)
    parser.add_argument("--quick", action="store_true", help="skip the pymunk identification")
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}")  # fmt: skip
    print(f"scenario: {args.scenario}")
    for name, value in time_engines(args.scenario, args.runouts).items():
        print(f"{name}: {value:.6g}")
    batch = bench_identification(args.scenario, engine="batch")
    print(f"identify_batch_wall_s: {batch['wall_s']:.3f}")
    print(f"identify_batch_cost: {batch['cost']:.9g}")
    print(f"identify_batch_simulations: {batch['simulations']}")
    if not args.quick:
        reference = bench_identification(args.scenario, engine="pymunk")
        print(f"identify_pymunk_wall_s: {reference['wall_s']:.3f}")
        print(f"identify_pymunk_cost: {reference['cost']:.9g}")
        print(f"identify_cost_difference: {abs(reference['cost'] - batch['cost']):.3g}")
    for samples in (1024, 4096, 16384):
        figures = bench_identification(args.scenario, samples=samples, starts=0)
        print(f"sampling_{samples}_wall_s: {figures['wall_s']:.3f}")


if __name__ == "__main__":
    main()
