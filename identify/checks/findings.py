"""The tool speaking up: findings about an answer that a reconstructionist should hear.

``findings_for`` is a pure function of the scenario, the reported parameters,
the search bounds and (optionally) the simulated case; any command can call it
on its answer (the identification's winner, a replay, a posterior's median
draw) and print or record what it returns.  Every threshold lives in
``Thresholds`` below, each with its reason; codes are stable strings for
scripts reading the ``warnings`` list of a JSON output.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from crashrecon.sim.case import CaseRecord, wrap_degrees
from crashrecon.sim.scenario import SIDES, Scenario
from crashrecon.sim.vehicle import G

__all__ = [
    "CODES",
    "THRESHOLDS",
    "Finding",
    "Thresholds",
    "findings_for",
    "outside_bounds",
    "scenario_findings",
    "unique_findings",
]

CODES = (
    "scenario",  # a plausibility warning of the scenario file (sim.scenario)
    "momentum",  # a warning of the momentum estimate (identify.estimates.momentum)
    "not_at_rest",  # a vehicle still moving at the simulated-time cap
    "cost_above_admissible",  # eq. (6) cost above 1
    "near_bound",  # a searched parameter within a few % of a bound of its range
    "yaw_rate",  # a pre-impact yaw rate unusual for normal driving
    "sideslip",  # a pre-impact velocity direction far from the heading
    "impulse_ratio",  # lambda above 1
    "inconsistent",  # the case fails the physical-consistency filter
    "outside_bounds",  # a given parameter outside the scenario's bounds (replay --set)
)


@dataclass(frozen=True)
class Thresholds:
    """Where each finding starts; the reasons are the comments beside the values."""

    # [-] fraction of a parameter's search range: the refinement's simplex is clipped to the
    # box (identify.space.from_unit), so an answer this close to an edge was most likely
    # stopped by it; the search "wanted to go further".  2 % is far above the simplex's
    # final size (xatol 1e-4 of the range, identify.search.refine), so round-off never triggers it.
    bound_fraction: float = 0.02
    # [rad/s] 29 deg/s: in steady cornering the lateral acceleration is v * omega, so at the
    # JARI speeds (13-23 m/s) 0.5 rad/s already needs 6.5-11.5 m/s^2 (0.7-1.2 g), at or past
    # the tyres' grip; a car driven normally (and a crash-test car towed straight) yaws far
    # less.  Above it the car was spinning or swerving hard.
    yaw_rate: float = 0.5
    # [rad] 10 deg between the CG velocity and the heading: the slip angle at which a tyre's
    # lateral force saturates (the JARI data's maximum slip angle, docs/model.md); beyond it the
    # car is sliding sideways, not driven.
    sideslip: float = math.radians(10.0)
    # [-] eq. (6) is 1 when the rest errors use up the admissible errors (E_t_adm, E_th_adm);
    # above it the answer does not reproduce the evidence within what the scenario admits.
    cost: float = 1.0
    # [-] the impulse ratio lambda (sim.impact): sheet metal sliding on sheet metal gives a
    # tangential impulse well below the normal one; above 1 only interlocking bodies (a
    # bumper snagging a wheel) explain it: possible, worth a second look.
    impulse_ratio: float = 1.0


THRESHOLDS = Thresholds()


@dataclass(frozen=True)
class Finding:
    """One warning: a stable ``code``, a one-line ``message``, the ``value`` it is about."""

    code: str
    message: str
    value: Any = None  # a number in the units the message states, or None

    def to_dict(self) -> dict:
        return {"code": self.code, "message": self.message, "value": self.value}


def unique_findings(findings: Iterable[Finding]) -> list[Finding]:
    """Each finding once (same code and message), in first-seen order."""
    seen: set[tuple[str, str]] = set()
    kept = []
    for f in findings:
        if (f.code, f.message) not in seen:
            seen.add((f.code, f.message))
            kept.append(f)
    return kept


def scenario_findings(scenario: Scenario) -> list[Finding]:
    """The scenario file's plausibility warnings (``Scenario.warnings``) as findings."""
    return [Finding("scenario", str(w), w.value) for w in scenario.warnings]


def findings_for(
    scenario: Scenario,
    parameters: Mapping[str, float],
    bounds: Mapping[str, tuple[float, float]] | None = None,
    case: CaseRecord | None = None,
    *,
    thresholds: Thresholds = THRESHOLDS,
) -> list[Finding]:
    """Every finding about an answer, in a fixed order.

    ``parameters`` in the named units (``sim.conditions``); ``bounds`` the
    search range of each parameter (None: no bound check, e.g. a replay of
    values the user chose); ``case`` the simulated case (None: no run-out or
    cost checks).
    """
    found: list[Finding] = []
    if case is not None:
        found += _not_at_rest(scenario, case)
        found += _cost(scenario, case, thresholds)
        if not case.consistent:
            found.append(Finding("inconsistent", "this case is not physically consistent (the "
                                 "bodies do not approach at O, the normal impulse pulls them "
                                 "together, or the impact creates energy or too little for the "
                                 "crush); it is simulated anyway"))
    if bounds is not None:
        found += _near_bounds(parameters, bounds, thresholds)
    found += _driving(scenario, parameters, thresholds)
    ratio = parameters.get("lambda")
    if ratio is not None and ratio > thresholds.impulse_ratio:
        found.append(Finding("impulse_ratio", f"lambda = {ratio:.3g} is above "
                             f"{thresholds.impulse_ratio:g}: the tangential impulse exceeds the "
                             "normal one, which only interlocking bodies explain; possible, "
                             "worth a second look", float(ratio)))
    return found


def _not_at_rest(scenario: Scenario, case: CaseRecord) -> list[Finding]:
    found = []
    for side in SIDES:
        rest = case.rest[side]
        if rest["at_rest"]:
            continue
        speed = rest.get("speed_at_cap")
        then = "" if speed is None else f" at about {speed:.2f} m/s"
        vehicle = scenario.vehicles[side]
        if vehicle.blocked:
            hint = "check its friction and blocked wheels"
        else:
            # free rolling straight ahead, only rolling resistance slows it: f_r g
            hint = (f"check blocked_wheels: with none blocked, rolling straight, only its "
                    f"rolling resistance {vehicle.rolling_resistance:g} slows it, by about "
                    f"{vehicle.rolling_resistance * G:.2f} m/s^2")
        found.append(Finding(
            "not_at_rest",
            f"vehicle {side} is still moving{then} at the time cap of {rest['time']:g} s, so its "
            f"computed rest position is not a rest position; raise settings.max_time, or {hint}",
            speed,
        ))
    return found


def _cost(scenario: Scenario, case: CaseRecord, thresholds: Thresholds) -> list[Finding]:
    if not case.cost > thresholds.cost:
        return []
    return [Finding(
        "cost_above_admissible",
        f"cost (eq. 6) {case.cost:.3g} is above {thresholds.cost:g}: the computed rest positions "
        f"lie outside the admissible errors ({scenario.admissible_position:g} m, "
        f"{math.degrees(scenario.admissible_yaw):g} deg); this answer does not reproduce the "
        "evidence",
        float(case.cost),
    )]


def _near_bounds(parameters: Mapping[str, float], bounds: Mapping[str, tuple[float, float]],
                 thresholds: Thresholds) -> list[Finding]:
    found = []
    for name, (low, high) in bounds.items():
        value = parameters.get(name)
        if value is None or not high > low:  # fixed parameters were not searched
            continue
        margin = thresholds.bound_fraction * (high - low)
        for which, bound, distance in (("low", low, value - low), ("high", high, high - value)):
            if distance <= margin:
                found.append(Finding(
                    "near_bound",
                    f"{name} = {value:.4g} lies within {100 * thresholds.bound_fraction:g} % of "
                    f"the {which} bound {bound:g} of its search range [{low:g}, {high:g}]: the "
                    f"search wanted to go further; widen parameters.{name} and re-run",
                    float(value),
                ))
                break
    return found


def _driving(scenario: Scenario, parameters: Mapping[str, float],
             thresholds: Thresholds) -> list[Finding]:
    """Pre-impact yaw rate and sideslip against what a normally driven car does."""
    found = []
    for side in SIDES:
        omega = parameters.get(f"omega_{side}")
        speed = parameters.get(f"V_{side}")
        if omega is not None and abs(omega) > thresholds.yaw_rate:
            lateral = "" if speed is None else (
                f"; at V_{side} = {speed:.1f} m/s, steady cornering at that rate needs "
                f"{abs(speed * omega) / G:.2f} g of lateral acceleration")
            found.append(Finding(
                "yaw_rate",
                f"omega_{side} = {omega:.3g} rad/s ({math.degrees(omega):.0f} deg/s) before "
                f"impact is above {thresholds.yaw_rate:g} rad/s: unusual for a vehicle driven "
                f"normally{lateral}",
                float(omega),
            ))
        direction = parameters.get(f"dir_{side}_deg")
        if direction is not None:
            heading = math.degrees(scenario.at_impact[side].yaw)
            slip = float(wrap_degrees(np.asarray(direction - heading)))
            if abs(slip) > math.degrees(thresholds.sideslip):
                found.append(Finding(
                    "sideslip",
                    f"vehicle {side} moves towards {direction:.1f} deg but heads {heading:.1f} "
                    f"deg at impact: a sideslip of {slip:+.1f} deg, above "
                    f"{math.degrees(thresholds.sideslip):g} deg, unusual for a vehicle driven "
                    "normally (it would be sliding sideways)",
                    slip,
                ))
    return found


def outside_bounds(parameters: Mapping[str, float],
                   bounds: Mapping[str, tuple[float, float]]) -> list[Finding]:
    """Given values outside the scenario's bounds (a replay may set any value)."""
    found = []
    for name, value in parameters.items():
        if name not in bounds or name in ("K_A", "K_B"):  # K drop out without crush data
            continue
        low, high = bounds[name]
        if not low <= value <= high:
            found.append(Finding("outside_bounds", f"{name} = {value:g} lies outside the "
                                 f"scenario bounds [{low:g}, {high:g}]", float(value)))
    return found
