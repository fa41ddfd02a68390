"""Calibration without a sampler: two parameters free, the posterior by quadrature on a grid.

    python -m tools.studies.grid_calibration [--case tbone] [--free dir_B_deg,omega_B]
        [--twins 40] [--first 0] [--grid 121] [--seed 0] [--out FILE]

The twins of ``crashrecon calibrate`` (``identify.checks.calibration.make_twin``: a truth from
the prior, its rest simulated, noise added), but each twin's posterior is conditioned on
the truth of every parameter except the two ``--free`` ones and computed on a grid of
``--grid`` x ``--grid`` crashes over their bounds (prior density times
``RestLikelihood``). No sampler is involved, so the coverage of the marginals' central
intervals tests what the samplers share: the twins' generation against the likelihood
and the prior. Prints the covered counts and the 10-bin histogram of the truths'
posterior quantiles per free parameter. ``--first`` is the first twin's index (twins
``first`` .. ``first + twins - 1``, so that two processes can share a range); ``--out``
writes each twin's quantiles as JSON. The runs docs/calibration.md cites are in data/ (the
printed lines as data/grid_calibration_tbone*.txt, whose first line says how each was made,
and data/grid_calibration_tbone_200.json; data/README.md).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from crashrecon.identify.checks.calibration import coverage_band, make_twin
from crashrecon.identify.posterior.likelihood import RestLikelihood
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario

LEVELS = (50, 90, 95)


def truth_quantiles(case: str, free: tuple[str, str], twins: range, grid: int,
                    seed: int) -> dict[str, list[float]]:  # fmt: skip
    """Per free parameter, each twin's truth's quantile in its grid posterior's marginal."""
    base = load_scenario(f"scenarios/{case}.yaml")
    prior = JointPrior.from_specs(ParameterSpace.from_bounds(base.bounds), base.priors)
    axes = [np.linspace(*base.bounds[name], grid) for name in free]
    columns = [PARAMETER_NAMES.index(name) for name in free]
    mesh = np.meshgrid(*axes, indexing="ij")
    quantiles: dict[str, list[float]] = {name: [] for name in free}
    for i in twins:
        twin = make_twin(base, i, seed)
        rows = np.tile(twin.truth, (mesh[0].size, 1))
        for column, values in zip(columns, mesh, strict=True):
            rows[:, column] = values.ravel()
        log_post = RestLikelihood(twin.scenario, twin.scenario.uncertainty).evaluate(
            rows).log_likelihood  # fmt: skip
        for name, column in zip(free, columns, strict=True):
            log_post = log_post + prior.priors[name].log_pdf(rows[:, column])
        weight = np.exp(log_post - np.max(log_post)).reshape(mesh[0].shape)
        for k, (name, column) in enumerate(zip(free, columns, strict=True)):
            marginal = weight.sum(axis=1 - k)
            # each grid value holds its cell's mass, centred on it: the cdf at a grid value
            # is the mass below it plus half its own (a cumulative sum alone puts every
            # quantile half a cell high, which matters when the posterior spans few cells)
            cdf = (np.cumsum(marginal) - 0.5 * marginal) / marginal.sum()
            quantiles[name].append(float(np.interp(twin.truth[column], axes[k], cdf)))
    return quantiles


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", default="tbone")
    parser.add_argument("--free", default="dir_B_deg,omega_B")
    parser.add_argument("--twins", type=int, default=40)
    parser.add_argument("--first", type=int, default=0, help="index of the first twin")
    parser.add_argument("--out", default=None, help="each twin's quantiles, JSON")
    parser.add_argument("--grid", type=int, default=121)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    free = tuple(name.strip() for name in args.free.split(","))
    if len(free) != 2 or any(name not in PARAMETER_NAMES for name in free):
        parser.error(f"--free {args.free}: two parameter names, e.g. dir_B_deg,omega_B")
    started = time.perf_counter()
    twins = range(args.first, args.first + args.twins)
    quantiles = truth_quantiles(args.case, (free[0], free[1]), twins, args.grid, args.seed)
    print(f"case: {args.case}, free: {', '.join(free)}, twins: {args.twins} (seed {args.seed}, "
          f"indices {twins.start}-{twins.stop - 1}), grid {args.grid} x {args.grid}, "
          f"{time.perf_counter() - started:.0f} s")
    if args.out:
        Path(args.out).write_text(json.dumps({"twins": list(twins), **quantiles}) + "\n")
    for level in LEVELS:
        low, high = coverage_band(args.twins, level / 100)
        print(f"binomial 95 % band of the {level} % count: {low}-{high}")
    for name, values in quantiles.items():
        q = np.array(values)
        covered = {level: int(np.sum(np.abs(q - 0.5) <= level / 200)) for level in LEVELS}
        print(f"{name}: covered " + ", ".join(f"{level} %: {covered[level]}/{args.twins}"
                                               for level in LEVELS) +
              f"; quantile histogram {np.histogram(q, bins=10, range=(0, 1))[0].tolist()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
