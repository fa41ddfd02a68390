"""crashrecon calibrate: do the posterior's intervals hold the truth as often as they claim?

Simulation-based calibration (identify.checks.calibration) over N twins, one dask task
each (tools.fanout).  Every finished twin is one JSON file in DIR/twins/
(written atomically), so an interrupted run keeps them and ``--resume``
computes only the rest; SIGINT / SIGTERM stop cleanly and write a partial
calibration.json from the twins finished so far.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from crashrecon.identify.posterior.options import EmceeOptions, ImportanceOptions, NestedOptions
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import Scenario, load_scenario
from crashrecon.tools.commands.identify import StopFlag
from crashrecon.tools.commands.sampler_choice import add_sampler_argument, settle_sampler_options
from crashrecon.tools.output import UsageError, provenance, read_json, save_figure, write_json
from crashrecon.tools.progress import ProgressBar

NAME = "calibrate"
HELP = ("Simulation-based calibration of the posterior: N synthetic crashes of known truth, "
        "coverage of the 50/90/95-percent intervals, rank histograms, and the point method's "
        "errors on the same crashes (one dask task per twin).")  # fmt: skip
TWINS_FOLDER = "twins"
_POSTERIOR = EmceeOptions()
_NESTED = NestedOptions()
_IMPORTANCE = ImportanceOptions()
DEFAULTS = {"draws": _POSTERIOR.draws, "target_ess": _POSTERIOR.target_ess,
            "identify_samples": 4096, "identify_evaluations": 800}  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML file (its priors:, uncertainty: and "
                        "bounds define the twins)")  # fmt: skip
    parser.add_argument("--twins", type=int, required=True, help="number of synthetic crashes")
    parser.add_argument("--draws", type=int, default=DEFAULTS["draws"],
                        help="posterior draws kept per twin (default 4000)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0,
                        help="seed; twin i depends on (seed, i) alone (default 0)")  # fmt: skip
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="worker processes of a LocalCluster started here, one per core by "
                       "default; 1 runs in this process without dask")  # fmt: skip
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="an existing dask cluster, e.g. tcp://127.0.0.1:8786")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default out/<scenario name>-calibration)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the twins already finished in DIR and compute the rest")
    parser.add_argument("--restart", action="store_true",
                        help="discard the twins of an earlier run in DIR")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    budget = parser.add_argument_group("posterior budget of each twin (crashrecon posterior's "
                                       "options; smaller is faster and less converged)")
    add_sampler_argument(budget)
    budget.add_argument("--live-points", type=int, default=None,
                        help=f"nested: live points per run (default {_NESTED.live_points})")
    budget.add_argument("--max-runs", type=int, default=None,
                        help=f"nested: budget of runs (default {_NESTED.max_runs})")
    from crashrecon.tools.commands.posterior import add_importance_arguments

    add_importance_arguments(budget)
    budget.add_argument("--walkers", type=int, default=None,
                        help=f"emcee: ensemble walkers (default {_POSTERIOR.walkers})")
    budget.add_argument("--max-steps", type=int, default=None,
                        help=f"emcee: budget of ensemble steps (default {_POSTERIOR.max_steps})")
    budget.add_argument("--target-ess", type=float, default=DEFAULTS["target_ess"],
                        help="bulk ESS every free parameter must reach (default 1000)")
    budget.add_argument("--sobol-points", type=int, default=None,
                        help="emcee: the starting pass over the prior, a power of two "
                        "(default 4096)")  # fmt: skip
    point = parser.add_argument_group("the point identification on each twin")
    point.add_argument("--identify-samples", type=int, default=DEFAULTS["identify_samples"],
                       help="Sobol' samples (crashrecon identify --samples; default 4096)")
    point.add_argument("--identify-evaluations", type=int,
                       default=DEFAULTS["identify_evaluations"],
                       help="Nelder-Mead evaluations per start (default 800)")  # fmt: skip


OWN_OPTIONS = {
    "emcee": {"--walkers": ("walkers", _POSTERIOR.walkers),
              "--max-steps": ("max_steps", _POSTERIOR.max_steps),
              "--sobol-points": ("sobol_points", _POSTERIOR.sobol_points)},
    "nested": {"--live-points": ("live_points", _NESTED.live_points),
               "--max-runs": ("max_runs", _NESTED.max_runs)},
    "importance": {"--repeats": ("repeats", _IMPORTANCE.repeats),
                   "--max-rounds": ("max_rounds", _IMPORTANCE.max_rounds),
                   "--no-handover": ("handover", _IMPORTANCE.handover)},
}


def check_options(args: argparse.Namespace) -> None:
    from crashrecon.tools.commands.posterior import check_importance_options

    settle_sampler_options(args, OWN_OPTIONS)
    check_importance_options(args)
    if args.twins < 1:
        raise UsageError(f"--twins {args.twins}: must be at least 1")
    if args.draws < 1:
        raise UsageError(f"--draws {args.draws}: must be at least 1")
    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must not be negative")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    if args.walkers < 4 or args.walkers % 2:
        raise UsageError(f"--walkers {args.walkers}: must be an even number >= 4")
    if args.max_steps < 8:
        raise UsageError(f"--max-steps {args.max_steps}: must be at least 8")
    if not (math.isfinite(args.target_ess) and args.target_ess > 0):
        raise UsageError(f"--target-ess {args.target_ess}: must be a positive number")
    if args.sobol_points < 2 or args.sobol_points & (args.sobol_points - 1):
        raise UsageError(f"--sobol-points {args.sobol_points}: must be a power of two >= 2")
    if args.identify_samples < 2 or args.identify_samples & (args.identify_samples - 1):
        raise UsageError(f"--identify-samples {args.identify_samples}: must be a power of two")
    if args.identify_evaluations < 1:
        raise UsageError(f"--identify-evaluations {args.identify_evaluations}: must be at "
                         "least 1")  # fmt: skip
    if args.resume and args.restart:
        raise UsageError("--resume and --restart exclude each other")
    if args.live_points < 2:
        raise UsageError(f"--live-points {args.live_points}: must be at least 2")
    if args.max_runs < 2:
        raise UsageError(f"--max-runs {args.max_runs}: must be at least 2 (R-hat compares runs)")


# ---- the task (runs in a worker) --------------------------------------------------------------


def twin_task(task: tuple) -> dict[str, Any] | None:
    """One twin, from everything it needs; a module-level function, sent by reference."""
    from crashrecon.identify.checks.calibration import run_twin
    from crashrecon.tools.fanout import stop_requested

    scenario, i, seed, options, identify_options = task
    return run_twin(scenario, i, seed, options, identify_options, should_stop=stop_requested)


# ---- the checkpoint: one file per finished twin -----------------------------------------------


class TwinStore:
    """DIR/twins/manifest.json (the inputs) and DIR/twins/twin-NNNNN.json (one per twin)."""

    def __init__(self, out: Path, manifest: dict[str, Any], *, resume: bool,
                 restart: bool) -> None:  # fmt: skip
        from crashrecon.tools.checkpoint import claim_folder

        self.folder = out / TWINS_FOLDER
        claim_folder(self.folder, manifest, resume=resume, restart=restart,
                     saved="finished twins", pieces="twin-*.json",
                     inputs="scenario, seed or budget")  # fmt: skip

    def path(self, i: int) -> Path:
        return self.folder / f"twin-{i:05d}.json"

    def load(self, i: int) -> dict[str, Any] | None:
        path = self.path(i)
        if not path.exists():
            return None
        twin = read_json(path, "twin")
        return twin if twin.get("index") == i else None

    def save(self, twin: dict[str, Any]) -> None:
        write_json(self.path(int(twin["index"])), twin)


# ---- the command ------------------------------------------------------------------------------


def run(args: argparse.Namespace) -> int:
    from crashrecon.identify.checks.calibration import CalibrationError, summarise_calibration
    from crashrecon.identify.posterior.emcee_sampler import SAMPLER_REVISION
    from crashrecon.identify.search.driver import IdentifyOptions
    from crashrecon.tools.fanout import fan_out

    check_options(args)
    scenario = load_scenario(args.scenario)
    for warning in scenario.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if scenario.uncertainty is None:
        raise UsageError(f"{args.scenario}: the scenario has no error model (uncertainty)")
    if args.scheduler is not None:
        from crashrecon.tools.fanout import probe_scheduler

        probe_scheduler(args.scheduler)  # a bad address fails here, before any file is written
    workers = args.workers or os.cpu_count() or 1
    out = Path(args.out) if args.out else Path("out") / f"{Path(args.scenario).stem}-calibration"
    options: EmceeOptions | NestedOptions | ImportanceOptions
    if args.sampler == "importance":
        from crashrecon.identify.posterior.importance import IMPORTANCE_REVISION
        from crashrecon.identify.posterior.nested import NESTED_REVISION

        options = ImportanceOptions(draws=args.draws, repeats=args.repeats,
                                    max_rounds=args.max_rounds, seed=args.seed, workers=1,
                                    target_ess=args.target_ess,
                                    handover=args.handover)  # fmt: skip
        revision = {"posterior_importance_revision": IMPORTANCE_REVISION,
                    "posterior_nested_revision": NESTED_REVISION}  # the handover's sampler
    elif args.sampler == "nested":
        from crashrecon.identify.posterior.nested import NESTED_REVISION

        options = NestedOptions(draws=args.draws, live_points=args.live_points,
                                max_runs=args.max_runs, seed=args.seed, workers=1,
                                target_ess=args.target_ess)  # fmt: skip
        revision = {"posterior_nested_revision": NESTED_REVISION}
    else:
        options = EmceeOptions(draws=args.draws, walkers=args.walkers, seed=args.seed,
                                   workers=1, target_ess=args.target_ess,
                                   max_steps=args.max_steps,
                                   sobol_points=args.sobol_points)  # fmt: skip
        revision = {"posterior_sampler_revision": SAMPLER_REVISION}
    identify_options = IdentifyOptions(samples=args.identify_samples, workers=1,
                                       max_evaluations=args.identify_evaluations)  # fmt: skip
    # keyed on the scenario's content, not its bytes: a comment edited in the file must not
    # orphan finished twins (the committed packs in data/ are resumed across sessions)
    manifest = {"command": "calibrate", "scenario_document_sha256": scenario.document_sha256,
                "seed": args.seed,
                "posterior": _options_dict(options), "identify": _options_dict(identify_options),
                **revision, "settings": scenario.settings.to_dict()}  # fmt: skip
    store = TwinStore(out, manifest, resume=args.resume, restart=args.restart)

    started = time.perf_counter()
    twins: dict[int, dict[str, Any]] = {}
    for i in range(args.twins):
        saved = store.load(i) if args.resume else None
        if saved is not None:
            twins[i] = saved
    todo = [i for i in range(args.twins) if i not in twins]
    stop = StopFlag()
    stop.install()
    bar = ProgressBar(enabled=False if args.quiet else None)
    bar("twins", len(twins), args.twins)

    def arrived(k: int, twin: dict[str, Any]) -> None:
        store.save(twin)
        twins[todo[k]] = twin
        bar("twins", len(twins), args.twins)

    tasks = [(scenario, i, args.seed, options, identify_options) for i in todo]
    try:
        _, info = fan_out(twin_task, tasks, workers=1 if args.scheduler is None and workers == 1
                          else workers, scheduler=args.scheduler, should_stop=stop,
                          on_result=arrived, label="twin")  # fmt: skip
    except CalibrationError as exc:
        raise UsageError(str(exc)) from None
    finally:
        bar.close()
    wall = time.perf_counter() - started
    done = [twins[i] for i in sorted(twins)]
    partial = len(done) < args.twins
    record = {
        "scenario_name": scenario.name,
        "partial": partial,
        "interrupted_by": stop.signal_name or None,
        "twins_requested": args.twins,
        "twins_done": len(done),
        "calibration": summarise_calibration(done),
        "method": {
            "reference": "Talts, Betancourt, Simpson, Vehtari & Gelman (2018), simulation-based "
                         "calibration; docs/posterior.md, Calibration",  # fmt: skip
            "truth": "drawn from the scenario's prior on its bounds; draws the physics rejects "
                     "(inconsistent, or a vehicle that never stops) redrawn and counted",
            "noise": "x, y ~ N(0, position_sd), yaw ~ N(0, yaw_sd) on each rest pose",
            "ranks": "count of thinned posterior draws (rank_draws, spread evenly over the kept "
                     "draws) below the truth, 0..rank_draws",  # fmt: skip
            "intervals": "central 50/90/95 % intervals of all kept draws",
            "band": "95 % binomial range of the covered count (scipy.stats.binom.interval)",
            "point_method": "crashrecon identify on the twin (options under 'identify'); "
                            "error = answer - truth",  # fmt: skip
        },
        "options": {"posterior": _options_dict(options),
                    "identify": _options_dict(identify_options), "seed": args.seed},
        "priors": {name: spec.to_dict() for name, spec in scenario.priors.items()},
        "uncertainty": scenario.uncertainty.to_dict(),
        "bounds": {k: list(v) for k, v in scenario.bounds.items()},
        "twins": done,
        "timings": {"wall_s": wall, "fan_out": info.kind, "workers": info.workers,
                    "scheduler": info.address, "resumed_twins": args.twins - len(todo),
                    "twin_total_s": [t["timings"]["total_s"] for t in done]},  # fmt: skip
        **provenance(scenario_path=args.scenario, scenario_sha256=scenario.sha256,
                     seed=args.seed, kind="calibration"),  # fmt: skip
        "scenario_document": scenario.document,
    }
    write_outputs(out, scenario, record)
    print(terminal_summary(scenario, record, out))
    return 130 if stop() else 0


def _options_dict(options: Any) -> dict[str, Any]:
    import dataclasses

    return {k: v for k, v in dataclasses.asdict(options).items() if k != "workers"}


def write_outputs(out: Path, scenario: Scenario, record: dict) -> None:
    from crashrecon.tools.render import plots
    from crashrecon.tools.render.calibration_plots import calibration_figure

    write_json(out / "calibration.json", record)
    if record["twins_done"]:
        partial = " (partial)" if record["partial"] else ""
        fig = calibration_figure(record["calibration"],
                                 title=f"{scenario.name}: calibration, "
                                 f"{record['twins_done']} twins{partial}")  # fmt: skip
        save_figure(fig, out / "calibration.png", dpi=100)
        plots.close(fig)


def coverage_cells(parameter: dict, twins: int, marks: dict[str, str]) -> list[str]:
    """The 50, 90 and 95 % cells, "covered/twins" each, marked with ``marks[verdict]``."""
    return [f"{c['covered']}/{twins}{marks.get(c['verdict'], '')}"
            for c in (parameter["coverage"][label] for label in ("50", "90", "95"))]  # fmt: skip


def terminal_summary(scenario: Scenario, record: dict, out: Path) -> str:
    from crashrecon.identify.checks.calibration import (  # loaded by the run already
        OVERCONFIDENT,
        TOO_WIDE,
    )

    cal = record["calibration"]
    n = record["twins_done"]
    lines = [f"{scenario.name}: calibration over {n} twins"
             + (f" [partial: {n} of {record['twins_requested']}]" if record["partial"] else "")]
    if n == 0:
        lines.append("no twin finished")
        return "\n".join(lines)
    lines.append(f"{'parameter':<11}{'50 %':>12}{'90 %':>12}{'95 %':>12}"
                 f"{'|err| point':>13}{'|err| median':>14}")  # fmt: skip
    for name in PARAMETER_NAMES:
        p = cal["parameters"].get(name)
        if p is None:
            continue
        cells = coverage_cells(p, n, {OVERCONFIDENT: "!", TOO_WIDE: "!"})
        lines.append(f"{name:<11}{cells[0]:>12}{cells[1]:>12}{cells[2]:>12}"
                     f"{p['point_error']['median_abs']:>13.3g}"
                     f"{p['posterior_median_error']['median_abs']:>14.3g}")  # fmt: skip
    band = cal["parameters"][next(iter(cal["parameters"]))]["coverage"]["90"]["band"]
    lines.append(f"90 % band for {n} twins: {band[0]}-{band[1]} covered (! = outside its band)")
    lines.append(f"converged posteriors: {cal['converged']} of {n}; misfits: {cal['misfit']}; "
                 f"redrawn truths: {cal['redraws']}")  # fmt: skip
    t = record["timings"]
    lines.append(f"wall {t['wall_s']:.1f} s on {t['workers']} worker(s) ({t['fan_out']})")
    lines.append(f"wrote {out}/calibration.json and calibration.png")
    return "\n".join(lines)
