"""Why the importance sampler's JARI 1 intervals are too narrow: twin by twin against nested.

    python -m tools.studies.importance_modes [TWIN ...]   # default: 29 48

For each JARI 1 calibration twin named (``make_twin``, seed 0, as in
docs/calibration_importance.md), the importance posterior is sampled again without its
handover (``ImportanceOptions(handover=False)``, the twin's own seed) and its 90 % intervals
are computed twice from the same points, with the raw importance weights and with the
Pareto-smoothed ones the sampler keeps, beside the nested posterior's interval of the same
twin from data/calibration_nested_jari1.jsonl.gz.  Prints a markdown table; the finding is
in docs/calibration_importance_findings_jari1.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import crashrecon  # noqa: F401  (the pins, before numpy)
import numpy as np
from crashrecon.identify.checks.calibration import derived_seed, make_twin
from crashrecon.identify.posterior.importance import sampler
from crashrecon.identify.posterior.mc_error import weighted_quantiles
from crashrecon.identify.posterior.options import ImportanceOptions
from crashrecon.identify.posterior.run import sample_posterior
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.calibration_pack import read_pack
from scipy.special import logsumexp

from tools.studies.pinned import restart_pinned

SCENARIO = Path("scenarios/jari1.yaml")
NESTED_PACK = Path("data/calibration_nested_jari1.jsonl.gz")
SHOWN = ("V_A", "V_B", "a_deg", "e", "lambda", "dir_B_deg")


class PsisCalls:
    """Records the raw log weights and the smoothed ones of every ``psis`` call."""

    def __init__(self) -> None:
        self.calls: list[tuple[np.ndarray, np.ndarray, float]] = []
        self._psis = sampler.psis

    def __call__(self, log_weights):
        smoothed, khat = self._psis(log_weights)
        self.calls.append((np.asarray(log_weights).copy(), np.asarray(smoothed).copy(), khat))
        return smoothed, khat


def nested_intervals() -> dict[int, dict]:
    """Each twin's posterior summary in the nested calibration pack, by twin index."""
    return {t["index"]: t["posterior"] for t in read_pack(NESTED_PACK)[0]["twins"]}


def interval_cell(low: float, high: float) -> str:
    return f"[{low:.3g}, {high:.3g}] ({high - low:.3g})"


def twin_rows(index: int, nested: dict[int, dict]) -> list[str]:
    scenario = load_scenario(SCENARIO)
    twin = make_twin(scenario, index, 0)
    calls = PsisCalls()
    sampler.psis = calls
    try:
        options = ImportanceOptions(seed=derived_seed(0, index), workers=1, handover=False)
        posterior = sample_posterior(twin.scenario, options, bounds=scenario.bounds)
    finally:
        sampler.psis = calls._psis
    repeats = len(posterior.repeat_rows)
    last = calls.calls[-(repeats + 1):-1]  # the final check: one call per repeat, then merged
    points = np.vstack(posterior.repeat_rows)

    def merged(k: int) -> np.ndarray:
        return np.exp(np.concatenate([c[k] - logsumexp(c[k]) for c in last]) - np.log(repeats))

    raw, smoothed = merged(0), merged(1)
    record = posterior.sampler_record
    verdict = "converged" if record["converged"] else f"not converged: {record['reason']}"
    khat = ", ".join(f"{c[2]:.2f}" for c in last) + f"; {verdict}"
    lines = []
    for name in SHOWN:
        c = PARAMETER_NAMES.index(name)
        cells = []
        for w in (raw, smoothed):
            low, high = weighted_quantiles(points[:, c], w, [0.05, 0.95])
            cells.append(interval_cell(low, high))
        lines.append(f"| {index} | {name} | {twin.truth[c]:.3g} | {cells[0]} | {cells[1]} | "
                     f"{interval_cell(*nested[index][name]['interval_90'])} | {khat} |")
    return lines


def main() -> None:
    restart_pinned()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("twins", nargs="*", type=int, default=[29, 48])
    args = parser.parse_args()
    nested = nested_intervals()
    print("| twin | parameter | truth | importance, raw weights: 90 % (width) | "
          "importance, smoothed weights | nested | k-hat of the repeats; verdict |")
    print("|---|---|---|---|---|---|---|")
    for index in args.twins:
        for line in twin_rows(index, nested):
            print(line)


if __name__ == "__main__":
    main()
