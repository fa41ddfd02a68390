"""Simulation-based calibration of the nested sampler, on the calibration's own twins.

    python -m tools.studies.nested_calibration [--case scenarios/jari1.yaml] [--twins 30]
        [--runs 4] [--nlive 64] [--workers 2] [--out data/nested_calibration_jari1.jsonl.gz]

Before dynesty can replace emcee in ``crashrecon posterior`` it must pass the
test emcee is held to (docs/calibration_emcee.md): over twins whose truth is known,
do its 90 % intervals hold the truth 90 % of the time?  The twins are those of
``crashrecon calibrate`` (``identify.checks.calibration.make_twin``, seed 0): the same
truths and the same noisy rest poses, so each can be set beside the emcee
posterior the committed calibration holds for it.  Each twin gets ``--runs``
independent dynesty runs of ``--nlive`` live points (``identify.posterior.nested.nested_run``),
merged: a fixed number, where ``crashrecon calibrate --sampler nested`` adds runs
until its convergence rule holds.  Per twin a JSON line (truth, medians, 90 %
intervals, which intervals cover the truth, the rank among 99 draws, R-hat
across the runs, evaluations and time), then the coverage of every parameter
against the binomial band.  ``--out`` keeps the lines (gzip-compressed when it ends in
.gz), added to those already in it; docs/samplers.md's run is
data/nested_calibration_jari1.jsonl.gz, its printed lines data/nested_calibration_jari1.txt
(data/README.md).
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from crashrecon.identify.checks.calibration import (
    RANK_DRAWS,
    coverage_band,
    derived_seed,
    make_twin,
    ranks_of,
    thinned,
)
from crashrecon.identify.ported.diagnostics import rhat_rank
from crashrecon.identify.posterior.nested import nested_run
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.posterior.summary import INTERVALS
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.batch import set_kernel_threads
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.output import write_atomic


def nested_twin(path: str, i: int, seed: int, runs: int, nlive: int) -> dict:
    """Twin ``i``'s nested posterior (``runs`` runs merged) against its truth."""
    import dynesty.utils

    set_kernel_threads(1)  # one process per core
    started = time.perf_counter()
    scenario = load_scenario(path)
    twin = make_twin(scenario, i, seed)
    space = ParameterSpace.from_bounds(scenario.bounds)
    prior = JointPrior.from_specs(space, scenario.priors)
    streams = np.random.SeedSequence([derived_seed(seed, i), 5]).generate_state(runs)
    done = [nested_run(twin.scenario, scenario.bounds, int(s), nlive) for s in streams]
    results = [r.dynesty_results() for r in done]
    merged = dynesty.utils.merge_runs(results, print_progress=False) if runs > 1 else results[0]
    rng = np.random.default_rng([derived_seed(seed, i), 6])
    draws = prior.rows_from_quantiles(merged.samples_equal(rstate=rng))
    weights = np.exp(merged.logwt - merged.logz[-1])
    kish = float(weights.sum() ** 2 / np.sum(weights**2))
    free = list(space.free)
    record: dict = {"index": i, "truth": {PARAMETER_NAMES[k]: float(twin.truth[k]) for k in free},
                    "median": {}, "interval_90": {}, "covered": {},
                    "ranks": ranks_of(twin.truth, thinned(draws, RANK_DRAWS), free),
                    "kish_ess": kish, "log_evidence": float(merged.logz[-1]),
                    "evaluations": int(sum(r.evaluations for r in done))}  # fmt: skip
    for k in free:
        name, x = PARAMETER_NAMES[k], draws[:, k]
        record["median"][name] = float(np.median(x))
        record["interval_90"][name] = [float(v) for v in np.quantile(x, [0.05, 0.95])]
        record["covered"][name] = {
            str(round(level * 100)): bool(np.quantile(x, (1 - level) / 2) <= twin.truth[k]
                                          <= np.quantile(x, (1 + level) / 2))
            for level in INTERVALS}  # fmt: skip
    if runs > 1:
        per_run = [prior.rows_from_quantiles(r.samples_equal(rstate=rng)) for r in results]
        size = min(len(d) for d in per_run)
        stacked = np.stack([d[:size] for d in per_run])
        record["r_hat_max_across_runs"] = max(rhat_rank(stacked[:, :, k]) for k in free)
    record["wall_s"] = time.perf_counter() - started
    return record


def read_lines(path: Path) -> list[str]:
    """The JSON lines already in ``path`` (none when it does not exist)."""
    if not path.exists():
        return []
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", encoding="utf-8") as handle:
        return [line.rstrip("\n") for line in handle if line.strip()]


def write_lines(path: Path, lines: list[str]) -> None:
    """``lines`` as JSON lines, atomically; gzip without a time stamp when ``path`` ends in .gz."""
    data = "".join(line + "\n" for line in lines).encode()
    if path.suffix == ".gz":
        data = gzip.compress(data, compresslevel=9, mtime=0)
    write_atomic(path, data)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="scenarios/jari1.yaml")
    parser.add_argument("--twins", type=int, default=30)
    parser.add_argument("--first", type=int, default=0, help="index of the first twin")
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--nlive", type=int, default=64, help="live points per run")
    parser.add_argument("--seed", type=int, default=0, help="the calibration's seed")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", type=Path, default=None, help="JSON lines, one per twin")
    args = parser.parse_args()
    indices = list(range(args.first, args.first + args.twins))
    records = []
    kept = read_lines(args.out) if args.out else []
    with ProcessPoolExecutor(max_workers=args.workers) as executor:
        jobs = executor.map(nested_twin, [args.case] * len(indices), indices,
                            [args.seed] * len(indices), [args.runs] * len(indices),
                            [args.nlive] * len(indices))  # fmt: skip
        for record in jobs:
            records.append(record)
            kept.append(json.dumps(record))
            if args.out:  # after every twin: a stopped study keeps what it has
                write_lines(args.out, kept)
            missed = [n for n, c in record["covered"].items() if not c["90"]]
            print(f"twin {record['index']}: V_A {record['truth']['V_A']:.2f} in "
                  f"[{record['interval_90']['V_A'][0]:.2f}, {record['interval_90']['V_A'][1]:.2f}]"
                  f", 90 % misses {missed or 'none'}, R-hat "
                  f"{record.get('r_hat_max_across_runs', float('nan')):.3f}, "
                  f"{record['evaluations']} crashes, {record['wall_s']:.0f} s", flush=True)
    n = len(records)
    print(f"coverage of {n} twins (binomial 95 % band at 90 %: {coverage_band(n, 0.90)})")
    for name in records[0]["covered"]:
        counts = {level: sum(r["covered"][name][level] for r in records)
                  for level in ("50", "90", "95")}  # fmt: skip
        print(f"  {name:10s} " + "  ".join(f"{lv} %: {c}/{n}" for lv, c in counts.items()))
    total = sum(sum(c["90"] for c in r["covered"].values()) for r in records)
    cells = sum(len(r["covered"]) for r in records)
    print(f"  all parameters at 90 %: {total}/{cells} = {total / cells:.3f}")


if __name__ == "__main__":
    main()
