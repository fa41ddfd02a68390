"""Where the posterior's modes are, before the first proposal: Nelder-Mead from the prior pass.

An adaptive importance sampler only learns about the places its proposals visit.  Fitted to
the prior pass alone, the first proposals follow the prior points of highest likelihood, and
a second mode whose best prior points happen to lie lower is dropped before any proposal
reaches its peak (JARI 1 calibration twin 29: the smaller of two speed modes, holding the
truth, never proposed; docs/calibration_importance_findings_jari1.md).  So, per repeat:

* ``SEARCHES`` starts are picked from the best ``CANDIDATE_SHARE`` of its prior pass, spread
  out (farthest-point order from the best, in units of the candidates' spread), not simply
  the best ones: in twin 29 the searches that found the second mode started from the 20th
  and 23rd best points;
* each runs ``SEARCH_EVALUATIONS`` steps of Nelder-Mead (``identify.ported.nelder_mead``)
  on the log target in the unbounded coordinates; all searches of all repeats advance in
  lockstep, one batch call of the engine per step;
* the ends within ``MODE_GAP`` of the best become modes, each with a Laplace approximation
  (the finite-difference Hessian of the log target, one batch per mode), and an end that
  lies inside a mode already found (Mahalanobis distance below the 99 % chi-square radius)
  is the same mode.

``laplace_mixture`` turns the modes into the first proposal: a Student-t per mode, every
mode given at least half of an equal share, so a mode that is lower at its peak is still
visited.  The searches' points are not draws of a proposal and never enter the importance
weights; they cost crashes, counted in the sampler's evaluations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from crashrecon.identify.ported.nelder_mead import nelder_mead
from crashrecon.identify.posterior.importance.mixture import DF, Mixture
from scipy.stats import chi2

SEARCHES = 16  # per repeat
SEARCH_EVALUATIONS = 150  # per search
CANDIDATE_SHARE = 0.1  # of the prior pass, best first: where the starts are picked
MODE_GAP = 8.0  # [-] of log target below the best end: a lower peak is not worth a component
MAX_MODES = 4  # per repeat
SIMPLEX_STEP = 0.5  # [-] of the candidates' spread: the first simplex's edges
HESSIAN_STEP = 0.05  # [-] of the candidates' spread: the finite-difference step
SAME_MODE = 0.99  # chi-square level of the Mahalanobis radius that makes an end the same mode
FAR = 1e300  # what a search is told of a rejected point (log target -inf)

LogTarget = Callable[[np.ndarray], np.ndarray]  # (N, d) unbounded points -> (N,) log target


@dataclass(frozen=True)
class Mode:
    """A peak of the log target and the Laplace approximation around it."""

    centre: np.ndarray  # (d,)
    log_peak: float
    covariance: np.ndarray  # (d, d)

    @property
    def log_mass(self) -> float:
        """log of the Laplace approximation's integral (the constant (2 pi)^(d/2) dropped)."""
        return self.log_peak + 0.5 * float(np.linalg.slogdet(self.covariance)[1])


def pick_starts(u: np.ndarray, log_target: np.ndarray,
                count: int = SEARCHES) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """``count`` spread-out points among the best of a pass, and the candidates' spread."""
    finite = np.flatnonzero(np.isfinite(log_target))
    order = finite[np.argsort(-log_target[finite], kind="stable")]
    candidates = u[order[: max(count, int(CANDIDATE_SHARE * u.shape[0]))]]
    spread = candidates.std(axis=0) + 1e-12
    chosen = [0]
    distance = np.sum(((candidates - candidates[0]) / spread) ** 2, axis=1)
    while len(chosen) < min(count, candidates.shape[0]):
        k = int(np.argmax(distance))
        chosen.append(k)
        distance = np.minimum(distance, np.sum(((candidates - candidates[k]) / spread) ** 2,
                                               axis=1))  # fmt: skip
    return candidates[chosen], spread


def search(log_target: LogTarget, starts: list[np.ndarray], spreads: list[np.ndarray],
           evaluations: int = SEARCH_EVALUATIONS,
           ) -> tuple[list[list[tuple[np.ndarray, float]]], int, int]:  # fmt: skip
    """Nelder-Mead from every start of every group in lockstep; the best point of each search.

    Returns, per group, (best point, its log target) of each search, the points evaluated
    and the batch calls made (one per step).
    """
    d = starts[0].shape[1]
    runs, points, best = [], [], []
    for g, (group, spread) in enumerate(zip(starts, spreads, strict=True)):
        for x0 in group:
            simplex = np.vstack([x0, x0 + SIMPLEX_STEP * np.diag(spread)])
            run = nelder_mead(simplex, np.full(d, -np.inf), np.full(d, np.inf),
                              maxfev=evaluations, adaptive=True)  # fmt: skip
            runs.append((g, run))
            points.append(next(run))
            best.append((x0, -np.inf))
    live = list(range(len(runs)))
    used = calls = 0
    while live:
        values = log_target(np.vstack([points[k] for k in live]))
        used += len(live)
        calls += 1
        still = []
        for k, value in zip(live, values, strict=True):
            if value > best[k][1]:
                best[k] = (points[k], float(value))
            try:
                points[k] = runs[k][1].send(-value if np.isfinite(value) else FAR)
                still.append(k)
            except StopIteration:
                pass
        live = still
    grouped: list[list[tuple[np.ndarray, float]]] = [[] for _ in starts]
    for (g, _), end in zip(runs, best, strict=True):
        grouped[g].append(end)
    return grouped, used, calls


def hessian_points(centre: np.ndarray, step: np.ndarray) -> np.ndarray:
    """The centre, centre +- h_i e_i, and centre +- h_i e_i +- h_j e_j (i < j)."""
    d = centre.size
    e = np.diag(step)
    rows = [centre]
    for i in range(d):
        rows += [centre + e[i], centre - e[i]]
    for i in range(d):
        for j in range(i + 1, d):
            rows += [centre + e[i] + e[j], centre + e[i] - e[j],
                     centre - e[i] + e[j], centre - e[i] - e[j]]  # fmt: skip
    return np.array(rows)


def laplace_covariance(values: np.ndarray, step: np.ndarray, spread: np.ndarray) -> np.ndarray:
    """The inverse of minus the central-difference Hessian, its curvatures floored.

    A curvature below 1 / spread^2 (flatter than the best prior points are spread, or not a
    maximum at all: the search had not ended on the peak) is set to it, so no direction of
    the approximation is wider than the candidates themselves.
    """
    d = step.size
    f0 = values[0]
    plus, minus = values[1:2 * d + 1:2], values[2:2 * d + 2:2]
    h = np.diag((plus - 2 * f0 + minus) / step**2)
    k = 2 * d + 1
    for i in range(d):
        for j in range(i + 1, d):
            pp, pm, mp, mm = values[k:k + 4]
            k += 4
            h[i, j] = h[j, i] = (pp - pm - mp + mm) / (4 * step[i] * step[j])
    if not np.all(np.isfinite(h)):
        return np.diag(spread**2)
    scale = 1.0 / spread  # whiten, so the floor is the same in every direction
    curvature, vectors = np.linalg.eigh(-(h / scale[:, None]) / scale[None, :])
    curvature = np.maximum(curvature, 1.0)
    whitened = (vectors / curvature) @ vectors.T
    return whitened * spread[:, None] * spread[None, :]


def find_modes(log_target: LogTarget, ends: list[tuple[np.ndarray, float]],
               spread: np.ndarray) -> tuple[list[Mode], int]:  # fmt: skip
    """Distinct modes among the searches' ends, best first; and the points evaluated."""
    ends = sorted((e for e in ends if np.isfinite(e[1])), key=lambda e: -e[1])
    if not ends:
        return [], 0
    radius = chi2.ppf(SAME_MODE, spread.size)
    step = HESSIAN_STEP * spread
    modes: list[Mode] = []
    used = 0
    for centre, value in ends:
        if value < ends[0][1] - MODE_GAP or len(modes) >= MAX_MODES:
            break
        if any(_mahalanobis2(centre, m) < radius for m in modes):
            continue
        points = hessian_points(centre, step)
        values = log_target(points)
        used += values.size
        # a neighbour above the end (the search had not quite reached the peak): centre there
        top = int(np.argmax(np.where(np.isfinite(values), values, -np.inf)))
        modes.append(Mode(points[top], float(max(value, values[top])),
                          laplace_covariance(values, step, spread)))  # fmt: skip
    return modes, used


def _mahalanobis2(x: np.ndarray, mode: Mode) -> float:
    delta = x - mode.centre
    return float(delta @ np.linalg.solve(mode.covariance, delta))


def laplace_mixture(modes: list[Mode], df: float = DF) -> Mixture:
    """A Student-t per mode, scale its Laplace covariance, shares from the Laplace masses.

    Each share is at least half of 1 / modes: the masses are those of peaks the searches
    may not have reached, and the first rounds are what corrects them.
    """
    log_mass = np.array([m.log_mass for m in modes])
    mass = np.exp(log_mass - log_mass.max())
    shares = mass / mass.sum()
    shares = np.maximum(shares, 0.5 / len(modes))
    shares /= shares.sum()
    chols = np.array([np.linalg.cholesky((m.covariance + m.covariance.T) / 2) for m in modes])
    return Mixture(shares, np.array([m.centre for m in modes]), chols, df)
