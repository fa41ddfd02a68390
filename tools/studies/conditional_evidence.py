"""Is a sampler's marginal right where it missed the truth? A check by conditional evidence.

    python -m tools.studies.conditional_evidence [--case tbone] [--parameter dir_B_deg]
        [--runs data/calibration_nested] [--twins 3,16 | --missed 90] [--points 9]
        [--workers 2] [--out FILE]

For a calibration twin whose interval missed the truth, the marginal posterior density of
one parameter theta_k at a value v is, up to a constant, prior(v) Z(v): Z(v) is the evidence
of the same data with theta_k fixed at v and every other parameter free (Bayes' rule on the
split theta = (theta_k, rest)). Each Z(v) is a nested-sampling computation of the 10
remaining parameters, made apart from the 11-parameter posterior the twin's interval came
from. On ``--points`` values spaced one posterior sd apart (from the twin's recorded 90 %
interval) around its median, and at the truth, the density log prior + log Z is joined
piecewise-linearly and integrated: the quantile of the truth in that marginal is the rank the
truth should have had. If the sampler's tails were too thin (truths outside because it
missed mass there), that quantile would sit well inside (0, 1) while the sampler's rank is
at 0 or 99; if both agree, the truth lies in the posterior's tail and the miss is the chance
every calibrated interval has.

Twins are rebuilt with ``identify.checks.calibration.make_twin`` and checked against their record
(the same measured rest poses). Each evidence: 2 runs of 64 live points with walks of 100
steps (the calibration's run size), seeded by the twin and the point. The twins are read from
the calibration's pack (``--runs``: data/calibration_nested_<case>.jsonl.gz, data/README.md);
docs/calibration.md shows the check's table when ``--out`` is
data/conditional_evidence_<case>.json. The marginal's arithmetic is
``identify.checks.evidence``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from crashrecon.identify.checks.calibration import make_twin
from crashrecon.identify.checks.evidence import truth_quantile
from crashrecon.identify.posterior.nested import sample_nested
from crashrecon.identify.posterior.options import NestedOptions
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.calibration_pack import read_pack
from crashrecon.tools.output import write_atomic

Z90 = 1.6448536269514722  # the standard normal's 95th percentile: a 90 % interval is 2 Z90 sd
EVIDENCE_RUNS = 2


def log_evidence_at(task: tuple) -> tuple[float, float, int]:
    """log Z of a twin's data with one parameter fixed; its error; the crashes it took."""
    twin_scenario, name, value, seed = task
    bounds = dict(twin_scenario.bounds)
    bounds[name] = (value, value)
    priors = {k: p for k, p in twin_scenario.priors.items() if k != name}
    scenario = dataclasses.replace(twin_scenario, priors=priors)
    options = NestedOptions(runs=EVIDENCE_RUNS, max_runs=EVIDENCE_RUNS, seed=seed)
    posterior = sample_nested(scenario, options, bounds=bounds)
    record = posterior.sampler_record
    return (float(record["log_evidence"]), float(record["log_evidence_error"]),
            int(posterior.evaluations))  # fmt: skip


def evidence_seed(seed: int, index: int, point: int) -> int:
    """The nested runs' seed of one evidence: a function of the twin and the point alone."""
    return int(np.random.SeedSequence([seed, index, 11, point]).generate_state(1)[0])


def check_twin(case: str, record: dict, name: str, seed: int, points: int,
               pool: ProcessPoolExecutor) -> dict:  # fmt: skip
    base = load_scenario(f"scenarios/{case}.yaml")
    i = int(record["index"])
    twin = make_twin(base, i, seed)
    for side in ("A", "B"):  # the rebuilt twin is the recorded one
        pose, saved = twin.scenario.measured_rest[side], record["measured_rest"][side]
        assert math.isclose(pose.x, saved["x_m"], abs_tol=1e-9), (i, side)
        assert math.isclose(math.degrees(pose.yaw), saved["yaw_deg"], abs_tol=1e-7), (i, side)
    prior = JointPrior.from_specs(ParameterSpace.from_bounds(base.bounds), base.priors)
    low, high = base.bounds[name]
    truth = float(record["truth"][name])
    median = float(record["posterior"][name]["median"])
    lo90, hi90 = record["posterior"][name]["interval_90"]
    sd = (hi90 - lo90) / (2 * Z90)
    grid = median + sd * (np.arange(points) - (points - 1) / 2)
    values = np.unique(np.clip(np.append(grid, truth), low, high))
    started = time.perf_counter()
    tasks = [(twin.scenario, name, float(v), evidence_seed(seed, i, k))
             for k, v in enumerate(values)]  # fmt: skip
    results = list(pool.map(log_evidence_at, tasks))
    log_z = np.array([r[0] for r in results])
    log_prior = prior.priors[name].log_pdf(values)
    quantile = truth_quantile(values, log_prior + log_z, truth, low, high)
    return {"index": i, "truth": truth, "median": median, "interval_90": [lo90, hi90],
            "rank": int(record["ranks"][name]), "rank_draws": int(record["rank_draws"]),
            "evidence_quantile": quantile, "values": values.tolist(),
            "log_z": log_z.tolist(), "log_z_error": [r[1] for r in results],
            "log_prior": log_prior.tolist(), "crashes": sum(r[2] for r in results),
            "seconds": time.perf_counter() - started}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", default="tbone")
    parser.add_argument("--parameter", default="dir_B_deg")
    parser.add_argument("--runs", default="data/calibration_nested",
                        help="the calibration's packed twins: <runs>_<case>.jsonl.gz")
    parser.add_argument("--twins", default=None, help="comma-separated indices")
    parser.add_argument("--missed", type=int, default=90,
                        help="with no --twins: every twin whose interval of this level missed")
    parser.add_argument("--points", type=int, default=9)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=None, help="JSON of the results (default: print)")
    args = parser.parse_args(argv)
    if args.parameter not in PARAMETER_NAMES:
        parser.error(f"--parameter: {args.parameter!r} is not one of {', '.join(PARAMETER_NAMES)}")
    calibration, _ = read_pack(f"{args.runs}_{args.case}.jsonl.gz")
    records = calibration["twins"]
    if args.twins:
        wanted = {int(t) for t in args.twins.split(",")}
        records = [r for r in records if r["index"] in wanted]
    else:
        records = [r for r in records if not r["covered"][args.parameter][str(args.missed)]]
    seed = int(calibration["seed"])
    print(f"{len(records)} twins of {args.case}, {args.parameter}: the truth's quantile in the "
          "marginal from conditional evidences, against the sampler's rank", flush=True)
    results = []
    with ProcessPoolExecutor(args.workers) as pool:
        for record in records:
            r = check_twin(args.case, record, args.parameter, seed, args.points, pool)
            results.append(r)
            print(f"twin {r['index']:3d}: truth {r['truth']:8.3f}, sampler median "
                  f"{r['median']:8.3f} [{r['interval_90'][0]:.3f}, {r['interval_90'][1]:.3f}]"
                  f", rank {r['rank']:2d}/{r['rank_draws']}; evidences: quantile "
                  f"{r['evidence_quantile']:.3f} ({r['crashes']} crashes, {r['seconds']:.0f} s)",
                  flush=True)  # fmt: skip
            if args.out:  # after every twin: a stopped study keeps what it has
                document = {"case": args.case, "parameter": args.parameter, "seed": seed,
                            "runs": args.runs, "points": args.points,
                            "evidence_runs": EVIDENCE_RUNS, "twins": results}  # fmt: skip
                write_atomic(Path(args.out), (json.dumps(document, indent=1) + "\n").encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
