"""Calibration study of the posterior on two geometries: writes docs/calibration.md.

    python -m tools.studies.calibration [--twins 100] [--budget default|emcee|reduced|importance]
        [--workers K | --scheduler ADDRESS] [--cases jari1,tbone] [--out DIR]
        [--data PREFIX] [--doc FILE] [--note TEXT] [--report-only]
    python -m tools.studies.calibration pack DIR data/NAME.jsonl.gz
    python -m tools.studies.calibration unpack data/NAME.jsonl.gz DIR

For each case it runs the very ``crashrecon calibrate`` command a user would
type (printed in the document) with ``--out DIR/<case>``, resuming from the twins
already finished there; a folder not made yet is first unpacked from the case's pack,
``<PREFIX>_<case>.jsonl.gz`` (``tools.calibration_pack``: the folder's calibration.json,
manifest and twins in one compressed JSON Lines file, data/README.md), so a run continues
from the committed twins. After the run the folder is packed again into that file, and the
document is written from the packs: the coverage table against nominal with the binomial
band, the rank histograms (beside the document: <doc name>_<case>.png, copied from the
run's calibration.png) and the point method's errors beside the posterior's.
``--report-only`` writes the document from the packs alone (also partial ones: the document
says so), drawing a missing figure from the pack's summary. ``pack`` and ``unpack`` do
those two steps alone, for a calibration run by hand.

Budgets, stated in the document beside every number:

* ``default``: ``crashrecon calibrate``'s own defaults, the nested sampler's
  (identify.posterior.nested: runs of 64 live points, walks of 100 steps, 4 runs at a
  time up to 16) and identify with 4096 samples and 10 starts of 800
  evaluations; run in out/calibration_nested, packed as
  data/calibration_nested_<case>.jsonl.gz, written to docs/calibration.md;
* ``emcee``: ``--sampler emcee`` at its defaults (24 walkers, up to 12000 steps
  to a bulk ESS of 1000, a 4096-point start); out/calibration_emcee,
  data/calibration_emcee_<case>.jsonl.gz, docs/calibration_emcee.md;
* ``reduced``: emcee with 32 walkers, 400 steps, a 1024-point start, identify
  with 1024 samples and 200 evaluations per start. Such chains are not
  converged (R-hat well above 1.01), so the table measures that budget, not
  the posterior's calibration at its defaults; out/calibration_reduced,
  data/calibration_reduced_<case>.jsonl.gz, docs/calibration_reduced.md.
* ``importance``: ``--sampler importance`` at its defaults (2 repeats) but ``--no-handover``
  (a twin that did not converge keeps its own answer; the comparison with the nested pack
  shows what the handover would give), identify at the reduced budget's 1024 samples and 200
  evaluations per start; out/calibration_importance,
  data/calibration_importance_<case>.jsonl.gz, docs/calibration_importance.md.  Both this
  document and docs/calibration.md compare the two samplers on their common twins.

``--out``, ``--data`` and ``--doc`` override those places. The document's paragraph "How
this run was made" is ``--note``; without it the paragraph of the document already there is
kept.

Printed targets (issue 11): the wall time for 100 twins and the coverage of
the 90 % intervals of V_A and V_B.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import shutil
import sys
from pathlib import Path
from typing import Any

import numpy as np
from crashrecon.identify.checks.calibration import (
    INTERVALS,
    OVERCONFIDENT,
    TOO_WIDE,
    chance_outside_band,
    normal_model_coverage,
    prior_coverage,
    width_scaled_error_spread,
)
from crashrecon.identify.checks.evidence import marginal_quantiles
from crashrecon.identify.posterior.priors import build_priors
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.scenario_priors import PriorSpec
from crashrecon.tools.calibration_pack import pack_folder, read_pack, unpack_folder
from crashrecon.tools.cli import main as crashrecon
from crashrecon.tools.commands.calibrate import coverage_cells
from crashrecon.tools.output import UsageError, save_figure, write_atomic

BUDGETS: dict[str, list[str]] = {
    "default": [],  # crashrecon calibrate's defaults: the nested sampler's
    "emcee": ["--sampler", "emcee"],
    "reduced": ["--sampler", "emcee", "--walkers", "32", "--max-steps", "400", "--sobol-points",
                "1024", "--draws", "2000", "--identify-samples", "1024",
                "--identify-evaluations", "200"],
    # the importance sampler at its defaults; the point method at the reduced budget (the
    # posterior is what is calibrated here; the point errors are the nested run's)
    # --no-handover: each twin's own answer, converged or not (the comparison with the nested
    # sampler's pack shows the default's, the handover's, answer beside it)
    "importance": ["--sampler", "importance", "--no-handover", "--identify-samples", "1024",
                   "--identify-evaluations", "200"],
}  # fmt: skip
# each budget's name in its places: out/calibration_<name>, data/calibration_<name>_<case>...
RUN_NAMES = {"default": "nested", "emcee": "emcee", "reduced": "reduced",
             "importance": "importance"}  # fmt: skip
DOCS = {"default": "docs/calibration.md", "emcee": "docs/calibration_emcee.md",
        "reduced": "docs/calibration_reduced.md",
        "importance": "docs/calibration_importance.md"}  # fmt: skip
NOTE = "How this run was made: "
CASES = {"jari1": "scenarios/jari1.yaml", "tbone": "scenarios/tbone.yaml"}
SHOWN = ("V_A", "V_B", "a_deg", "e", "lambda", "f_A", "f_B", "dir_A_deg", "dir_B_deg",
         "omega_A", "omega_B")  # fmt: skip


def calibrate_command(case: str, out: Path, args: argparse.Namespace) -> list[str]:
    where = ["--scheduler", args.scheduler] if args.scheduler else (
        ["--workers", str(args.workers)] if args.workers else [])  # fmt: skip
    return ["calibrate", CASES[case], "--twins", str(args.twins), *BUDGETS[args.budget],
            "--seed", str(args.seed), *where, "--out", str(out / case), "--quiet"]  # fmt: skip


def run_case(case: str, out: Path, args: argparse.Namespace) -> int:
    command = calibrate_command(case, out, args)
    if (out / case / "twins" / "manifest.json").exists():
        command.append("--resume")
    print("crashrecon " + " ".join(command), flush=True)
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):
        code = crashrecon(command)
    print(captured.getvalue(), flush=True)
    return code


# ---- the document -----------------------------------------------------------------------------


def coverage_rows(record: dict) -> list[str]:
    cal = record["calibration"]
    n = cal["twins"]
    reference = prior_coverage(record_priors(record), record["twins"])
    rows = ["| parameter | 50 % | 90 % | 95 % | rank uniformity p | the prior alone: 50/90/95 % |",
            "|---|---|---|---|---|---|"]  # fmt: skip
    for name in SHOWN:
        p = cal["parameters"].get(name)
        if p is None:
            continue
        cells = coverage_cells(p, n, {OVERCONFIDENT: " (low)", TOO_WIDE: " (high)"})
        uniform = "-" if p["rank_uniform_p"] is None else f"{p['rank_uniform_p']:.3f}"
        alone = "/".join(str(reference[name][label]) for label in ("50", "90", "95"))
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {uniform} | {alone} |")
    any_p = next(iter(cal["parameters"].values()))["coverage"]
    bands = ", ".join(f"{label} %: {any_p[label]['band'][0]}-{any_p[label]['band'][1]}"
                      for label in ("50", "90", "95"))  # fmt: skip
    rows.append("")
    rows.append(f"Binomial 95 % band of the covered count for {n} twins: {bands}. "
                "(low) = below the band, too many truths outside: overconfident intervals; "
                "(high) = above it: needlessly wide ones. The rank uniformity p is a "
                "chi-square test of the 10-bin rank histogram (shown from 50 twins on). The "
                "last column is the coverage the prior itself, used as the posterior, would "
                "have on these twins' truths: calibrated by construction, it strays from "
                "nominal only because the truths are a finite sample of the prior. Where the "
                "data say little about a parameter its posterior is close to its prior, and "
                "its coverage should be read against this column as much as against the "
                "band.")
    rows.extend(["", chance_sentence(cal, n)])
    return rows


def chance_sentence(cal: dict, n: int) -> str:
    """How many of the table's cells a calibrated posterior would flag by chance alone."""
    chances = [chance_outside_band(n, level) for level in INTERVALS]
    cells = len(cal["parameters"]) * len(chances)
    flagged = sum(c["verdict"] in (OVERCONFIDENT, TOO_WIDE)
                  for p in cal["parameters"].values() for c in p["coverage"].values())
    return (f"Flagged by chance: even a calibrated posterior falls outside the band with "
            f"probability {100 * min(chances):.1f}-{100 * max(chances):.1f} % per cell here, so of "
            f"these {cells} cells {len(cal['parameters']) * sum(chances):.1f} are expected "
            f"outside by chance alone (an expectation, whatever the cells' correlations); "
            f"{flagged} are.")


def record_priors(record: dict) -> dict:
    """The calibration's priors, rebuilt from what its record saved."""
    specs = {name: PriorSpec(**saved) for name, saved in record["priors"].items()}
    return build_priors(ParameterSpace.from_bounds(record["bounds"]), specs)


def normal_model_rows(record: dict) -> list[str]:
    """Coverage expected on these very truths, for the normal-prior parameters."""
    model = normal_model_coverage(record_priors(record), record["twins"])
    if not model:
        return []
    cal = record["calibration"]
    rows = ["Given these twins' truths: the count a calibrated posterior would cover, in a "
            "normal model (`identify.checks.calibration.normal_model_coverage`: normal prior, "
            "normal likelihood as wide as each twin's posterior implies; the band is the "
            "count's 95 % range given the truths, from the Poisson-binomial law).", "",
            "| parameter | 50 %: observed / expected (band) | 90 % | 95 % |",
            "|---|---|---|---|"]  # fmt: skip
    for name in SHOWN:
        if name not in model or name not in cal["parameters"]:
            continue
        cells = []
        for label in ("50", "90", "95"):
            m = model[name][label]
            seen = cal["parameters"][name]["coverage"][label]["covered"]
            outside = "" if m["band"][0] <= seen <= m["band"][1] else " (outside)"
            cells.append(f"{seen} / {m['expected']:.1f} ({m['band'][0]}-{m['band'][1]})"
                         f"{outside}")  # fmt: skip
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return rows + [""]


def spread_rows(record: dict) -> list[str]:
    """The errors in units of the posteriors' own widths, one line per parameter."""
    twins = record["twins"]
    if len(twins) < 20:
        return []
    cells = []
    for name in SHOWN:
        if name in record["calibration"]["parameters"]:
            sd, (low, high) = width_scaled_error_spread(twins, name)
            cells.append(f"{name} {sd:.2f} ({low:.2f}-{high:.2f})")
    return ["Errors against the widths (`identify.checks.calibration.width_scaled_error_spread`): "
            "the sd over twins of (truth - posterior median) / (90 % width / 3.29), near 1 "
            "for a calibrated posterior, above 1 when the intervals are narrower than the "
            "errors (bootstrap 95 % range in brackets): " + "; ".join(cells) + ".", ""]


def error_rows(record: dict) -> list[str]:
    cal = record["calibration"]
    rows = ["| parameter | point method: median error (5-95 %) | median abs | posterior "
            "median: median error (5-95 %) | median abs |", "|---|---|---|---|---|"]  # fmt: skip
    for name in SHOWN:
        p = cal["parameters"].get(name)
        if p is None:
            continue
        a, b = p["point_error"], p["posterior_median_error"]
        rows.append(f"| {name} | {a['median']:+.3g} ({a['range_90'][0]:+.3g} to "
                    f"{a['range_90'][1]:+.3g}) | {a['median_abs']:.3g} | {b['median']:+.3g} "
                    f"({b['range_90'][0]:+.3g} to {b['range_90'][1]:+.3g}) | "
                    f"{b['median_abs']:.3g} |")  # fmt: skip
    return rows


def verdicts(record: dict) -> list[str]:
    """Which way coverage misses, per parameter (the 90 % interval)."""
    cal = record["calibration"]
    low = [n for n, p in cal["parameters"].items()
           if p["coverage"]["90"]["verdict"].endswith("overconfident")]  # fmt: skip
    high = [n for n, p in cal["parameters"].items()
            if p["coverage"]["90"]["verdict"].endswith("too wide")]  # fmt: skip
    lines = []
    if low:
        lines.append(f"90 % intervals below the band (overconfident): {', '.join(low)}.")
    if high:
        lines.append(f"90 % intervals above the band (too wide): {', '.join(high)}.")
    if not low and not high:
        lines.append("Every 90 % interval's coverage lies within the binomial band.")
    n = cal["twins"]
    band = next(iter(cal["parameters"].values()))["coverage"]["90"]["band"]
    if band[1] >= n:
        share = sum(p["coverage"]["90"]["covered"] for p in cal["parameters"].values()) / (
            n * len(cal["parameters"]))  # fmt: skip
        lines.append(f"With {n} twins the band of the 90 % count reaches {n}: intervals that "
                     "are too wide cannot show as such. Over all parameters the 90 % intervals "
                     f"held the truth in {100 * share:.0f} % of the cases.")  # fmt: skip
    return lines


def twin_seconds(record: dict) -> list[float]:
    return [float(t["timings"]["total_s"]) for t in record["twins"]]


def truth_costs(record: dict) -> list[float]:
    """Cost (paper eq. 6) of each twin's own truth against its noisy rest poses."""
    admissible = record["scenario_document"]["admissible"]
    position, yaw = float(admissible["position_m"]), float(admissible["yaw_deg"])
    costs = []
    for twin in record["twins"]:
        total = 0.0
        for side in ("A", "B"):
            exact, measured = twin["exact_rest"][side], twin["measured_rest"][side]
            total += math.hypot(measured["x_m"] - exact["x_m"],
                                measured["y_m"] - exact["y_m"]) / position  # fmt: skip
            total += abs(measured["yaw_deg"] - exact["yaw_deg"]) / yaw
        costs.append(total)
    return costs


def expected_truth_cost(share: float = 0.5, count: int = 200_000) -> tuple[float, float]:
    """Mean of eq. (6) at the truth, and P(cost <= 1), when the noise sd is ``share`` of the
    admissible errors (the default error model): Monte Carlo, seeded."""
    rng = np.random.default_rng(0)
    position = np.hypot(rng.normal(0, share, (count, 2)), rng.normal(0, share, (count, 2)))
    yaw = np.abs(rng.normal(0, share, (count, 2)))
    cost = position.sum(axis=1) + yaw.sum(axis=1)
    return float(cost.mean()), float(np.mean(cost <= 1.0))


def convergence_line(record: dict) -> str:
    twins = record["twins"]
    r_hat = sorted(t["convergence"]["r_hat_max"] or float("nan") for t in twins)
    ess = sorted(t["convergence"]["ess_min"] or float("nan") for t in twins)
    mid = len(twins) // 2
    cal = record["calibration"]
    rule = ("the importance sampler's own rule: k-hat <= 0.7, ESS >= its target for every "
            "parameter, R-hat <= 1.01 across the repeats" if is_importance(record) else
            "R-hat <= 1.01 and ESS >= 400 for every parameter")  # fmt: skip
    return (f"converged posteriors ({rule}): "
            f"{cal['converged']} of {cal['twins']}; median over twins of the largest R-hat "
            f"{r_hat[mid]:.2f} and of the smallest bulk ESS {ess[mid]:.0f} (the ranks are "
            f"taken among {cal['rank_draws']} thinned draws); fit misfits (no draw within "
            f"the admissible errors): {cal['misfit']}; best draw not explained by the error "
            f"model (p < 0.01): {cal.get('error_model_misfit', 'not recorded')}; truths "
            "redrawn (physically "
            f"inconsistent or never at rest): {cal['redraws']}")  # fmt: skip


def pack_path(prefix: str, case: str) -> Path:
    """A case's pack: data/calibration_nested + jari1 -> data/calibration_nested_jari1.jsonl.gz"""
    return Path(f"{prefix}_{case}.jsonl.gz")


def draw_figure(record: dict, path: Path) -> None:
    """The rank histograms and coverage, as ``crashrecon calibrate`` draws calibration.png."""
    from crashrecon.tools.render import plots
    from crashrecon.tools.render.calibration_plots import calibration_figure

    partial = " (partial)" if record["partial"] else ""
    fig = calibration_figure(record["calibration"],
                             title=f"{record['scenario_name']}: calibration, "
                             f"{record['twins_done']} twins{partial}")  # fmt: skip
    save_figure(fig, path, dpi=100)
    plots.close(fig)


def case_section(case: str, record: dict, out: Path, doc: Path, args) -> list[str]:
    picture = doc.parent / f"{doc.stem}_{case}.png"  # docs/calibration.md: calibration_jari1.png
    source = out / case / "calibration.png"
    if not args.report_only and source.exists():  # the figure of the run just made
        shutil.copyfile(source, picture)
    elif not picture.exists():
        draw_figure(record, picture)
    seconds = twin_seconds(record)
    mean = sum(seconds) / len(seconds)
    t = record["timings"]
    posterior = record["options"]["posterior"]
    ident = record["options"]["identify"]
    state = (f"**partial: {record['twins_done']} of {record['twins_requested']} twins**"
             if record["partial"] else f"{record['twins_done']} twins")  # fmt: skip
    if is_importance(record):
        then = ("before the handover to the nested sampler" if posterior.get("handover", True)
                else "then reported as it is, converged or not (--no-handover)")
        sampler = (f"posterior by the importance sampler, {posterior['repeats']} repeats, "
                   f"rounds of {posterior['round_size']} proposals per repeat, at most "
                   f"{posterior['max_evaluations']} crashes {then} (target ESS "
                   f"{posterior['target_ess']:g}), {posterior['draws']} kept draws")  # fmt: skip
    elif is_nested(record):
        sampler = (f"posterior by the nested sampler, runs of {posterior['live_points']} live "
                   f"points with random walks of {posterior['walks']} steps, {posterior['runs']} "
                   f"at a time up to {posterior['max_runs']} (target ESS "
                   f"{posterior['target_ess']:g}), at most {posterior['draws']} kept draws")
    else:
        sampler = (f"posterior {posterior['walkers']} walkers, at most {posterior['max_steps']} "
                   f"steps (target ESS {posterior['target_ess']:g}), a "
                   f"{posterior['sobol_points']}-point start, {posterior['draws']} kept draws")
    lines = [
        f"## {record['scenario_name']} (`{CASES[case]}`)",
        "",
        f"`{' '.join(record['command_line'])}` (the last invocation, from its calibration.json, "
        f"packed in `{pack_path(args.data, case)}`)",
        "",
        f"- {state}; budget per twin: {sampler}; identification {ident['samples']} samples, "
        f"{ident['starts']} starts of at most {ident['max_evaluations']} evaluations.",
        f"- {convergence_line(record)}.",
        f"- the twins' own truths against their noisy rest poses: cost (eq. 6) median "
        f"{float(np.median(truth_costs(record))):.2f}, within the admissible errors (cost <= 1) "
        f"in {sum(c <= 1 for c in truth_costs(record))} of {record['twins_done']} twins.",
        f"- time: {mean:.0f} s per twin on one worker (mean of {len(seconds)}); the last "
        f"invocation ran on {t['workers']} worker(s) ({t['fan_out']}), {t['wall_s']:.0f} s "
        f"wall, {t['resumed_twins']} twins taken from the checkpoint.",
        "",
        "Coverage of the central intervals (twins whose interval holds the truth):",
        "",
        *coverage_rows(record),
        "",
        *verdicts(record),
        "",
        *normal_model_rows(record),
        *spread_rows(record),
        f"![rank histograms and coverage]({picture.name})",
        "",
        "Errors against the truth, over the same twins: the identification's point answer "
        "and the posterior median.",
        "",
        *error_rows(record),
        "",
        *evidence_section(case, record, args.data),
        *sampler_comparison(case, record, args.data),
        *findings(case, doc),
    ]
    return lines


COMPARED = {"nested": "data/calibration_nested", "importance": "data/calibration_importance"}


def sampler_of(record: dict) -> str:
    return "importance" if is_importance(record) else "nested" if is_nested(record) else "emcee"


def sampler_comparison(case: str, record: dict, data: str) -> list[str]:
    """The nested and the importance sampler on the twins both have: coverage and cost.

    Shown in both documents when the other sampler's pack exists; the twins of one index
    are the same crash for both (same seed), so the comparison is twin by twin.
    """
    own = sampler_of(record)
    if own not in COMPARED:
        return []
    other = "importance" if own == "nested" else "nested"
    pack = pack_path(COMPARED[other], case)
    if not pack.exists():
        return []
    records = {own: record, other: read_pack(pack)[0]}
    common = sorted(set.intersection(*({t["index"] for t in r["twins"]}
                                       for r in records.values())))  # fmt: skip
    if not common:
        return []
    from crashrecon.identify.checks.calibration import summarise_calibration

    twins = {k: [t for t in r["twins"] if t["index"] in set(common)] for k, r in records.items()}
    # without the handover (--no-handover) an importance twin is its own answer, converged or
    # not: beside it, the converged twins alone, and the answer the default gives, the
    # importance sampler's where it converged and otherwise the nested sampler's record of
    # the same twin (its own seed, where a handover would have used the importance seed)
    handover = records["importance"]["options"]["posterior"].get("handover", True)
    order = ["nested", "importance"]
    if not handover:
        nested_by_index = {t["index"]: t for t in twins["nested"]}
        twins["importance, converged only"] = [t for t in twins["importance"]
                                               if t["convergence"]["converged"]]
        twins["importance, else nested"] = [t if t["convergence"]["converged"]
                                            else nested_by_index[t["index"]]
                                            for t in twins["importance"]]  # fmt: skip
        order += ["importance, converged only", "importance, else nested"]

    cal = {k: summarise_calibration(twins[k]) for k in order}
    n = len(common)
    kept = len(twins.get("importance, converged only", twins["importance"]))
    rows = [f"### The two samplers on the same {n} twins (indices {common[0]}-{common[-1]}, "
            f"{'all' if n == common[-1] - common[0] + 1 else 'those both finished'})", "",
            "| parameter | " + " | ".join(f"{k} 50 / 90 / 95 %" for k in order) + " |",
            "|---" * (len(order) + 1) + "|"]
    for name in SHOWN:
        if name not in cal["nested"]["parameters"]:
            continue
        cells = [" / ".join(coverage_cells(cal[k]["parameters"][name], cal[k]["twins"],
                                           {OVERCONFIDENT: " (low)", TOO_WIDE: " (high)"}))
                 for k in order]  # fmt: skip
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    bands = []
    for count in sorted({n, kept}, reverse=True):
        probe = summarise_calibration(twins["nested"][:count])
        any_p = next(iter(probe["parameters"].values()))["coverage"]
        bands.append(f"{count} twins, " + ", ".join(
            f"{label} %: {any_p[label]['band'][0]}-{any_p[label]['band'][1]}"
            for label in ("50", "90", "95")))  # fmt: skip
    rows += ["", f"Binomial 95 % bands: {'; '.join(bands)}.", "",
             "| sampler | converged | handed over to nested | crashes per twin (median, mean) "
             "| posterior s per twin (mean, one worker) |", "|---|---|---|---|---|"]
    for k in ("nested", "importance"):
        evaluations = [t["convergence"]["evaluations"] for t in twins[k]]
        seconds = [t["timings"]["posterior_s"] for t in twins[k]]
        handed = (sum(t["convergence"].get("runs") is not None for t in twins[k])
                  if k == "importance" and handover else "-")  # fmt: skip
        rows.append(f"| {k} | {cal[k]['converged']} of {n} | {handed} | "
                    f"{np.median(evaluations):.0f}, {np.mean(evaluations):.0f} | "
                    f"{np.mean(seconds):.1f} |")  # fmt: skip
    differ = {k: [t["posterior"]["V_A"]["interval_90"] for t in twins[k]]
              for k in ("nested", "importance")}  # fmt: skip
    width = [(b[1] - b[0]) / (a[1] - a[0]) - 1 for a, b in zip(differ["nested"],
                                                                 differ["importance"],
                                                                 strict=True)]  # fmt: skip
    how = ("A handed-over twin's posterior is the nested sampler's (its seed differs from "
           "the nested run's own)." if handover else
           "Run with --no-handover: a twin that did not converge keeps the importance "
           "sampler's own answer in the second column; the last column puts the nested "
           "sampler's record of that twin in its place, as the default (the handover) would.")
    rows += ["", f"V_A's 90 % interval, importance against nested, twin by twin: width "
             f"{100 * float(np.median(width)):+.1f} % (median; 90 % of twins within "
             f"{100 * float(np.quantile(width, 0.05)):+.1f} to "
             f"{100 * float(np.quantile(width, 0.95)):+.1f} %). {how} The machine was shared "
             "while both ran, so the seconds compare loosely; the crashes do not depend on "
             "it.", ""]
    return rows


def findings(case: str, doc: Path) -> list[str]:
    """What was found out about this geometry's misses: a hand-written file kept beside the
    document (<doc name>_findings_<case>.md), so that regenerating the tables keeps it."""
    path = doc.parent / f"{doc.stem}_findings_{case}.md"
    return [path.read_text().rstrip(), ""] if path.exists() else []


def evidence_section(case: str, record: dict, data: str) -> list[str]:
    """The conditional-evidence check of the twins' misses, when it was run on these twins
    (its ``--runs`` is this calibration's ``--data``; its results are kept beside the pack)."""
    path = Path(data).parent / f"conditional_evidence_{case}.json"
    if not path.exists():
        return []
    check = json.loads(path.read_text())
    if Path(check["runs"]) != Path(data) or not check["twins"]:
        return []
    name = check["parameter"]
    low, high = record["bounds"][name]
    missed = sum(not t["covered"][name]["90"] for t in record["twins"])
    rows = [f"### {name} without the sampler: the conditional-evidence check", "",
            f"`python -m tools.studies.conditional_evidence --case {case} --parameter {name}` "
            f"(results in `{path}`): for twins whose {name} interval missed, the marginal "
            f"posterior of {name} is rebuilt as prior x evidence, with {name} fixed at "
            f"{len(check['twins'][0]['values'])} values and the other parameters free (each "
            f"evidence {check['evidence_runs']} nested runs), apart from the posterior the "
            f"interval came from. Checked: {len(check['twins'])} of the {missed} twins whose "
            "90 % interval missed (the study is slow: about a million crashes a twin).", "",
            "| twin | truth | sampler: median [90 %] | sampler rank of 99 | evidences: 5 / 50 / "
            "95 % | truth's quantile there | crashes |",
            "|---|---|---|---|---|---|---|"]  # fmt: skip
    for t in check["twins"]:
        q05, q50, q95 = marginal_quantiles(t, low, high)
        rows.append(f"| {t['index']} | {t['truth']:.2f} | {t['median']:.2f} "
                    f"[{t['interval_90'][0]:.2f}, {t['interval_90'][1]:.2f}] | {t['rank']} | "
                    f"{q05:.2f} / {q50:.2f} / {q95:.2f} | {t['evidence_quantile']:.3f} | "
                    f"{t['crashes']} |")  # fmt: skip
    return rows + [""]


INTRO = """# Calibration: does a 90 % interval hold the truth 90 % of the time?

Made by `python -m tools.studies.calibration` (simulation-based calibration, Talts et al. 2018;
`docs/posterior.md`, "Calibration"). For each twin i (seeded by the seed and i alone) a true
set of conditions is drawn from the scenario's prior on its bounds (draws the physics rejects
are redrawn and counted: the posterior gives them zero likelihood, so the twins and the
posterior share the prior restricted to physically consistent crashes that come to rest), its
rest poses are simulated with the batch engine, noise from the scenario's error model is added
(x, y ~ N(0, position_sd), yaw ~ N(0, yaw_sd)), and the posterior of that twin is sampled.
The rank of each true value is counted among 99 posterior draws spread evenly over the kept
draws (ranks 0-99, 10 bins); the 50/90/95 % central intervals come from all kept draws. The
same twins are identified with the paper's point method (`crashrecon identify`), whose error
is shown beside the posterior median's. Each twin is one task of `dask.distributed`
(`tools/fanout.py`); the results do not depend on the number or kind of workers.

The twins' random streams depend on the seed and the index alone, not on the scenario, and both
geometries here have 11 free parameters in the same order: twin i of JARI 1 and twin i of the
T-bone have their truths at the same prior quantiles and the same noise in units of the error
model's sd. Each geometry's coverage is a test of its own, but the two are not independent
samples: a truth far in the tail of one geometry's prior (say dir_B at -3 sd) is as far in the
other's, and both tables feel it. The prior-alone column shows it.
"""


def is_nested(record: dict) -> bool:
    return record["options"]["posterior"].get("sampler") == "dynesty"


def is_importance(record: dict) -> bool:
    return record["options"]["posterior"].get("sampler") == "importance"


def write_doc(records: dict[str, dict], out: Path, doc: Path, args) -> None:
    lines = [INTRO]
    nested = all(is_nested(r) for r in records.values())
    importance = all(is_importance(r) for r in records.values())
    lines += [IMPORTANCE if importance else NESTED if nested else EMCEE, ""]
    budget = "reduced" if any(r["options"]["posterior"].get("max_steps", 12000) < 12000
                              for r in records.values()) else "default"  # fmt: skip
    if budget == "reduced":
        lines += ["**This is not the issue's target run.** It ran at the reduced budget "
                  "below (the posterior's defaults need about 200 000 simulated crashes per "
                  "twin, some minutes each on this machine), and with fewer twins than the "
                  "100 asked for: what fitted in an hour on a 2-core machine shared with "
                  "other work. At this budget the chains are not converged, so the tables "
                  "measure this budget's intervals, not the posterior's at its defaults; "
                  "rerun with `--budget default --twins 100` for the real test.", ""]
    if args.note:
        lines += [f"{NOTE}{args.note}", ""]
    for case, record in records.items():
        lines += case_section(case, record, out, doc, args)
    mean, inside = expected_truth_cost()
    why = WHY_IMPORTANCE if importance else WHY_NESTED if nested else WHY_EMCEE
    lines += [WHY.format(samplers=why, mean=mean, inside=100 * inside), ""]
    write_atomic(doc, ("\n".join(lines).rstrip() + "\n").encode())


NESTED = """**Sampler: the nested sampler** (`identify/posterior/nested.py`, the default since its
calibration: this one). Each twin's posterior is made of independent dynesty runs, merged;
R-hat compares the runs and the ESS is the smaller of Kish's and the runs' bulk ESS
(`docs/posterior.md`, "Sampling it"). The twins are the same as in `docs/calibration_emcee.md`
(the same truths and noisy rest poses for the same seed and index), so the two samplers can be
compared twin by twin. The first twins were computed with `--sampler nested` given explicitly,
before it became the default: the same options, the same manifest, the same twins."""

IMPORTANCE = """**Sampler: `--sampler importance`** (`identify/posterior/importance/`,
`docs/posterior.md`, "Adaptive importance sampling"). Each twin's posterior is two
independent adaptive importance-sampling repeats, merged. By default a twin whose repeats do
not reach k-hat <= 0.7, ESS >= 1000 and R-hat <= 1.01 within the crash budget is handed over
to the nested sampler; these runs were made with `--no-handover`, so such a twin keeps the
importance sampler's own answer, counted as not converged, and the comparison below each table
shows beside it the default's answer (the nested sampler's record of that twin). The twins
are those of `docs/calibration.md` (the same truths and noisy rest poses for the same seed and
index), so the two samplers are compared twin by twin below each table. The point method ran
at a reduced budget here (1024 samples, 200 evaluations per start): its errors are not those of
`docs/calibration.md`."""

EMCEE = """**Sampler: `--sampler emcee`** (`identify/posterior.py`, the default until the nested
sampler's calibration, `docs/calibration.md`, measured it better converged at a fifth of the
crashes)."""

WHY = """## Reading the results

A rank histogram is flat when the posterior is right, U-shaped (truths in the tails) when the
intervals are too narrow, humped when they are too wide, and tilted when the posterior is
biased. Things in the machinery, rather than the model, can bend it, and they are visible in
the twin records of calibration.json (`convergence`, `ranks`):

{samplers}

The point method's errors beside the posterior median's answer the issue's second question:
the identification returns one member of the set of conditions that fit, chosen by its search,
so its error spreads over the whole evidence set (for the speeds, several m/s), while the
posterior median sits near the middle of that set.

**The fit check and the default error model disagree.** With noise sd = half the admissible
errors (the default `uncertainty:`), the cost of eq. (6) *at the truth itself* has mean
{mean:.2f} and is <= 1 in only {inside:.0f} % of data sets (Monte Carlo, both vehicles: two
Rayleigh position errors and two half-normal yaw errors). So the posterior's verdict "no draw
within the admissible errors" (`fit.misfit`) fires for many twins whose model is exactly right.
The posterior therefore also reports `fit.error_model_check`: the chi-square of the best draw's
six normalised rest errors against 6 degrees of freedom, which calls a gap "not noise" only
below p = 0.01, so on a correct model it fires in at most about 1 % of data sets (tested);
`misfit` stays as the issue defines it (no draw with cost <= 1), and the report and the
terminal say which of the two fired. Twins made before that check have no such field."""

WHY_NESTED = """\
* **Runs that disagree.** A largest R-hat above 1.01 says the runs disagree more than their
  weights allow: each run's random walks did not make its live points independent, and the
  merged draws may then be too narrow. The cure is longer walks (`--walks`) or more runs.
* **Separate modes.** An impact that can be explained two ways gives a posterior with two
  clusters; a run with few live points can miss the smaller one, which the other runs then
  show as disagreement."""

WHY_IMPORTANCE = """\
* **Tails the proposals miss.** An importance sampler fails silently where its proposal is
  thin and the posterior is not; Pareto k-hat (<= 0.7) and R-hat between the repeats are the
  checks, and a twin failing them is handed to the nested sampler. Measured here, they do
  not catch it all: on both geometries the intervals of the impact parameters and the
  speeds are a few per cent narrower than the nested sampler's on twins called converged
  (the findings under each table), because two repeats that miss the same tail agree. A
  posterior piled against a bound is a further weak spot (the logistic map makes it an
  exponential tail).
* **Separate modes.** A repeat whose proposals found one of two clusters gives intervals
  around it alone; the mode search from spread-out starts (revision 4), the other repeat,
  R-hat between them, and the prior's own pass (a component of every weight's mixture) are
  the guard."""

WHY_EMCEE = """\
* **Unconverged chains.** The kept draws are the last three quarters of the chain. A largest
  R-hat far above 1.01 says the walkers have not mixed: the draws are then not draws from the
  posterior, and their intervals may be too wide (walkers still spread as they started, over
  a tempered Sobol' pass of the prior) or too narrow (walkers that all settled in one part of
  the posterior). With a bulk ESS below the 99 draws the rank is taken among, the ranks are
  counted among correlated draws. The cure is the budget (`--max-steps`, `--target-ess`), not
  the table.
* **Separate modes.** An impact that can be explained two ways gives a posterior with two
  clusters; a chain that found one of them gives intervals around it alone.
* **Stranded walkers.** The first run at the default budget (24 twins, sampler revision 1)
  found most chains unconverged, and on the worst of them one walker of 24 sat for the whole
  chain in a secondary mode about 10 below the others in log-density (JARI 1 twin 5: R-hat
  1.127, ESS 122). Since revision 2 the posterior moves such walkers next to the bulk during
  the warm-up (`identify/posterior.py`, `stranded_walkers`); twin 5 then converged at 11200
  steps. Re-running each of those 24 twins to step 3000 (where the moves end) showed 13
  whose chains revision 2 changes; they were removed (a resumed run redoes them), the other 11
  are the same chains and were kept. Each twin's `convergence` gives its steps and R-hat."""


def kept_note(doc: Path) -> str:
    """The paragraph "How this run was made" of the document already at ``doc`` ("" if none)."""
    if not doc.exists():
        return ""
    for line in doc.read_text().splitlines():
        if line.startswith(NOTE):
            return line.removeprefix(NOTE)
    return ""


def pack_command(argv: list[str]) -> int:
    """``pack DIR FILE`` / ``unpack FILE DIR``: a calibration folder into its pack and back."""
    parser = argparse.ArgumentParser(prog=f"calibration.py {argv[0]}",
                                     description=pack_command.__doc__)  # fmt: skip
    if argv[0] == "pack":
        parser.add_argument("folder", help="crashrecon calibrate's --out folder")
        parser.add_argument("pack", help="the pack to write, e.g. data/NAME.jsonl.gz")
    else:
        parser.add_argument("pack", help="a pack, e.g. data/calibration_nested_jari1.jsonl.gz")
        parser.add_argument("folder", help="a new folder, for crashrecon calibrate --resume")
    args = parser.parse_args(argv[1:])
    try:
        if argv[0] == "pack":
            record = pack_folder(args.folder, args.pack)
            print(f"packed {record['twins_done']} twins of {args.folder} into {args.pack}")
        else:
            record = unpack_folder(args.pack, args.folder)
            print(f"unpacked {record['twins_done']} twins of {args.pack} into {args.folder}")
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ("pack", "unpack"):
        return pack_command(argv)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--twins", type=int, default=100)
    parser.add_argument("--budget", choices=tuple(BUDGETS), default="default")
    parser.add_argument("--seed", type=int, default=0)
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None)
    where.add_argument("--scheduler", default=None)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--out", default=None,
                        help="the runs' folders, DIR/<case> (default out/calibration_<budget's "
                        "name>: nested, emcee, reduced)")  # fmt: skip
    parser.add_argument("--data", default=None, metavar="PREFIX",
                        help="the packs, PREFIX_<case>.jsonl.gz (default "
                        "data/calibration_<budget's name>)")  # fmt: skip
    parser.add_argument("--doc", default=None,
                        help="the document (default docs/calibration.md, with --budget emcee "
                        "docs/calibration_emcee.md)")  # fmt: skip
    parser.add_argument("--note", default=None,
                        help="a paragraph on how this run was made (machine, load, stops); "
                        "default: the one of the document already there")  # fmt: skip
    parser.add_argument("--report-only", action="store_true",
                        help="write the document from the packs in --data alone")
    args = parser.parse_args(argv)
    name = RUN_NAMES[args.budget]
    args.out = args.out or f"out/calibration_{name}"
    args.data = args.data or f"data/calibration_{name}"
    args.doc = args.doc or DOCS[args.budget]
    out, doc = Path(args.out), Path(args.doc)
    if args.note is None:
        args.note = kept_note(doc)
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    records: dict[str, dict[str, Any]] = {}
    for case in cases:
        pack = pack_path(args.data, case)
        if not args.report_only:
            if pack.exists() and not (out / case / "twins" / "manifest.json").exists():
                unpack_folder(pack, out / case)  # continue from the committed twins
                print(f"unpacked {pack} into {out / case}", flush=True)
            run_case(case, out, args)
            if (out / case / "calibration.json").exists():
                pack_folder(out / case, pack)
                print(f"packed {out / case} into {pack}", flush=True)
        if pack.exists():
            records[case] = read_pack(pack)[0]
    records = {c: r for c, r in records.items() if r["twins_done"]}
    if not records:
        print("no finished twins: nothing to report")
        return 1
    write_doc(records, out, doc, args)
    for case, record in records.items():
        seconds = twin_seconds(record)
        workers = max(1, int(record["timings"]["workers"]))
        per_100 = 100 * (sum(seconds) / len(seconds)) / workers
        cal = record["calibration"]["parameters"]
        n = record["twins_done"]
        print(f"{case}_twins_done: {n}")
        cores = os.cpu_count() or 1
        print(f"{case}_wall_100_twins_s: {per_100:.0f} (mean twin time x 100 / {workers} "
              "worker(s), at this run's budget)")  # fmt: skip
        print(f"{case}_wall_100_twins_on_{cores}_workers_s: {per_100 * workers / cores:.0f} "
              "(extrapolated: twins are independent tasks)")  # fmt: skip
        for name in ("V_A", "V_B"):
            c = cal[name]["coverage"]["90"]
            print(f"{case}_coverage_90_{name}: {c['covered']}/{n} (band {c['band'][0]}-"
                  f"{c['band'][1]}: {c['verdict']})")  # fmt: skip
    print(f"wrote {doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
