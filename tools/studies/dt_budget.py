"""The run-out time step from an error budget: prints a table and ``name: value`` lines.

    python tools/studies/dt_budget.py [--cases 1000] [--dts 1,2,5,10]
                                      [--integrators euler,trapezoid] [--scenarios A.yaml,...]

For each scenario (the three JARI tests and tests/data/twin.yaml) it draws
Sobol' samples in the scenario's bounds, keeps the first ``--cases``
physically consistent ones (paper eqs. 2-4), runs both vehicles of each out
with the batch engine at each time step and at the reference step 0.25 ms
(same integrator), and reports the largest shift of the rest pose of the
reference points: position [m] and yaw [deg].  Cases in which a vehicle is
still moving at the time cap at the reference step are left out (they are
infeasible for the identification) and counted.

The budget (issue 13): the largest shift must stay below 1 % of the
admissible position error (1 m for JARI: 1 cm) and 1 % of the admissible yaw
error (17 deg: 0.17 deg).  The result is written into sim/settings.py's
docstring and the README by hand.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import Any

import numpy as np
from crashrecon.identify.search.sample import sobol_samples
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import apply_impact, is_consistent, post_impact, pre_impact, run_outs
from crashrecon.sim.scenario import SIDES, Scenario, load_scenario

SCENARIOS = ("scenarios/jari1.yaml", "scenarios/jari4.yaml", "scenarios/jari5.yaml",
             "tests/data/twin.yaml")  # fmt: skip
REFERENCE_DT = 2.5e-4  # [s]
BUDGET_FRACTION = 0.01  # [-] of the admissible errors


def consistent_rows(scenario: Scenario, count: int, seed: int = 3) -> np.ndarray:
    """The first ``count`` consistent Sobol' rows of the scenario's bounds."""
    space = ParameterSpace.from_bounds(scenario.bounds)
    drawn = 1 << max(1, (4 * count - 1).bit_length())
    while True:
        rows = sobol_samples(space, drawn, seed)
        pre = pre_impact(scenario, rows)
        keep = np.flatnonzero(is_consistent(scenario, rows, apply_impact(scenario, rows, pre)))
        if keep.size >= count or drawn >= 1 << 20:
            return rows[keep[:count]]
        drawn *= 4


def rest_poses(scenario: Scenario, rows: np.ndarray, dt: float, integrator: str):
    """(x, y, yaw, at_rest) of the reference points, (N, 2) each (columns A, B)."""
    settings = replace(scenario.settings, dt=dt, integrator=integrator)
    pre = pre_impact(scenario, rows)
    post = post_impact(scenario, pre, apply_impact(scenario, rows, pre))
    rest, _ = run_outs(scenario, rows, post, engine="batch", settings=settings)
    stack = lambda d: np.stack([d[s] for s in SIDES], axis=-1)  # noqa: E731
    return stack(rest.x), stack(rest.y), stack(rest.yaw), stack(rest.at_rest)


def shifts(scenario: Scenario, rows: np.ndarray, dts: list[float], integrator: str) -> dict:
    """Largest position [m] and yaw [deg] shift against REFERENCE_DT, per dt."""
    rx, ry, ryaw, rrest = rest_poses(scenario, rows, REFERENCE_DT, integrator)
    valid = rrest.all(axis=1)
    out: dict[Any, Any] = {"cases": int(valid.sum()), "capped": int((~valid).sum())}
    for dt in dts:
        x, y, yaw, _ = rest_poses(scenario, rows, dt, integrator)
        position = np.hypot(x - rx, y - ry)[valid]
        turn = np.degrees(np.abs(yaw - ryaw))[valid]
        out[dt] = (float(position.max()), float(np.percentile(position, 99)),
                   float(turn.max()), float(np.percentile(turn, 99)))  # fmt: skip
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--dts", default="1,2,5,10", help="time steps [ms], comma-separated")
    parser.add_argument("--integrators", default="euler,trapezoid")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    args = parser.parse_args()
    dts = [float(v) * 1e-3 for v in args.dts.split(",")]
    print(f"reference dt: {REFERENCE_DT * 1e3:g} ms; shifts of the rest pose (reference "
          f"points, both vehicles): max / 99th percentile")  # fmt: skip
    print("| integrator | scenario | cases | dt [ms] | position max [mm] | p99 [mm] | "
          "yaw max [deg] | p99 [deg] | within budget |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    worst: dict[tuple[str, float], tuple[float, float, bool]] = {}
    for integrator in args.integrators.split(","):
        for path in args.scenarios.split(","):
            scenario = load_scenario(path)
            budget_m = BUDGET_FRACTION * scenario.admissible_position
            budget_deg = BUDGET_FRACTION * np.degrees(scenario.admissible_yaw)
            rows = consistent_rows(scenario, args.cases)
            table = shifts(scenario, rows, dts, integrator)
            for dt in dts:
                pos, pos99, yaw, yaw99 = table[dt]
                ok = pos < budget_m and yaw < budget_deg
                print(f"| {integrator} | {scenario.name} | {table['cases']} | {dt * 1e3:g} | "
                      f"{pos * 1e3:.3g} | {pos99 * 1e3:.3g} | {yaw:.3g} | {yaw99:.3g} | "
                      f"{'yes' if ok else 'no'} |")  # fmt: skip
                key = (integrator, dt)
                prev = worst.get(key, (0.0, 0.0, True))
                worst[key] = (max(prev[0], pos), max(prev[1], yaw), prev[2] and ok)
    for (integrator, dt), (pos, yaw, ok) in worst.items():
        tag = f"{integrator}_{dt * 1e3:g}ms"
        print(f"dt_largest_shift_mm_{tag}: {pos * 1e3:.4g}")
        print(f"dt_largest_yaw_shift_deg_{tag}: {yaw:.4g}")
        print(f"dt_within_budget_{tag}: {ok}")


if __name__ == "__main__":
    main()
