"""crashrecon check: validate scenario files without running them.

Every problem of every file is listed on stdout, one a line, naming the file,
the key path and the value (``error: ...``); warnings (``warning: ...``) do
not change the exit code.  Exit code 2 if any file has an error, else 0 with
a one-line summary per file.
"""

from __future__ import annotations

import argparse

from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import Scenario, ScenarioError, load_scenario

NAME = "check"
HELP = "Validate scenario files (types, keys, physical plausibility) without running them."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario YAML file(s)")


def summary(scenario: Scenario) -> str:
    """One line: name, free and fixed parameters, warnings, the file's SHA-256 prefix."""
    fixed = sum(1 for lo, hi in scenario.bounds.values() if lo == hi)
    free = len(PARAMETER_NAMES) - fixed
    warnings = len(scenario.warnings)
    return (f"{scenario.path}: ok ({scenario.name!r}: {free} free and {fixed} fixed parameters"
            f"{', crush data' if scenario.has_crush_data() else ''}"
            f"{evidence_note(scenario)}"
            f"{''.join(f', pre_impact {s}' for s in scenario.pre_impact)}; {warnings} warning"
            f"{'' if warnings == 1 else 's'}; sha256 {scenario.sha256[:12]})")


def evidence_note(scenario: Scenario) -> str:
    """", N evidence items (kinds)" when the scenario has an evidence section."""
    if scenario.evidence is None:
        return ""
    items = scenario.evidence.items()
    kinds = ", ".join(dict.fromkeys(item.kind for item in items))
    return f", {len(items)} evidence item{'' if len(items) == 1 else 's'} ({kinds})"


def check_file(path: str) -> tuple[list[str], bool]:
    """The lines to print for one file and whether it is usable."""
    try:
        scenario = load_scenario(path)
    except ScenarioError as exc:
        lines = [f"error: {p}" for p in exc.problems]
        lines += [f"warning: {w}" for w in exc.warnings]
        errors, warnings = len(exc.problems), len(exc.warnings)
        lines.append(f"{path}: {errors} error{'' if errors == 1 else 's'}, {warnings} "
                     f"warning{'' if warnings == 1 else 's'}")
        return lines, False
    return [f"warning: {w}" for w in scenario.warnings] + [summary(scenario)], True


def run(args: argparse.Namespace) -> int:
    usable = True
    for path in args.scenarios:
        lines, ok = check_file(path)
        usable = usable and ok
        for line in lines:
            print(line)
    return 0 if usable else 2
