"""crashrecon identify: the paper's procedure end to end, result.json and reconstruction.png."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from crashrecon.identify.checks.findings import Finding, findings_for, scenario_findings
from crashrecon.identify.search.driver import Identification, IdentifyOptions, identify
from crashrecon.identify.search.sample import check_sample_count
from crashrecon.sim.case import row_to_named, simulate_case, simulate_cases
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import Scenario, load_scenario
from crashrecon.tools.checkpoint import FileCheckpoint
from crashrecon.tools.interrupt import StopFlag, stop_on_signals
from crashrecon.tools.outdir import claim_output_folder
from crashrecon.tools.output import UsageError, provenance, save_figure, write_json
from crashrecon.tools.progress import ProgressBar
from crashrecon.tools.records import case_record, warnings_record
from crashrecon.tools.render import plots as plot
from crashrecon.tools.terminal import impact_table, print_findings

NAME = "identify"
HELP = ("Identify pre-impact speeds, directions, yaw rates and impact parameters from rest "
        "positions.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--samples", type=int, default=4096,
                        help="Sobol' samples, a power of two (default 4096)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the scrambled Sobol' points")
    parser.add_argument("--starts", type=int, default=10,
                        help="Nelder-Mead starts from the Pareto set (default 10)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="worker processes (default: all cores); the result does not depend "
                        "on it")
    parser.add_argument("--engine", choices=("batch", "pymunk"), default="batch",
                        help="run-out engine of the search; the winner is always re-simulated "
                        "with pymunk")
    parser.add_argument("--bounds", choices=("scenario", "auto"), default=None,
                        help="'auto': speed, direction and yaw-rate bounds from the momentum "
                        "estimate (crashrecon momentum); default: the scenario's "
                        "identification.bounds, else 'scenario'")
    parser.add_argument("--max-evaluations", type=int, default=800,
                        help="Nelder-Mead evaluations per start (default 800)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default out/<scenario name>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue an interrupted run from the checkpoint in DIR")
    parser.add_argument("--restart", action="store_true",
                        help="discard the checkpoint of an interrupted run in DIR")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def check_options(args: argparse.Namespace) -> None:
    try:
        check_sample_count(args.samples)
    except ValueError as exc:
        raise UsageError(f"--samples {args.samples}: {exc}") from None
    if args.starts < 0:
        raise UsageError(f"--starts {args.starts}: must not be negative")
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    if args.max_evaluations < 1:
        raise UsageError(f"--max-evaluations {args.max_evaluations}: must be at least 1")
    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must not be negative")


def choose_bounds(scenario: Scenario, mode: str) -> tuple[dict, dict]:
    """The bounds of the search and where each came from."""
    if mode == "scenario":
        return dict(scenario.bounds), {name: "scenario" for name in PARAMETER_NAMES}
    from crashrecon.identify.estimates.bounds import auto_bounds
    from crashrecon.identify.estimates.momentum import MomentumError

    try:
        return auto_bounds(scenario)
    except MomentumError as exc:
        raise UsageError(f"--bounds auto: {exc}") from None


def run(args: argparse.Namespace) -> int:
    check_options(args)
    scenario = load_scenario(args.scenario)
    for warning in scenario.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    bounds, bounds_source = choose_bounds(scenario, args.bounds or scenario.bounds_mode)
    out = Path(args.out) if args.out else Path("out") / Path(args.scenario).stem
    options = IdentifyOptions(samples=args.samples, seed=args.seed, starts=args.starts,
                              workers=args.workers, engine=args.engine,
                              max_evaluations=args.max_evaluations)
    manifest = {
        "scenario_sha256": scenario.sha256,
        "bounds": {k: list(v) for k, v in bounds.items()},
        "samples": options.samples,
        "seed": options.seed,
        "starts": options.starts,
        "engine": options.engine,
        "max_evaluations": options.max_evaluations,
        "settings": scenario.settings.to_dict(),
    }
    with claim_output_folder(out, NAME), stop_on_signals() as stop:
        checkpoint = FileCheckpoint(out, manifest, resume=args.resume, restart=args.restart)
        return identify_into(out, args, scenario, bounds, bounds_source, options, checkpoint,
                             stop)


def identify_into(out: Path, args: argparse.Namespace, scenario: Scenario, bounds: dict,
                  bounds_source: dict, options: IdentifyOptions, checkpoint: FileCheckpoint,
                  stop: StopFlag) -> int:
    """The work of ``run`` once the folder is held: search, confirm, write; the exit code."""
    bar = ProgressBar(enabled=False if args.quiet else None)
    try:
        found = identify(scenario, bounds, options, should_stop=stop, progress=bar,
                         checkpoint=checkpoint)
    finally:
        bar.close()
    if not math.isfinite(found.best_cost):
        record: dict = {"partial": True, "parameters": None, "message": "stopped before any case "
                  "was evaluated"} if stop() else {"partial": False, "parameters": None,
                  "message": "no physically consistent sample: widen the bounds"}
        record["warnings"] = warnings_record(scenario_findings(scenario))
        record.update(provenance(scenario_path=args.scenario, scenario_sha256=scenario.sha256,
                                 seed=args.seed, kind="result"))
        write_json(out / "result.json", record)
        print(f"{record['message']}; wrote {out}/result.json", file=sys.stderr)
        return 130 if stop() else 1
    record, panels, findings = confirm_and_record(scenario, found, bounds, bounds_source)
    record["interrupted_by"] = stop.signal_name or None
    record.update(provenance(scenario_path=args.scenario, scenario_sha256=scenario.sha256,
                             seed=args.seed, kind="result"))
    fig = plot.case_figure(scenario, panels, suptitle=f"{scenario.name}: reconstruction"
                           + (" (partial)" if found.partial else ""))
    save_figure(fig, out / "reconstruction.png", dpi=110)
    plot.close(fig)
    write_json(out / "result.json", record)
    if not found.partial:
        checkpoint.discard()
    p = record["parameters"]
    ev = record["evidence_set"]
    print(impact_table(record["impact"]["quantities"]))
    print(f"{scenario.name}: cost {record['cost']:.4g}, V_A {p['V_A']:.2f} m/s, V_B {p['V_B']:.2f} "
          f"m/s; {ev['count']} admissible cases (cost <= 1)"
          + (" [partial]" if found.partial else "") + f"; wrote {out}/result.json and "
          f"{out}/reconstruction.png")
    print_findings(findings)
    return 130 if stop() else 0


def _range(ev: dict, name: str) -> str:
    r = ev["ranges"][name]
    return "none" if r is None else f"{r['min']:.2f}-{r['max']:.2f}"


def confirm_and_record(scenario: Scenario, found: Identification, bounds: dict,
                       bounds_source: dict) -> tuple[dict, list, list[Finding]]:
    """Re-simulate the winners with pymunk (the reference) and build result.json; the
    findings about the answer (identify.checks.findings) are in it under ``warnings`` too."""
    best = row_to_named(found.best_row)
    confirmed = simulate_case(scenario, best, engine="pymunk")
    batch = simulate_cases(scenario, found.best_row, engine="batch")
    sampling_best = row_to_named(found.sampling_best_row)
    sampling_case = simulate_case(scenario, sampling_best, engine="pymunk")

    record = case_record(scenario, confirmed)
    stats = {
        "samples": int(found.sampling.rows.shape[0]),
        "samples_finished": int(found.sampling.finished.sum()),
        "consistent": int((found.sampling.consistent & found.sampling.finished).sum()),
        "simulations": found.sampling.simulations + found.refinement_evaluations,
        "refinement_evaluations": found.refinement_evaluations,
        "pareto_front": int(found.front.size),
        "wall_s": found.wall_s,
    }
    record.update({
        "partial": found.partial,
        "engine": found.options.engine,
        "options": {"samples": found.options.samples, "seed": found.options.seed,
                    "starts": found.options.starts, "workers": found.options.workers,
                    "max_evaluations": found.options.max_evaluations},
        "bounds": {k: list(v) for k, v in bounds.items()},
        "bounds_source": bounds_source,
        "stats": stats,
        "stage_best": {
            "sampling": {"parameters": sampling_best, "cost": sampling_case.cost},
            "refinement": {"parameters": best, "cost": confirmed.cost},
        },
        "rest_by_engine": {
            "pymunk": confirmed.rest,
            "batch": {s: {"x": float(batch.rest.x[s][0]), "y": float(batch.rest.y[s][0]),
                          "yaw_deg": math.degrees(float(batch.rest.yaw[s][0]))}
                      for s in ("A", "B")} if batch.rest is not None else None,
            "batch_cost": float(batch.cost[0]),
        },
        "starts": [
            {
                "sample_index": int(index),
                "start_parameters": row_to_named(r.start_row),
                "start_cost": r.start_cost,
                "parameters": row_to_named(r.row),
                "cost": r.cost,
                "evaluations": r.nfev,
                "message": r.message,
            }
            for index, r in zip(found.start_indices, found.refinements, strict=False)
            if r is not None
        ],
        "evidence_set": found.evidence.to_dict(),
    })
    findings = findings_for(scenario, best, bounds, confirmed)
    record["warnings"] = warnings_record([*scenario_findings(scenario), *findings])
    panels = [
        (sampling_case.traces, sampling_case.rest,
         f"best after sampling (step 4): cost {sampling_case.cost:.3g}\n"
         f"V_A {sampling_best['V_A']:.2f} m/s, V_B {sampling_best['V_B']:.2f} m/s"),
        (confirmed.traces, confirmed.rest,
         f"best after refinement (step 5): cost {confirmed.cost:.3g}\n"
         f"V_A {best['V_A']:.2f} m/s, V_B {best['V_B']:.2f} m/s"),
    ]
    return record, panels, findings



