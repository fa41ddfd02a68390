"""crashrecon massprops: Section 5.1 estimates of yaw inertia and crush CG shift."""

from __future__ import annotations

import argparse
import json
import math

from crashrecon.sim.massprops import (
    CRUSHED_ENDS,
    DEFAULT_SHIFT_PER_CRUSH,
    box_yaw_inertia,
    crashed_mass_properties,
)
from crashrecon.sim.vehicle import MassProperties
from crashrecon.tools.output import UsageError, provenance

NAME = "massprops"
HELP = ("Estimate the yaw inertia of a vehicle as a box (paper eq. (7)) and how crush "
        "changes it and moves the CG (paper Section 5.1).")

UNITS = {
    "mass": "kg",
    "length": "m",
    "width": "m",
    "crush": "m",
    "deformed_mass": "kg",
    "deformed_shift": "m",
    "yaw_inertia_box": "kg m2",
    "yaw_inertia": "kg m2",
    "yaw_inertia_crashed": "kg m2",
    "yaw_inertia_change": "-",
    "cg_shift": "m",
    "cg_offset_change": "m",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mass", type=float, required=True, metavar="KG", help="vehicle mass")
    parser.add_argument("--length", type=float, required=True, metavar="M",
                        help="intact overall length")
    parser.add_argument("--width", type=float, required=True, metavar="M",
                        help="intact overall width")
    parser.add_argument("--yaw-inertia", type=float, metavar="KG_M2",
                        help="measured intact yaw inertia (default: the box estimate); the "
                        "crashed value scales it by the box-estimate ratio")
    parser.add_argument("--crush", type=float, metavar="M", help="mean crush depth")
    parser.add_argument("--crushed-end", choices=CRUSHED_ENDS, default="front",
                        help="the crushed end of the vehicle (default: front)")
    parser.add_argument("--deformed-mass", type=float, metavar="KG",
                        help="mass of the part that deforms")
    parser.add_argument("--deformed-shift", type=float, metavar="M",
                        help="how far the deforming part's own CG moves (default: "
                        f"{DEFAULT_SHIFT_PER_CRUSH:g} x --crush)")
    parser.add_argument("--json", action="store_true", help="print a JSON object (SI units)")


def estimate(args: argparse.Namespace) -> dict:
    """The record ``--json`` prints: inputs echoed, estimates, units (all SI)."""
    box = box_yaw_inertia(args.mass, args.length, args.width)  # paper eq. (7)
    if args.yaw_inertia is not None and not (math.isfinite(args.yaw_inertia)
                                             and args.yaw_inertia > 0.0):
        raise UsageError(f"--yaw-inertia {args.yaw_inertia!r}: must be a positive finite number")
    intact_inertia = box if args.yaw_inertia is None else args.yaw_inertia
    if args.deformed_mass is None and args.deformed_shift is not None:
        raise UsageError("--deformed-shift needs --deformed-mass")
    if args.deformed_mass is not None and args.crush is None:
        raise UsageError("--deformed-mass needs --crush (the CG shift is caused by crush)")

    record: dict = {
        "mass": args.mass,
        "length": args.length,
        "width": args.width,
        "crush": args.crush,
        "crushed_end": args.crushed_end if args.crush is not None else None,
        "deformed_mass": args.deformed_mass,
        "deformed_shift": None,
        "yaw_inertia_box": box,
        "yaw_inertia": intact_inertia,
        "yaw_inertia_crashed": None,
        "yaw_inertia_change": None,
        "cg_shift": None,
        "cg_offset_change": None,
    }
    if args.crush is not None:
        deformed_shift = args.deformed_shift
        if args.deformed_mass is not None and deformed_shift is None:
            deformed_shift = DEFAULT_SHIFT_PER_CRUSH * args.crush
        intact = MassProperties(mass=args.mass, yaw_inertia=intact_inertia)
        crashed = crashed_mass_properties(
            intact,
            length=args.length,
            width=args.width,
            crush=args.crush,
            crushed_end=args.crushed_end,
            deformed_mass=args.deformed_mass,
            deformed_shift=deformed_shift,
        )
        record["yaw_inertia_crashed"] = crashed.yaw_inertia
        record["yaw_inertia_change"] = crashed.yaw_inertia / intact_inertia - 1.0
        if args.deformed_mass is not None:
            dx, dy = crashed.cg_offset
            record["deformed_shift"] = deformed_shift
            record["cg_shift"] = (dx**2 + dy**2) ** 0.5
            record["cg_offset_change"] = [dx, dy]
    record["units"] = UNITS
    return record


def table(record: dict) -> str:
    def row(label: str, value: str) -> str:
        return f"{label:<28} {value}"

    lines = [
        row("mass", f"{record['mass']:.1f} kg"),
        row("length x width", f"{record['length']:.3f} m x {record['width']:.3f} m"),
        row("yaw inertia, box (eq. 7)", f"{record['yaw_inertia_box']:.1f} kg m2"),
    ]
    if record["yaw_inertia"] != record["yaw_inertia_box"]:
        lines.append(row("yaw inertia, given", f"{record['yaw_inertia']:.1f} kg m2"))
    if record["yaw_inertia_crashed"] is not None:
        lines.append(row(f"crush ({record['crushed_end']})", f"{record['crush']:.3f} m"))
        lines.append(row("yaw inertia, crashed",
                         f"{record['yaw_inertia_crashed']:.1f} kg m2 "
                         f"({100.0 * record['yaw_inertia_change']:+.1f} %)"))
    if record["cg_shift"] is not None:
        dx, dy = record["cg_offset_change"]
        lines.append(row("deformed part", f"{record['deformed_mass']:.1f} kg, its CG moves "
                         f"{record['deformed_shift']:.3f} m"))
        lines.append(row("CG shift", f"{record['cg_shift']:.4f} m "
                         f"(body frame dx {dx:+.4f} m, dy {dy:+.4f} m)"))
    return "\n".join(lines)


_TOO_LARGE = ("the values are too large: the estimate leaves the range of floating-point "
              "numbers (check the units: kg and m)")


def _numbers(value) -> list[float]:
    if isinstance(value, dict):
        return [x for v in value.values() for x in _numbers(v)]
    if isinstance(value, list):
        return [x for v in value for x in _numbers(v)]
    return [float(value)] if isinstance(value, int | float) and not isinstance(value, bool) else []


def run(args: argparse.Namespace) -> int:
    try:
        record = estimate(args)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    except OverflowError:  # e.g. --length 1e300: L^2 leaves the float range
        raise UsageError(_TOO_LARGE) from None
    if not all(math.isfinite(v) for v in _numbers(record)):
        raise UsageError(_TOO_LARGE)
    if args.json:
        record.update(provenance(scenario_path=None, scenario_sha256=None))
        print(json.dumps(record, indent=2, allow_nan=False))  # every number checked finite
    else:
        print(table(record))
    return 0
