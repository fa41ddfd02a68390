"""The Monte Carlo error of every figure posterior.json reports.

A median, an interval end or a probability P(x > v) computed from a finite run of a
sampler is itself random: another seed gives another value.  Its standard error
here is measured from the run's own replication wherever the sampler has one, not
assumed from an effective sample size alone (docs/posterior.md, "Monte Carlo
error"; the check over seeds is docs/reproducibility.md's seed table):

* ``Replicates`` (nested sampling's independent runs, importance sampling's
  repeats): the figure is computed on each replicate's own weighted sample, and
  the spread over the R replicates, sd / sqrt(R) (the merged sample averages them;
  Higson et al. 2018, "Sampling errors in nested sampling parameter estimation",
  take the same replication as the reference their bootstrap is judged by), is the
  merged estimate's error.  With few replicates that spread is itself uncertain:
  sd is divided by c4(R), which makes it unbiased for normal figures, and it is
  never taken below the error an ideal sampler of the merged sample's ESS would
  have (sqrt(p (1 - p) / ESS) / density), so that two replicates agreeing by chance
  cannot report an error of nearly zero.  The figures posterior.json prints are
  those of the kept draws, a resample of the merged sample: the resample's own error
  (the same formula with the number of kept draws, times the finite-population factor
  when they are drawn without replacement) is added in quadrature.  (The nested
  sampler's merged runs of JARI 1 hold about 3,200 points: its 4,000 kept draws are
  all of them, resampled systematically, and add almost nothing.)
* ``ChainErrors`` (emcee): ArviZ's Monte Carlo error of a quantile (the ESS of the
  indicator x <= q, walkers as chains), and of a probability (the ESS of the
  indicator x > v): the autocorrelation-time estimate of the same long-run variance
  that batch means estimate, with the walkers' own chains as the batches.

Each takes a parameter's column index and returns errors in the parameter's units.

Figures of quantities made from each draw and draws of their own (the pre-impact answer's
V0 = sqrt(V^2 + 2 mu g d), with d and mu drawn from their priors, ``pre_impact.py``) get
theirs from ``derived``: the same replicates (or chain), each row replaced by its derived
columns.  That is exact when the derived columns are a function of the row (pre_impact.py
seeds each row's draws from the row itself): the kept draws are then a resample of the
merged sample's derived values as they are of its parameters.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from crashrecon.identify.ported.diagnostics import mcse_mean, mcse_quantile
from scipy.special import gammaln

STEP = 0.02  # the density at a quantile from the quantiles this far either side

# derived columns (n, k) of rows (n, 13), a function of each row alone
DerivedColumns = Callable[[np.ndarray], np.ndarray]


def laplace_share(p: float, n: float) -> float:
    """p moved to (p n + 1) / (n + 2), so that a share of 0 or 1 of n draws does not claim
    an error of 0 (Laplace's rule of succession)."""
    return (p * n + 1.0) / (n + 2.0)


def ratio_of_shares(w: np.ndarray, event: np.ndarray,
                    given: np.ndarray | None) -> tuple[float, float]:  # fmt: skip
    """(P(event | given), P(given)) of the weighted sample; P(event | given) is nan when no
    weight is on ``given``.  ``given`` None: the unconditional P(event), and 1."""
    if given is None:
        return float(w @ event), 1.0
    q = float(w @ given)
    return (float(w @ (event * given)) / q if q > 0 else math.nan), q


def weighted_quantiles(x: np.ndarray, w: np.ndarray, levels: Sequence[float]) -> np.ndarray:
    """Quantiles of the weighted sample (x, w): the inverse of its midpoint CDF, interpolated."""
    order = np.argsort(x, kind="stable")
    xs, ws = x[order], w[order]
    cdf = np.cumsum(ws) - 0.5 * ws
    cdf /= ws.sum()
    return np.interp(levels, cdf, xs)


def quantile_errors_from_size(x: np.ndarray, w: np.ndarray, size: float,
                              levels: Sequence[float]) -> np.ndarray:  # fmt: skip
    """sqrt(p (1 - p) / size) / density at each quantile of (x, w): an ideal sample's error."""
    p = np.asarray(levels, dtype=float)
    low = np.clip(p - STEP, 0.0, 1.0)
    high = np.clip(p + STEP, 0.0, 1.0)
    q = weighted_quantiles(x, w, np.concatenate([low, high]))
    inverse_density = (q[p.size:] - q[: p.size]) / (high - low)
    return np.sqrt(p * (1 - p) / max(size, 1e-12)) * inverse_density


def c4(count: int) -> float:
    """E[sd] / sigma for ``count`` normal values: sd / c4 is unbiased for sigma."""
    return math.sqrt(2.0 / (count - 1)) * math.exp(gammaln(count / 2) - gammaln((count - 1) / 2))


def replicate_spread(values: np.ndarray) -> np.ndarray:
    """sd over the replicates (axis 0) / sqrt(R) / c4(R): the error of their average."""
    count = values.shape[0]
    if count < 2:
        return np.zeros(values.shape[1:])
    return values.std(axis=0, ddof=1) / math.sqrt(count) / c4(count)


@dataclass(frozen=True)
class Replicates:
    """Independent weighted samples of one posterior, merged, and the kept resample's size."""

    rows: tuple[np.ndarray, ...]  # each replicate's sample, (n_j, 13)
    weights: tuple[np.ndarray, ...]  # each replicate's weights, normalised
    merged_rows: np.ndarray  # (n, 13)
    merged_weights: np.ndarray  # (n,), normalised
    ess: dict[int, float]  # the merged sample's ESS per free column (the floor's size)
    kept: int  # draws resampled from the merged sample for the report; 0: none
    # the kept draws are ``kept`` of one systematic resample of this many (nested: the first
    # kept of the merged run's resample), so without replacement: their own error shrinks
    # by the finite-population factor 1 - kept / population; 0: drawn independently
    population: int = 0

    @classmethod
    def of_equal_shares(cls, rows: Sequence[np.ndarray], weights: Sequence[np.ndarray],
                        ess: dict[int, float], kept: int) -> Replicates:  # fmt: skip
        """Replicates merged with equal shares (each normalised, then divided by R)."""
        normalised = tuple(np.asarray(w, dtype=float) / np.sum(w) for w in weights)
        merged = np.concatenate(normalised) / len(normalised)
        return cls(rows=tuple(rows), weights=normalised, merged_rows=np.vstack(rows),
                   merged_weights=merged, ess=ess, kept=kept)

    def quantile_errors(self, column: int, levels: Sequence[float]) -> np.ndarray:
        x, w = self.merged_rows[:, column], self.merged_weights
        each = np.array([weighted_quantiles(r[:, column], v, levels)
                         for r, v in zip(self.rows, self.weights, strict=True)])
        floor = quantile_errors_from_size(x, w, self.ess[column], levels)
        merged = np.maximum(replicate_spread(each), floor)
        resample = quantile_errors_from_size(x, w, self.kept, levels) if self.kept else 0.0
        return np.sqrt(merged**2 + self._finite_population() * resample**2)

    def exceedance_error(self, column: int, value: float) -> float:
        x, w = self.merged_rows[:, column], self.merged_weights
        p = float(w @ (x > value))
        each = np.array([float(v @ (r[:, column] > value))
                         for r, v in zip(self.rows, self.weights, strict=True)])
        floor = math.sqrt(p * (1 - p) / max(self.ess[column], 1e-12))
        merged = max(float(replicate_spread(each)), floor)
        resample = p * (1 - p) / self.kept if self.kept else 0.0
        return math.sqrt(merged**2 + self._finite_population() * resample)

    def probability_error(self, event: int, given: int | None = None) -> float:
        """The error of P(event | given) (0/1 columns; unconditional without ``given``).

        The floor and the kept draws' own error count only the draws on ``given``, and use
        Laplace's share, so that a probability of 0 or 1 does not claim an error of 0.
        """
        def share(rows: np.ndarray, w: np.ndarray) -> tuple[float, float]:
            return ratio_of_shares(w, rows[:, event], None if given is None else rows[:, given])

        p, q = share(self.merged_rows, self.merged_weights)
        if not math.isfinite(p):
            return math.nan
        each = np.array([share(r, v)[0] for r, v in zip(self.rows, self.weights, strict=True)])
        size = self.ess[event] * q
        floor_p = laplace_share(p, size)
        floor = math.sqrt(floor_p * (1 - floor_p) / max(size, 1e-12))
        spread = float(replicate_spread(each)) if np.all(np.isfinite(each)) else 0.0
        merged = max(spread, floor)
        kept = self.kept * q
        kept_p = laplace_share(p, kept)
        resample = kept_p * (1 - kept_p) / kept if kept > 0 else 0.0
        return math.sqrt(merged**2 + self._finite_population() * resample)

    def derived(self, columns: DerivedColumns, size: float) -> Replicates:
        """The replicates of ``columns`` of each row (module doc); ``size`` is the floor's
        sample size for every derived column (the ESS of the parameter they are made from)."""
        merged = columns(self.merged_rows)
        return dataclasses.replace(self, rows=tuple(columns(r) for r in self.rows),
                                   merged_rows=merged,
                                   ess=dict.fromkeys(range(merged.shape[1]), size))

    def _finite_population(self) -> float:
        return max(0.0, 1.0 - self.kept / self.population) if self.population else 1.0


@dataclass(frozen=True)
class ChainErrors:
    """emcee's chain after warm-up, (walkers, steps, 13): ArviZ's errors, walkers as chains."""

    rows: np.ndarray

    def quantile_errors(self, column: int, levels: Sequence[float]) -> np.ndarray:
        chains = self.rows[:, :, column]
        return np.array([mcse_quantile(chains, p) for p in levels])

    def exceedance_error(self, column: int, value: float) -> float:
        return mcse_mean((self.rows[:, :, column] > value).astype(float))

    def probability_error(self, event: int, given: int | None = None) -> float:
        """The error of P(event | given) (0/1 columns): the delta method's linearised ratio
        (e g - p g) / P(given) through ArviZ's error of a mean, floored as ``Replicates``'
        at the chain's draws on ``given`` with Laplace's share."""
        e = self.rows[:, :, event]
        g = np.ones_like(e) if given is None else self.rows[:, :, given]
        q = float(g.mean())
        if q <= 0:
            return math.nan
        p = float((e * g).mean()) / q
        size = e.size * q
        floor_p = laplace_share(p, size)
        return max(mcse_mean((e * g - p * g) / q), math.sqrt(floor_p * (1 - floor_p) / size))

    def derived(self, columns: DerivedColumns, size: float) -> ChainErrors:
        """The chain of ``columns`` of each row (module doc); ``size`` is unused: the chain
        measures its own ESS."""
        walkers, steps, _ = self.rows.shape
        return ChainErrors(columns(self.rows.reshape(walkers * steps, -1)).reshape(
            walkers, steps, -1))
