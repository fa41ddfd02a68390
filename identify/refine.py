"""Refinement by the simplex method (paper Table 1, step 5).

Nelder-Mead (``scipy.optimize.minimize``) on the cost of eq. (6), in the unit
cube of the free parameters with bounds [0, 1].

Infeasible points are handled explicitly, not left to chance: a point whose
impulse is not physical (the bodies separate at O, or energy would be created
beyond the crush energy) has no run-out to speak of, and a point whose vehicle
does not stop within the time cap has no rest position.  Both get the cost
``INFEASIBLE + violation``: larger than any feasible cost the search meets,
and growing with the size of the violation, so the simplex is pushed back to
the feasible side instead of stalling on a flat plateau.  Such a point can
never be reported as the answer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from identify.evidence import EvidenceSet
from identify.lockstep import run_lockstep
from identify.space import ParameterSpace
from sim.case import CaseBatch, deformation_energy, simulate_cases
from sim.scenario import Scenario

INFEASIBLE = 1.0e3  # cost floor of infeasible points, far above any feasible cost
SIMPLEX_STEP = 0.05  # initial simplex edge, as a fraction of each parameter's range


class Stopped(Exception):
    """Raised inside the objective when the user asked to stop."""


def penalised_costs(scenario: Scenario, batch: CaseBatch) -> np.ndarray:
    """Eq. (6) cost of feasible rows; INFEASIBLE + violation for the others."""
    impact = batch.impact
    separation = np.maximum(0.0, -impact.approach_speed)  # [m/s]
    separation += np.where(impact.impulse_normal > 0.0, 0.0, 1.0)  # pulling impulse
    created = np.maximum(0.0, deformation_energy(scenario, batch.params) - impact.energy_lost)
    violation = separation + created / np.maximum(impact.energy_before, 1.0)
    costs = np.where(batch.consistent, batch.cost, INFEASIBLE + violation)
    if batch.rest is not None:
        keep = np.flatnonzero(batch.consistent)
        moving = ~(batch.rest.at_rest["A"] & batch.rest.at_rest["B"])
        costs[keep[moving]] = INFEASIBLE + batch.cost[keep[moving]]
    return costs


@dataclass
class RefineResult:
    """One Nelder-Mead run from one start."""

    start_row: np.ndarray
    start_cost: float
    row: np.ndarray  # best feasible (or least infeasible) point evaluated
    cost: float
    nfev: int
    nit: int
    message: str
    stopped: bool = False
    evidence: EvidenceSet = field(default_factory=EvidenceSet)


def initial_simplex(x0: np.ndarray, step: float = SIMPLEX_STEP) -> np.ndarray:
    """x0 and one vertex per axis, stepped inward from whichever bound is nearer."""
    vertices = [x0]
    for i in range(x0.size):
        vertex = x0.copy()
        vertex[i] = x0[i] + step if x0[i] + step <= 1.0 else x0[i] - step
        vertices.append(vertex)
    return np.array(vertices)


def refine(
    scenario: Scenario,
    space: ParameterSpace,
    start_row: np.ndarray,
    start_cost: float,
    *,
    max_evaluations: int,
    engine: str = "batch",
    should_stop: Callable[[], bool] = lambda: False,
    on_evaluation: Callable[[], None] = lambda: None,
) -> RefineResult:
    """Minimise eq. (6) from ``start_row`` with Nelder-Mead; keep the best point seen."""

    def value_of_row(row: np.ndarray) -> float:
        batch = simulate_cases(scenario, row[None, :], engine=engine)
        return float(penalised_costs(scenario, batch)[0])

    return _nelder_mead(space, start_row, start_cost, value_of_row, max_evaluations=max_evaluations,
                        should_stop=should_stop, on_evaluation=on_evaluation)  # fmt: skip


def refine_lockstep(
    scenario: Scenario,
    space: ParameterSpace,
    starts: list[tuple[np.ndarray, float]],
    *,
    max_evaluations: int,
    should_stop: Callable[[], bool] = lambda: False,
    on_evaluation: Callable[[], None] = lambda: None,
    on_finished: Callable[[int, RefineResult], None] = lambda index, result: None,
) -> list[RefineResult]:
    """``refine`` from every ``(start_row, start_cost)`` at once, on the batch engine.

    The runs advance in lockstep (``identify.lockstep``): each round evaluates
    one point of every unfinished run in one batch call.  Every run returns what
    ``refine`` returns for its start alone; only the wall time changes.
    ``on_finished(index, result)`` is called (from the run's thread) as each run
    ends, so a finished start can be checkpointed before the others end.
    """

    def search(index: int, start: tuple[np.ndarray, float]):
        def run(value_of_row: Callable[[np.ndarray], float]) -> RefineResult:
            result = _nelder_mead(space, start[0], start[1], value_of_row,
                                  max_evaluations=max_evaluations, should_stop=should_stop,
                                  on_evaluation=on_evaluation)  # fmt: skip
            on_finished(index, result)
            return result

        return run

    def values_of_rows(rows: np.ndarray) -> np.ndarray:
        return penalised_costs(scenario, simulate_cases(scenario, rows, engine="batch"))

    return run_lockstep([search(i, start) for i, start in enumerate(starts)], values_of_rows)


def _nelder_mead(
    space: ParameterSpace,
    start_row: np.ndarray,
    start_cost: float,
    value_of_row: Callable[[np.ndarray], float],
    *,
    max_evaluations: int,
    should_stop: Callable[[], bool],
    on_evaluation: Callable[[], None],
) -> RefineResult:
    result = RefineResult(start_row=start_row, start_cost=start_cost, row=start_row.copy(),
                          cost=start_cost, nfev=0, nit=0, message="")  # fmt: skip

    def objective(unit: np.ndarray) -> float:
        if should_stop():
            raise Stopped
        row = space.from_unit(unit)
        value = value_of_row(row[0])
        result.nfev += 1
        result.evidence.add(row, np.array([value]))
        if value < result.cost:
            result.cost, result.row = value, row[0].copy()
        on_evaluation()
        return value

    x0 = space.to_unit(start_row[None, :])[0]
    try:
        outcome = minimize(
            objective,
            x0,
            method="Nelder-Mead",
            bounds=[(0.0, 1.0)] * space.dimension,
            options={
                "initial_simplex": initial_simplex(x0),
                "maxfev": max_evaluations,
                "xatol": 1e-4,
                "fatol": 1e-4,
                "adaptive": True,  # scales the moves with the dimension (Gao & Han 2012)
            },
        )
        result.nit = int(outcome.nit)
        result.message = str(outcome.message)
    except Stopped:
        result.stopped = True
        result.message = "stopped by the user"
    return result
