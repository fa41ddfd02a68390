"""A mixture of multivariate Student-t densities: the proposal of the importance sampler.

Fitted to weighted points by EM with the degrees of freedom fixed (Peel & McLachlan 2000,
"Robust mixture modelling using the t distribution", with each point's importance weight
multiplying its responsibility).  A t of few degrees of freedom has heavier tails than the
posterior it is fitted to, which is what an importance proposal needs: the weights stay
bounded where the posterior's tails are wider than a normal's.

Every random choice comes from the generator passed in; the Cholesky factors are
numpy's (LAPACK), computed once per fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import gammaln, logsumexp

# [-] degrees of freedom of every component.  On the closed-form box of
# tests/test_importance.py (a peak 1 sd inside a bound, which the logistic map turns into
# an exponential tail of the unbounded coordinate) 5 degrees leave V_A's upper 95 % end
# and log Z 1-2 of their stated errors low over 12 seeds; 3 degrees with the wide copies
# below (WIDE_SHARE 0.2) halve that, but in 11 dimensions cost so many draws far out that
# a concentrated calibration twin (JARI 1 twin 0) no longer converged in 27,000 crashes,
# while 5 degrees without them converged in 26,600.  log Z's stated error includes the gap
# to an unbiased estimate (sampler.Repeat.log_evidence_by_rounds) for that reason.
DF = 5.0
EM_ITERATIONS = 60
EM_TOLERANCE = 1e-6  # [-] change of the mean weighted log-density that ends EM
RIDGE = 1e-6  # [-] of each coordinate's variance, added to every covariance
# [-] the share of each component's copy with WIDE times its scale in a proposal (a
# "defensive" mixture: the tails of the fit are where an importance sampler fails silently;
# the prior's own Sobol' pass stays a component of every weight's mixture anyway)
WIDE_SHARE = 0.0  # off by default: see DF
WIDE = 2.0
MIN_SHARE = 0.01  # [-] a component with less of the weight is dropped
WEIGHT_FLOOR = 1e-8  # [-] of the largest weight: points below it are left out of a fit


@dataclass(frozen=True)
class Mixture:
    """sum_k share_k t_DF(u; mean_k, chol_k chol_k^T), on the sampler's unbounded coordinates."""

    shares: np.ndarray  # (K,)
    means: np.ndarray  # (K, d)
    chols: np.ndarray  # (K, d, d) lower Cholesky factors of the scale matrices
    df: float = DF

    def component_log_pdf(self, u: np.ndarray, maha: np.ndarray | None = None) -> np.ndarray:
        """(N, K): log share_k + log t_k(u) of every point and component (``maha``: the
        squared Mahalanobis distances, when known)."""
        u = np.atleast_2d(u)
        d = u.shape[1]
        if maha is None:
            maha = self.mahalanobis(u)
        const = gammaln((self.df + d) / 2) - gammaln(self.df / 2) - d / 2 * math.log(
            self.df * math.pi)  # fmt: skip
        log_det = np.sum(np.log(np.diagonal(self.chols, axis1=1, axis2=2)), axis=1)
        return (np.log(self.shares) + const - log_det
                - (self.df + d) / 2 * np.log1p(maha / self.df))  # fmt: skip

    def mahalanobis(self, u: np.ndarray) -> np.ndarray:
        """(N, K): |chol_k^-1 (u - mean_k)|^2."""
        return np.column_stack([_mahalanobis(u, m, c) for m, c in zip(self.means, self.chols,
                                                                       strict=True)])

    def log_pdf(self, u: np.ndarray) -> np.ndarray:
        return logsumexp(self.component_log_pdf(u), axis=1)

    def draw(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` points; the components' counts are drawn first (multinomial), then each."""
        d = self.means.shape[1]
        counts = rng.multinomial(count, self.shares)
        parts = []
        for k, n in enumerate(counts):
            if n == 0:
                continue
            z = rng.standard_normal((n, d))
            scale = np.sqrt(self.df / rng.chisquare(self.df, n))
            parts.append(self.means[k] + (z @ self.chols[k].T) * scale[:, None])
        points = np.vstack(parts)
        return points[rng.permutation(count)]

    def to_dict(self) -> dict:
        """The mixture in posterior.json (unbounded coordinates): shares, means, scale sds."""
        sds = np.sqrt(np.einsum("kij,kij->ki", self.chols, self.chols))
        return {"df": self.df, "shares": self.shares.tolist(), "means": self.means.tolist(),
                "scale_sd": sds.tolist()}  # fmt: skip


def widen(mixture: Mixture, share: float = WIDE_SHARE, wide: float = WIDE) -> Mixture:
    """The mixture with each component also as a copy of ``wide`` x its scale, ``share`` of it."""
    if share <= 0:
        return mixture
    return Mixture(np.concatenate([mixture.shares * (1 - share), mixture.shares * share]),
                   np.concatenate([mixture.means, mixture.means]),
                   np.concatenate([mixture.chols, mixture.chols * wide]), mixture.df)


def _mahalanobis(u: np.ndarray, mean: np.ndarray, chol: np.ndarray) -> np.ndarray:
    """|chol^-1 (u - mean)|^2 of every point: one d x d inverse, then a product."""
    inverse = np.linalg.inv(chol)
    z = (u - mean) @ inverse.T
    return np.einsum("ij,ij->i", z, z)


def fit_mixture(u: np.ndarray, weights: np.ndarray, components: int, rng: np.random.Generator,
                df: float = DF, centres: np.ndarray | None = None) -> Mixture:  # fmt: skip
    """EM fit of a ``components``-t mixture to points ``u`` (N, d) with ``weights`` (N,).

    Started from ``centres`` (the previous proposal's means: a component that has found a
    mode keeps it while the weights there are still few), completed to ``components`` by
    k-means++ centres drawn with the weights (the generator decides which); components
    that end with less than MIN_SHARE of the weight are dropped.
    """
    u = np.atleast_2d(u)
    w = np.asarray(weights, float)
    keep = w > WEIGHT_FLOOR * w.max()  # points of negligible weight change nothing
    u, w = u[keep], w[keep] / w[keep].sum()
    n, d = u.shape
    spread = np.sqrt(np.sum(w[:, None] * (u - w @ u) ** 2, axis=0)) + 1e-12
    given = np.empty((0, d)) if centres is None else np.atleast_2d(centres)
    components = max(1, min(max(components, given.shape[0]), n))
    centres = _kmeans_pp(u, w, components, rng, spread, given)
    # a first assignment by the nearest centre (in units of the spread)
    dist = np.sum(((u[:, None, :] - centres[None]) / spread) ** 2, axis=2)
    resp = np.zeros((n, components))
    resp[np.arange(n), np.argmin(dist, axis=1)] = 1.0
    scale = np.ones((n, components))  # the latent scales of the t (1 = the normal's step)
    previous = -np.inf
    mixture = None
    for _ in range(EM_ITERATIONS):
        shares, means, chols = [], [], []
        for k in range(components):
            r = w * resp[:, k]
            mass = r.sum()
            if mass < MIN_SHARE:
                continue
            ru = r * scale[:, k]
            mean = ru @ u / ru.sum()
            centred = u - mean
            cov = (centred * ru[:, None]).T @ centred / mass
            cov = (cov + cov.T) / 2 + np.diag(RIDGE * spread**2)
            shares.append(mass)
            means.append(mean)
            chols.append(np.linalg.cholesky(cov))
        mixture = Mixture(np.array(shares) / np.sum(shares), np.array(means), np.array(chols), df)
        maha = mixture.mahalanobis(u)
        log_c = mixture.component_log_pdf(u, maha)
        log_p = logsumexp(log_c, axis=1)
        current = float(w @ log_p)
        resp = np.exp(log_c - log_p[:, None])
        components = mixture.shares.size
        scale = (df + d) / (df + maha)
        if abs(current - previous) < EM_TOLERANCE * max(1.0, abs(current)):
            break
        previous = current
    assert mixture is not None
    return mixture


def _kmeans_pp(u: np.ndarray, w: np.ndarray, k: int, rng: np.random.Generator,
               spread: np.ndarray, given: np.ndarray) -> np.ndarray:  # fmt: skip
    """k-means++ seeding (Arthur & Vassilvitskii 2007) with the points' weights, after ``given``."""
    centres = list(given[:k]) or [u[rng.choice(u.shape[0], p=w)]]
    for _ in range(len(centres), k):
        dist = np.min(np.stack([np.sum(((u - c) / spread) ** 2, axis=1) for c in centres]),
                      axis=0)  # fmt: skip
        p = w * dist
        if p.sum() <= 0:
            break
        centres.append(u[rng.choice(u.shape[0], p=p / p.sum())])
    return np.array(centres)
