"""The evidence beside the rest poses, in the likelihood (docs/evidence.md).

Each item of the scenario's ``evidence:`` section (``sim.evidence.EvidenceItem``) is an
independent term of the log-likelihood, added to the rest poses' term:

* EDR speed: the speed ``V`` of that vehicle just before the impact, normal, sd as given;
* EDR delta-V: each body-frame component (forward, left) of that vehicle's delta-V in
  the impulse (``sim.impact_quantities``), normal, sd a share of the measured component
  with a floor of 1 km/h;
* mark point: the nearest approach of the wheel's (or the CG's) simulated path to the
  point over the whole run-out (``sim.marks``), a normal term on that distance with mean 0;
* crush energy: the kinetic energy the impulse dissipates (paper eq. (2)) against the sum
  of both vehicles' crush energies, normal; with only one vehicle's crush, a soft lower
  bound ``log(Phi((dE - m) / sd) - Phi(-m / sd))`` (the other vehicle's share unknown,
  flat on [0, dE]).

Every term leaves out its constant, as the rest poses' term does.  ``predict`` gives the
model's value of every item for a batch of rows; the terms and the summaries read it.
"""

from __future__ import annotations

import numpy as np
from crashrecon.sim.case import COLUMN, CaseBatch, quantities_of_rows
from crashrecon.sim.evidence import EvidenceItem
from crashrecon.sim.impact_quantities import KMH_PER_MS
from crashrecon.sim.marks import MarkLayout
from crashrecon.sim.scenario import SIDES, Scenario
from scipy.special import ndtr

_COMPONENT = {"forward": 0, "left": 1}


def mark_layout(scenario: Scenario) -> MarkLayout | None:
    """The engines' form of the scenario's mark points; None without marks (no cost)."""
    if scenario.evidence is None or not scenario.evidence.has_marks():
        return None
    return MarkLayout.of(scenario.vehicles, scenario.evidence.marks, SIDES)


def predict(scenario: Scenario, rows: np.ndarray, mark_distance: np.ndarray | None
            ) -> np.ndarray:
    """(N, items) the model's value of each evidence item, in the item's unit.

    ``rows`` (N, 13) are physically consistent cases; ``mark_distance`` (N, marks) their
    nearest approach to each mark, from a run-out with ``mark_layout(scenario)``.
    """
    assert scenario.evidence is not None  # callers test it: no evidence, no items
    items = scenario.evidence.items()
    rows = np.atleast_2d(rows)
    out = np.empty((rows.shape[0], len(items)))
    needs_impulse = any(i.kind in ("edr_delta_v", "crush_energy") for i in items)
    quantities = quantities_of_rows(scenario, rows) if needs_impulse and rows.size else None
    mark = 0
    for j, item in enumerate(items):
        if item.kind == "edr_speed":
            out[:, j] = rows[:, COLUMN[f"V_{item.vehicle}"]] * KMH_PER_MS
        elif item.kind == "edr_delta_v":
            assert quantities is not None and item.component is not None
            body = quantities.delta_v_body[item.vehicle][:, _COMPONENT[item.component]]
            out[:, j] = body * KMH_PER_MS
        elif item.kind == "crush_energy":
            assert quantities is not None
            out[:, j] = quantities.energy_lost
        else:  # mark
            assert mark_distance is not None
            out[:, j] = mark_distance[:, mark]
            mark += 1
    return out


def item_log_likelihood(item: EvidenceItem, predicted: np.ndarray) -> np.ndarray:
    """The term of one item for the predicted values ``predicted`` (any shape)."""
    if item.lower_bound:
        upper = ndtr((predicted - item.measured) / item.sd)
        with np.errstate(divide="ignore"):  # no energy lost at all: log 0 = -inf
            return np.log(np.maximum(upper - ndtr(-item.measured / item.sd), 0.0))
    z = (predicted - item.measured) / item.sd
    return -0.5 * z * z


def log_likelihood(items: tuple[EvidenceItem, ...], predicted: np.ndarray) -> np.ndarray:
    """(N,) the sum of every item's term."""
    total = np.zeros(predicted.shape[0])
    for j, item in enumerate(items):
        total = total + item_log_likelihood(item, predicted[:, j])
    return total


def batch_log_likelihood(scenario: Scenario, batch: CaseBatch) -> np.ndarray:
    """(kept,) the evidence's log-likelihood of the consistent rows of ``batch``."""
    assert scenario.evidence is not None and batch.rest is not None
    kept = batch.params[batch.consistent]
    predicted = predict(scenario, kept, batch.rest.mark_distance)
    return log_likelihood(scenario.evidence.items(), predicted)


def standardised(item: EvidenceItem, predicted: np.ndarray) -> np.ndarray:
    """(prediction - measured) / sd (a mark: its distance / sd)."""
    return (predicted - item.measured) / item.sd


def predictive_p_value(item: EvidenceItem, predicted: np.ndarray) -> float:
    """Posterior predictive p-value of the measured value, over draws' predictions.

    A replicated measurement of a draw is normal about its prediction with the item's sd,
    so P(replicate <= measured) is the mean of Phi((measured - predicted) / sd) over the
    draws, exactly, without drawing noise.  Two-sided: twice the smaller tail.  A lower
    bound (one vehicle's crush) is one-sided: the probability that the crush of the total
    would read at least the measured value, mean of Phi((predicted - measured) / sd).
    """
    if predicted.size == 0:
        return float("nan")
    below = float(np.mean(ndtr((item.measured - predicted) / item.sd)))
    if item.lower_bound:
        return 1.0 - below
    return min(1.0, 2.0 * min(below, 1.0 - below))

