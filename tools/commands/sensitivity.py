"""crashrecon sensitivity: how a wrong CG location or yaw inertia corrupts a reconstruction.

The paper's Section 5 as a command (``identify.search.sensitivity`` does the work):

* without ``--reidentify`` (Tables 4, 5, 7): the reference solution's
  pre-impact conditions are run again with one mass property of one vehicle
  changed; the table gives the cost of eq. (6) and its ratio to the
  reference cost;
* with ``--reidentify`` (Tables 6, 8): the identification is run again for
  each variation; the table gives V_A, omega_A, V_B, omega_B and their change
  against the reference.

The reference is a ``result.json`` of ``crashrecon identify`` (``--from``)
or, without it, an identification made first and written to
``DIR/reference/``.  Output in DIR: ``sensitivity.csv``, ``sensitivity.md``,
``sensitivity.json``, ``rest_positions.png`` (rest positions over the
tolerance rectangles, like the paper's Figures 11-16) and ``cost.png``
(normalised cost against the variation).
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
import re
import sys
from pathlib import Path

from crashrecon.identify.checks.findings import findings_for, scenario_findings
from crashrecon.identify.search.driver import IdentifyOptions, identify
from crashrecon.identify.search.sample import check_sample_count
from crashrecon.identify.search.sensitivity import (
    REPORTED,
    CostRow,
    CostStudy,
    ReidentifyRow,
    ReidentifyStudy,
    cost_study,
    reference_case,
    reidentify_study,
)
from crashrecon.sim.case import row_to_named
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import SIDES, Scenario, load_scenario
from crashrecon.sim.variation import PARAMETERS, PHASES, format_variation, vary_mass_property
from crashrecon.tools.interrupt import stop_on_signals
from crashrecon.tools.outdir import claim_output_folder
from crashrecon.tools.output import (
    UsageError,
    finite_number,
    provenance,
    read_json,
    save_figure,
    write_atomic,
    write_json,
)
from crashrecon.tools.records import warnings_record
from crashrecon.tools.render import plots as plot
from crashrecon.tools.terminal import print_findings

NAME = "sensitivity"
HELP = ("Change the CG location or yaw inertia of one vehicle and show how the reconstruction "
        "changes (paper Section 5, Tables 4-8).")

DEFAULTS = IdentifyOptions()
PARAM_TEXT = {"cg_x": "CG longitudinal (positive forward)",
              "cg_y": "CG lateral (positive to the left)",
              "yaw_inertia": "yaw moment of inertia"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    # a list such as "-50,-30,10" must read as a value of --values, not as an option: accept
    # anything that starts like a negative number (the rule of Python 3.13's argparse; this
    # parser has no option that looks like one)
    parser._negative_number_matcher = re.compile(r"^-\.?\d")
    parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--param", required=True, metavar="|".join(PARAMETERS),
                        help="the mass property to change: cg_x, cg_y [mm] or yaw_inertia [%%]")
    parser.add_argument("--vehicle", required=True, metavar="A|B", help="the vehicle changed")
    parser.add_argument("--values", required=True, metavar="LIST",
                        help="comma-separated variations, mm for cg_x/cg_y, %% for yaw_inertia "
                        "(e.g. -50,-30,-10,10,30,50); the reference (0) is always added")
    parser.add_argument("--from", dest="from_result", metavar="RESULT.json",
                        help="reference solution: a result.json of crashrecon identify (default: "
                        "identify it first, into DIR/reference)")
    parser.add_argument("--reidentify", action="store_true",
                        help="identify again for every variation (Tables 6, 8) instead of "
                        "re-running the reference conditions (Tables 4, 5, 7)")
    parser.add_argument("--phase", default="both", metavar="|".join(PHASES),
                        help="which mass properties change: both (default; impulse and run-out), "
                        "pre (impulse only) or post (run-out only)")
    parser.add_argument("--engine", default="pymunk", choices=("pymunk", "batch"),
                        help="run-out engine of the study's cases (default pymunk, the "
                        "reference; identification searches always use batch)")
    parser.add_argument("--samples", type=int, default=None,
                        help=f"identification: Sobol' samples (default: those of --from, else "
                        f"{DEFAULTS.samples})")
    parser.add_argument("--seed", type=int, default=None,
                        help="identification: seed (default: that of --from, else "
                        f"{DEFAULTS.seed})")
    parser.add_argument("--starts", type=int, default=None,
                        help=f"identification: Nelder-Mead starts (default: those of --from, else "
                        f"{DEFAULTS.starts})")
    parser.add_argument("--max-evaluations", type=int, default=None,
                        help="identification: evaluations per start (default: those of --from, "
                        f"else {DEFAULTS.max_evaluations})")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="identification: worker processes (default: all cores)")
    parser.add_argument("--bounds", choices=("scenario", "auto"), default=None,
                        help="identification bounds (default: those recorded in --from, else "
                        "the scenario's); 'auto' as in crashrecon identify")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output folder (default out/sensitivity/<scenario>-<param>-<vehicle>"
                        "[-reidentify])")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


# ---- checking the command line ----------------------------------------------------------------


def parse_values(text: str) -> list[float]:
    """``"-50,-30,10"`` -> [-50.0, -30.0, 10.0]; a bad list is a ``UsageError``."""
    items = [item.strip() for item in text.split(",")]
    if not text.strip() or any(item == "" for item in items):
        raise UsageError(f"--values {text!r}: expected comma-separated numbers, e.g. -50,10,50")
    return [finite_number(item, f"--values {text!r}") for item in items]


def check_arguments(args: argparse.Namespace) -> list[float]:
    if args.param not in PARAMETERS:
        raise UsageError(f"--param {args.param!r}: expected one of {', '.join(PARAMETERS)}")
    if args.vehicle not in SIDES:
        raise UsageError(f"--vehicle {args.vehicle!r}: expected one of {', '.join(SIDES)}")
    if args.phase not in PHASES:
        raise UsageError(f"--phase {args.phase!r}: expected one of {', '.join(PHASES)}")
    values = parse_values(args.values)
    if args.samples is not None:
        try:
            check_sample_count(args.samples)
        except ValueError as exc:
            raise UsageError(f"--samples {args.samples}: {exc}") from None
    for name in ("starts", "seed"):
        if getattr(args, name) is not None and getattr(args, name) < 0:
            raise UsageError(f"--{name} {getattr(args, name)}: must not be negative")
    if args.max_evaluations is not None and args.max_evaluations < 1:
        raise UsageError(f"--max-evaluations {args.max_evaluations}: must be at least 1")
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    return values


def check_variations(scenario: Scenario, args: argparse.Namespace, values: list[float]) -> None:
    """Every variation must give a possible vehicle (CG between the axles, inertia > 0)."""
    for value in values:
        try:
            vary_mass_property(scenario, args.vehicle, args.param, value, phase=args.phase)
        except ValueError as exc:
            raise UsageError(f"--values: vehicle {args.vehicle}: {exc}") from None


# ---- the reference ----------------------------------------------------------------------------


def read_reference(path: str, scenario: Scenario) -> dict:
    """Parameters, options and bounds of a result.json; missing parameters: ``UsageError``."""
    from crashrecon.tools.commands.replay import parameters_from_result

    parameters = parameters_from_result(path)
    data = read_json(path)
    if data.get("scenario_sha256") not in (None, scenario.sha256):
        print(f"warning: {path} was made from another version of {scenario.path} "
              "(scenario_sha256 differs)", file=sys.stderr)
    if data.get("partial"):
        print(f"warning: {path} is a partial result (an interrupted identification)",
              file=sys.stderr)
    options = data.get("options") if isinstance(data.get("options"), dict) else {}
    bounds = None
    recorded = data.get("bounds")
    if isinstance(recorded, dict) and all(
        isinstance(recorded.get(n), list) and len(recorded[n]) == 2
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in recorded[n])
        for n in PARAMETER_NAMES
    ):
        bounds = {n: (float(recorded[n][0]), float(recorded[n][1])) for n in PARAMETER_NAMES}
    return {"parameters": parameters, "options": options, "bounds": bounds}


def identify_options(args: argparse.Namespace, recorded: dict) -> IdentifyOptions:
    """Command line first, then the options recorded in --from, then the defaults."""

    def pick(name: str, default: int) -> int:
        given = getattr(args, name)
        if given is not None:
            return int(given)
        value = recorded.get(name)
        return int(value) if isinstance(value, int) and not isinstance(value, bool) else default

    options = IdentifyOptions(samples=pick("samples", DEFAULTS.samples),
                              seed=pick("seed", DEFAULTS.seed),
                              starts=pick("starts", DEFAULTS.starts), workers=args.workers,
                              max_evaluations=pick("max_evaluations", DEFAULTS.max_evaluations))
    try:
        check_sample_count(options.samples)
    except ValueError as exc:
        raise UsageError(f"samples {options.samples}: {exc}") from None
    return options


def identify_reference(scenario: Scenario, args: argparse.Namespace, bounds: dict,
                       bounds_source: dict, options: IdentifyOptions, out: Path,
                       stop, bar) -> dict[str, float]:
    """Identify the unvaried case first and write it like crashrecon identify does."""
    from crashrecon.tools.commands.identify import confirm_and_record

    if not args.quiet:
        print(f"{scenario.name}: identifying the reference solution", file=sys.stderr)
    found = identify(scenario, bounds, options, should_stop=stop, progress=bar)
    bar.close()
    if not math.isfinite(found.best_cost):
        raise UsageError("the reference identification found no physically consistent sample: "
                         "widen the bounds, or give a reference with --from")
    # its findings are printed with the study's, which are about the same reference
    record, panels, _ = confirm_and_record(scenario, found, bounds, bounds_source)
    record.update(provenance(scenario_path=args.scenario, scenario_sha256=scenario.sha256,
                             seed=options.seed, kind="result"))
    fig = plot.case_figure(scenario, panels, suptitle=f"{scenario.name}: reference reconstruction")
    save_figure(fig, out / "reference" / "reconstruction.png", dpi=110)
    plot.close(fig)
    write_json(out / "reference" / "result.json", record)
    return row_to_named(found.best_row)


# ---- tables -----------------------------------------------------------------------------------


def _num(value: float, digits: int = 4) -> str:
    return "" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _errors(case) -> dict[str, float]:
    out = {}
    for side in SIDES:
        e = case.errors[side]
        out[f"err_{side}_m"] = math.hypot(e["x"], e["y"])
        out[f"err_{side}_yaw_deg"] = e["yaw_deg"]
    return out


def csv_rows(study: CostStudy | ReidentifyStudy) -> list[dict]:
    """One flat dict per row: the CSV's columns, SI units (degrees where named)."""
    rows = []
    for row in study.rows:
        flat = {"param": study.param, "vehicle": study.vehicle, "phase": study.phase,
                "value": row.value, "unit": study.unit, "label": row.label,
                "consistent": row.consistent, "cost": row.cost, "ratio": row.ratio,
                "cost_increase": row.cost - study.reference.cost}
        if isinstance(row, ReidentifyRow):
            flat.update({"fixed_cost": row.fixed_cost, "fixed_ratio": row.fixed_ratio})
            for name in REPORTED:
                flat[name] = row.parameters[name]
                flat[f"{name}_change_pct"] = row.change_pct[name]
            flat["partial"] = row.partial
        for side in SIDES:
            rest = row.case.rest[side]
            flat.update({f"rest_{side}_x_m": rest["x"], f"rest_{side}_y_m": rest["y"],
                         f"rest_{side}_yaw_deg": rest["yaw_deg"]})
        flat.update(_errors(row.case))
        rows.append(flat)
    return rows


def csv_text(study: CostStudy | ReidentifyStudy) -> str:
    rows = csv_rows(study)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


def markdown_table(study: CostStudy | ReidentifyStudy) -> list[str]:
    """The table alone (rows as the paper's, one per variation)."""
    if isinstance(study, CostStudy):
        lines = ["| variation | cost (eq. 6) | cost / reference | cost - reference | "
                 "consistent | e_A [m] | e_thA [deg] | e_B [m] | e_thB [deg] |",
                 "|---|---:|---:|---:|---|---:|---:|---:|---:|"]
        for row in study.rows:
            e = _errors(row.case)
            lines.append(f"| {row.label} | {_num(row.cost)} | {_num(row.ratio)} | "
                         f"{row.cost - study.reference.cost:+.3g} | "
                         f"{'yes' if row.consistent else 'no'} | {e['err_A_m']:.2f} | "
                         f"{e['err_A_yaw_deg']:+.1f} | {e['err_B_m']:.2f} | "
                         f"{e['err_B_yaw_deg']:+.1f} |")
        return lines
    lines = ["| variation | V_A [m/s] | % | omega_A [rad/s] | % | V_B [m/s] | % | "
             "omega_B [rad/s] | % | cost | cost / ref. | ref. conditions: cost / ref. |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for again in study.rows:
        cells = [again.label + (" (partial)" if again.partial else "")]
        for name in REPORTED:
            cells += [f"{again.parameters[name]:.2f}", f"{again.change_pct[name]:+.1f}"]
        cells += [_num(again.cost), _num(again.ratio), _num(again.fixed_ratio)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def markdown_text(study: CostStudy | ReidentifyStudy, scenario: Scenario, source: str) -> str:
    ref = study.reference
    p = ref.parameters
    if isinstance(study, ReidentifyStudy):
        kind = "identified again for each variation (the paper's Tables 6, 8)"
    else:
        kind = "the reference conditions re-run for each variation (the paper's Tables 4, 5, 7)"
    lines = [
        f"# {scenario.name}: {PARAM_TEXT[study.param]} of vehicle {study.vehicle}",
        "",
        f"Scenario `{scenario.path}`; {kind}; mass properties changed: {study.phase} "
        f"(pre = impulse, post = run-out); engine {study.engine}.",
        "",
        f"Reference ({source}): cost (eq. 6) {ref.cost:.4g}; V_A {p['V_A']:.2f} m/s, "
        f"omega_A {p['omega_A']:.3f} rad/s, V_B {p['V_B']:.2f} m/s, omega_B "
        f"{p['omega_B']:.3f} rad/s.",
        "",
        *markdown_table(study),
        "",
        "*cost / reference*: the cost of eq. (6) divided by the reference cost. A reference "
        "cost near zero makes these ratios large whatever the variation does; read the raw "
        "cost and its increase beside them. e_A, e_B: rest-position errors of R (eq. 5).",
    ]
    if isinstance(study, ReidentifyStudy):
        o = study.options
        lines += ["", f"Identification options: {o.samples} samples, seed {o.seed}, {o.starts} "
                  f"starts, {o.max_evaluations} evaluations per start; the same bounds for "
                  "every variation. %: 100 (value - reference) / |reference|. *ref. "
                  "conditions*: the reference solution run in the varied scenario."]
        lines += [f"- {note}" for note in study.notes]
    return "\n".join(lines) + "\n"


# ---- pictures ---------------------------------------------------------------------------------


def write_pictures(study: CostStudy | ReidentifyStudy, scenario: Scenario, out: Path) -> None:
    unit = study.unit
    what = "re-identified" if isinstance(study, ReidentifyStudy) else "reference conditions"
    # by value, so that the colour map runs from the most negative to the most positive
    rows: list[CostRow | ReidentifyRow] = sorted(study.rows, key=lambda row: row.value)
    cases = [(row.label, row.case.traces, row.case.rest) for row in rows]
    fig = plot.variation_figure(scenario, cases, title=f"{scenario.name}: {PARAM_TEXT[study.param]}"
                                f" of vehicle {study.vehicle} ({what})")
    save_figure(fig, out / "rest_positions.png", dpi=110)
    plot.close(fig)
    values = [row.value for row in study.rows]
    series = [(what, values, [row.ratio for row in study.rows])]
    if isinstance(study, ReidentifyStudy):
        series.append(("reference conditions", values, [row.fixed_ratio for row in study.rows]))
    fig = plot.sensitivity_cost_figure(series, xlabel=f"{study.param} variation [{unit}]",
                                       title=f"{scenario.name}: vehicle {study.vehicle}, "
                                       f"reference cost {study.reference.cost:.3g}")
    save_figure(fig, out / "cost.png", dpi=110)
    plot.close(fig)


# ---- the command ------------------------------------------------------------------------------


def run(args: argparse.Namespace) -> int:
    from crashrecon.tools.commands.identify import choose_bounds
    from crashrecon.tools.progress import ProgressBar

    values = check_arguments(args)
    scenario = load_scenario(args.scenario)
    for warning in scenario.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    check_variations(scenario, args, values)
    default = f"{Path(args.scenario).stem}-{args.param}-{args.vehicle}" + (
        "-reidentify" if args.reidentify else "")
    out = Path(args.out) if args.out else Path("out") / "sensitivity" / default

    recorded = read_reference(args.from_result, scenario) if args.from_result else {}
    options = identify_options(args, recorded.get("options", {}))
    if args.bounds is not None or recorded.get("bounds") is None:
        bounds, bounds_source = choose_bounds(scenario, args.bounds or "scenario")
    else:
        bounds = recorded["bounds"]
        bounds_source = {name: args.from_result for name in PARAMETER_NAMES}
    with claim_output_folder(out, NAME), stop_on_signals() as stop:
        bar = ProgressBar(enabled=False if args.quiet else None)
        if args.from_result:
            parameters, source = recorded["parameters"], f"`{args.from_result}`"
        else:
            parameters = identify_reference(scenario, args, bounds, bounds_source, options, out,
                                            stop, bar)
            source = f"identified first, `{out / 'reference' / 'result.json'}`"
            if stop():
                print(f"stopped during the reference identification; wrote its partial result to "
                      f"{out}/reference/result.json", file=sys.stderr)
                return 130

        study: CostStudy | ReidentifyStudy
        if args.reidentify:
            def announce(index: int, count: int, value: float) -> None:
                bar.close()
                if not args.quiet:
                    print(f"re-identifying at {format_variation(args.param, value)} "
                          f"({index}/{count})", file=sys.stderr)

            reference = reference_case(scenario, parameters, engine=args.engine)
            try:
                study = reidentify_study(scenario, reference, param=args.param,
                                         vehicle=args.vehicle, values=values, bounds=bounds,
                                         options=options, phase=args.phase, engine=args.engine,
                                         should_stop=stop, on_variation=announce,
                                         progress=bar)
            finally:
                bar.close()
        else:
            study = cost_study(scenario, parameters, param=args.param, vehicle=args.vehicle,
                               values=values, phase=args.phase, engine=args.engine)

        record = study.to_dict()
        record["scenario_name"] = scenario.name
        record["reference_source"] = args.from_result or str(out / "reference" / "result.json")
        record["interrupted_by"] = stop.signal_name or None
        # the findings about the reference solution (identify.checks.findings), e.g. near a bound
        findings = findings_for(scenario, study.reference.parameters, bounds,
                                study.reference.case)
        record["warnings"] = warnings_record([*scenario_findings(scenario), *findings])
        record.update(provenance(scenario_path=args.scenario, scenario_sha256=scenario.sha256,
                                 seed=options.seed if args.reidentify or not args.from_result
                                 else None, kind="sensitivity"))
        write_json(out / "sensitivity.json", record)
        write_atomic(out / "sensitivity.csv", csv_text(study).encode())
        write_atomic(out / "sensitivity.md", markdown_text(study, scenario, source).encode())
        write_pictures(study, scenario, out)
        ratios = ", ".join(f"{row.label} {_num(row.ratio, 3)}" for row in study.rows[1:])
        print(f"{scenario.name}: {args.param} of {args.vehicle}, reference cost "
              f"{study.reference.cost:.4g}; cost / reference: {ratios}; wrote "
              f"{out}/sensitivity.csv, sensitivity.md, sensitivity.json, rest_positions.png, "
              "cost.png")
        print_findings(findings)
        return 130 if stop() else 0

