"""Speed of the run-out engines and of the identification: prints ``name: value`` lines.

    python tools/studies/bench.py [--scenario scenarios/jari1.yaml] [--quick]

Measures, in one run on this machine: pymunk and batch milliseconds per vehicle
run-out (the same JARI-like post-impact states for both), nanoseconds per
vehicle-step of the batch kernel (all kernel threads, and one), their ratio;
``sim.case.simulate_cases`` on 64 rows and on one; the full default
identification (4096 samples, 10 starts) with all cores, its phases, and with one worker;
``posterior_wall_s`` (the default posterior of crashrecon posterior, the nested sampler,
converged or not: its diagnostics are printed beside it), ``posterior_importance_wall_s``
(``--sampler importance``, with its crashes, ESS and k-hat; V_A and log Z of both) and
``posterior_emcee_wall_s`` (the same with ``--sampler emcee``); the largest rest-pose
shift of the default dt against 0.25 ms (tools/studies/dt_budget.py, 200 cases per
scenario with ``--quick``, else 1000); the whole ``crashrecon momentum`` (runout method);
without ``--quick`` also the pymunk-engine identification (many minutes) and the sampling
stage alone for
1024, 4096 and 16384 samples.  Where the time of each goes: tools/studies/speed_profile.py.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import Any

import numpy as np
from crashrecon.identify.search.sample import sobol_samples
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim import engine_pymunk
from crashrecon.sim.batch import (
    BatchSetups,
    BatchStarts,
    kernel_threads,
    numba_available,
    run_out_batch,
)
from crashrecon.sim.case import (
    apply_impact,
    is_consistent,
    post_impact,
    pre_impact,
    runout_vehicle,
    simulate_cases,
)
from crashrecon.sim.impact import BodyState
from crashrecon.sim.scenario import load_scenario
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.tyres import TyreSetup

from tools.studies.bench_identify import bench_identification
from tools.studies.bench_momentum import bench_momentum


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


def time_engines(path: str, count: int) -> dict[str, Any]:
    setups, post = runout_cases(path, count)
    settings = load_scenario(path).settings
    started = time.perf_counter()
    reference = [
        engine_pymunk.run_out([s], [BodyState(post.x[i], post.y[i], post.yaw[i], post.vx[i],
                                              post.vy[i], post.omega[i])], settings)[0]
        for i, s in enumerate(setups)
    ]
    pymunk_ms = 1e3 * (time.perf_counter() - started) / len(setups)
    stacked = BatchSetups.stack(setups)
    starts = BatchStarts(post.x, post.y, post.yaw, post.vx, post.vy, post.omega)
    kernel = "numba" if numba_available() else "numpy"
    figures: dict[int, float] = {}
    for threads in (1, kernel_threads()):
        # compile or load both kernels (serial and threaded) before timing either
        run_out_batch(stacked, starts, settings, kernel=kernel, threads=threads)
    for threads in (1, kernel_threads()):
        started = time.perf_counter()
        batch = run_out_batch(stacked, starts, settings, kernel=kernel, threads=threads)
        figures[threads] = time.perf_counter() - started
    batch_s = figures[kernel_threads()]
    steps = float(np.sum(np.round(batch.time / settings.dt)))  # vehicle-steps of the batch
    started = time.perf_counter()
    run_out_batch(stacked, starts, settings, kernel="numpy")
    numpy_ms = 1e3 * (time.perf_counter() - started) / len(setups)
    gap = max(max(abs(batch.x[i] - r.x), abs(batch.y[i] - r.y)) for i, r in enumerate(reference))
    return {
        "runouts_timed": len(setups),
        "mean_runout_s": float(np.mean([r.time for r in reference])),
        "dt_s": settings.dt,
        "integrator": settings.integrator,
        "kernel_threads": kernel_threads(),
        "ns_per_vehicle_step": 1e9 * batch_s / steps,
        "ns_per_vehicle_step_1_thread": 1e9 * figures[1] / steps,
        "pymunk_ms_per_runout": pymunk_ms,
        "batch_ms_per_runout": 1e3 * batch_s / len(setups),
        f"batch_{kernel}_1_thread_ms_per_runout": 1e3 * figures[1] / len(setups),
        "batch_numpy_ms_per_runout": numpy_ms,
        "speedup_batch_over_pymunk": pymunk_ms / (1e3 * batch_s / len(setups)),
        "max_rest_gap_m": gap,
    }


def time_forward_model(path: str, rows: int = 64, repeats: int = 20) -> dict[str, Any]:
    """sim.case.simulate_cases on ``rows`` rows per call (a posterior's vectorised call)."""
    scenario = load_scenario(path)
    params = sobol_samples(ParameterSpace.from_bounds(scenario.bounds), rows, seed=2)
    simulate_cases(scenario, params)  # warm
    started = time.perf_counter()
    for _ in range(repeats):
        batch = simulate_cases(scenario, params)
    wall = (time.perf_counter() - started) / repeats
    one = time.perf_counter()
    for i in range(repeats):
        simulate_cases(scenario, params[i % rows])
    single = (time.perf_counter() - one) / repeats
    return {f"simulate_cases_{rows}_rows_ms": 1e3 * wall,
            f"simulate_cases_{rows}_rows_consistent": int(batch.consistent.sum()),
            "simulate_cases_1_row_ms": 1e3 * single}


def dt_budget_figures(cases: int) -> dict[str, Any]:
    """Largest rest-pose shift at the default dt against 0.25 ms (tools/studies/dt_budget.py)."""
    from tools.studies.dt_budget import SCENARIOS, consistent_rows, shifts

    dt = RunoutSettings().dt
    position = yaw = 0.0
    for path in SCENARIOS:
        scenario = load_scenario(path)
        rows = consistent_rows(scenario, cases)
        table = shifts(scenario, rows, [dt], scenario.settings.integrator)
        position, yaw = max(position, table[dt][0]), max(yaw, table[dt][2])
    return {"dt_budget_cases_per_scenario": cases, "dt_largest_shift_mm": 1e3 * position,
            "dt_largest_yaw_shift_deg": yaw}


def timed_posterior(path: str, options):
    """A posterior of ``path`` with ``options``' sampler: the run, its summary, its wall time."""
    from crashrecon.identify.posterior.run import sample_posterior
    from crashrecon.identify.posterior.summary import summarise

    started = time.perf_counter()
    posterior = sample_posterior(load_scenario(path), options)
    wall = time.perf_counter() - started
    return posterior, summarise(posterior), wall


def posterior_figures(path: str) -> dict[str, Any]:
    """``crashrecon posterior``'s default, the nested sampler, one process per core."""
    from crashrecon.identify.posterior.options import NestedOptions

    posterior, summary, wall = timed_posterior(path, NestedOptions(workers=os.cpu_count() or 1))
    d = summary["diagnostics"]
    return {"posterior_wall_s": wall, "posterior_evaluations": posterior.evaluations,
            "posterior_runs": d["runs"], "posterior_ess_min": d["ess_min"],
            "posterior_ess_V_A": summary["parameters"]["V_A"]["ess"],
            "posterior_ess_V_B": summary["parameters"]["V_B"]["ess"],
            "posterior_r_hat_max": d["r_hat_max"],
            "posterior_converged": str(d["converged"]),
            **answer_figures("posterior", summary)}


def answer_figures(prefix: str, summary: dict[str, Any]) -> dict[str, Any]:
    """V_A's median and 90 % interval and log Z with its error, as ``prefix_...`` lines."""
    v_a, d = summary["parameters"]["V_A"], summary["diagnostics"]
    return {f"{prefix}_V_A_median": v_a["median"], f"{prefix}_V_A_interval_90":
            f"{v_a['interval_90'][0]:.3f} {v_a['interval_90'][1]:.3f}",
            f"{prefix}_log_evidence": d.get("log_evidence"),
            f"{prefix}_log_evidence_error": d.get("log_evidence_error")}


def importance_posterior_figures(path: str) -> dict[str, Any]:
    """``crashrecon posterior --sampler importance`` at its defaults, all kernel threads.

    Printed beside the nested sampler's: its crashes, ESS, k-hat, wall time, V_A and log Z;
    ``posterior_importance_handover`` says whether it handed over to the nested sampler
    (then the other figures are the handover's, the importance stage's k-hat apart).
    """
    from crashrecon.identify.posterior.options import ImportanceOptions

    posterior, summary, wall = timed_posterior(path, ImportanceOptions(workers=os.cpu_count() or 1))
    d = summary["diagnostics"]
    own = d["handover"]["importance"] if "handover" in d else d
    return {"posterior_importance_wall_s": wall,
            "posterior_importance_evaluations": posterior.evaluations,
            "posterior_importance_ess_min": d["ess_min"],
            "posterior_importance_ess_kish": d["ess_kish"],
            "posterior_importance_khat": own["khat"],
            "posterior_importance_r_hat_max": d["r_hat_max"],
            "posterior_importance_rounds": own["rounds"],
            "posterior_importance_converged": str(d["converged"]),
            "posterior_importance_handover": str("handover" in d),
            **answer_figures("posterior_importance", summary)}


def emcee_posterior_figures(path: str) -> dict[str, Any]:
    """``crashrecon posterior --sampler emcee`` at its defaults, all kernel threads."""
    from crashrecon.identify.posterior.options import EmceeOptions

    posterior, summary, wall = timed_posterior(path, EmceeOptions(workers=os.cpu_count() or 1))
    d = summary["diagnostics"]
    return {"posterior_emcee_wall_s": wall, "posterior_emcee_evaluations": posterior.evaluations,
            "posterior_emcee_steps": d["steps"], "posterior_emcee_ess_min": d["ess_min"],
            "posterior_emcee_r_hat_max": d["r_hat_max"],
            "posterior_emcee_converged": str(d["converged"])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenarios/jari1.yaml")
    parser.add_argument("--runouts", type=int, default=200)
    parser.add_argument("--quick", action="store_true", help="skip the pymunk identification")
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}")
    print(f"scenario: {args.scenario}")
    for name, value in time_engines(args.scenario, args.runouts).items():
        print(f"{name}: {value:.6g}" if isinstance(value, float) else f"{name}: {value}")
    for name, value in time_forward_model(args.scenario).items():
        print(f"{name}: {value:.6g}" if isinstance(value, float) else f"{name}: {value}")
    batch = bench_identification(args.scenario, engine="batch")
    print(f"identify_batch_wall_s: {batch['wall_s']:.3f}")
    print(f"identify_batch_cost: {batch['cost']:.9g}")
    print(f"identify_batch_simulations: {batch['simulations']}")
    for phase in ("sampling", "starts", "refinement"):
        print(f"identify_batch_{phase}_wall_s: {batch[f'{phase}_wall_s']:.3f}")
    one = bench_identification(args.scenario, engine="batch", workers=1)
    print(f"identify_batch_1_worker_wall_s: {one['wall_s']:.3f}")
    print(f"identify_batch_1_worker_cost: {one['cost']:.9g}")
    for name, value in posterior_figures(args.scenario).items():
        print(f"{name}: {value:.6g}" if isinstance(value, float) else f"{name}: {value}")
    for name, value in importance_posterior_figures(args.scenario).items():
        print(f"{name}: {value:.6g}" if isinstance(value, float) else f"{name}: {value}")
    for name, value in emcee_posterior_figures(args.scenario).items():
        print(f"{name}: {value:.6g}" if isinstance(value, float) else f"{name}: {value}")
    for name, value in bench_momentum(args.scenario).items():
        print(f"{name}: {value:.4g}")
    for name, value in dt_budget_figures(200 if args.quick else 1000).items():
        print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}")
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
