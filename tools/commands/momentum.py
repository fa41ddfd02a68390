"""crashrecon momentum: the linear-momentum first estimate of the pre-impact speeds."""

from __future__ import annotations

import argparse
import json
import math
import sys

from identify.findings import Finding, scenario_findings
from identify.momentum import MAX_CONDITION, MomentumError, MomentumEstimate, estimate_momentum
from sim.scenario import SIDES, load_scenario
from tools.output import UsageError, provenance
from tools.records import warnings_record

NAME = "momentum"
HELP = (
    "Estimate the pre-impact speeds from the run-outs and linear momentum (low / nominal / "
    "high over the friction range): the nominal values identification bounds centre on."
)

KMH = 3.6  # [km/h per m/s]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--json", action="store_true", help="print a JSON object (SI units)")
    parser.add_argument("--dir-A", dest="dir_a", type=float, metavar="DEG",
                        help="approach direction of A (default: fixed in the scenario, else "
                        "the yaw at impact)")  # fmt: skip
    parser.add_argument("--dir-B", dest="dir_b", type=float, metavar="DEG",
                        help="approach direction of B (same default)")  # fmt: skip
    parser.add_argument("--max-condition", type=float, default=MAX_CONDITION, metavar="C",
                        help="refuse when the 2x2 momentum system's condition number exceeds "
                        f"C (default {MAX_CONDITION:g}: about 11 deg between the "
                        "directions)")  # fmt: skip


def _given_directions(args: argparse.Namespace) -> dict[str, float] | None:
    given = {}
    for side, value in (("A", args.dir_a), ("B", args.dir_b)):
        if value is None:
            continue
        if not math.isfinite(value):
            raise UsageError(f"--dir-{side} {value!r}: the direction must be finite")
        given[side] = value
    return given or None


def table(estimate: MomentumEstimate) -> str:
    """The estimate as a small plain-text table (m/s and km/h)."""
    e = estimate
    lines = [f"momentum estimate: {e.name} ({e.scenario})"]
    dirs = ", ".join(f"{s} {math.degrees(e.directions[s]):.1f} deg ({e.direction_sources[s]})"
                     for s in SIDES)  # fmt: skip
    lines.append(f"approach directions: {dirs}")
    lines.append(f"angle between them {math.degrees(e.angle_between):.1f} deg, "
                 f"condition number {e.condition_number:.3g}")  # fmt: skip
    lines.append("")
    lines.append(f"{'':<24}{'low':>10}{'nominal':>10}{'high':>10}")

    def row(label: str, low: float, nominal: float, high: float, fmt: str = ".2f") -> None:
        lines.append(f"{label:<24}{low:>10{fmt}}{nominal:>10{fmt}}{high:>10{fmt}}")

    for s in SIDES:
        f = e.friction[s]
        row(f"friction f_{s} [-]", f.low, f.nominal, f.high)
    for s in SIDES:
        v = e.speed[s]
        row(f"V_{s} [m/s]", v.low, v.nominal, v.high)
        row(f"V_{s} [km/h]", KMH * v.low, KMH * v.nominal, KMH * v.high, ".1f")
    for s in SIDES:
        v = e.post_speed[s]
        row(f"post-impact {s} [m/s]", v.low, v.nominal, v.high)
    for s in SIDES:
        w = e.post_yaw_rate[s]
        row(f"post yaw rate {s} [rad/s]", w.low, w.nominal, w.high)
    lines.append("")
    for s in SIDES:
        r = e.runout[s]
        direction, turn = math.degrees(r.direction), math.degrees(r.yaw_change)
        lines.append(
            f"run-out {s}: {r.distance:.2f} m towards {direction:.1f} deg, yaw change "
            f"{turn:+.1f} deg, mu_eff {e.mu_eff[s]:.3f} (nominal); pre-impact yaw rate implied "
            f"by angular momentum about O {e.implied_yaw_rate[s]:+.2f} rad/s"
        )
    crush = ""
    if e.crush_energy is not None:
        low, high = e.crush_energy
        crush = f", crush needs {low / 1e3:.1f}-{high / 1e3:.1f} kJ"
    verdict = "plausible" if e.energy_consistent else "NOT plausible"
    lines.append(f"impact energy (nominal): before {e.energy_before / 1e3:.1f} kJ, after "
                 f"{e.energy_after / 1e3:.1f} kJ, lost {e.energy_lost / 1e3:.1f} kJ{crush}: "
                 f"{verdict}")  # fmt: skip
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    for warning in scenario.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if not (math.isfinite(args.max_condition) and args.max_condition >= 1.0):
        raise UsageError(f"--max-condition {args.max_condition!r}: must be a finite number >= 1")
    try:
        estimate = estimate_momentum(scenario, directions_deg=_given_directions(args),
                                     max_condition=args.max_condition)  # fmt: skip
    except MomentumError as exc:
        raise UsageError(str(exc)) from None
    for note in estimate.warnings:
        print(f"warning: {note}", file=sys.stderr)
    if args.json:
        record = {**estimate.to_dict(),
                  **provenance(scenario_path=args.scenario, scenario_sha256=scenario.sha256)}
        # the same {code, message, value} list as every other JSON output
        record["warnings"] = warnings_record(
            [*scenario_findings(scenario), *(Finding("momentum", n) for n in estimate.warnings)])
        print(json.dumps(record, indent=2, allow_nan=False))  # every value is finite
    else:
        print(table(estimate))
    return 0
