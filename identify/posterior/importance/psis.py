"""Pareto-smoothed importance sampling: smoothed weights and the shape k-hat of their tail.

Vehtari, Simpson, Gelman, Yao & Gabry (2024), "Pareto smoothed importance sampling",
Journal of Machine Learning Research 25(72): the largest M = min(S / 5, 3 sqrt(S)) of S
importance weights are replaced by the expected order statistics of a generalised Pareto
distribution fitted to them (Zhang & Stephens 2009's empirical-Bayes fit, with the paper's
weak prior on k), and no weight is left above the largest raw one.  The fitted shape k-hat
says whether the estimate can be trusted: below 0.7 the smoothed estimates converge at a
usable rate; above it the variance of the raw weights is so large (or infinite) that no
number of draws of that proposal gives a reliable answer (the paper, sec. 3).

Ported from arviz 0.23 (``arviz.stats.stats.psislw``, ``_psislw``, ``_gpdfit``,
``_gpinv``) for one vector of log weights, with relative efficiency 1 (independent draws);
``tests/test_importance.py`` holds it equal to arviz.  Not imported from arviz: importing it
costs seconds of CPU (xarray, pandas), more than a posterior of a small case.

    ArviZ, Copyright 2015-2024 ArviZ contributors, licensed under the Apache License,
    Version 2.0 (http://www.apache.org/licenses/LICENSE-2.0).  The code below is modified
    from it: only the 1-D path, -inf log weights (rejected points) set aside, no xarray.
"""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp


def psis(log_weights: np.ndarray) -> tuple[np.ndarray, float]:
    """Smoothed, normalised log weights (-inf stays -inf) and the Pareto shape k-hat.

    k-hat is inf when fewer than 5 weights lie in the tail (too few finite weights).
    """
    log_weights = np.asarray(log_weights, dtype=float)
    out = np.full(log_weights.shape, -np.inf)
    finite = np.flatnonzero(np.isfinite(log_weights))
    if finite.size == 0:
        return out, float("inf")
    smoothed, k = _psislw(log_weights[finite].copy())
    out[finite] = smoothed
    return out, float(k)


def _psislw(x: np.ndarray) -> tuple[np.ndarray, float]:
    n_samples = x.size
    cutoff_ind = -int(np.ceil(min(n_samples / 5.0, 3 * n_samples**0.5))) - 1
    cutoffmin = np.log(np.finfo(float).tiny)
    x -= np.max(x)
    x_sort_ind = np.argsort(x, kind="stable")
    xcutoff = max(x[x_sort_ind[max(cutoff_ind, -n_samples)]], cutoffmin)
    expxcutoff = np.exp(xcutoff)
    (tailinds,) = np.where(x > xcutoff)
    x_tail = x[tailinds]
    tail_len = len(x_tail)
    if tail_len <= 4:
        k = np.inf  # not enough tail samples for the fit
    else:
        x_tail_si = np.argsort(x_tail, kind="stable")
        x_tail = np.exp(x_tail) - expxcutoff
        k, sigma = _gpdfit(x_tail[x_tail_si])
        if np.isfinite(k):
            sti = np.arange(0.5, tail_len) / tail_len
            smoothed_tail = np.log(_gpinv(sti, k, sigma) + expxcutoff)
            x[tailinds[x_tail_si]] = smoothed_tail
            x[x > 0] = 0  # truncated at the largest raw weight
    x -= logsumexp(x)
    return x, float(k)


def _gpdfit(ary: np.ndarray) -> tuple[float, float]:
    """Zhang & Stephens (2009) estimate of the generalised Pareto shape and scale (sorted ary)."""
    prior_bs = 3
    prior_k = 10
    n = len(ary)
    m_est = 30 + int(n**0.5)
    b_ary = 1 - np.sqrt(m_est / (np.arange(1, m_est + 1, dtype=float) - 0.5))
    b_ary /= prior_bs * ary[int(n / 4 + 0.5) - 1]
    b_ary += 1 / ary[-1]
    k_ary = np.log1p(-b_ary[:, None] * ary).mean(axis=1)
    len_scale = n * (np.log(-(b_ary / k_ary)) - k_ary - 1)
    weights = 1 / np.exp(len_scale - len_scale[:, None]).sum(axis=1)
    real_idxs = weights >= 10 * np.finfo(float).eps  # negligible weights removed
    if not np.all(real_idxs):
        weights = weights[real_idxs]
        b_ary = b_ary[real_idxs]
    weights /= weights.sum()
    b_post = np.sum(b_ary * weights)
    k_post = np.log1p(-b_post * ary).mean()
    sigma = -k_post / b_post
    k_post = (n * k_post + prior_k * 0.5) / (n + prior_k)  # the weak prior on k
    return float(k_post), float(sigma)


def _gpinv(probs: np.ndarray, kappa: float, sigma: float) -> np.ndarray:
    """Quantiles of the generalised Pareto distribution at ``probs`` (all inside (0, 1))."""
    if sigma <= 0:
        return np.full_like(probs, np.nan)
    if np.abs(kappa) < np.finfo(float).eps:
        return -np.log1p(-probs) * sigma
    # For a very heavy tail (kappa >> 1) the top quantiles overflow to inf; _psislw truncates
    # them at the largest raw weight, so the overflow is expected and not worth a warning.
    with np.errstate(over="ignore"):
        return np.expm1(-kappa * np.log1p(-probs)) / kappa * sigma
