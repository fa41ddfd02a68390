"""The mass-property sensitivity study of the paper's Section 5, as two pure drivers.

Both take a reference solution (the pre-impact conditions and impact
parameters of a reconstruction) and a list of variations of one mass
property of one vehicle (``sim.variation``: ``cg_x`` / ``cg_y`` in mm,
``yaw_inertia`` in %):

* ``cost_study`` (the paper's Tables 4, 5 and 7): keep the reference
  conditions, change the property, run the case again, and report the cost of
  eq. (6) and its ratio to the reference cost;
* ``reidentify_study`` (Tables 6 and 8): identify the case again in the
  varied scenario and report the identified ``V_A, omega_A, V_B, omega_B``
  and their change against the reference.

Normalisation: ``ratio = cost / reference cost``, where the reference cost is
that of the same conditions in the unvaried scenario, run by the same engine;
the row at value 0 *is* the reference, so its ratio is exactly 1.  The paper
normalises by its own best cost, which it does not print; a reference cost
near zero makes every ratio explode, so both the raw cost and the ratio are
reported.

Nothing here reads or writes files or prints; progress comes in as callables.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from crashrecon.identify.search.driver import IdentifyOptions, identify
from crashrecon.sim.case import CaseRecord, row_to_named, simulate_case
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import Scenario
from crashrecon.sim.variation import UNITS, format_variation, vary_mass_property

__all__ = [
    "REPORTED",
    "CostRow",
    "CostStudy",
    "Reference",
    "ReidentifyRow",
    "ReidentifyStudy",
    "cost_ratio",
    "cost_study",
    "percent_change",
    "reference_case",
    "reidentify_study",
    "study_values",
]

REPORTED = ("V_A", "omega_A", "V_B", "omega_B")  # the quantities of the paper's Tables 6, 8


# ---- small named steps ------------------------------------------------------------------------


def study_values(values: Iterable[float]) -> tuple[float, ...]:
    """The rows of a study: 0 (the reference) first, then ``values`` in their order,
    each once.  Raises ``ValueError`` for a value that is not a finite number."""
    rows = [0.0]
    for value in values:
        number = value if isinstance(value, int | float) and not isinstance(value, bool) else None
        if number is None or not math.isfinite(number):
            raise ValueError(f"variation value {value!r}: must be a finite number")
        if float(value) not in rows:
            rows.append(float(value))
    return tuple(rows)


def cost_ratio(cost: float, reference_cost: float) -> float:
    """``cost / reference_cost``; 1 when both are 0, inf for a positive cost over 0."""
    if reference_cost > 0.0:
        return cost / reference_cost
    return 1.0 if cost == reference_cost else math.inf


def percent_change(value: float, reference: float) -> float:
    """[%] ``100 (value - reference) / |reference|``: the sign says up or down, also for a
    negative reference (a yaw rate); NaN for a zero reference."""
    if reference == 0.0:
        return math.nan
    return 100.0 * (value - reference) / abs(reference)


def _check_parameters(parameters: Mapping[str, float]) -> dict[str, float]:
    missing = [name for name in PARAMETER_NAMES if name not in parameters]
    if missing:
        raise ValueError(f"reference parameters missing: {', '.join(missing)}")
    return {name: float(parameters[name]) for name in PARAMETER_NAMES}


def _rest_summary(case: CaseRecord) -> dict:
    """Rest poses of R and the eq. (5) errors of a case, JSON-ready (no traces)."""
    return {"rest": case.rest, "errors": case.errors}


# ---- the reference ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Reference:
    """The solution every variation is compared with."""

    parameters: dict[str, float]  # the 13 unknowns, named units
    cost: float  # [-] eq. (6) in the unvaried scenario
    case: CaseRecord

    def to_dict(self) -> dict:
        return {"parameters": self.parameters, "cost": self.cost,
                "consistent": self.case.consistent, **_rest_summary(self.case)}


def reference_case(scenario: Scenario, parameters: Mapping[str, float], *,
                   engine: str = "pymunk") -> Reference:
    """Simulate the reference solution in the unvaried scenario."""
    parameters = _check_parameters(parameters)
    case = simulate_case(scenario, parameters, engine=engine)
    return Reference(parameters=parameters, cost=case.cost, case=case)


# ---- Tables 4, 5, 7: the cost of the reference conditions in a varied scenario ---------------


@dataclass(frozen=True)
class CostRow:
    """One variation with the reference conditions kept."""

    value: float  # [mm] for cg_x, cg_y; [%] for yaw_inertia
    label: str  # "reference", "+50 mm", "-10 %"
    consistent: bool  # the impulse still passes eqs. (2)-(4) (the case is run anyway)
    cost: float  # [-] eq. (6)
    ratio: float  # [-] cost / reference cost
    case: CaseRecord

    def to_dict(self) -> dict:
        return {"value": self.value, "label": self.label, "consistent": self.consistent,
                "cost": self.cost, "ratio": self.ratio, **_rest_summary(self.case)}


@dataclass(frozen=True)
class CostStudy:
    """The rows of a cost-ratio study, reference (value 0) first."""

    param: str  # cg_x, cg_y, yaw_inertia
    vehicle: str  # A or B
    phase: str  # both, pre, post (sim.variation)
    engine: str  # run-out engine of every row
    reference: Reference
    rows: tuple[CostRow, ...]

    @property
    def unit(self) -> str:
        return UNITS[self.param]

    def to_dict(self) -> dict:
        return {"study": "cost", "param": self.param, "unit": self.unit, "vehicle": self.vehicle,
                "phase": self.phase, "engine": self.engine, "reference": self.reference.to_dict(),
                "rows": [row.to_dict() for row in self.rows]}


def varied_cost(scenario: Scenario, reference: Reference, *, param: str, vehicle: str,
                value: float, phase: str = "both", engine: str = "pymunk") -> CostRow:
    """One row of Tables 4, 5, 7: the reference conditions run in the varied scenario."""
    if value == 0.0:
        case = reference.case  # the same scenario and conditions: the same case
    else:
        varied = vary_mass_property(scenario, vehicle, param, value, phase=phase)
        case = simulate_case(varied, reference.parameters, engine=engine)
    return CostRow(value=value, label=format_variation(param, value), consistent=case.consistent,
                   cost=case.cost, ratio=cost_ratio(case.cost, reference.cost),
                   case=case)


def cost_study(
    scenario: Scenario,
    parameters: Mapping[str, float],
    *,
    param: str,
    vehicle: str,
    values: Iterable[float],
    phase: str = "both",
    engine: str = "pymunk",
) -> CostStudy:
    """Tables 4, 5, 7: the cost of eq. (6) of the reference conditions for each variation.

    Every variation is checked before anything is simulated, so a bad value
    (``ValueError`` from ``sim.variation``) costs no time.
    """
    rows_values = study_values(values)
    for value in rows_values:
        vary_mass_property(scenario, vehicle, param, value, phase=phase)  # validate only
    reference = reference_case(scenario, parameters, engine=engine)
    rows = tuple(varied_cost(scenario, reference, param=param, vehicle=vehicle, value=value,
                             phase=phase, engine=engine) for value in rows_values)
    return CostStudy(param=param, vehicle=vehicle, phase=phase, engine=engine,
                     reference=reference, rows=rows)


# ---- Tables 6, 8: identification again in a varied scenario ----------------------------------


@dataclass(frozen=True)
class ReidentifyRow:
    """One variation identified again; the row at value 0 is the reference itself."""

    value: float  # [mm] or [%]
    label: str
    parameters: dict[str, float]  # identified, named units
    cost: float  # [-] eq. (6) of the identified case in the varied scenario
    ratio: float  # [-] cost / reference cost
    fixed_cost: float  # [-] eq. (6) of the *reference* conditions in the varied scenario
    fixed_ratio: float  # [-] fixed_cost / reference cost (the cost study's ratio)
    change_pct: dict[str, float]  # [%] REPORTED name -> percent_change against the reference
    consistent: bool
    partial: bool  # the identification was stopped before it finished
    wall_s: float  # [s] of the identification (0 for the reference row)
    case: CaseRecord

    def to_dict(self) -> dict:
        return {"value": self.value, "label": self.label, "parameters": self.parameters,
                "cost": self.cost, "ratio": self.ratio, "fixed_cost": self.fixed_cost,
                "fixed_ratio": self.fixed_ratio, "change_pct": self.change_pct,
                "consistent": self.consistent, "partial": self.partial, "wall_s": self.wall_s,
                **_rest_summary(self.case)}


@dataclass(frozen=True)
class ReidentifyStudy:
    param: str
    vehicle: str
    phase: str
    engine: str  # engine of the confirming simulations (the search runs options.engine)
    options: IdentifyOptions
    bounds: dict[str, tuple[float, float]]
    reference: Reference
    rows: tuple[ReidentifyRow, ...]
    notes: list[str] = field(default_factory=list)

    @property
    def unit(self) -> str:
        return UNITS[self.param]

    def to_dict(self) -> dict:
        o = self.options
        return {"study": "reidentify", "param": self.param, "unit": self.unit,
                "vehicle": self.vehicle, "phase": self.phase, "engine": self.engine,
                "options": {"samples": o.samples, "seed": o.seed, "starts": o.starts,
                            "engine": o.engine, "max_evaluations": o.max_evaluations},
                "bounds": {k: list(v) for k, v in self.bounds.items()},
                "reference": self.reference.to_dict(),
                "rows": [row.to_dict() for row in self.rows], "notes": self.notes}


def _reference_row(reference: Reference) -> ReidentifyRow:
    return ReidentifyRow(value=0.0, label="reference", parameters=reference.parameters,
                         cost=reference.cost, ratio=1.0, fixed_cost=reference.cost,
                         fixed_ratio=1.0, change_pct={name: 0.0 for name in REPORTED},
                         consistent=reference.case.consistent, partial=False, wall_s=0.0,
                         case=reference.case)


def reidentify_study(
    scenario: Scenario,
    reference: Reference,
    *,
    param: str,
    vehicle: str,
    values: Iterable[float],
    bounds: Mapping[str, tuple[float, float]] | None = None,
    options: IdentifyOptions | None = None,
    phase: str = "both",
    engine: str = "pymunk",
    should_stop: Callable[[], bool] = lambda: False,
    on_variation: Callable[[int, int, float], None] = lambda index, count, value: None,
    progress: Callable[[str, int, int], None] = lambda stage, done, total: None,
) -> ReidentifyStudy:
    """Tables 6, 8: identify the case again for each variation (``identify.search.driver``).

    The search uses ``bounds`` (default: the scenario's) and ``options`` for
    every variation (default ``IdentifyOptions()``), which should be those that found
    ``reference``; its
    winner is re-simulated with ``engine`` like ``crashrecon identify`` does.
    ``on_variation(index, count, value)`` is called before each identification.
    A stop request ends the study after the current identification, whose row
    is marked partial.
    """
    options = IdentifyOptions() if options is None else options
    rows_values = study_values(values)
    varied = {v: vary_mass_property(scenario, vehicle, param, v, phase=phase)
              for v in rows_values if v != 0.0}  # validate all first
    bounds = dict(scenario.bounds if bounds is None else bounds)
    rows = [_reference_row(reference)]
    notes: list[str] = []
    for index, value in enumerate(rows_values[1:], start=1):
        if should_stop():
            notes.append(f"stopped before {format_variation(param, value)}")
            break
        on_variation(index, len(rows_values) - 1, value)
        started = time.perf_counter()
        found = identify(varied[value], bounds, options, should_stop=should_stop,
                         progress=progress)
        wall = time.perf_counter() - started
        if not math.isfinite(found.best_cost):
            notes.append(f"{format_variation(param, value)}: no physically consistent sample")
            continue
        parameters = row_to_named(found.best_row)
        case = simulate_case(varied[value], parameters, engine=engine)
        fixed = varied_cost(scenario, reference, param=param, vehicle=vehicle, value=value,
                            phase=phase, engine=engine)
        rows.append(ReidentifyRow(
            value=value, label=format_variation(param, value), parameters=parameters,
            cost=case.cost, ratio=cost_ratio(case.cost, reference.cost), fixed_cost=fixed.cost,
            fixed_ratio=fixed.ratio,
            change_pct={n: percent_change(parameters[n], reference.parameters[n])
                        for n in REPORTED},
            consistent=case.consistent, partial=found.partial, wall_s=wall, case=case,
        ))
    return ReidentifyStudy(param=param, vehicle=vehicle, phase=phase, engine=engine,
                           options=options, bounds=bounds, reference=reference,
                           rows=tuple(rows), notes=notes)
