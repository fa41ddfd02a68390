"""crashrecon posterior: the answer as a distribution (posterior.json, draws.csv, pictures)."""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
import sys
from pathlib import Path

import numpy as np
from crashrecon.identify.posterior.options import EmceeOptions, ImportanceOptions, NestedOptions
from crashrecon.identify.search.sample import check_sample_count
from crashrecon.sim.conditions import PARAMETER_NAMES, PARAMETER_UNITS
from crashrecon.sim.scenario import Scenario, load_scenario
from crashrecon.tools.checkpoint import FileCheckpoint
from crashrecon.tools.commands.identify import choose_bounds
from crashrecon.tools.commands.sampler_choice import add_sampler_argument, settle_sampler_options
from crashrecon.tools.interrupt import stop_on_signals
from crashrecon.tools.outdir import claim_output_folder
from crashrecon.tools.output import (
    UsageError,
    parameter_assignments,
    provenance,
    read_json,
    save_figure,
    write_atomic,
    write_json,
)
from crashrecon.tools.progress import ProgressBar
from crashrecon.tools.terminal import print_findings

NAME = "posterior"
HELP = ("Sample the posterior distribution of the pre-impact conditions given the rest poses: "
        "medians, 90-percent intervals, probabilities, diagnostics and a fit check.")
_DEFAULT = EmceeOptions()
_NESTED = NestedOptions()
_IMPORTANCE = ImportanceOptions()
DEFAULTS = {"draws": _DEFAULT.draws, "target_ess": _DEFAULT.target_ess}
OWN_OPTIONS = {
    "emcee": {"--walkers": ("walkers", _DEFAULT.walkers), "--max-steps": ("max_steps",
              _DEFAULT.max_steps), "--start-points": ("start_points", _DEFAULT.sobol_points),
              "--from": ("from_result", None)},
    "nested": {"--live-points": ("live_points", _NESTED.live_points),
               "--walks": ("walks", _NESTED.walks), "--max-runs": ("max_runs", _NESTED.max_runs)},
    "importance": {"--repeats": ("repeats", _IMPORTANCE.repeats),
                   "--max-rounds": ("max_rounds", _IMPORTANCE.max_rounds),
                   "--no-handover": ("handover", _IMPORTANCE.handover)},
}  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML file (priors: and uncertainty: are read)")
    parser.add_argument("--draws", type=int, default=DEFAULTS["draws"],
                        help=f"kept draws written to draws.csv (default {_DEFAULT.draws})")
    add_sampler_argument(parser)
    parser.add_argument("--live-points", type=int, default=None,
                        help=f"nested: live points per run (default {_NESTED.live_points})")
    parser.add_argument("--walks", type=int, default=None,
                        help=f"nested: steps of each random walk (default {_NESTED.walks})")
    parser.add_argument("--max-runs", type=int, default=None,
                        help=f"nested: budget of runs, added {_NESTED.runs} at a time (default "
                        f"{_NESTED.max_runs})")  # fmt: skip
    add_importance_arguments(parser)
    parser.add_argument("--walkers", type=int, default=None,
                        help=f"emcee: ensemble walkers (default {_DEFAULT.walkers}, at least "
                        "twice the free parameters)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of every random choice")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="threads of the run-out kernel (emcee) or processes for the runs "
                        "(nested); default: all cores; the draws do not depend on it")  # fmt: skip
    parser.add_argument("--from", dest="from_result", metavar="RESULT.json",
                        help="emcee: add an identification's answers (crashrecon identify) to "
                        "the starting pass")  # fmt: skip
    parser.add_argument("--exceed", action="append", default=[], metavar="NAME=VALUE",
                        help="report P(NAME > VALUE), e.g. V_A=13.89 (50 km/h); repeatable")
    parser.add_argument("--max-steps", type=int, default=None,
                        help=f"emcee: budget of ensemble steps (default {_DEFAULT.max_steps})")
    parser.add_argument("--target-ess", type=float, default=DEFAULTS["target_ess"],
                        help="bulk ESS every free parameter must reach (default "
                        f"{_DEFAULT.target_ess:.0f})")  # fmt: skip
    parser.add_argument("--start-points", type=int, default=None,
                        help="emcee: Sobol' points of the starting pass over the prior, a power "
                        "of two (default 4096)")  # fmt: skip
    parser.add_argument("--bounds", choices=("scenario", "auto"), default=None,
                        help="the prior's support: the scenario's bounds (default) or 'auto' "
                        "(momentum-centred, as crashrecon identify --bounds auto)")  # fmt: skip
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default out/<scenario name>)")  # fmt: skip
    parser.add_argument("--resume", action="store_true",
                        help="continue an interrupted run from the checkpoint in DIR")
    parser.add_argument("--restart", action="store_true",
                        help="discard the checkpoint of an interrupted run in DIR")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def add_importance_arguments(parser) -> None:
    """--sampler importance's own options (crashrecon posterior and calibrate)."""
    parser.add_argument("--repeats", type=int, default=None,
                        help=f"importance: independent repeats, merged and compared (default "
                        f"{_IMPORTANCE.repeats})")  # fmt: skip
    parser.add_argument("--max-rounds", type=int, default=None,
                        help=f"importance: budget of adaptation rounds (default "
                        f"{_IMPORTANCE.max_rounds})")  # fmt: skip
    parser.add_argument("--no-handover", dest="handover", action="store_false", default=None,
                        help="importance: report a posterior that has not converged as it is "
                        "instead of running the nested sampler")  # fmt: skip


def check_importance_options(args: argparse.Namespace) -> None:
    if args.repeats < 1:
        raise UsageError(f"--repeats {args.repeats}: must be at least 1")
    if args.max_rounds < 1:
        raise UsageError(f"--max-rounds {args.max_rounds}: must be at least 1")


def check_options(args: argparse.Namespace) -> None:
    settle_sampler_options(args, OWN_OPTIONS)
    check_importance_options(args)
    if args.draws < 1:
        raise UsageError(f"--draws {args.draws}: must be at least 1")
    if args.walkers < 4 or args.walkers % 2:
        raise UsageError(f"--walkers {args.walkers}: must be an even number >= 4")
    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must not be negative")
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    if args.max_steps < 8:
        raise UsageError(f"--max-steps {args.max_steps}: must be at least 8")
    if not (math.isfinite(args.target_ess) and args.target_ess > 0):
        raise UsageError(f"--target-ess {args.target_ess}: must be a positive number")
    try:
        check_sample_count(args.start_points)
    except ValueError as exc:
        raise UsageError(f"--start-points {args.start_points}: {exc}") from None
    if args.resume and args.restart:
        raise UsageError("--resume and --restart exclude each other")
    if args.live_points < 2:
        raise UsageError(f"--live-points {args.live_points}: must be at least 2")
    if args.max_runs < 2:
        raise UsageError(f"--max-runs {args.max_runs}: must be at least 2 (R-hat compares runs)")
    if args.walks < 1:
        raise UsageError(f"--walks {args.walks}: must be at least 1")


def seed_rows_from(path: str, scenario: Scenario) -> np.ndarray:
    """The answer and every refined start of an identification's result.json, as rows."""
    from crashrecon.tools.commands.replay import parameters_from_result

    data = read_json(path)
    rows = [parameters_from_result(path, scenario.sha256)]
    for start in data.get("starts") or []:
        params = start.get("parameters") if isinstance(start, dict) else None
        if isinstance(params, dict) and all(isinstance(params.get(n), int | float)
                                            and math.isfinite(params[n]) for n in PARAMETER_NAMES):
            rows.append({n: float(params[n]) for n in PARAMETER_NAMES})
    return np.array([[r[n] for n in PARAMETER_NAMES] for r in rows])


def run(args: argparse.Namespace) -> int:
    check_options(args)
    scenario = load_scenario(args.scenario)
    for warning in scenario.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    questions = parameter_assignments(args.exceed, "--exceed", ", e.g. V_A=13.89",
                                      names=exceedance_names(scenario))
    bounds, bounds_source = choose_bounds(scenario, args.bounds or "scenario")
    seed_rows = seed_rows_from(args.from_result, scenario) if args.from_result else None
    out = Path(args.out) if args.out else Path("out") / Path(args.scenario).stem
    options, manifest = sampler_options(args, scenario, bounds, seed_rows)
    with claim_output_folder(out, NAME), stop_on_signals() as stop:
        return sample_and_write(args, scenario, options, bounds, bounds_source, seed_rows,
                                questions, manifest, out, stop)


def exceedance_names(scenario: Scenario) -> tuple[str, ...]:
    """What --exceed may ask about: the parameters and the pre_impact columns (V0_A, ...)."""
    from crashrecon.identify.posterior.pre_impact import column_names

    return (*PARAMETER_NAMES, *column_names(scenario))


def sampler_options(args, scenario: Scenario, bounds: dict, seed_rows
                    ) -> tuple[EmceeOptions | NestedOptions | ImportanceOptions, dict]:  # fmt: skip
    """The chosen sampler's options and the checkpoint's manifest (what a resume must match)."""
    common = {"command": "posterior", "scenario_sha256": scenario.sha256,
              "bounds": {k: list(v) for k, v in bounds.items()}, "seed": args.seed,
              "settings": scenario.settings.to_dict()}  # fmt: skip
    if args.sampler == "nested":
        from crashrecon.identify.posterior.nested import (
            NESTED_REVISION,  # after the checks: bad input fails fast
        )

        nested = NestedOptions(draws=args.draws, live_points=args.live_points, walks=args.walks,
                               max_runs=args.max_runs, seed=args.seed, workers=args.workers,
                               target_ess=args.target_ess)  # fmt: skip
        return nested, {**common, "sampler": nested.sampler, "nested_revision": NESTED_REVISION,
                        "live_points": nested.live_points, "walks": nested.walks,
                        "runs": nested.runs}  # fmt: skip
    if args.sampler == "importance":
        from crashrecon.identify.posterior.importance import IMPORTANCE_REVISION
        from crashrecon.identify.posterior.nested import NESTED_REVISION

        importance = ImportanceOptions(draws=args.draws, repeats=args.repeats,
                                       max_rounds=args.max_rounds, seed=args.seed,
                                       workers=args.workers, target_ess=args.target_ess,
                                       handover=args.handover)  # fmt: skip
        # the nested sampler's runs of a handover are what a resume finds in the checkpoint
        return importance, {**common, "sampler": importance.sampler,
                            "importance_revision": IMPORTANCE_REVISION,
                            "nested_revision": NESTED_REVISION,
                            "importance": importance_record(importance)}  # fmt: skip
    from crashrecon.identify.posterior.emcee_sampler import SAMPLER_REVISION

    options = EmceeOptions(draws=args.draws, walkers=args.walkers, seed=args.seed,
                               workers=args.workers, target_ess=args.target_ess,
                               max_steps=args.max_steps,
                               sobol_points=args.start_points)  # fmt: skip
    return options, {**common, "walkers": options.walkers, "block": options.block,
                     "sampler_revision": SAMPLER_REVISION, "sobol_points": options.sobol_points,
                     "seed_rows": None if seed_rows is None else seed_rows.tolist()}  # fmt: skip


def importance_record(options: ImportanceOptions) -> dict:
    return {"sampler": "importance", "draws": options.draws, "repeats": options.repeats,
            "start_points": options.start_points, "round_size": options.round_size,
            "max_rounds": options.max_rounds, "max_evaluations": options.max_evaluations,
            "components": options.components,
            "seed": options.seed, "target_ess": options.target_ess,
            "handover": options.handover}  # fmt: skip


def options_record(options: EmceeOptions | NestedOptions | ImportanceOptions,
                   from_result: str | None) -> dict:  # fmt: skip
    if isinstance(options, ImportanceOptions):
        return {**importance_record(options), "workers": options.workers}
    if isinstance(options, NestedOptions):
        return {"sampler": "nested", "draws": options.draws, "live_points": options.live_points,
                "walks": options.walks, "runs": options.runs, "max_runs": options.max_runs,
                "seed": options.seed, "workers": options.workers,
                "target_ess": options.target_ess}  # fmt: skip
    return {"sampler": "emcee", "draws": options.draws, "walkers": options.walkers,
            "seed": options.seed, "workers": options.workers, "target_ess": options.target_ess,
            "max_steps": options.max_steps, "block": options.block,
            "sobol_points": options.sobol_points, "from_result": from_result}  # fmt: skip


def sample_and_write(args, scenario, options, bounds, bounds_source, seed_rows, questions,
                     manifest, out: Path, stop) -> int:  # fmt: skip
    from crashrecon.identify.posterior.likelihood import PosteriorError
    from crashrecon.identify.posterior.run import sample_posterior

    checkpoint = FileCheckpoint(out, manifest, resume=args.resume, restart=args.restart)
    bar = ProgressBar(enabled=False if args.quiet else None)
    try:
        posterior = sample_posterior(scenario, options, bounds=bounds, seed_rows=seed_rows,
                                     should_stop=stop, progress=bar,
                                     checkpoint=checkpoint)  # fmt: skip
    except PosteriorError as exc:
        raise UsageError(f"{args.scenario}: {exc}") from None
    finally:
        bar.close()
    if posterior.draws.shape[0] == 0:  # stopped in the starting pass or the first run
        print(f"stopped before the first draws: nothing written; --resume continues from the "
              f"checkpoint in {out}", file=sys.stderr)  # fmt: skip
        return 130
    record, findings = posterior_record(scenario, posterior, bounds, bounds_source, questions,
                                        options_record(options, args.from_result),
                                        args.scenario)  # fmt: skip
    record["interrupted_by"] = stop.signal_name or None
    write_outputs(out, scenario, posterior, record)
    if not posterior.partial and record["diagnostics"]["converged"]:
        checkpoint.discard()  # an unconverged chain stays, so --resume --max-steps can extend it
    print(terminal_summary(scenario, record, out))
    print_findings(findings)
    return 130 if stop() else 0


def posterior_record(scenario: Scenario, posterior, bounds: dict, bounds_source: dict,
                     questions: dict[str, float], options: dict, scenario_path: str,
                     command_line: list[str] | None = None) -> tuple[dict, list]:
    """posterior.json's record of a sampled posterior, and the findings it carries.

    ``options`` is the sampler's options record (``options_record``); the command and
    ``crashrecon.posterior`` both build the record here.
    """
    from crashrecon.identify.posterior.pre_impact import (
        pre_impact_exceedance,
        pre_impact_exceedance_errors,
        pre_impact_record,
    )
    from crashrecon.identify.posterior.summary import impact_summary, summarise

    asked = {name: value for name, value in questions.items() if name in PARAMETER_NAMES}
    summary = summarise(posterior, asked)
    if len(asked) < len(questions):  # V0_A and the other pre_impact columns, in the order asked
        others = {name: value for name, value in questions.items() if name not in asked}
        answers = {**summary["exceedance"],
                   **pre_impact_exceedance(scenario, posterior, others)}
        errors = {**summary["exceedance_mc_se"],
                  **pre_impact_exceedance_errors(scenario, posterior, others)}
        keys = [f"{name}>{value:g}" for name, value in questions.items()]
        summary["exceedance"] = {key: answers[key] for key in keys}
        summary["exceedance_mc_se"] = {key: errors[key] for key in keys if key in errors}
    pre_impact = pre_impact_record(scenario, posterior)
    representative, findings = representative_case(scenario, posterior, bounds, summary)
    record = {
        "scenario_name": scenario.name,
        "partial": posterior.partial,
        "interrupted_by": None,
        **summary,
        "impact": impact_summary(scenario, posterior) if posterior.draws.size else None,
        **({} if pre_impact is None else {"pre_impact": pre_impact}),
        "representative": representative,
        "warnings": [f.to_dict() for f in findings],
        "priors": posterior.prior.to_dict(),
        "uncertainty": posterior.uncertainty.to_dict(),
        "bounds": {k: list(v) for k, v in bounds.items()},
        "bounds_source": bounds_source,
        "options": options,
        "settings": scenario.settings.to_dict(),
        "wall_s": posterior.wall_s,
        **provenance(scenario_path=scenario_path, scenario_sha256=scenario.sha256,
                     seed=options["seed"], kind="posterior", command_line=command_line),
        "scenario_document": scenario.document,
    }
    if scenario.evidence is not None:  # keys of docs/outputs.md, "Evidence"; none without it
        record["evidence"], evidence_findings = evidence_entries(scenario, posterior)
        record["warnings"] += [f.to_dict() for f in evidence_findings]
        findings += evidence_findings
    return record, findings


def evidence_entries(scenario: Scenario, posterior) -> tuple[list, list]:
    """posterior.json's ``evidence`` list and a warning for each item the draws miss."""
    from crashrecon.identify.checks.findings import Finding
    from crashrecon.identify.posterior.evidence_summary import evidence_record, misfits

    entries = evidence_record(scenario, posterior.evidence_predicted)
    return entries, [Finding("evidence_misfit", message, p) for message, p in misfits(entries)]


def representative_case(scenario: Scenario, posterior, bounds: dict,
                        summary: dict) -> tuple[dict | None, list]:  # fmt: skip
    """The draw of highest posterior density, re-simulated with pymunk, and the warnings:
    those of that case (identify.checks.findings) and the posterior's own (convergence, fit,
    clusters)."""
    from crashrecon.identify.checks.findings import Finding, findings_for, scenario_findings
    from crashrecon.identify.posterior.summary import representative_draw
    from crashrecon.sim.case import row_to_named, simulate_case

    findings = list(scenario_findings(scenario))
    diagnostics, fit = summary["diagnostics"], summary["fit"]
    if not diagnostics["converged"]:
        r_hat, ess = diagnostics["r_hat_max"], diagnostics["ess_min"]
        findings.append(Finding("not_converged", "the posterior has not converged (R-hat max "
                                f"{r_hat:.3f}, ESS min {ess:.0f}; needed <= 1.01 and >= 400): do "
                                "not quote its intervals" if r_hat is not None else "the "
                                "posterior has no diagnostics (stopped too early)", r_hat))
    if fit["misfit"]:
        findings.append(Finding("misfit", fit["message"], fit["best_cost"]))
    if summary["clusters"].get("separate"):
        findings.append(Finding("clusters", summary["clusters"]["message"],
                                summary["clusters"].get("separation")))  # fmt: skip
    if posterior.draws.shape[0] == 0:
        return None, findings
    parameters = row_to_named(representative_draw(posterior))
    case = simulate_case(scenario, parameters, engine="pymunk")
    findings += [f for f in findings_for(scenario, parameters, bounds, case)
                 if f.code != "cost_above_admissible" or not fit["misfit"]]  # fmt: skip
    record = {"note": "the kept draw of highest posterior density, re-simulated with the "
              "pymunk engine: one concrete case that fits, not the answer (the answer is the "
              "distribution above)", "parameters": parameters, "cost": case.cost,
              "rest": case.rest, "errors": case.errors, "impact": case.impact}  # fmt: skip
    return record, findings


def draws_csv(posterior, extra: dict[str, np.ndarray] | None = None) -> bytes:
    """Every kept draw; ``extra`` appends columns (the pre_impact ones), one value a draw."""
    from crashrecon.identify.posterior.likelihood import ERROR_COLUMNS

    extra = extra or {}
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    # ev_<i>: each draw's predicted value of evidence item i, then the pre_impact columns
    # (docs/outputs.md); none without an evidence or pre_impact section
    predicted = posterior.evidence_predicted
    columns = {} if predicted is None else {f"ev_{i}": predicted[:, i]
                                            for i in range(predicted.shape[1])}
    columns.update(extra)
    writer.writerow([*PARAMETER_NAMES, *ERROR_COLUMNS, "log_likelihood", "cost", *columns])
    added = [[str(int(v)) if column.dtype.kind in "iub" else repr(float(v)) for v in column]
             for column in columns.values()]  # an integer flag (avoidable_A) reads 0 or 1
    for k, (row, blob) in enumerate(zip(posterior.draws, posterior.draw_blobs, strict=True)):
        writer.writerow([repr(float(v)) for v in (*row, *blob)] + [c[k] for c in added])
    return buffer.getvalue().encode()


def write_outputs(out: Path, scenario: Scenario, posterior, record: dict) -> None:
    from crashrecon.identify.posterior.pre_impact import pre_impact_columns
    from crashrecon.tools.render import plots
    from crashrecon.tools.render.evidence_plots import draw_marks
    from crashrecon.tools.render.posterior_plots import corner_figure, rest_cloud_figure

    partial = " (partial)" if posterior.partial else ""
    write_atomic(out / "draws.csv", draws_csv(posterior, pre_impact_columns(scenario, posterior)))
    if posterior.draws.shape[0] >= 2 * posterior.space.dimension:
        fig = corner_figure(posterior.draws, posterior.space.free_names,
                            title=f"{scenario.name}: posterior{partial}")  # fmt: skip
        save_figure(fig, out / "posterior.png", dpi=72)
        plots.close(fig)
        fig = rest_cloud_figure(scenario, posterior.draw_blobs[:, :6], seed=posterior.options.seed,
                                title=f"{scenario.name}: rest poses of posterior draws{partial}")
        draw_marks(fig.axes[0], scenario, posterior.draws, seed=posterior.options.seed)
        save_figure(fig, out / "rest_cloud.png", dpi=110)
        plots.close(fig)
    write_json(out / "posterior.json", record)


def terminal_summary(scenario: Scenario, record: dict, out: Path) -> str:
    """What the command prints: the parameters (the median and both ends of the 90 % interval
    with the same decimals, by unit, no finer than their Monte Carlo errors allow:
    tools.render.quantities) and the median's Monte Carlo error, the probabilities, delta-V,
    the fit, the clusters and the convergence."""
    from crashrecon.tools.render.quantities import error_places, fixed, impact_quantity, parameter

    lines = [f"{scenario.name}: posterior" + (" [partial]" if record["partial"] else "")]
    lines.append(f"{'parameter':<11}{'median':>10}{'90 % interval':>22}  {'unit':<6}"
                 f"{'ESS':>7}{'R-hat':>8}{'MC se':>8}")  # fmt: skip
    for name in PARAMETER_NAMES:
        p = record["parameters"][name]
        q = parameter(name)
        unit = PARAMETER_UNITS[name]
        if "value" in p:
            lines.append(f"{name:<11}{q.text(p['value']):>10}{'(fixed)':>22}  {unit:<6}")
            continue
        low, high = p["interval_90"]
        ess = f"{p['ess']:.0f}" if p["ess"] is not None else "-"
        r_hat = f"{p['r_hat']:.3f}" if p["r_hat"] is not None else "-"
        errors = p.get("mc_se") or {}
        median = q.text(p["median"], places=q.places_allowed(p["median"],
                                                             errors=[errors.get("median")]))
        span = q.interval(low, high, sep=" - ", places=q.places_allowed(
            low, high, errors=errors.get("interval_90") or ()))
        lines.append(f"{name:<11}{median:>10}{span:>22}  {unit:<6}{ess:>7}{r_hat:>8}"
                     f"{q.error_text(errors.get('median')):>8}")  # fmt: skip
    for question, probability in record["exceedance"].items():
        error = (record.get("exceedance_mc_se") or {}).get(question)
        places = min(error_places(error), 4) if error else 3
        lines.append(f"P({question}) = {probability:.{places}f}"
                     + (f" (Monte Carlo error {fixed(error, max(places, 0))})" if error else ""))
    impact = record.get("impact") or {}
    parts = []
    for side in ("A", "B"):
        d = impact.get(f"delta_v_{side}_kmh")
        if d is not None:
            q = impact_quantity(f"delta_v_{side}_kmh")
            parts.append(f"{side} {q.text(d['median'])} km/h "
                         f"({q.interval(*d['interval_90'], sep=' - ')})")  # fmt: skip
    if parts:
        lines.append("delta-V " + ", ".join(parts) + " (median, 90 %)")
    fit = record["fit"]
    if fit.get("misfit"):  # the warning printed below says the rest: not twice
        lines.append(f"fit: no posterior draw within the admissible errors (best cost "
                     f"{fit['best_cost']:.2f}); see the warning below")
    else:
        lines.append(f"fit: {fit['message']}")
    clusters = record["clusters"]
    lines.append("clusters: the draws form two separate groups; see the warning below"
                 if clusters.get("separate") else f"clusters: {clusters['message']}")
    if record.get("evidence"):
        from crashrecon.identify.posterior.evidence_summary import MISFIT_P

        missed = sum(1 for e in record["evidence"] if (e["p_value"] or 0.0) < MISFIT_P)
        lines.append(f"evidence: {len(record['evidence'])} items, " + (
            f"{missed} not reproduced; see the warning below" if missed else
            f"each reproduced by the draws (predictive p >= {MISFIT_P:g})"))
    d = record["diagnostics"]
    sampler = (record.get("options") or {}).get("sampler") or (
        "nested" if "runs" in d else "emcee" if "walkers" in d else "other")
    budget = {"nested": lambda: f"{d['runs']} runs x {d['live_points_per_run']} live points",
              "emcee": lambda: f"{d['steps']} steps x {d['walkers']} walkers",
              "importance": lambda: f"{d.get('repeats', '?')} repeats x "
                                    f"{d.get('rounds', '?')} rounds"}.get(
        sampler, lambda: f"{d.get('kept_draws', '?')} draws")()  # fmt: skip
    r_hat = "-" if d.get("r_hat_max") is None else f"{d['r_hat_max']:.3f}"
    ess = "-" if d.get("ess_min") is None else f"{d['ess_min']:.0f}"
    stopped = " (the run was stopped)" if record["partial"] else ""
    if d["converged"]:
        lines.append(f"converged: R-hat max {r_hat}, ESS min {ess} ({budget}, "
                     f"{d['evaluations']} simulated cases, {record['wall_s']:.1f} s)")
    elif sampler == "nested":
        lines.append(f"NOT CONVERGED (R-hat max {r_hat}, ESS min {ess} after {budget}): do not "
                     f"quote these intervals; add runs with --resume --max-runs "
                     f"{2 * max(d['runs'], 2)}{stopped}")  # fmt: skip
    elif sampler == "emcee":
        lines.append(f"NOT CONVERGED (R-hat max {r_hat}, ESS min {ess} after {d['steps']} "
                     f"steps): do not quote these intervals; extend the chain with --resume "
                     f"--max-steps {2 * max(d['steps'], 1)}{stopped}")  # fmt: skip
    else:
        lines.append(f"NOT CONVERGED (R-hat max {r_hat}, ESS min {ess} after {budget}): do not "
                     f"quote these intervals{stopped}")  # fmt: skip
    moved = d.get("walkers_moved") or []
    if moved:
        lines.append(f"warm-up: {len(moved)} stranded walker(s) moved next to the others (last "
                     f"at step {max(m['step'] for m in moved)}); the kept draws start after "
                     f"step {d['burn_in']}")  # fmt: skip
    lines.append(f"wrote {out}/posterior.json, draws.csv, posterior.png and rest_cloud.png")
    return "\n".join(lines)
