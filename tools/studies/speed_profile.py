"""Where the time of the default identification, posterior and pymunk run-out goes.

    python -m tools.studies.speed_profile [--scenario scenarios/jari1.yaml]

Prints ``name: value`` lines, the profile behind the speed paragraph of the README:

* ``identify_*``: the default identification on every core, its phases (sampling,
  Pareto starts, refinement); then the refinement again in this process, the
  kernel's seconds (time inside ``run_out_batch``) apart from the Python around
  it, per lockstep round; and the sampling stage's kernel seconds in one process.
* ``posterior_run_*``: one run of the default nested sampler (64 live points) in
  this process on the serial kernel; the default posterior is ``runs / cores``
  such runs on each core.
* ``pymunk_us_*``: one pymunk step with no velocity callback, with an empty one,
  with one that only reads the angle and sets the velocity, the plain-float tyre
  law of one vehicle, and the whole run-out per step.

The kernel seconds are taken by wrapping ``sim.case.run_out_batch`` here, in the
study, so nothing in ``sim`` or ``identify`` carries timers.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
import timeit

import crashrecon.sim.case
import numpy as np
from crashrecon.identify.search.driver import IdentifyOptions, identify
from crashrecon.identify.search.refine import refine_lockstep
from crashrecon.sim.batch import set_kernel_threads
from crashrecon.sim.case import simulate_cases
from crashrecon.sim.scenario import load_scenario


@contextlib.contextmanager
def kernel_clock():
    """Seconds, calls and vehicle-steps spent in the batch engine while the block runs."""
    totals = {"seconds": 0.0, "calls": 0, "vehicle_steps": 0.0}
    engine = crashrecon.sim.case.run_out_batch

    def timed(setups, starts, settings, **options):
        started = time.perf_counter()
        rest = engine(setups, starts, settings, **options)
        totals["seconds"] += time.perf_counter() - started
        totals["calls"] += 1
        totals["vehicle_steps"] += float(np.sum(np.round(rest.time / settings.dt)))
        return rest

    crashrecon.sim.case.run_out_batch = timed
    try:
        yield totals
    finally:
        crashrecon.sim.case.run_out_batch = engine


def identification_profile(path: str) -> dict[str, float]:
    scenario = load_scenario(path)
    cores = os.cpu_count() or 1
    identify(scenario, options=IdentifyOptions(workers=cores))  # warm: compile, caches
    found = identify(scenario, options=IdentifyOptions(workers=cores))
    figures = {"identify_wall_s": found.wall_s,
               **{f"identify_{k}_wall_s": v for k, v in found.phase_wall_s.items()}}  # fmt: skip
    starts = [(found.sampling.rows[i], float(found.sampling.costs[i]))
              for i in found.start_indices]  # fmt: skip
    set_kernel_threads(cores)
    with kernel_clock() as kernel:
        started = time.perf_counter()
        results = refine_lockstep(scenario, found.space, starts,
                                  max_evaluations=found.options.max_evaluations)
        wall = time.perf_counter() - started
    set_kernel_threads(None)
    rounds = kernel["calls"]
    crashes = sum(result.nfev for result in results)
    figures.update({
        "identify_refinement_in_process_wall_s": wall,
        "identify_refinement_rounds": rounds,
        "identify_refinement_kernel_s": kernel["seconds"],
        "identify_refinement_python_s": wall - kernel["seconds"],
        "identify_refinement_kernel_ms_per_round": 1e3 * kernel["seconds"] / rounds,
        "identify_refinement_python_ms_per_round": 1e3 * (wall - kernel["seconds"]) / rounds,
        "identify_refinement_steps_per_vehicle": kernel["vehicle_steps"] / (2 * crashes),
    })  # fmt: skip
    set_kernel_threads(1)
    with kernel_clock() as kernel:
        started = time.perf_counter()
        simulate_cases(scenario, found.sampling.rows)
        wall = time.perf_counter() - started
    set_kernel_threads(None)
    figures.update({
        "identify_sampling_one_process_wall_s": wall,
        "identify_sampling_kernel_s": kernel["seconds"],
        "identify_sampling_ns_per_vehicle_step": 1e9 * kernel["seconds"] / kernel["vehicle_steps"],
    })  # fmt: skip
    return figures


def posterior_profile(path: str) -> dict[str, float]:
    from crashrecon.identify.posterior.nested import sample_nested
    from crashrecon.identify.posterior.options import NestedOptions

    scenario = load_scenario(path)
    set_kernel_threads(1)
    with kernel_clock() as kernel:
        started = time.perf_counter()
        posterior = sample_nested(scenario, NestedOptions(workers=1, runs=1, max_runs=1))
        wall = time.perf_counter() - started
    set_kernel_threads(None)
    return {
        "posterior_run_wall_s": wall,
        "posterior_run_crashes": posterior.evaluations,
        "posterior_run_kernel_s": kernel["seconds"],
        "posterior_run_python_s": wall - kernel["seconds"],
        "posterior_run_ns_per_vehicle_step": 1e9 * kernel["seconds"] / kernel["vehicle_steps"],
        "posterior_run_steps_per_vehicle": kernel["vehicle_steps"] / (2 * posterior.evaluations),
        "posterior_run_python_us_per_crash": 1e6 * (wall - kernel["seconds"])
        / posterior.evaluations,
    }


def pymunk_profile(path: str, runouts: int = 30) -> dict[str, float]:
    import pymunk
    from crashrecon.sim.engine_pymunk import run_out
    from crashrecon.sim.impact import BodyState
    from crashrecon.sim.tyres import wheel_rows, wheels_force

    from tools.studies.bench import runout_cases

    steps = 2000

    def per_step(velocity_func) -> float:
        space = pymunk.Space()
        body = pymunk.Body(1000.0, 2000.0)
        body.velocity = (5.0, 1.0)
        space.add(body)
        if velocity_func is not None:
            body.velocity_func = velocity_func
        started = time.perf_counter()
        for _ in range(steps):
            space.step(0.001)
        return 1e6 * (time.perf_counter() - started) / steps

    def setters(body, gravity, damping, dt) -> None:
        body.angle  # noqa: B018 (the read the callback makes)
        pymunk.Body.velocity.fset(body, (1.0, 2.0))
        pymunk.Body.angular_velocity.fset(body, 0.1)

    setups, post = runout_cases(path, runouts)
    settings = load_scenario(path).settings
    wheels, law = wheel_rows(setups[0]), (setups[0].mu, setups[0].rolling, setups[0].alpha_max)
    law_us = 1e6 * timeit.timeit(lambda: wheels_force(wheels, *law, float(post.yaw[0]),
                                                      float(post.vx[0]), float(post.vy[0]),
                                                      float(post.omega[0]), 0.2),
                                 number=20000) / 20000  # fmt: skip
    started = time.perf_counter()
    results = [run_out([setups[i]], [BodyState(post.x[i], post.y[i], post.yaw[i], post.vx[i],
                                                post.vy[i], post.omega[i])], settings)[0]
               for i in range(runouts)]  # fmt: skip
    wall = time.perf_counter() - started
    return {
        "pymunk_us_step_no_callback": per_step(None),
        "pymunk_us_step_empty_callback": per_step(lambda body, gravity, damping, dt: None),
        "pymunk_us_step_angle_and_setters": per_step(setters),
        "pymunk_us_tyre_law_one_vehicle": law_us,
        "pymunk_us_per_step_whole": 1e6 * wall / (sum(r.time for r in results) / settings.dt),
        "pymunk_ms_per_runout": 1e3 * wall / runouts,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenarios/jari1.yaml")
    args = parser.parse_args()
    print(f"scenario: {args.scenario}")
    for profile in (identification_profile, posterior_profile, pymunk_profile):
        for name, value in profile(args.scenario).items():
            print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}")


if __name__ == "__main__":
    main()
