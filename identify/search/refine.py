"""Refinement by the simplex method (paper Table 1, step 5).

Nelder-Mead (scipy's, as the generator ``identify.ported.nelder_mead``, so that many
runs can share one batch call per round) on the cost of eq. (6), in the unit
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
from crashrecon.identify.ported.nelder_mead import nelder_mead
from crashrecon.identify.search.evidence import EvidenceSet
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import CaseBatch, deformation_energy, simulate_cases
from crashrecon.sim.scenario import Scenario

INFEASIBLE = 1.0e3  # cost floor of infeasible points, far above any feasible cost
SIMPLEX_STEP = 0.05  # initial simplex edge, as a fraction of each parameter's range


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
    return refine_lockstep(scenario, space, [(start_row, start_cost)],
                           max_evaluations=max_evaluations, engine=engine,
                           should_stop=should_stop, on_evaluation=on_evaluation)[0]


def refine_lockstep(
    scenario: Scenario,
    space: ParameterSpace,
    starts: list[tuple[np.ndarray, float]],
    *,
    max_evaluations: int,
    engine: str = "batch",
    should_stop: Callable[[], bool] = lambda: False,
    on_evaluation: Callable[[], None] = lambda: None,
    on_finished: Callable[[int, RefineResult], None] = lambda index, result: None,
) -> list[RefineResult]:
    """Nelder-Mead from every ``(start_row, start_cost)`` at once (``refine`` is one start).

    The runs advance in lockstep: each round takes the next point of every
    unfinished run and evaluates them in one batch call.  A row's value is a pure
    function of the row (the batch engine advances every case by itself, in the
    same arithmetic, whatever else is in the batch), so every run returns what
    it returns alone; only the wall time changes.
    ``on_finished(index, result)`` is called as each run ends, so a finished start
    can be checkpointed before the others end.
    """
    searches = [_Search(space, row, cost, max_evaluations) for row, cost in starts]
    live = []
    for index, search in enumerate(searches):
        if search.unit is None:
            on_finished(index, search.result)
        else:
            live.append(index)
    while live:
        if should_stop():
            for index in live:
                searches[index].stop()
                on_finished(index, searches[index].result)
            break
        rows = space.from_unit(np.vstack([searches[index].unit for index in live]))
        values = penalised_costs(scenario, simulate_cases(scenario, rows, engine=engine))
        for index, row, value in zip(live, rows, values, strict=True):
            searches[index].tell(row, float(value))
            on_evaluation()
            if searches[index].unit is None:
                on_finished(index, searches[index].result)
        live = [index for index in live if searches[index].unit is not None]
    return [search.result for search in searches]


class _Search:
    """One Nelder-Mead run (``identify.ported.nelder_mead``) in the unit cube, and its bookkeeping.

    ``unit`` is the point of the unit cube the run asks to be evaluated next (None
    once it has ended); ``tell`` hands it that point's parameter row and cost (the
    caller maps the points of a whole round with one ``space.from_unit``).  The
    result keeps the best point seen and every evaluated row (the evidence set).
    """

    def __init__(self, space: ParameterSpace, start_row: np.ndarray, start_cost: float,
                 max_evaluations: int) -> None:
        self.result = RefineResult(start_row=start_row, start_cost=start_cost,
                                   row=start_row.copy(), cost=start_cost, nfev=0, nit=0,
                                   message="")
        x0 = space.to_unit(start_row[None, :])[0]
        # adaptive: scales the moves with the dimension (Gao & Han 2012)
        self._steps = nelder_mead(initial_simplex(x0), np.zeros(x0.size), np.ones(x0.size),
                                  maxfev=max_evaluations, xatol=1e-4, fatol=1e-4,
                                  adaptive=True)
        self.unit: np.ndarray | None = None
        self._ask(None)

    def _ask(self, value: float | None) -> None:
        """Advance the run to its next point (``value``: the last point's cost)."""
        try:
            self.unit = next(self._steps) if value is None else self._steps.send(value)
        except StopIteration as end:
            self.result.nit, self.result.message = end.value.nit, end.value.message
            self.unit = None

    def tell(self, row: np.ndarray, value: float) -> None:
        """Record the cost of ``row`` (the parameters of ``unit``) and move on."""
        result = self.result
        result.nfev += 1
        result.evidence.add(row[None, :], np.array([value]))
        if value < result.cost:
            result.cost, result.row = value, row.copy()
        self._ask(value)

    def stop(self) -> None:
        """End the run where it is, at the user's request; its best point so far stands."""
        self._steps.close()
        self.unit = None
        self.result.stopped = True
        self.result.message = "stopped by the user"
