"""The importance sampler's 90 % intervals against the nested sampler's, twin by twin.

    python -m tools.studies.importance_widths [--cases jari1,tbone]

Reads the two calibration packs of each case (data/calibration_importance_<case>.jsonl.gz,
data/calibration_nested_<case>.jsonl.gz: the same twins for the same seed and index) and
prints, for the twins the nested sampler converged on, split by whether the importance
sampler said it converged: the median over twins of each parameter's width ratio
(importance / nested, 90 % interval) and how many truths each sampler's 90 % interval holds.
A calibrated importance sampler has ratios near 1 on the twins it calls converged; ratios
below 1 there are what its own diagnostics did not see.  Findings:
docs/calibration_importance_findings_<case>.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from crashrecon.identify.posterior.result import R_HAT_MAX
from crashrecon.tools.calibration_pack import read_pack

DATA = Path("data")
TARGET_ESS = 1000.0  # its default --target-ess


def width(twin: dict, name: str) -> float:
    low, high = twin["posterior"][name]["interval_90"]
    return high - low


def table(case: str) -> list[str]:
    importance = read_pack(DATA / f"calibration_importance_{case}.jsonl.gz")[0]["twins"]
    nested = read_pack(DATA / f"calibration_nested_{case}.jsonl.gz")[0]["twins"]
    n = min(len(importance), len(nested))
    names = list(importance[0]["posterior"])
    rows = [f"{case}: twins 0-{n - 1}, those the nested sampler converged on",
            "",
            "| importance says | twins | " + " | ".join(names) + " |",
            "|---|---|" + "---|" * len(names)]
    for converged in (True, False):
        chosen = [i for i in range(n) if nested[i]["convergence"]["converged"]
                  and importance[i]["convergence"]["converged"] == converged]  # fmt: skip
        cells = []
        for name in names:
            ratio = np.median([width(importance[i], name) / width(nested[i], name)
                               for i in chosen]) if chosen else float("nan")  # fmt: skip
            held = [sum(t[i]["covered"][name]["90"] for i in chosen)
                    for t in (importance, nested)]  # fmt: skip
            cells.append(f"{ratio:.2f} ({held[0]} / {held[1]})")
        label = "converged" if converged else "not converged"
        rows.append(f"| {label} | {len(chosen)} | " + " | ".join(cells) + " |")
    rows += ["", "Each cell: the median width ratio, importance / nested, of the 90 % intervals; "
             "in brackets the truths held by the importance and by the nested intervals.", ""]
    rows += [why_not_converged(importance), ""]
    return rows


def why_not_converged(twins: list[dict]) -> str:
    """What failed in the twins the importance sampler did not call converged.

    A twin record keeps R-hat and the smallest ESS, not k-hat: a twin that fails neither
    of those failed on k-hat alone (or ran out of crashes first: its evaluations say)."""
    failed = [t["convergence"] for t in twins if not t["convergence"]["converged"]]
    r_hat = [c for c in failed if (c["r_hat_max"] or 0.0) > R_HAT_MAX]
    ess = [c for c in failed if c["ess_min"] < TARGET_ESS]
    both = [c for c in r_hat if c["ess_min"] < TARGET_ESS]
    r_hats = sorted(c["r_hat_max"] for c in r_hat)
    neither = len(failed) - len(r_hat) - len(ess) + len(both)
    return (f"not converged: {len(failed)} of {len(twins)} twins; R-hat across the repeats "
            f"above {R_HAT_MAX} in {len(r_hat)} (median {np.median(r_hats):.3f}, largest "
            f"{r_hats[-1]:.3f}), the smallest ESS below {TARGET_ESS:.0f} in {len(ess)} "
            f"({len(both)} of them also R-hat), neither in {neither}; "
            f"median crashes {np.median([c['evaluations'] for c in failed]):.0f} (the budget "
            "is 50,000: a round that would pass it is not started)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="jari1,tbone")
    args = parser.parse_args(argv)
    for case in args.cases.split(","):
        print("\n".join(table(case)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
