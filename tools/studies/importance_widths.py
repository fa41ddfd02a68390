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
from crashrecon.tools.calibration_pack import read_pack

DATA = Path("data")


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
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="jari1,tbone")
    args = parser.parse_args(argv)
    for case in args.cases.split(","):
        print("\n".join(table(case)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
