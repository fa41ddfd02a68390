"""Validation on the JARI crash tests: writes docs/validation.md.

    python -m tools.studies.validate [--cases jari1,jari4,jari5] [--out DIR] [--doc FILE]

Each case is identified twice, with the very ``crashrecon identify`` command a
user would type (printed in the document, so every number can be reproduced):

* the paper's protocol: ``--bounds auto`` — speed bounds from the linear-
  momentum estimate (runout method) +/-20 %, directions from the yaw at impact +/-10 deg, yaw
  rates near zero; the nominal values come from the scenario's geometry and
  rest positions alone, never from the measured speeds;
* the wide protocol: the scenario's own bounds (speeds 5-35 m/s, directions
  +/-30 deg around the yaw, yaw rates +/-1.5 rad/s).

Only this script reads a scenario's ``reference`` values, to compare.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import statistics
from pathlib import Path
from typing import Any

from crashrecon.identify.estimates.momentum import MomentumError, estimate_momentum
from crashrecon.identify.estimates.runout import (
    RunoutEstimate,
    describe_alternatives,
    estimate_runout,
)
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.cli import main as crashrecon
from crashrecon.tools.output import write_atomic

# The paper's published figures (Section 4, Tables 3 and 6); None where it gives none.
PUBLISHED: dict[str, dict[str, Any]] = {
    "jari1": {"V_A": 12.9, "V_B": 13.4, "err_A": "about 6 %", "err_B": "about 3 %",
              "other": "e = 0.20, lambda = 0.57"},
    "jari4": {"V_A": 13.6, "V_B": 19.6, "err_A": "about 12 %", "err_B": "about 13 %",
              "other": "Table 6 reference: omega_A = 0.42, omega_B = 0.18 rad/s"},
    "jari5": {"V_A": None, "V_B": None, "err_A": "not given", "err_B": "not given",
              "other": "Figure 8 only"},
}  # fmt: skip

PROTOCOLS = {
    "paper": ["--bounds", "auto"],
    "wide": [],
}


def identify_command(case: str, protocol: str, out: Path, seed: int) -> list[str]:
    return ["identify", f"scenarios/{case}.yaml", *PROTOCOLS[protocol], "--seed", str(seed),
            "--out", str(out / f"{case}-{protocol}-seed{seed}"), "--restart", "--quiet"]


def run_command(args: list[str], result: Path) -> dict:
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(captured):
        code = crashrecon(args)
    record = json.loads(result.read_text()) if result.exists() else {}
    return {"args": args, "code": code, "log": captured.getvalue(), "result": record}


def run_case(case: str, protocol: str, out: Path, seed: int) -> dict:
    args = identify_command(case, protocol, out, seed)
    return run_command(args, out / f"{case}-{protocol}-seed{seed}" / "result.json")


def run_posterior(case: str, out: Path, seed: int, max_steps: int | None) -> dict:
    """``crashrecon posterior`` at its defaults (or a stated step budget), asking P(V_A >
    measured): the share of the posterior above the truth."""
    measured = load_scenario(f"scenarios/{case}.yaml").reference.get("V_A")
    folder = out / f"{case}-posterior-seed{seed}"
    args = ["posterior", f"scenarios/{case}.yaml", "--seed", str(seed), "--out", str(folder),
            "--restart", "--quiet"]  # fmt: skip
    if measured is not None:
        args += ["--exceed", f"V_A={measured:g}"]
    if max_steps is not None:  # a step budget is emcee's
        args += ["--sampler", "emcee", "--max-steps", str(max_steps)]
    return run_command(args, folder / "posterior.json")


def spread(runs: list[dict], name: str) -> str:
    """Median and range of an identified speed over the seeds' runs."""
    values = [r["result"]["parameters"][name] for r in runs
              if (r["result"].get("parameters") or {}).get(name) is not None]  # fmt: skip
    if not values:
        return "n/a"
    return f"{statistics.median(values):.2f} ({min(values):.2f}-{max(values):.2f})"


def posterior_cell(run: dict, name: str) -> str:
    p = (run["result"].get("parameters") or {}).get(name) or {}
    if "median" not in p:
        return "n/a"
    low, high = p["interval_90"]
    return f"{p['median']:.2f} [{low:.2f}, {high:.2f}]"


def posterior_verdict(run: dict) -> str:
    record = run["result"]
    if not record:
        return "failed"
    fit, diag = record["fit"], record["diagnostics"]
    if fit["misfit"]:
        noise = fit.get("error_model_check") or {}
        p = noise.get("p_value")
        verdict = "misfit" + (f" (noise p = {p:.2g})" if isinstance(p, float) else "")
    else:
        verdict = f"fits ({100 * fit['fraction_admissible']:.0f} %)"
    return f"{verdict}; {'converged' if diag['converged'] else 'NOT converged'}"


def seed_stability(first: dict, second: dict) -> list[str]:
    """Medians of two seeds' posteriors against 3 Monte Carlo standard errors."""
    lines = []
    for name in ("V_A", "V_B"):
        a = first["result"]["parameters"][name]
        b = second["result"]["parameters"][name]
        gap = abs(a["median"] - b["median"])
        allowed = 3.0 * math.hypot(a["mc_se_median"], b["mc_se_median"])
        lines.append(f"| {name} | {a['median']:.3f} | {b['median']:.3f} | {gap:.3f} | "
                     f"{a['mc_se_median']:.3f}, {b['mc_se_median']:.3f} | {allowed:.3f} | "
                     f"{'yes' if gap <= allowed else 'NO'} |")  # fmt: skip
    return lines


def percent(value: float | None, reference: float | None) -> str:
    if value is None or reference is None:
        return "n/a"
    return f"{100.0 * (value - reference) / reference:+.1f} %"


def fmt(value: float | None, digits: int = 2) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def evidence_range(record: dict, name: str) -> str:
    ranges = record.get("evidence_set", {}).get("ranges", {})
    r = ranges.get(name)
    return "none" if not r else f"{r['min']:.1f}-{r['max']:.1f}"


def findings(protocol: str, record: dict, reference: dict[str, float]) -> list[str]:
    """Plain statements the numbers support: a speed at its bound, a measured speed outside
    the searched box, no admissible case at all."""
    notes = []
    bounds, params = record.get("bounds") or {}, record.get("parameters") or {}
    for side in ("A", "B"):
        name = f"V_{side}"
        if name not in bounds or name not in params:
            continue
        lo, hi = bounds[name]
        value = params[name]
        if hi > lo and min(value - lo, hi - value) <= 0.01 * (hi - lo):
            notes.append(f"  - {protocol}: {name} = {value:.2f} m/s sits at a bound of its box "
                         f"[{lo:.2f}, {hi:.2f}]: the search wanted to go further.")  # fmt: skip
        measured = reference.get(name)
        if measured is not None and not lo <= measured <= hi:
            notes.append(f"  - {protocol}: the measured {name} = {measured:.2f} m/s lies outside "
                         f"the searched box [{lo:.2f}, {hi:.2f}], so this protocol cannot find "
                         "it.")  # fmt: skip
    if record.get("evidence_set", {}).get("count", 1) == 0:
        notes.append(f"  - {protocol}: no evaluated case brings both vehicles within the "
                     "admissible errors (cost <= 1): the reconstruction does not reach the "
                     "evidence.")  # fmt: skip
    return notes


def summary_row(case: str, runs: dict[str, list[dict]], momentum: dict, posterior: dict,
                side: str) -> str:  # fmt: skip
    """One case's row of the speed of ``side``: the first estimate, the identification's
    spread over the seeds in both protocols, the posterior, the published value."""
    measured = load_scenario(f"scenarios/{case}.yaml").reference.get(f"V_{side}")
    pub = PUBLISHED.get(case, {})
    estimate = "refused" if "error" in momentum else f"{momentum[side].nominal:.2f}"
    return (f"| {case} | {fmt(measured)} | {estimate} | {spread(runs['paper'], f'V_{side}')} | "
            f"{spread(runs['wide'], f'V_{side}')} | {posterior_cell(posterior, f'V_{side}')} | "
            f"{posterior_verdict(posterior)} | {fmt(pub.get(f'V_{side}'))} |")


def momentum_row(path: str) -> dict:
    """The runout estimate's speeds (``crashrecon momentum``'s default, what ``--bounds auto``
    centres on) and, under ``"estimates"``, both estimates for ``momentum_section``."""
    try:
        estimates = first_estimates(load_scenario(path))
    except MomentumError as exc:
        return {"error": str(exc)}
    runout = estimates["runout"]
    return {**{side: runout.speed[side] for side in ("A", "B")}, "estimates": estimates}


# ---- the two first estimates (crashrecon momentum --method runout | straight) ------------------


def first_estimates(scenario) -> dict[str, Any]:
    """Both momentum estimates of one scenario: ``straight`` and ``runout``."""
    straight = estimate_momentum(scenario)
    return {"straight": straight, "runout": estimate_runout(scenario, straight=straight)}


def momentum_section(case: str, momentum: dict, reference: dict[str, float]) -> list[str]:
    """Both first estimates beside the measured speed, and what the runout flags say."""
    if "error" in momentum:
        return [f"Momentum estimates: refused — {momentum['error']}"]
    runout: RunoutEstimate = momentum["estimates"]["runout"]
    straight = momentum["estimates"]["straight"]
    lines = [f"First estimates (`crashrecon momentum scenarios/{case}.yaml`, both methods; "
             "low-high over the friction range):", "",
             "| method | V_A [m/s] | err A | V_B [m/s] | err B | pre-impact yaw A, B [rad/s] "
             "(angular momentum about O) |", "|---|---|---|---|---|---|"]  # fmt: skip
    for label, e in (("runout", runout), ("straight", straight)):
        a, b = e.speed["A"], e.speed["B"]
        lines.append(
            f"| {label} | {a.nominal:.2f} ({a.low:.2f}-{a.high:.2f}) | "
            f"{percent(a.nominal, reference.get('V_A'))} | {b.nominal:.2f} "
            f"({b.low:.2f}-{b.high:.2f}) | {percent(b.nominal, reference.get('V_B'))} | "
            f"{e.implied_yaw_rate['A']:+.2f}, {e.implied_yaw_rate['B']:+.2f} |"
        )
    lines += [f"| measured | {fmt(reference.get('V_A'))} | | {fmt(reference.get('V_B'))} "
              "| | |", ""]  # fmt: skip
    turns = ", ".join(f"{s} turns {math.degrees(runout.chosen[s]['nominal'].turn):+.0f} deg"
                      for s in ("A", "B"))  # fmt: skip
    mid = runout.impact["nominal"]
    lines.append(f"Run-out estimate: {turns} after the impact; impulse on B "
                 f"({runout.impulse_on_b[0]:.0f}, {runout.impulse_on_b[1]:.0f}) N s, which at "
                 f"a = {math.degrees(mid.angle):.0f} deg implies restitution "
                 f"{fmt(mid.restitution)} and impulse ratio {fmt(mid.impulse_ratio)}.")  # fmt: skip
    if runout.flags:
        lines += ["", "What the flags say (where the rest poses and a straight approach "
                  "disagree):", ""]  # fmt: skip
        lines += [f"- {flag}." for flag in runout.flags]
    else:
        lines += ["", "Flags: none — the rest poses agree with a straight approach."]
    others = describe_alternatives(runout)
    if others:
        lines += ["", f"Other spin senses that also reach both rest poses: {len(others)} "
                  "(`crashrecon momentum` lists them)."]  # fmt: skip
    lines.append("")
    return lines


def momentum_summary(cases: dict[str, dict]) -> list[str]:
    """One line per case: both estimates of V_A beside the measured speed, and the flag count."""
    lines = ["First estimates (m/s; error against the measured V_A):", "",
             "| case | measured V_A | runout V_A | straight V_A | runout V_B | straight V_B | "
             "flags |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for case, momentum in cases.items():
        measured = load_scenario(f"scenarios/{case}.yaml").reference.get("V_A")
        if "error" in momentum:
            lines.append(f"| {case} | {fmt(measured)} | refused | refused | | | |")
            continue
        r, s = momentum["estimates"]["runout"], momentum["estimates"]["straight"]
        lines.append(
            f"| {case} | {fmt(measured)} | {r.speed['A'].nominal:.2f} "
            f"({percent(r.speed['A'].nominal, measured)}) | {s.speed['A'].nominal:.2f} "
            f"({percent(s.speed['A'].nominal, measured)}) | {r.speed['B'].nominal:.2f} | "
            f"{s.speed['B'].nominal:.2f} | {len(r.flags)} |"
        )
    return [*lines, ""]


# ---- the per-case sections ------------------------------------------------------------------


def case_section(case: str, runs: dict[str, list[dict]], momentum: dict,
                 posterior: dict) -> list[str]:  # fmt: skip
    scenario = load_scenario(f"scenarios/{case}.yaml")
    ref = scenario.reference
    pub = PUBLISHED.get(case, {})
    lines = [f"## {scenario.name} (`scenarios/{case}.yaml`)", ""]
    notes = str(scenario.document.get("notes", ""))
    if notes.upper().lstrip().startswith("NOT RECONSTRUCTED"):
        lines += ["**Not reconstructed.** The scenario's notes say no reading of the printed "
                  "(sign-less) data reproduces the rest positions (docs/sign_hypotheses.md); "
                  "the numbers below belong to the least bad reading and are not a "
                  "reconstruction.", ""]  # fmt: skip
    lines.append(f"Measured (scenario `reference`): V_A = {fmt(ref.get('V_A'))} m/s, "
                 f"V_B = {fmt(ref.get('V_B'))} m/s.")  # fmt: skip
    lines += ["", *momentum_section(case, momentum, ref)]
    lines += ["", "| protocol | V_A [m/s] | err A | V_B [m/s] | err B | cost | evidence V_A | "
              "evidence V_B | admissible cases | wall [s] |",
              "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for protocol, run in ((f"{p}, seed {r['args'][r['args'].index('--seed') + 1]}", r)
                          for p, seeds in runs.items() for r in seeds):
        record = run["result"]
        params = record.get("parameters") or {}
        va, vb = params.get("V_A"), params.get("V_B")
        lines.append(
            f"| {protocol} | {fmt(va)} | {percent(va, ref.get('V_A'))} | {fmt(vb)} | "
            f"{percent(vb, ref.get('V_B'))} | {fmt(record.get('cost'), 3)} | "
            f"{evidence_range(record, 'V_A')} | {evidence_range(record, 'V_B')} | "
            f"{record.get('evidence_set', {}).get('count', 0)} | "
            f"{fmt(record.get('stats', {}).get('wall_s'), 1)} |"
        )
    lines.append(f"| paper (published) | {fmt(pub.get('V_A'))} | {pub.get('err_A', 'n/a')} | "
                 f"{fmt(pub.get('V_B'))} | {pub.get('err_B', 'n/a')} | | | | | |")  # fmt: skip
    lines += ["", f"Paper, other published values: {pub.get('other', 'none')}.", ""]
    lines += posterior_section(posterior, ref)
    lines += ["Commands:", ""]
    for run in [r for seeds in runs.values() for r in seeds] + [posterior]:
        lines.append(f"    crashrecon {' '.join(run['args'])}")
    lines.append("")
    for protocol, run in ((p, seeds[0]) for p, seeds in runs.items()):
        record = run["result"]
        if record.get("bounds"):
            b = record["bounds"]
            err = record["errors"]
            lines.append(f"- {protocol}: bounds V_A {b['V_A'][0]:.2f}-{b['V_A'][1]:.2f}, "
                         f"V_B {b['V_B'][0]:.2f}-{b['V_B'][1]:.2f} m/s "
                         f"(V_A from {record['bounds_source']['V_A']}); rest errors "
                         f"A {math.hypot(err['A']['x'], err['A']['y']):.2f} m "
                         f"/ {err['A']['yaw_deg']:+.1f} deg, "
                         f"B {math.hypot(err['B']['x'], err['B']['y']):.2f} m "
                         f"/ {err['B']['yaw_deg']:+.1f} deg.")  # fmt: skip
        lines += findings(protocol, record, ref)
        if run["code"] not in (0,):
            lines.append(f"- {protocol}: the command exited with code {run['code']}: "
                         f"{run['log'].strip().splitlines()[-1] if run['log'].strip() else ''}")
    lines.append("")
    return lines


def sampler_budget(diagnostics: dict) -> str:
    """What the sampler spent, in its own terms (posterior.json's diagnostics)."""
    if "runs" in diagnostics:  # nested
        return (f"nested sampler, {diagnostics['runs']} runs x "
                f"{diagnostics['live_points_per_run']} live points, log Z "
                f"{diagnostics['log_evidence']:.2f}")  # fmt: skip
    return f"emcee, {diagnostics['steps']} steps x {diagnostics['walkers']} walkers"


def posterior_section(run: dict, reference: dict[str, float]) -> list[str]:
    record = run["result"]
    if not record:
        return [f"Posterior: the command failed (exit {run['code']}).", ""]
    d, fit = record["diagnostics"], record["fit"]
    lines = ["Posterior (`crashrecon posterior`, the scenario's priors and error model): "
             "median and central intervals:", "",
             "| unknown | median | 50 % | 90 % | 95 % | ESS | R-hat |",
             "|---|---|---|---|---|---|---|"]
    for name, p in record["parameters"].items():
        if "median" not in p:
            continue
        lines.append(f"| {name} | {p['median']:.3g} | {p['interval_50'][0]:.3g}-"
                     f"{p['interval_50'][1]:.3g} | {p['interval_90'][0]:.3g}-"
                     f"{p['interval_90'][1]:.3g} | {p['interval_95'][0]:.3g}-"
                     f"{p['interval_95'][1]:.3g} | {p['ess']:.0f} | {p['r_hat']:.3f} |")
    lines += ["", f"- fit: {fit['message']} (best cost {fit['best_cost']:.3g}, median "
              f"{fit['median_cost']:.3g})", f"- clusters: {record['clusters']['message']}",
              f"- diagnostics: {sampler_budget(d)}, {d['evaluations']} simulated cases, R-hat "
              f"max {d['r_hat_max']:.3f}, ESS min {d['ess_min']:.0f}: "
              f"{'converged' if d['converged'] else 'NOT converged'}; {record['wall_s']:.0f} s"]
    for question, probability in record.get("exceedance", {}).items():
        lines.append(f"- P({question}) = {probability:.3f} (the measured speed's place in the "
                     "posterior)")
    lines.append("")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default="jari1,jari4,jari5")
    parser.add_argument("--out", default="out/validation")
    parser.add_argument("--doc", default="docs/validation.md")
    parser.add_argument("--seeds", default="0,1,2,3,4",
                        help="seeds of the identification (its answer moves with the seed)")
    parser.add_argument("--stability-case", default="jari1",
                        help="case whose posterior is run with a second seed")  # fmt: skip
    parser.add_argument("--posterior-max-steps", type=int, default=None,
                        help="run the posteriors with --sampler emcee and this step budget "
                        "(default: the command's own sampler and budget)")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    out = Path(args.out)
    sections: list[str] = []
    estimates: dict[str, dict] = {}
    columns = ("| case | measured | first estimate (runout) | identify, paper protocol: median "
               f"(range) over seeds {args.seeds} | identify, wide: median (range) | posterior: "
               "median [90 %] | posterior verdict | published |")
    rule = "|---|---|---|---|---|---|---|---|"
    summary = {"A": [columns, rule], "B": [columns, rule]}
    stability: list[str] = []
    for case in args.cases.split(","):
        runs = {protocol: [run_case(case, protocol, out, seed) for seed in seeds]
                for protocol in PROTOCOLS}  # fmt: skip
        posterior = run_posterior(case, out, seeds[0], args.posterior_max_steps)
        momentum = momentum_row(f"scenarios/{case}.yaml")
        estimates[case] = momentum
        sections += case_section(case, runs, momentum, posterior)
        for side in ("A", "B"):
            summary[side].append(summary_row(case, runs, momentum, posterior, side))
        if case == args.stability_case and len(seeds) > 1 and posterior["result"]:
            second = run_posterior(case, out, seeds[1], args.posterior_max_steps)
            if second["result"]:
                stability = [f"Seed stability ({case}): the posterior with seeds {seeds[0]} and "
                             f"{seeds[1]}; their medians must agree within 3 Monte Carlo "
                             "standard errors (3 sqrt(se_1^2 + se_2^2)).", "",
                             f"| speed | median, seed {seeds[0]} | median, seed {seeds[1]} | "
                             "gap | MC se | 3 se | within |", "|---|---|---|---|---|---|---|",
                             *seed_stability(posterior, second), "",
                             f"    crashrecon {' '.join(second['args'])}", ""]  # fmt: skip
        print(f"{case}: done", flush=True)
    head = [
        "# Validation on the JARI crash tests",
        "",
        "Produced by `python -m tools.studies.validate`; every number below comes from the "
        "`crashrecon identify` or `crashrecon posterior` command printed with it (identify "
        "at its defaults: 4096 Sobol' samples, 10 Nelder-Mead starts, batch engine, winner "
        "re-simulated with pymunk; posterior at its defaults unless a step budget is stated). "
        "The identification's single best point moves with its seed, so no headline figure "
        "below comes from one seed: the identification is given as the median and range over "
        "the seeds, the posterior as its median and 90 % interval.",
        "",
        "Two protocols. *paper*: the paper's Step 3, bounds about +/-20 % around nominal "
        "values a reconstructionist would choose without knowing the answer — here the "
        "linear-momentum estimate of `crashrecon momentum` (geometry and rest positions "
        "only; its default *runout* method, which solves each vehicle's post-impact velocity "
        "from its rest pose with the run-out model), directions the yaw at impact +/-10 deg, "
        "yaw rates near zero. *wide*: the "
        "scenario's own bounds, speeds 5-35 m/s, directions +/-30 deg around the yaw, yaw "
        "rates +/-1.5 rad/s. The measured speeds (`reference`) are read by this script only, "
        "to compare.",
        "",
        "*evidence V_A / V_B*: the range of the speed over every evaluated case whose rest "
        "positions fall within the admissible errors (cost <= 1). A range much wider than the "
        "identified value's error means the rest positions alone do not pin that speed down.",
        "",
    ]
    budget = ("" if args.posterior_max_steps is None else " Posteriors ran with --sampler "
              f"emcee --max-steps {args.posterior_max_steps}.")  # fmt: skip
    head += ["Summary, V_A (m/s; the paper gives no measured V_B):" + budget, "", *summary["A"],
             "", "Summary, V_B (m/s):", "", *summary["B"], "", *stability]  # fmt: skip
    head += momentum_summary(estimates)
    write_atomic(Path(args.doc), ("\n".join(head + sections) + "\n").encode())
    print(f"wrote {args.doc}")


if __name__ == "__main__":
    main()
