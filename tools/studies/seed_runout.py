"""Does the runout estimate help the identification?  Prints a markdown table.

    python -m tools.studies.seed_runout [--workers W] [--samples N]

For JARI 1, JARI 4 and two twins made by replay (tests/data/twin.yaml, a straight approach,
friction inside the twin's 0.7-0.9 range), it measures:

* ``--bounds auto`` centred on the straight estimate (before issue 12) against centred on the
  runout estimate (now the default): the identification's best cost (eq. 6) and its speed
  errors against the measured (JARI: V_A only) or true (twin) speeds, and whether the searched
  box contains them;
* a Nelder-Mead start seeded at the runout estimate (its speeds, the headings, no yaw rate, the
  implied restitution and impulse ratio clipped into their bounds, nominal friction), inside
  the runout-centred bounds, against the identification's own best.

The identification is ``identify.search.driver.identify`` with the CLI's defaults (4096 samples,
10 starts, batch engine, seed 0).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml
from crashrecon.identify.estimates.bounds import auto_bounds
from crashrecon.identify.estimates.momentum import estimate_momentum
from crashrecon.identify.estimates.runout import estimate_runout
from crashrecon.identify.search.driver import IdentifyOptions, identify
from crashrecon.identify.search.refine import penalised_costs, refine
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import named_to_row, row_to_named, simulate_case, simulate_cases
from crashrecon.sim.scenario import SIDES, Scenario, load_scenario

TWIN = Path("tests/data/twin.yaml")
TWINS = {  # V_A, V_B [m/s], a_deg, e, lambda, f_A, f_B: a straight approach, no yaw rate
    "twin T-bone": (15.5, 8.5, 0.0, 0.2, 0.4, 0.8, 0.8),
    "twin oblique": (12.0, 7.0, 10.0, 0.15, 0.3, 0.75, 0.85),
}


def twin_scenario(folder: Path, name: str) -> tuple[Scenario, dict[str, float]]:
    speed_a, speed_b, angle, restitution, ratio, f_a, f_b = TWINS[name]
    scenario = load_scenario(TWIN)
    parameters = scenario.middle()
    parameters.update(V_A=speed_a, V_B=speed_b, a_deg=angle, e=restitution, f_A=f_a, f_B=f_b,
                      omega_A=0.0, omega_B=0.0, **{"lambda": ratio})  # fmt: skip
    record = simulate_case(scenario, parameters, engine="pymunk")
    doc = yaml.safe_load(TWIN.read_text())
    for s in SIDES:
        rest = record.rest[s]
        doc["rest"][s] = {"x_m": rest["x"], "y_m": rest["y"], "yaw_deg": rest["yaw_deg"]}
    path = folder / f"{name.replace(' ', '_')}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_scenario(path), {"V_A": speed_a, "V_B": speed_b}


def seeded_row(scenario: Scenario, bounds: dict) -> np.ndarray:
    """The runout estimate as one parameter row, clipped into ``bounds``."""
    estimate = estimate_runout(scenario)
    named = {name: 0.5 * (lo + hi) for name, (lo, hi) in bounds.items()}
    implied = estimate.impact["nominal"]
    named.update(V_A=estimate.speed["A"].nominal, V_B=estimate.speed["B"].nominal,
                 omega_A=0.0, omega_B=0.0, a_deg=math.degrees(implied.angle))  # fmt: skip
    if math.isfinite(implied.restitution):
        named["e"] = implied.restitution
    if math.isfinite(implied.impulse_ratio):
        named["lambda"] = implied.impulse_ratio
    for s in SIDES:
        named[f"dir_{s}_deg"] = math.degrees(estimate.directions[s])
    for name, (lo, hi) in bounds.items():
        named[name] = min(max(named[name], lo), hi)
    return named_to_row(named)


def run(scenario: Scenario, bounds: dict, options: IdentifyOptions) -> dict:
    started = time.perf_counter()
    found = identify(replace(scenario), bounds, options)
    best = row_to_named(found.best_row)
    return {"cost": found.best_cost, "V_A": best["V_A"], "V_B": best["V_B"],
            "wall_s": time.perf_counter() - started, "bounds": bounds}  # fmt: skip


def seeded(scenario: Scenario, bounds: dict) -> dict:
    row = seeded_row(scenario, bounds)
    space = ParameterSpace.from_bounds(bounds)
    start_cost = float(penalised_costs(scenario, simulate_cases(scenario, row[None, :]))[0])
    result = refine(scenario, space, row, start_cost, max_evaluations=800)
    best = row_to_named(result.row)
    return {"start_cost": start_cost, "cost": result.cost, "V_A": best["V_A"],
            "V_B": best["V_B"]}  # fmt: skip


def error(value: float, reference: float | None) -> str:
    return "n/a" if reference is None else f"{100 * (value - reference) / reference:+.1f} %"


def inside(bounds: dict, name: str, reference: float | None) -> str:
    if reference is None:
        return "n/a"
    lo, hi = bounds[name]
    return "yes" if lo <= reference <= hi else "no"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--samples", type=int, default=4096)
    args = parser.parse_args()
    options = IdentifyOptions(samples=args.samples, starts=10, workers=args.workers, seed=0)
    folder = Path(tempfile.mkdtemp(prefix="seed_runout_"))
    cases: dict[str, tuple[Scenario, dict[str, float]]] = {}
    for case in ("jari1", "jari4"):
        scenario = load_scenario(f"scenarios/{case}.yaml")
        cases[case] = (scenario, dict(scenario.reference))
    for name in TWINS:
        cases[name] = twin_scenario(folder, name)
    print("| case | bounds centred on | V_A box | V_A in box | V_B box | V_B in box | cost | "
          "V_A | err A | V_B | err B |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for case, (scenario, reference) in cases.items():
        centres = {"straight": auto_bounds(scenario, estimate_momentum(scenario))[0],
                   "runout": auto_bounds(scenario)[0]}  # fmt: skip
        for label, bounds in centres.items():
            r = run(scenario, bounds, options)
            print(f"| {case} | {label} | {bounds['V_A'][0]:.2f}-{bounds['V_A'][1]:.2f} | "
                  f"{inside(bounds, 'V_A', reference.get('V_A'))} | "
                  f"{bounds['V_B'][0]:.2f}-{bounds['V_B'][1]:.2f} | "
                  f"{inside(bounds, 'V_B', reference.get('V_B'))} | {r['cost']:.3f} | "
                  f"{r['V_A']:.2f} | {error(r['V_A'], reference.get('V_A'))} | {r['V_B']:.2f} | "
                  f"{error(r['V_B'], reference.get('V_B'))} |", flush=True)  # fmt: skip
        s = seeded(scenario, centres["runout"])
        print(f"| {case} | runout, one start seeded at the estimate (start cost "
              f"{s['start_cost']:.3f}) | | | | | {s['cost']:.3f} | {s['V_A']:.2f} | "
              f"{error(s['V_A'], reference.get('V_A'))} | {s['V_B']:.2f} | "
              f"{error(s['V_B'], reference.get('V_B'))} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
