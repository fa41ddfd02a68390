"""The likelihood of the rest poses and the sampler's coordinates (docs/posterior.md).

* ``RestLikelihood``: independent normal errors of the rest poses (sd from the
  scenario's ``uncertainty``), zero likelihood for a case the physics rejects
  (no approach at O, energy created, a vehicle that never stops).  One call
  evaluates a whole batch of rows through the batch engine.
* ``BoxTransform``: the samplers move in an unbounded space, each free
  parameter mapped onto its bounds by a logistic function, with the log
  Jacobian added; boundaries are then infinitely far away and a posterior
  piled up against a bound costs no rejected proposals.
* ``LogPosterior``: prior + Jacobian + likelihood on those coordinates, in the
  vectorised form emcee calls (the fit rides along as blobs).
* ``sampling_space``: the free parameters, their prior and the error model,
  after the checks every sampler needs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from crashrecon.identify.posterior.evidence_terms import batch_log_likelihood, mark_layout
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import cost, simulate_cases
from crashrecon.sim.scenario import Scenario
from crashrecon.sim.scenario_priors import Uncertainty

ERROR_COLUMNS = ("e_x_A", "e_y_A", "e_yaw_A_deg", "e_x_B", "e_y_B", "e_yaw_B_deg")
BLOB_WIDTH = len(ERROR_COLUMNS) + 2  # the 6 errors, log-likelihood, cost (eq. 6)


@dataclass(frozen=True)
class Evaluation:
    """The likelihood of N rows and what it was made of."""

    log_likelihood: np.ndarray  # (N,), -inf where the physics rejects the case
    errors: np.ndarray  # (N, 6) eq. (5) errors, NaN where not simulated
    cost: np.ndarray  # (N,) eq. (6), inf where not simulated


@dataclass(frozen=True)
class RestLikelihood:
    """log L = -1/2 sum over vehicles [(dx^2 + dy^2) / s_p^2 + dyaw^2 / s_yaw^2].

    The statistical model of docs/posterior.md; with the scenario's ``evidence:``, plus
    each item's term (``evidence_terms``, docs/evidence.md).
    """

    scenario: Scenario
    uncertainty: Uncertainty

    def evaluate(self, rows: np.ndarray) -> Evaluation:
        rows = np.atleast_2d(rows)
        n = rows.shape[0]
        log_l, errors, costs = np.full(n, -np.inf), np.full((n, 6), np.nan), np.full(n, np.inf)
        if n == 0:
            return Evaluation(log_l, errors, costs)
        # evidence beside the rest poses (evidence_terms); without it, the very same call
        batch = simulate_cases(self.scenario, rows, marks=mark_layout(self.scenario))
        if batch.errors is None or batch.rest is None:
            return Evaluation(log_l, errors, costs)
        kept = np.flatnonzero(batch.consistent)
        e = batch.errors.as_matrix()
        s_p, s_yaw = self.uncertainty.position_sd, math.degrees(self.uncertainty.yaw_sd)
        value = -0.5 * ((e[:, 0] ** 2 + e[:, 1] ** 2 + e[:, 3] ** 2 + e[:, 4] ** 2) / s_p**2
                        + (e[:, 2] ** 2 + e[:, 5] ** 2) / s_yaw**2)
        stopped = batch.rest.at_rest["A"] & batch.rest.at_rest["B"]
        if self.scenario.evidence is not None:
            value = value + batch_log_likelihood(self.scenario, batch)
        log_l[kept] = np.where(stopped, value, -np.inf)
        errors[kept] = e
        costs[kept] = cost(self.scenario, batch.errors)
        return Evaluation(log_l, errors, costs)


@dataclass(frozen=True)
class BoxTransform:
    """theta = low + (high - low) * sigmoid(u) for each free parameter; fixed ones stay."""

    space: ParameterSpace

    def rows(self, u: np.ndarray) -> np.ndarray:
        u = np.atleast_2d(u)
        free = self.space.free
        rows = np.tile(self.space.low, (u.shape[0], 1))
        rows[:, free] = self.space.low[free] + self._span * _sigmoid(u)
        return rows

    def parameter(self, u: np.ndarray, j: int) -> np.ndarray:
        """The j-th free parameter from its coordinates ``u`` (any shape), as ``rows`` does."""
        i = self.space.free[j]
        return self.space.low[i] + self._span[j] * _sigmoid(u)

    def unbounded(self, rows: np.ndarray) -> np.ndarray:
        free = self.space.free
        share = (np.atleast_2d(rows)[:, free] - self.space.low[free]) / self._span
        return np.log(share) - np.log1p(-share)

    def log_jacobian(self, u: np.ndarray) -> np.ndarray:
        """log |d theta / d u|, summed over the free parameters."""
        u = np.atleast_2d(u)
        # log sigmoid(u) + log(1 - sigmoid(u)), written to stay finite for large |u|
        return np.sum(np.log(self._span) - np.logaddexp(0.0, u) - np.logaddexp(0.0, -u), axis=1)

    @property
    def _span(self) -> np.ndarray:
        free = self.space.free
        return self.space.high[free] - self.space.low[free]


def _sigmoid(u: np.ndarray) -> np.ndarray:
    return np.exp(-np.logaddexp(0.0, -u))


@dataclass
class LogPosterior:
    """emcee's vectorised log-probability on the unbounded space; blobs carry the fit."""

    likelihood: RestLikelihood
    prior: JointPrior
    transform: BoxTransform
    evaluations: int = 0
    on_evaluation: Callable[[int], None] = lambda count: None

    def __call__(self, u: np.ndarray) -> list[tuple[float, np.ndarray]]:
        rows = self.transform.rows(u)
        log_p = self.prior.log_pdf(rows) + self.transform.log_jacobian(u)
        finite = np.flatnonzero(np.isfinite(log_p))
        blobs = np.full((rows.shape[0], BLOB_WIDTH), np.nan)
        blobs[:, 6], blobs[:, 7] = -np.inf, np.inf
        out = np.full(rows.shape[0], -np.inf)
        if finite.size:
            fit = self.likelihood.evaluate(rows[finite])
            out[finite] = log_p[finite] + fit.log_likelihood
            blobs[finite, :6] = fit.errors
            blobs[finite, 6] = fit.log_likelihood
            blobs[finite, 7] = fit.cost
        self.evaluations += int(finite.size)
        self.on_evaluation(int(finite.size))
        return [(float(out[i]), blobs[i]) for i in range(rows.shape[0])]


class PosteriorError(ValueError):
    """The posterior cannot be sampled (no physically consistent case to start from)."""


def sampling_space(scenario: Scenario, bounds: Mapping[str, tuple[float, float]] | None,
                   count: int, too_few: str) -> tuple[ParameterSpace, JointPrior, Uncertainty]:
    """The free parameters, their prior and the error model, after the checks every sampler
    needs.

    ``count`` walkers or live points must be at least twice the free parameters;
    ``too_few`` says why, with {count}, {d} and {need} filled in.
    """
    space = ParameterSpace.from_bounds(bounds or scenario.bounds)
    if space.dimension < 1:
        raise PosteriorError("every parameter is fixed: there is nothing to sample")
    if count < 2 * space.dimension:
        raise PosteriorError(too_few.format(count=count, d=space.dimension,
                                            need=2 * space.dimension))
    if scenario.uncertainty is None:
        raise PosteriorError("the scenario has no error model (uncertainty)")
    return space, JointPrior.from_specs(space, scenario.priors), scenario.uncertainty
