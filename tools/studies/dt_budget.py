"""The run-out time step from an error budget: prints a table and ``name: value`` lines.

    python -m tools.studies.dt_budget [--cases 1000] [--dts 0.5,1,2,5,10]
                                      [--integrators euler,trapezoid] [--scenarios A.yaml,...]
                                      [--write docs/dt_budget.md]

For each scenario (the three JARI tests and tests/data/twin.yaml) it draws
Sobol' samples in the scenario's bounds, keeps the first ``--cases``
physically consistent ones (paper eqs. 2-4), runs both vehicles of each out
with the batch engine at each time step and at the reference step 0.25 ms
(same integrator), and reports the largest shift of the rest pose of the
reference points: position [m] and yaw [deg].  Cases in which a vehicle is
still moving at the time cap at the reference step are left out (they are
infeasible for the identification) and counted.

The budget: the largest shift must stay below 1 % of the admissible position
error (1 m for JARI: 1 cm) and 1 % of the admissible yaw error (17 deg: 0.17 deg),
so that the time step's error is a small part of what a reconstruction may miss by.

``--write docs/dt_budget.md`` writes the tables as the document that sim/settings.py,
docs/model.md and docs/performance.md cite; it holds no timing, so the same code gives
the same file.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from crashrecon.identify.search.sample import sobol_samples
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import apply_impact, is_consistent, post_impact, pre_impact, run_outs
from crashrecon.sim.scenario import SIDES, Scenario, load_scenario

SCENARIOS = ("scenarios/jari1.yaml", "scenarios/jari4.yaml", "scenarios/jari5.yaml",
             "tests/data/twin.yaml")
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
                   float(turn.max()), float(np.percentile(turn, 99)))
    return out


def budget_table(args) -> tuple[list[dict[str, Any]], dict[str, tuple[float, float]]]:
    """One record per (integrator, scenario, dt), and each scenario's budget [m, deg]."""
    dts = [float(v) * 1e-3 for v in args.dts.split(",")]
    records: list[dict[str, Any]] = []
    budgets: dict[str, tuple[float, float]] = {}
    for integrator in args.integrators.split(","):
        for path in args.scenarios.split(","):
            scenario = load_scenario(path)
            budget_m = BUDGET_FRACTION * scenario.admissible_position
            budget_deg = BUDGET_FRACTION * float(np.degrees(scenario.admissible_yaw))
            budgets[scenario.name] = (budget_m, budget_deg)
            table = shifts(scenario, consistent_rows(scenario, args.cases), dts, integrator)
            for dt in dts:
                pos, pos99, yaw, yaw99 = table[dt]
                records.append({"integrator": integrator, "scenario": scenario.name,
                                "cases": table["cases"], "capped": table["capped"], "dt": dt,
                                "position": pos, "position_p99": pos99, "yaw": yaw,
                                "yaw_p99": yaw99, "ok": pos < budget_m and yaw < budget_deg})
    return records, budgets


def _figure(value: float) -> str:
    """Three significant digits, without an exponent."""
    return f"{value:.0f}" if abs(value) >= 1000 else f"{value:.3g}"


def document(records: list[dict[str, Any]], budgets: dict[str, tuple[float, float]],
             cases: int) -> str:
    """The tables as Markdown: largest shifts, then 99th percentiles, scheme x scenario."""
    names = list(dict.fromkeys(r["scenario"] for r in records))
    rows = list(dict.fromkeys((r["integrator"], r["dt"]) for r in records))
    cell = {(r["integrator"], r["dt"], r["scenario"]): r for r in records}

    def table(position: str, yaw: str, marked: bool) -> list[str]:
        lines = ["| step, dt | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
        for integrator, dt in rows:
            cells = []
            for name in names:
                r = cell[(integrator, dt, name)]
                text = f"{_figure(r[position] * 1e3)} / {_figure(r[yaw])}"
                cells.append(f"**{text}**" if marked and not r["ok"] else text)
            label = {"euler": "Chipmunk's Euler order", "trapezoid": "trapezoid"}[integrator]
            default = " (default)" if (integrator, dt) == ("trapezoid", 1e-3) else ""
            lines.append(f"| {label}, {dt * 1e3:g} ms{default} | " + " | ".join(cells) + " |")
        return lines

    capped = {name: cell[(rows[0][0], rows[0][1], name)]["capped"] for name in names}
    left_out = ", ".join(f"{name}: {n}" for name, n in capped.items() if n) or "none here"
    budget = "; ".join(f"{name}: {m * 1e3:.3g} mm and {deg:.3g} deg"
                       for name, (m, deg) in budgets.items())
    if len(set(budgets.values())) == 1:
        m, deg = next(iter(budgets.values()))
        budget = f"{m * 1e3:.3g} mm and {deg:.3g} deg in every scenario here"
    return "\n".join([
        "# The run-out time step: its error budget",
        "",
        "Generated by `python -m tools.studies.dt_budget --write docs/dt_budget.md`; do not "
        "edit by hand. `sim/settings.py`, [model.md](model.md#post-impact-vehicle) and "
        "[performance.md](performance.md) cite it.",
        "",
        f"For each scenario, the first {cases} physically consistent Sobol' samples of its "
        "bounds (paper eqs. 2-4) are run out by the batch engine at each time step, and at "
        "0.25 ms with the same scheme as the reference. A case in which a vehicle is still "
        f"moving at the time cap at the reference step is left out ({left_out}). The budget "
        "is 1 % of the scenario's admissible errors: " + budget + ". The twin is "
        "`tests/data/twin.yaml`.",
        "",
        "Largest shift of either vehicle's rest pose (reference point) against the "
        "reference, position [mm] / yaw [deg]; a bold cell misses the budget:",
        "",
        *table("position", "yaw", True),
        "",
        "The 99th percentile of the same shifts:",
        "",
        *table("position_p99", "yaw_p99", False),
        "",
    ])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--dts", default="0.5,1,2,5,10", help="time steps [ms], comma-separated")
    parser.add_argument("--integrators", default="euler,trapezoid")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--write", metavar="PATH", help="also write the tables as Markdown")
    args = parser.parse_args()
    records, budgets = budget_table(args)
    print(f"reference dt: {REFERENCE_DT * 1e3:g} ms; shifts of the rest pose (reference "
          f"points, both vehicles): max / 99th percentile")
    print("| integrator | scenario | cases | dt [ms] | position max [mm] | p99 [mm] | "
          "yaw max [deg] | p99 [deg] | within budget |")
    print("|---|---|---|---|---|---|---|---|---|")
    worst: dict[tuple[str, float], tuple[float, float, bool]] = {}
    for r in records:
        print(f"| {r['integrator']} | {r['scenario']} | {r['cases']} | {r['dt'] * 1e3:g} | "
              f"{r['position'] * 1e3:.3g} | {r['position_p99'] * 1e3:.3g} | {r['yaw']:.3g} | "
              f"{r['yaw_p99']:.3g} | {'yes' if r['ok'] else 'no'} |")
        key = (r["integrator"], r["dt"])
        prev = worst.get(key, (0.0, 0.0, True))
        worst[key] = (max(prev[0], r["position"]), max(prev[1], r["yaw"]), prev[2] and r["ok"])
    for (integrator, dt), (pos, yaw, ok) in worst.items():
        tag = f"{integrator}_{dt * 1e3:g}ms"
        print(f"dt_largest_shift_mm_{tag}: {pos * 1e3:.4g}")
        print(f"dt_largest_yaw_shift_deg_{tag}: {yaw:.4g}")
        print(f"dt_within_budget_{tag}: {ok}")
    if args.write:
        Path(args.write).write_text(document(records, budgets, args.cases), encoding="utf-8")
        print(f"written: {args.write}")


if __name__ == "__main__":
    main()
