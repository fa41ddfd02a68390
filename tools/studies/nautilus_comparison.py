"""nautilus-sampler on JARI 1 calibration twins, beside the nested and importance samplers.

    pip install nautilus-sampler   # not a dependency of crashrecon (docs/samplers.md)
    python -m tools.studies.nautilus_comparison [TWIN ...]   # default: 29 48

nautilus (Lange 2023, "nautilus: boosting Bayesian importance nested sampling with deep
learning", MNRAS 525:3181) samples by importance nested sampling inside neural-network
bounds of the likelihood.  Measured here because the issue names it as the library to compare
against an importance sampler of our own: for each twin (``make_twin``, seed 0, as in
docs/calibration_importance.md) it samples the same prior (its unit-cube transform,
``JointPrior.rows_from_quantiles``) and the same likelihood (``RestLikelihood.evaluate``, one
vectorised call per batch) with 500 live points and one network, to an effective size of 2000,
and prints its crashes, its wall time, the share of that time spent in the crashes, and its
90 % intervals beside the nested sampler's of the same twin
(data/calibration_nested_jari1.jsonl.gz).  Findings: docs/samplers.md.
"""

from __future__ import annotations

import argparse
import time

import crashrecon  # noqa: F401  (the pins, before numpy)
import numpy as np
from crashrecon.identify.checks.calibration import make_twin
from crashrecon.identify.posterior.likelihood import RestLikelihood, sampling_space
from crashrecon.identify.posterior.mc_error import weighted_quantiles
from crashrecon.sim.batch import set_kernel_threads
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario

from tools.studies.importance_modes import SCENARIO, interval_cell, nested_intervals
from tools.studies.pinned import restart_pinned

SHOWN = ("V_A", "V_B", "a_deg", "lambda")
LIVE_POINTS = 500
NETWORKS = 1  # nautilus's default is 4: four times the training for the same answer here
TARGET_ESS = 2000
QUANTILE_EDGE = 1e-12  # unit-cube points kept this far inside (0, 1)
REJECTED = -1e300  # nautilus is told this of a physically inconsistent point (log L -inf)


def run_twin(index: int, nested: dict[int, dict]) -> list[str]:
    import nautilus

    base = load_scenario(SCENARIO)
    twin = make_twin(base, index, 0)
    _, prior, uncertainty = sampling_space(twin.scenario, base.bounds, 4096, "{count}{d}{need}")
    likelihood = RestLikelihood(twin.scenario, uncertainty)
    crashes, crash_s = [0], [0.0]

    def log_likelihood(unit: np.ndarray) -> np.ndarray:
        rows = prior.rows_from_quantiles(np.clip(np.atleast_2d(unit), QUANTILE_EDGE,
                                                 1 - QUANTILE_EDGE))  # fmt: skip
        started = time.perf_counter()
        log_l = likelihood.evaluate(rows).log_likelihood
        crash_s[0] += time.perf_counter() - started
        crashes[0] += rows.shape[0]
        return np.where(np.isfinite(log_l), log_l, REJECTED)

    started = time.perf_counter()
    sampler = nautilus.Sampler(lambda unit: unit, log_likelihood, n_dim=prior.space.dimension,
                               n_live=LIVE_POINTS, n_networks=NETWORKS, vectorized=True,
                               pass_dict=False, seed=0)  # fmt: skip
    sampler.run(n_eff=TARGET_ESS, discard_exploration=True)
    wall = time.perf_counter() - started
    points, log_w, _ = sampler.posterior()
    w = np.exp(log_w - log_w.max())
    rows = prior.rows_from_quantiles(np.clip(points, QUANTILE_EDGE, 1 - QUANTILE_EDGE))
    lines = []
    for name in SHOWN:
        c = PARAMETER_NAMES.index(name)
        low, high = weighted_quantiles(rows[:, c], w / w.sum(), [0.05, 0.95])
        lines.append(f"| {index} | {name} | {twin.truth[c]:.3g} | {interval_cell(low, high)} | "
                     f"{interval_cell(*nested[index][name]['interval_90'])} | "
                     f"{crashes[0]} | {wall:.1f} | {crash_s[0]:.1f} | {sampler.log_z:.2f} |")
    return lines


def main() -> None:
    restart_pinned()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("twins", nargs="*", type=int, default=[29, 48])
    args = parser.parse_args()
    try:
        import nautilus  # noqa: F401
    except ImportError:
        raise SystemExit("nautilus_comparison: pip install nautilus-sampler first") from None
    set_kernel_threads(1)
    nested = nested_intervals()
    print("| twin | parameter | truth | nautilus 90 % (width) | nested 90 % (width) | crashes | "
          "wall s | of which crashes s | log Z |")
    print("|---|---|---|---|---|---|---|---|---|")
    for index in args.twins:
        for line in run_twin(index, nested):
            print(line, flush=True)


if __name__ == "__main__":
    main()
