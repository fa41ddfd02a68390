"""Is the reported Monte Carlo error honest?  The spread of medians over seeds, measured.

    python -m tools.studies.mc_error run [--case scenarios/jari1.yaml] [--seeds 12] [--workers 2]
    python -m tools.studies.mc_error table [--case ...] [--seeds 12] > data/mc_error_jari1.txt

``run`` samples the default posterior of the case (``crashrecon posterior``'s
options, pinned as the command pins them) once per seed 0..N-1 and keeps every
finished nested run under ``out/studies/mc_error/<case>/seed-NNN/`` (the runs are
the expensive part; a rerun only samples the seeds not yet there).  ``table``
reads them back and compares, for each free parameter, the standard deviation of
the reported medians over the seeds with the mean of the Monte Carlo error each
run reports (``posterior.json``'s ``mc_se``, as the code computes it now, and the
formula the code used before, sqrt(pi/2) sd / sqrt(ESS)),
and the same for the 5 % and 95 % interval ends (``mc_se``).  docs/reproducibility.md's seed
table is this ``table``'s output.
"""

from __future__ import annotations

import argparse
import io
import math
import os
from pathlib import Path

import crashrecon  # noqa: F401  (the pins, before numpy)
import numpy as np
from crashrecon.identify.posterior.options import NestedOptions
from crashrecon.identify.posterior.run import sample_posterior
from crashrecon.identify.posterior.summary import summarise
from crashrecon.sim.scenario import load_scenario

from tools.studies.pinned import restart_pinned

ROOT = Path("out/studies/mc_error")
SHOWN = ("V_A", "V_B", "a_deg", "e", "lambda", "f_A", "f_B", "dir_A_deg", "dir_B_deg", "omega_A",
         "omega_B")  # fmt: skip


class FolderStore:
    """The nested runs of one seed as .npz files, kept after the run (a study re-reads them)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)

    def load(self, key: str):
        path = self.folder / f"{key}.npz"
        if not path.exists():
            return None
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}

    def save(self, key: str, value) -> None:
        buffer = io.BytesIO()
        np.savez(buffer, **value)
        temporary = self.folder / f".{key}.npz"
        temporary.write_bytes(buffer.getvalue())
        os.replace(temporary, self.folder / f"{key}.npz")


def posterior_of(case: str, seed: int, workers: int):
    scenario = load_scenario(case)
    store = FolderStore(ROOT / Path(case).stem / f"seed-{seed:03d}")
    options = NestedOptions(seed=seed, workers=workers)
    return sample_posterior(scenario, options, bounds=scenario.bounds, checkpoint=store)


def run(args) -> None:
    for seed in range(args.seeds):
        posterior = posterior_of(args.case, seed, args.workers)
        summary = summarise(posterior)["parameters"]
        print(f"seed {seed}: {posterior.evaluations} crashes, V_A {summary['V_A']['median']:.3f}"
              f" +- {summary['V_A']['mc_se_median']:.3f}, V_B {summary['V_B']['median']:.3f}"
              f" +- {summary['V_B']['mc_se_median']:.3f}", flush=True)


def table(args) -> None:
    rows = []
    for seed in range(args.seeds):
        posterior = posterior_of(args.case, seed, 1)  # every run read back: nothing sampled
        rows.append(summarise(posterior)["parameters"])
    print(f"# {args.case}: the default nested posterior (crashrecon posterior's options, "
          f"pinned), seeds 0-{args.seeds - 1}; evaluated by crashrecon {crashrecon.__version__}")
    print("# per figure: the sd of the figure over the seeds | the mean over the seeds of the "
          "Monte Carlo error each run reports | their ratio (1 is honest; the target is "
          "within a factor 1.25)")
    print("# before: the error the code reported until now, sqrt(pi/2) sd / sqrt(ESS), for "
          "the median only")
    print("| parameter | median: sd over seeds | before: mean se | ratio | now: mean se | ratio "
          "| 5 % end: sd | mean se | ratio | 95 % end: sd | mean se | ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in SHOWN:
        medians = [r[name]["median"] for r in rows]
        spread = float(np.std(medians, ddof=1))
        before = float(np.mean([math.sqrt(math.pi / 2) * r[name]["sd"] / math.sqrt(r[name]["ess"])
                                for r in rows]))  # fmt: skip
        now = float(np.mean([r[name]["mc_se"]["median"] for r in rows]))
        cells = [name, f"{spread:.4f}", f"{before:.4f}", f"{spread / before:.2f}", f"{now:.4f}",
                 f"{spread / now:.2f}"]
        for end in (0, 1):
            values = [r[name]["interval_90"][end] for r in rows]
            errors = [r[name]["mc_se"]["interval_90"][end] for r in rows]
            sd, se = float(np.std(values, ddof=1)), float(np.mean(errors))
            cells += [f"{sd:.4f}", f"{se:.4f}", f"{sd / se:.2f}"]
        print("| " + " | ".join(cells) + " |")
    for name in ("V_A", "V_B"):
        print(f"# medians of {name}: " + " ".join(f"{r[name]['median']:.3f}" for r in rows))
        print(f"# reported mc_se of {name}'s median: "
              + " ".join(f"{r[name]['mc_se']['median']:.3f}" for r in rows))
    # the standardised deviations from the mean over the seeds: sd near 1 when honest
    for name in ("V_A", "V_B"):
        mean = np.mean([r[name]["median"] for r in rows])
        z = [(r[name]["median"] - mean) / r[name]["mc_se"]["median"] for r in rows]
        print(f"# {name}: sd of (median - mean of medians) / its reported se over the seeds: "
              f"{np.std(z, ddof=1):.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("run", "table"))
    parser.add_argument("--case", default="scenarios/jari1.yaml")
    parser.add_argument("--seeds", type=int, default=12)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    restart_pinned()
    (run if args.what == "run" else table)(args)


if __name__ == "__main__":
    main()
