"""Validation of the pre-impact answer and of compare on twins of known truth.

    python -m tools.studies.pre_impact_validation run locked [--twins 100] [--max-runs 4]
    python -m tools.studies.pre_impact_validation run rolling [--twins 100] [--max-runs 4]
        [--live-points 64]
    python -m tools.studies.pre_impact_validation report [--doc docs/pre_impact_validation.md]

Twins of ``scenarios/worked/jari1_braking.yaml`` (JARI 1 with both cars' front wheels locked
and a pre_impact section), made by ``identify.checks.calibration.make_twin``: the truth from
the prior, its rest poses simulated and the error model's noise added.  Each twin also draws
a true braking distance, drag factor and reaction time per vehicle from the pre_impact priors
(its own stream, ``twin_rng(seed, i, PRE_IMPACT_TRUTH_STREAM)``), which give its true V0.

* ``locked``: the twin's nested posterior under the reading that made it (the scenario
  itself; the nested sampler's default runs of 64 live points and walks of 100 steps, but
  ``--max-runs 4`` by default: one block of 4 runs, about 80,000 crashes, where the
  command adds blocks up to 16 runs until R-hat and ESS pass; a twin costs 1-3 min of one
  core at the default and the session had two shared cores), V0 from its draws as
  ``crashrecon posterior`` computes it, and whether the 50/90/95 % intervals of V0 (and
  of V) hold the truth; its log Z.
* ``rolling``: the same twin's data under the other reading
  (``scenarios/worked/jari1_b_rolling.yaml``: B's front wheels rolling), its log Z only.
  A rolling B runs out far, so its crashes cost several times a locked one's: twin 0 took
  about 8 min of one core at 4 runs of 64; ``--max-runs 2 --live-points 32`` (a quarter)
  gives a log Z with an error of about 0.4, small beside the log B of several units that
  separates the readings on JARI 1 (docs/compare.md), and each row records its budget.

Both append one JSON line per twin to their pack (``data/pre_impact_twins_<part>.jsonl.gz``),
rewritten whole after each twin, so a run stopped at any time keeps what it finished and
``run`` continues after the last twin already there.  The two parts are separate processes
(a core each); ``report`` joins them by twin index and writes the document.
"""

from __future__ import annotations

import argparse
import dataclasses
import gzip
import io
import json
import math
import time
from pathlib import Path

import crashrecon  # noqa: F401  (the pins, before numpy)
import numpy as np
from crashrecon.identify.checks.calibration import (
    chance_outside_band,
    coverage_band,
    derived_seed,
    make_twin,
    thinned,
    twin_rng,
)
from crashrecon.identify.posterior.options import NestedOptions
from crashrecon.identify.posterior.pre_impact import (
    approach_draws,
    sample_quantity,
    speed_at_braking_onset,
)
from crashrecon.identify.posterior.run import sample_posterior
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.output import write_atomic

from tools.studies.pinned import restart_pinned

LOCKED = Path("scenarios/worked/jari1_braking.yaml")
ROLLING = Path("scenarios/worked/jari1_b_rolling.yaml")
PRE_IMPACT_TRUTH_STREAM = 30  # issue 30; apart from make_twin's streams 0 (truth) and 1 (noise)
LEVELS = ("50", "90", "95")
RANK_DRAWS = 99


def pack_path(part: str) -> Path:
    return Path(f"data/pre_impact_twins_{part}.jsonl.gz")


def read_pack(part: str) -> list[dict]:
    path = pack_path(part)
    if not path.exists():
        return []
    with gzip.open(path, "rt", encoding="utf-8") as handle:
        return [json.loads(line) for line in handle if line.strip()]


def write_pack(part: str, rows: list[dict]) -> None:
    buffer = io.BytesIO()
    with gzip.GzipFile(fileobj=buffer, mode="wb", mtime=0) as handle:  # mtime 0: same bytes
        for row in rows:
            handle.write((json.dumps(row, sort_keys=True) + "\n").encode())
    write_atomic(pack_path(part), buffer.getvalue())


def pre_impact_truth(scenario, truth: np.ndarray, i: int, seed: int) -> dict:
    """The twin's true d, mu, t_r per vehicle (from the pre_impact priors) and its true V0."""
    rng = twin_rng(seed, i, PRE_IMPACT_TRUTH_STREAM)
    result = {}
    for side, spec in scenario.pre_impact.items():
        d, mu, t_r = (float(sample_quantity(q, rng.random(1))[0]) for q in spec.quantities())
        v = float(truth[PARAMETER_NAMES.index(f"V_{side}")])
        result[side] = {"braking_distance_m": d, "drag_factor": mu, "reaction_time_s": t_r,
                        "V": v, "V0": float(speed_at_braking_onset(v, mu, d))}
    return result


def covered(x: np.ndarray, value: float) -> dict[str, bool]:
    out = {}
    for label in LEVELS:
        level = int(label) / 100
        low, high = np.quantile(x, [(1 - level) / 2, (1 + level) / 2])
        out[label] = bool(low <= value <= high)
    return out


def twin_options(i: int, seed: int, max_runs: int, live_points: int = 64) -> NestedOptions:
    return NestedOptions(seed=derived_seed(seed, i), workers=1, max_runs=max_runs,
                         runs=min(4, max_runs), live_points=live_points)


def locked_twin(scenario, i: int, seed: int, max_runs: int, live_points: int) -> dict:
    started = time.perf_counter()
    twin = make_twin(scenario, i, seed)
    truth = pre_impact_truth(scenario, twin.truth, i, seed)
    options = twin_options(i, seed, max_runs, live_points)
    posterior = sample_posterior(twin.scenario, options, bounds=scenario.bounds)
    approaches = approach_draws(twin.scenario, posterior.draws, options.seed)
    sides = {}
    for side, approach in approaches.items():
        t = truth[side]
        v0 = approach.speed_at_onset
        sides[side] = {
            "truth": t,
            "V0_median": float(np.median(v0)),
            "V0_interval_90": [float(q) for q in np.quantile(v0, [0.05, 0.95])],
            "V0_covered": covered(v0, t["V0"]),
            "V_covered": covered(approach.speed_at_impact, t["V"]),
            "V0_rank": int(np.sum(thinned(v0[:, None], RANK_DRAWS)[:, 0] < t["V0"])),
            "p_avoidable_at_limit": float(np.mean(approach.avoidable)),
            "avoidable_truth": bool(
                approach.spec.speed_limit * t["reaction_time_s"]
                + approach.spec.speed_limit ** 2 / (2 * t["drag_factor"] * 9.81)
                < t["V0"] * t["reaction_time_s"] + t["braking_distance_m"]),
        }
    record = posterior.sampler_record or {}
    conv = posterior.convergence
    return {"index": i, "sides": sides, "log_evidence": record.get("log_evidence"),
            "log_evidence_error": record.get("log_evidence_error"),
            "converged": bool(conv.converged) if conv else False,
            "evaluations": posterior.evaluations, "seconds": time.perf_counter() - started}


def rolling_twin(scenario, rolling, i: int, seed: int, max_runs: int,
                 live_points: int) -> dict:
    started = time.perf_counter()
    twin = make_twin(scenario, i, seed)  # the data: made with the wheels locked
    data = dataclasses.replace(rolling, measured_rest=twin.scenario.measured_rest)
    options = twin_options(i, seed, max_runs, live_points)
    posterior = sample_posterior(data, options, bounds=rolling.bounds)
    record = posterior.sampler_record or {}
    conv = posterior.convergence
    return {"index": i, "log_evidence": record.get("log_evidence"),
            "log_evidence_error": record.get("log_evidence_error"),
            "converged": bool(conv.converged) if conv else False,
            "evaluations": posterior.evaluations, "seconds": time.perf_counter() - started}


def run(part: str, twins: int, seed: int, max_runs: int, live_points: int) -> None:
    scenario = load_scenario(LOCKED)
    rolling = load_scenario(ROLLING)
    rows = read_pack(part)
    for i in range(len(rows), twins):
        row = (locked_twin(scenario, i, seed, max_runs, live_points) if part == "locked"
               else rolling_twin(scenario, rolling, i, seed, max_runs, live_points))
        row["seed"], row["max_runs"] = seed, max_runs
        row["live_points"] = live_points
        rows.append(row)
        write_pack(part, rows)
        print(f"{part} twin {i}: {row['seconds']:.0f} s, log Z {row['log_evidence']:.2f}",
              flush=True)


# ---- the document -----------------------------------------------------------------------------


def report(doc: Path) -> None:
    locked, rolling = read_pack("locked"), read_pack("rolling")
    lines = ["# Validation of the pre-impact answer and of compare", "",
             "Generated by `python -m tools.studies.pre_impact_validation report` from "
             "`data/pre_impact_twins_locked.jsonl.gz` and `data/pre_impact_twins_rolling.jsonl.gz` "
             "(written by its `run locked` and `run rolling`); do not edit by hand.", "",
             "Twins of `scenarios/worked/jari1_braking.yaml` (`identify.checks.calibration."
             "make_twin`, seed 0): the truth drawn from the prior, the rest poses simulated "
             "with both cars' front wheels locked, the error model's noise added. Each twin "
             "also draws its true braking distance, drag factor and reaction time from the "
             "pre_impact priors, which give its true V0. Every posterior is the nested "
             f"sampler with {budget(locked + rolling)} (the command's default adds blocks "
             "of 4 runs, up to 16, until R-hat <= 1.01 and ESS >= 1000; a twin at that "
             "default costs 1-3 min of one core, more than the session's two shared cores "
             "allowed for 100 twins and two readings), one process.", "",
             "The pack's rows 0-99 of the locked part were made with the pre-impact draws of "
             "commit 2d88ba2: one generator per vehicle, seeded from the twin's seed and the "
             "vehicle, one draw per kept posterior draw. Since then each posterior point "
             "carries its own draws, seeded from the point itself (docs/pre_impact.md, "
             "\"Decisions\"): the same law for V0, other numbers, so `run locked` from an "
             "empty pack now gives other V0 intervals for the same posteriors. Those rows "
             "were also made unpinned (the study imported numpy before crashrecon and did "
             "not restart with glibc's libm mask, docs/reproducibility.md): their posteriors "
             "are this machine's, not the pinned ones another machine re-runs. The study now "
             "pins itself as the command does (`tools/studies/pinned.py`).", ""]
    lines += coverage_section(locked)
    lines += compare_section(locked, rolling)
    doc.write_text("\n".join(lines) + "\n", encoding="utf-8")


def budget(rows: list[dict]) -> str:
    kinds = sorted({(r.get("live_points", 64), r["max_runs"]) for r in rows})
    shown = " or ".join(f"{runs} runs of {live}" for live, runs in kinds) if kinds else "4 of 64"
    return f"walks of 100 steps and {shown} live points"


def coverage_section(locked: list[dict]) -> list[str]:
    n = len(locked)
    lines = ["## Coverage of V0", ""]
    if n == 0:
        return lines + ["No twin has been run.", ""]
    converged = sum(r["converged"] for r in locked)
    minutes = sum(r["seconds"] for r in locked) / 60
    short = "**Fewer than the 100 the issue asks for**: the time the session had. "
    lines += [f"{n} twins ({converged} converged; {minutes:.0f} min of wall time, one "
              "process beside other work on a shared 2-core machine). "
              f"{short if n < 100 else ''}"
              "A central interval of level p should hold the truth in about p n twins; the "
              "band is the 95 % binomial band of that count.", "",
              "What this tests: the twins' braking distance, drag factor and reaction time "
              "come from the same priors the answer draws from, so V0's coverage rests on V's "
              "(the posterior of the speed at impact) and on the plumbing that pairs each "
              "draw's V with its own pre-impact draws; it cannot show that the priors are "
              "right for a real road. V's own coverage is beside it for that reason.", "",
              "| vehicle | quantity | 50 % | 90 % | 95 % |", "|---|---|---|---|---|"]
    outside = 0
    for side in ("A", "B"):
        for what, key in (("V0 (braking onset)", "V0_covered"), ("V (impact)", "V_covered")):
            cells = []
            for label in LEVELS:
                count = sum(r["sides"][side][key][label] for r in locked)
                low, high = coverage_band(n, int(label) / 100)
                verdict = "" if low <= count <= high else " **outside**"
                outside += bool(verdict)
                cells.append(f"{count}/{n} (band {low}-{high}){verdict}")
            lines.append(f"| {side} | {what} | " + " | ".join(cells) + " |")
    expected = 4 * sum(chance_outside_band(n, int(label) / 100) for label in LEVELS)
    lines += ["", f"Flagged by chance: of these 12 cells a calibrated answer puts {expected:.1f} "
              f"outside its band by chance alone (an expectation, whatever the cells' "
              f"correlations); {outside} {'is' if outside == 1 else 'are'}."]
    groups: dict[tuple[int, int], list[dict]] = {}
    for r in locked:
        groups.setdefault((r.get("live_points", 64), r["max_runs"]), []).append(r)
    if len(groups) > 1:
        lines += ["", "By the posterior's budget (an ESS below the target of 1000 makes the "
                  "interval ends noisier, and two runs of 32 live points can miss a small "
                  "mode, which narrows an interval; the V0 columns, 90 %):", ""]
        for (live, runs), rows in sorted(groups.items(), reverse=True):
            first, last = rows[0]["index"], rows[-1]["index"]
            cells = ", ".join(
                f"{side} {sum(r['sides'][side]['V0_covered']['90'] for r in rows)}/{len(rows)}"
                for side in ("A", "B"))
            done = sum(r["converged"] for r in rows)
            lines.append(f"- {runs} runs of {live} live points: twins {first}-{last} "
                         f"({len(rows)}; {done} reached R-hat <= 1.01 and ESS >= 1000), "
                         f"V0 covered at 90 %: {cells}.")
    lines += ["", "Avoidability: the twins' true verdict (at the limit the car stops before O) "
              "against the posterior probability P(avoidable):", ""]
    for side in ("A", "B"):
        truths = [r["sides"][side]["avoidable_truth"] for r in locked]
        p = [r["sides"][side]["p_avoidable_at_limit"] for r in locked]
        expected = sum(p)
        lines.append(f"- {side}: {sum(truths)} of {n} twins avoidable in truth; the posterior "
                     f"probabilities add up to {expected:.1f} (the count a calibrated "
                     "probability expects).")
    return lines + [""]


def compare_section(locked: list[dict], rolling: list[dict]) -> list[str]:
    by_index = {r["index"]: r for r in locked}
    pairs = [(by_index[r["index"]], r) for r in rolling if r["index"] in by_index]
    paired = [locked_row for locked_row, _ in pairs]
    lines = ["## compare on twins made with the wheels locked", "",
             f"The rolling reading's posteriors ran at {budget(rolling)} (a rolling B runs "
             "out far, and its crashes cost several times a locked one's), the locked ones "
             f"of these twins at {budget(paired)}: "
             "each log Z is an estimate with its own error, and the error of log B combines "
             "both.", ""]
    if not pairs:
        return lines + ["No twin has both readings yet.", ""]
    log_b = np.array([a["log_evidence"] - b["log_evidence"] for a, b in pairs])
    errors = np.array([math.hypot(a["log_evidence_error"], b["log_evidence_error"])
                       for a, b in pairs])
    wins = int(np.sum(log_b > 0))
    clear = int(np.sum(log_b > 1.1))  # B > 3: more than "barely worth mentioning"
    wrong = int(np.sum(log_b < -1.1))
    sure = int(np.sum(log_b > 2 * errors))  # more than two Monte Carlo errors above 0
    n = len(pairs)
    lines += [f"{n} twins with both readings: the locked reading (the one that made the data) "
              f"has the larger evidence in **{wins} of {n}** ({100 * wins / n:.0f} %); "
              f"log B(locked : rolling) > 1.1 (B > 3) in {clear}, < -1.1 in {wrong}; more "
              f"than two of its Monte Carlo errors above 0 in {sure}. "
              f"Median log B {np.median(log_b):.2f}, quartiles {np.quantile(log_b, 0.25):.2f} "
              f"to {np.quantile(log_b, 0.75):.2f}; median error of log B "
              f"{np.median(errors):.2f}.", "",
              "| twin | log Z locked | log Z rolling | log B | error |", "|---|---|---|---|---|"]
    for (a, b), lb, err in zip(pairs, log_b, errors, strict=True):
        lines.append(f"| {a['index']} | {a['log_evidence']:.2f} | {b['log_evidence']:.2f} | "
                     f"{lb:.2f} | {err:.2f} |")
    return lines + [""]


def main() -> None:
    restart_pinned()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="action", required=True)
    go = sub.add_parser("run")
    go.add_argument("part", choices=("locked", "rolling"))
    go.add_argument("--twins", type=int, default=100)
    go.add_argument("--seed", type=int, default=0)
    go.add_argument("--max-runs", type=int, default=4)
    go.add_argument("--live-points", type=int, default=64)
    rep = sub.add_parser("report")
    rep.add_argument("--doc", type=Path, default=Path("docs/pre_impact_validation.md"))
    args = parser.parse_args()
    if args.action == "run":
        run(args.part, args.twins, args.seed, args.max_runs, args.live_points)
    else:
        report(args.doc)


if __name__ == "__main__":
    main()
