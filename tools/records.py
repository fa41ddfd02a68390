"""JSON-ready records of scenarios and cases, shared by every command that writes results."""

from __future__ import annotations

import math
from collections.abc import Iterable

from crashrecon.identify.checks.findings import Finding, unique_findings
from crashrecon.sim.case import CaseRecord
from crashrecon.sim.scenario import SIDES, Scenario
from crashrecon.sim.vehicle import WHEELS, Vehicle


def vehicle_record(vehicle: Vehicle, friction: float) -> dict:
    """Everything the run-out used of one vehicle, SI units (degrees where named)."""
    return {
        "mass": vehicle.pre.mass,
        "yaw_inertia": vehicle.pre.yaw_inertia,
        "cg_offset": list(vehicle.pre.cg_offset),
        "cg_to_front_axle": vehicle.cg_to_front_axle,
        "wheelbase": vehicle.wheelbase,
        "track": vehicle.track,
        "length": vehicle.length,
        "width": vehicle.width,
        "front_overhang": vehicle.overhang_front,
        "friction": friction,
        "rolling_resistance": vehicle.rolling_resistance,
        "max_slip_angle_deg": math.degrees(vehicle.max_slip_angle),
        "blocked_wheels": [w for w in WHEELS if w in vehicle.blocked],
        "steer_deg": [math.degrees(s) for s in vehicle.steer],
        "post_impact": {
            "mass": vehicle.post.mass,
            "yaw_inertia": vehicle.post.yaw_inertia,
            "cg_offset": list(vehicle.post.cg_offset),
        },
    }


def measured_rest_record(scenario: Scenario) -> dict:
    return {
        s: {
            "x": scenario.measured_rest[s].x,
            "y": scenario.measured_rest[s].y,
            "yaw_deg": math.degrees(scenario.measured_rest[s].yaw),
        }
        for s in SIDES
    }


def case_record(scenario: Scenario, case: CaseRecord) -> dict:
    """The replay record: enough to re-check the impulse and re-run the run-out."""
    return {
        "scenario_name": scenario.name,
        "parameters": case.parameters,
        "vehicles": {
            s: vehicle_record(scenario.vehicles[s], case.parameters[f"f_{s}"]) for s in SIDES
        },
        "at_impact": {
            s: {
                "x": scenario.at_impact[s].x,
                "y": scenario.at_impact[s].y,
                "yaw_deg": math.degrees(scenario.at_impact[s].yaw),
            }
            for s in SIDES
        },
        "impact": case.impact,
        "rest": case.rest,
        "measured_rest": measured_rest_record(scenario),
        "errors": case.errors,
        "cost": case.cost,
        "admissible": {
            "position_m": scenario.admissible_position,
            "yaw_deg": math.degrees(scenario.admissible_yaw),
        },
        "settings": scenario.settings.to_dict(),
        # the whole input, so the record re-runs without the original file
        "scenario_document": scenario.document,
    }


def warnings_record(findings: Iterable[Finding]) -> list[dict]:
    """The ``warnings`` list of a JSON output: ``{code, message, value}``, each once."""
    return [f.to_dict() for f in unique_findings(findings)]
