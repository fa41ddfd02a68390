"""Benchmark of ``crashrecon momentum`` with the runout method: prints ``name: value`` lines.

    python tools/studies/bench_momentum.py [SCENARIO] [--repeat N]

``momentum_runout_wall_s`` is the wall time of the whole command as a user runs it (a fresh
``crashrecon`` process: interpreter start, imports, numba's cached kernel, both methods, the
table), the best of ``--repeat`` runs (default 3) because the machine is shared.  The target
is 2 s (issue 12).  ``momentum_runout_solve_s`` is the estimate alone in a warm process (the
part identify.estimates.inverse_runout and identify.estimates.runout control) and
``momentum_runout_runouts`` the run-outs it simulates; the ``_cpu_s`` figures are the
process's user + system time, and ``momentum_straight_*`` the same command with
``--method straight`` (no numba: the floor of interpreter start and imports).

tools/studies/bench.py can call ``bench_momentum(path)`` and print its items.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

CRASHRECON = Path(sys.executable).with_name("crashrecon")


def command_wall(path: str, repeat: int = 3, method: str = "runout") -> tuple[float, float]:
    """[s] best wall time and best CPU time (user + system, less sensitive to other users of
    the machine) of ``crashrecon momentum PATH --method METHOD`` in a new process."""
    program = ([str(CRASHRECON)] if CRASHRECON.exists()
               else [sys.executable, "-m", "crashrecon.tools.cli"])
    command = [*program, "momentum", path, "--method", method]
    best, best_cpu = float("inf"), float("inf")
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, env=dict(os.environ))
        best = min(best, time.perf_counter() - started)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        best_cpu = min(best_cpu, cpu)
    return best, best_cpu


def solve_time(path: str) -> tuple[float, int]:
    """[s] the runout estimate in this (warmed) process, and how many run-outs it simulated."""
    from crashrecon.identify.estimates.runout import estimate_runout
    from crashrecon.sim.batch import warm_up
    from crashrecon.sim.scenario import SIDES, load_scenario

    warm_up()
    scenario = load_scenario(path)
    started = time.perf_counter()
    estimate = estimate_runout(scenario)
    wall = time.perf_counter() - started
    runouts = sum(r.evaluations for s in SIDES for r in {id(x): x for x in
                                                         estimate.inverse[s].values()}.values())
    return wall, runouts


def bench_momentum(path: str = "scenarios/jari1.yaml", *, repeat: int = 3) -> dict[str, float]:
    solve, runouts = solve_time(path)
    wall, cpu = command_wall(path, repeat)
    straight_wall, straight_cpu = command_wall(path, repeat, "straight")
    return {"momentum_runout_wall_s": wall, "momentum_runout_cpu_s": cpu,
            "momentum_straight_wall_s": straight_wall, "momentum_straight_cpu_s": straight_cpu,
            "momentum_runout_solve_s": solve, "momentum_runout_runouts": runouts}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="scenarios/jari1.yaml")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"scenario: {args.scenario}")
    for name, value in bench_momentum(args.scenario, repeat=args.repeat).items():
        print(f"{name}: {value:.3f}" if isinstance(value, float) else f"{name}: {value}")


if __name__ == "__main__":
    main()
