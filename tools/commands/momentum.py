"""crashrecon momentum: the linear-momentum first estimate of the pre-impact speeds.

``--method runout`` (the default) solves each vehicle's post-impact velocity from
its rest pose with the run-out model (identify.estimates.runout) and prints the
``straight`` method (identify.estimates.momentum) beside it; ``--method straight`` prints
the straight method alone, as before.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from crashrecon.identify.checks.findings import Finding, scenario_findings
from crashrecon.identify.estimates.momentum import (
    MAX_CONDITION,
    MomentumError,
    MomentumEstimate,
    estimate_momentum,
)
from crashrecon.identify.estimates.runout import (
    RunoutEstimate,
    describe_alternatives,
    estimate_runout,
)
from crashrecon.sim.scenario import SIDES, load_scenario
from crashrecon.tools.output import UsageError, provenance
from crashrecon.tools.records import warnings_record

NAME = "momentum"
HELP = (
    "Estimate the pre-impact speeds from the run-outs and linear momentum (low / nominal / "
    "high over the friction range): the nominal values identification bounds centre on. "
    "--method runout (default) solves the post-impact velocities from the rest poses with the "
    "run-out model and shows the straight-line method beside it, with flags where the "
    "evidence and a straight approach disagree."
)
METHODS = ("runout", "straight")

KMH = 3.6  # [km/h per m/s]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--json", action="store_true", help="print a JSON object (SI units)")
    parser.add_argument("--method", choices=METHODS, default="runout",
                        help="runout: post-impact velocities whose simulated run-out reaches "
                        "the rest poses (default; the straight method beside it); straight: "
                        "straight-line run-out and work-energy alone")
    parser.add_argument("--dir-A", dest="dir_a", type=float, metavar="DEG",
                        help="approach direction of A (default: fixed in the scenario, else "
                        "the yaw at impact)")
    parser.add_argument("--dir-B", dest="dir_b", type=float, metavar="DEG",
                        help="approach direction of B (same default)")
    parser.add_argument("--max-condition", type=float, default=MAX_CONDITION, metavar="C",
                        help="refuse when the 2x2 momentum system's condition number exceeds "
                        f"C (default {MAX_CONDITION:g}: about 11 deg between the "
                        "directions)")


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
                     for s in SIDES)
    lines.append(f"approach directions: {dirs}")
    lines.append(f"angle between them {math.degrees(e.angle_between):.1f} deg, "
                 f"condition number {e.condition_number:.3g}")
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
                 f"{verdict}")
    return "\n".join(lines)


def runout_table(estimate: RunoutEstimate) -> str:
    """Both methods side by side, then the impulse, the energies and the flags."""
    e, st = estimate, estimate.straight
    lines = [f"momentum estimate: {e.name} ({e.scenario}), method runout (straight beside it)"]
    dirs = ", ".join(f"{s} {math.degrees(e.directions[s]):.1f} deg ({e.direction_sources[s]})"
                     for s in SIDES)
    lines.append(f"approach directions: {dirs}")
    lines.append(f"angle between them {math.degrees(st.angle_between):.1f} deg, "
                 f"condition number {e.condition_number:.3g}")
    lines.append("")
    head = f"{'low':>8}{'nominal':>9}{'high':>8}"
    lines.append(f"{'':<30}{'runout':^25}   {'straight':^25}")
    lines.append(f"{'':<30}{head}    {head}")

    def row(label: str, a, b, fmt: str = ".2f") -> None:
        def cells(r) -> str:
            if r is None:
                return " " * 25
            return f"{r.low:>8{fmt}}{r.nominal:>9{fmt}}{r.high:>8{fmt}}"

        lines.append(f"{label:<30}{cells(a)}    {cells(b)}".rstrip())

    for s in SIDES:
        row(f"friction f_{s} [-]", e.friction[s], st.friction[s])
    for s in SIDES:
        row(f"V_{s} [m/s]", e.speed[s], st.speed[s])
        row(f"V_{s} [km/h]", _kmh(e.speed[s]), _kmh(st.speed[s]), ".1f")
    for s in SIDES:
        row(f"post-impact {s} [m/s]", e.post_speed[s], st.post_speed[s])
    for s in SIDES:
        row(f"post yaw rate {s} [rad/s]", e.post_yaw_rate[s], st.post_yaw_rate[s])
    for s in SIDES:
        lines.append(f"{'pre yaw rate ' + s + ' [rad/s] (1)':<30}{e.implied_yaw_rate[s]:>17.2f}"
                     f"{'':>12}{st.implied_yaw_rate[s]:>17.2f}")
    lines.append("(1) implied by angular momentum about O, nominal")
    lines.append("")
    for s in SIDES:
        result = e.inverse[s]["nominal"]
        chosen = e.chosen[s]["nominal"]
        lines.append(f"inverse run-out {result.message}; used: turns "
                     f"{math.degrees(chosen.turn):+.0f} deg")
    px, py = e.impulse_on_b
    mid = e.impact["nominal"]
    lines.append(f"impulse on B: ({px:.0f}, {py:.0f}) N s, |P| {math.hypot(px, py):.0f} N s; "
                 f"on the surface at a = {math.degrees(mid.angle):.0f} deg: P_n "
                 f"{mid.impulse_normal:.0f}, P_t {mid.impulse_tangential:.0f} N s, "
                 f"restitution {_num(mid.restitution)}, "
                 f"impulse ratio {_num(mid.impulse_ratio)}")
    lo, hi = e.impact["low"], e.impact["high"]
    lines.append(f"  over a = {math.degrees(lo.angle):.0f}..{math.degrees(hi.angle):.0f} deg: "
                 f"restitution {_num(lo.restitution)}..{_num(hi.restitution)}, impulse ratio "
                 f"{_num(lo.impulse_ratio)}..{_num(hi.impulse_ratio)} (n/a: the impulse would "
                 "pull the vehicles together on that surface)")
    crush = ""
    if e.crush_energy is not None:
        crush = f", crush needs {e.crush_energy[0] / 1e3:.1f}-{e.crush_energy[1] / 1e3:.1f} kJ"
    verdict = "plausible" if e.energy_consistent else "NOT plausible"
    lines.append(f"impact energy (nominal, with the implied yaw rates): before "
                 f"{e.energy_before / 1e3:.1f} kJ, after {e.energy_after / 1e3:.1f} kJ, lost "
                 f"{e.energy_lost / 1e3:.1f} kJ{crush}: {verdict}")
    lines.append("")
    if e.flags:
        lines.append("flags (where the evidence and a straight approach disagree):")
        lines += [f"  - {flag}" for flag in e.flags]
    else:
        lines.append("flags: none (the rest poses agree with a straight approach)")
    others = describe_alternatives(e)
    if others:
        lines.append("other spin senses that also reach both rest poses (nominal friction):")
        lines += [f"  - {line}" for line in others]
    return "\n".join(lines)


def _num(value: float) -> str:
    return f"{value:.2f}" if math.isfinite(value) else "n/a"


def _kmh(r):
    return type(r)(KMH * r.low, KMH * r.nominal, KMH * r.high)


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    for warning in scenario.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if not (math.isfinite(args.max_condition) and args.max_condition >= 1.0):
        raise UsageError(f"--max-condition {args.max_condition!r}: must be a finite number >= 1")
    given = _given_directions(args)
    try:
        estimate = estimate_momentum(scenario, directions_deg=given,
                                     max_condition=args.max_condition)
        runout = None
        if args.method == "runout":
            runout = estimate_runout(scenario, directions_deg=given,
                                     max_condition=args.max_condition,
                                     straight=estimate)
    except MomentumError as exc:
        raise UsageError(str(exc)) from None
    for note in estimate.warnings:
        print(f"warning: {note}", file=sys.stderr)
    if args.json:
        record = estimate.to_dict() if runout is None else runout.to_dict()
        record = {**record,
                  **provenance(scenario_path=args.scenario, scenario_sha256=scenario.sha256),
                  "scenario_document": scenario.document}
        # the same {code, message, value} list as every other JSON output
        record["warnings"] = warnings_record(
            [*scenario_findings(scenario), *(Finding("momentum", n) for n in estimate.warnings)])
        print(json.dumps(record, indent=2, allow_nan=False))  # every value is finite
    else:
        print(table(estimate) if runout is None else runout_table(runout))
    return 0
