"""crashrecon replay: simulate one case from given pre-impact conditions."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from crashrecon.identify.checks.findings import findings_for, outside_bounds, scenario_findings
from crashrecon.sim.case import simulate_case
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.outdir import claim_output_folder
from crashrecon.tools.output import (
    UsageError,
    check_schema,
    parameter_assignments,
    provenance,
    read_json,
    save_figure,
    write_json,
)
from crashrecon.tools.records import case_record, warnings_record
from crashrecon.tools.render import plots as plot
from crashrecon.tools.terminal import impact_table, print_findings

NAME = "replay"
HELP = "Simulate one case (impulse, run-out to rest) and write replay.json and replay.png."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--set", dest="assignments", action="append", default=[],
                        metavar="NAME=VALUE",
                        help=f"set a parameter ({', '.join(PARAMETER_NAMES)}); unset ones take "
                        "the middle of their scenario bounds")
    parser.add_argument("--from", dest="from_result", metavar="RESULT.json",
                        help="take the parameters of a result file (--set overrides them)")
    parser.add_argument("--out", default="out/replay", metavar="DIR", help="output folder")
    parser.add_argument("--engine", choices=("pymunk", "batch"), default="pymunk",
                        help="run-out engine (pymunk is the reference)")


def parameters_from_result(path: str, scenario_sha256: str | None = None) -> dict[str, float]:
    data = read_json(path)
    check_schema(data, path, ("result", "replay"))
    recorded = data.get("scenario_sha256")
    if scenario_sha256 and isinstance(recorded, str) and recorded and recorded != scenario_sha256:
        print(f"warning: {path} was computed from a different scenario file (SHA-256 "
              f"{recorded[:12]}..., this one {scenario_sha256[:12]}...)", file=sys.stderr)
    params = data.get("parameters")
    if not isinstance(params, dict):
        raise UsageError(f"{path}: key 'parameters' is missing or not an object")
    values = {}
    for name in PARAMETER_NAMES:
        value = params.get(name)
        if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(
            value
        ):
            raise UsageError(f"{path}: parameters.{name} = {value!r}: expected a finite number")
        values[name] = float(value)
    return values


def replay_record(scenario, parameters: dict[str, float], engine: str, scenario_path: str,
                  command_line: list[str] | None = None) -> tuple[dict, object, list]:
    """replay.json's record of one simulated case, the case, and the findings about it.

    ``parameters`` holds all 13 unknowns; the command and ``crashrecon.replay`` both build
    the record here.
    """
    case = simulate_case(scenario, parameters, engine=engine)
    # no bound check on the answer: a replay's values are the user's choice, not a search's
    found = findings_for(scenario, parameters, None, case)
    given = outside_bounds(parameters, scenario.bounds)
    record = case_record(scenario, case)
    record["engine"] = engine
    record["warnings"] = warnings_record([*scenario_findings(scenario), *given, *found])
    record.update(provenance(scenario_path=scenario_path, scenario_sha256=scenario.sha256,
                             kind="replay", command_line=command_line))
    return record, case, found


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    for warning in scenario.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    parameters = scenario.middle()
    if args.from_result:
        parameters.update(parameters_from_result(args.from_result, scenario.sha256))
    parameters.update(parameter_assignments(args.assignments, "--set"))
    given = outside_bounds(parameters, scenario.bounds)
    print_findings(given)

    out = Path(args.out)
    with claim_output_folder(out, NAME):
        record, case, found = replay_record(scenario, parameters, args.engine, args.scenario)

        fig = plot.case_figure(
            scenario,
            [(case.traces, case.rest, f"cost (eq. 6) = {case.cost:.3g}")],
            suptitle=f"{scenario.name}: replay, V_A = {parameters['V_A']:.2f} m/s, "
            f"V_B = {parameters['V_B']:.2f} m/s",
        )
        save_figure(fig, out / "replay.png", dpi=110)
        plot.close(fig)
        write_json(out / "replay.json", record)
        print(impact_table(case.impact["quantities"]))
        rest = case.rest
        print(f"cost {case.cost:.4g}; rest A ({rest['A']['x']:.2f}, {rest['A']['y']:.2f}) m, "
              f"B ({rest['B']['x']:.2f}, {rest['B']['y']:.2f}) m; wrote {out}/replay.json "
              f"and {out}/replay.png")
        print_findings(found)
        return 0
