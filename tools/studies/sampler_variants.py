"""Does another proposal give a calibration twin's marginals another width? Sampler variants.

    python -m tools.studies.sampler_variants [--case tbone] [--twins 1,3] [--runs 8]
        [--variants default,facc25,rslice] [--parameters dir_B_deg,V_A,V_B] [--seed 0]
        [--workers 2] [--out FILE]

A calibration twin's interval can miss its truth because the truth lies in the posterior's
tail (the chance every calibrated interval has) or because the sampler's marginal is too
narrow. The second leaves a trace: another sampler, run on the same twin, gives wider
intervals. For each twin (rebuilt with ``identify.checks.calibration.make_twin``: the calibration's
own truth and noisy rest poses) and each variant, ``--runs`` nested runs of 64 live points
(``live256``: 256) are made (``posterior.nested.nested_run``, seeded as the calibration seeds
a twin's runs, so the default variant's first runs are the calibration's own), merged, and
the weighted 5, 25, 50, 75 and 95 % points of each parameter printed with the crashes they
took. The printed lines of a run are kept in data/ (data/sampler_variants_tbone_vb.txt: its
first line says how it was made; data/README.md).

Variants (dynesty's proposal options; ``default`` is the posterior's):
  default   random walks of 100 steps, target acceptance 0.5
  facc25    the same walks, target acceptance 0.25 (larger steps)
  walks300  random walks of 300 steps
  rslice    dynesty's random-direction slice sampling (14 slices: dynesty's 3 + d), no step
            size to tune
  rslice30  the same, 30 slices
  live256   the default proposal, 256 live points a run instead of 64: a sampler that loses
            part of the posterior for want of live points loses less of it with more
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from crashrecon.identify.checks.calibration import derived_seed, make_twin
from crashrecon.identify.posterior.nested import (
    importance_weights,
    merge_runs,
    nested_run,
    run_seed,
)
from crashrecon.identify.posterior.options import NestedOptions
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.calibration_pack import read_pack
from crashrecon.tools.output import write_atomic

VARIANTS: dict[str, dict | None] = {
    "default": None,  # what the posterior runs
    "facc25": {"sample": "rwalk", "walks": NestedOptions().walks, "facc": 0.25},
    "walks300": {"sample": "rwalk", "walks": 300},
    "rslice": {"sample": "rslice"},
    "rslice30": {"sample": "rslice", "slices": 30},
    "live256": None,  # the default proposal with 4 times the live points (LIVE_POINTS)
}
# variants that change the number of live points rather than the proposal
LIVE_POINTS = {"live256": 256}
CASES = {"jari1": "scenarios/jari1.yaml", "tbone": "scenarios/tbone.yaml"}
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)  # the 90 and 50 % central intervals and the median


def one_run(task: tuple):
    scenario, seed, variant = task
    return nested_run(scenario, scenario.bounds, seed, live_points_of(variant),
                      walks=NestedOptions().walks, proposal=VARIANTS[variant])  # fmt: skip


def live_points_of(variant: str) -> int:
    return LIVE_POINTS.get(variant, NestedOptions().live_points)


def weighted_quantiles(values: np.ndarray, weights: np.ndarray) -> list[float]:
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order])
    cumulative /= cumulative[-1]
    return [float(np.interp(q, cumulative, values[order])) for q in QUANTILES]


def summarise(scenario, runs: list, parameters: list[str]) -> dict:
    """The merged runs' weighted quantiles of ``parameters``, in the prior's own units."""
    merged = merge_runs(runs)
    weights = importance_weights(merged)
    prior = JointPrior.from_specs(ParameterSpace.from_bounds(scenario.bounds), scenario.priors)
    rows = prior.rows_from_quantiles(np.asarray(merged["samples_u"]))
    out = {"crashes": sum(r.evaluations for r in runs),
           "ess_kish": float(1.0 / np.sum(weights**2)),
           "log_evidence": float(np.asarray(merged["logz"])[-1])}  # fmt: skip
    for name in parameters:
        out[name] = weighted_quantiles(rows[:, PARAMETER_NAMES.index(name)], weights)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", default="tbone", choices=sorted(CASES))
    parser.add_argument("--twins", default="1,3", help="comma-separated indices")
    parser.add_argument("--runs", type=int, default=8, help="nested runs per twin and variant")
    parser.add_argument("--variants", default="default,facc25,rslice")
    parser.add_argument("--parameters", default="dir_B_deg,V_A,V_B")
    parser.add_argument("--seed", type=int, default=0, help="the calibration's seed")
    parser.add_argument("--calibration", default="data/calibration_nested",
                        help="the calibration whose twins' truths are recorded beside the "
                        "results: its pack <calibration>_<case>.jsonl.gz")  # fmt: skip
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=None, help="JSON lines of the results (default: print)")
    args = parser.parse_args(argv)
    variants = args.variants.split(",")
    parameters = args.parameters.split(",")
    for v in variants:
        if v not in VARIANTS:
            parser.error(f"--variants: {v!r} is not one of {', '.join(VARIANTS)}")
    for name in parameters:
        if name not in PARAMETER_NAMES:
            parser.error(f"--parameters: {name!r} is not one of {', '.join(PARAMETER_NAMES)}")
    if args.runs < 1:
        parser.error(f"--runs: {args.runs} must be at least 1")
    base = load_scenario(CASES[args.case])
    pack = Path(f"{args.calibration}_{args.case}.jsonl.gz")
    saved = read_pack(pack)[0]["twins"] if pack.exists() else []
    records = {record["index"]: record for record in saved}
    lines = []
    with ProcessPoolExecutor(args.workers) as pool:
        for i in (int(t) for t in args.twins.split(",")):
            scenario = make_twin(base, i, args.seed).scenario
            seed = derived_seed(args.seed, i)  # the calibration's posterior seed of twin i
            for variant in variants:
                started = time.perf_counter()
                tasks = [(scenario, run_seed(seed, j), variant) for j in range(args.runs)]
                runs = list(pool.map(one_run, tasks))
                line = {"case": args.case, "twin": i, "variant": variant,
                        "proposal": VARIANTS[variant], "runs": args.runs, "seed": args.seed,
                        "live_points": live_points_of(variant),
                        **summarise(scenario, runs, parameters),
                        "wall_s": time.perf_counter() - started}  # fmt: skip
                if i in records:
                    line["truth"] = {n: records[i]["truth"][n] for n in parameters}
                lines.append(line)
                shown = "; ".join(f"{n} {q05:.2f} / {q50:.2f} / {q95:.2f} (90 % width "
                                  f"{q95 - q05:.2f}, 50 % width {q75 - q25:.2f})"
                                  for n in parameters
                                  for q05, q25, q50, q75, q95 in [line[n]])  # fmt: skip
                print(f"twin {i} {variant:9s} {line['crashes']:8d} crashes: {shown}", flush=True)
                if args.out:  # after every variant: a stopped study keeps what it has
                    text = "".join(json.dumps(x) + "\n" for x in lines)
                    write_atomic(Path(args.out), text.encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
