"""A marginal posterior rebuilt from conditional evidences, and the truth's quantile in it.

The conditional-evidence check of a calibration twin (``tools/studies/conditional_evidence.py``)
computes, at a few values v of one parameter, log prior(v) + log Z(v), Z(v) the evidence of
the twin's data with that parameter fixed at v and the others free: the log density of its
marginal posterior, up to a constant, at those points. Here the points are joined and
integrated; pure numpy, no file or terminal I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def marginal_cdf(values: np.ndarray, log_density: np.ndarray, low: float,
                 high: float) -> tuple[np.ndarray, np.ndarray]:
    """A fine grid over [low, high] and the CDF of the marginal whose log density is piecewise
    linear through the points (flat beyond the outermost ones, to the parameter's bounds)."""
    order = np.argsort(values)
    x, f = np.asarray(values)[order], np.asarray(log_density)[order]
    fine = np.linspace(low, high, 20001)
    density = np.exp(np.interp(fine, x, f) - np.max(f))
    cdf = np.concatenate([[0.0], np.cumsum((density[1:] + density[:-1]) * np.diff(fine) / 2)])
    return fine, cdf / cdf[-1]


def truth_quantile(values: np.ndarray, log_density: np.ndarray, truth: float,
                   low: float, high: float) -> float:
    """The truth's quantile in that marginal."""
    fine, cdf = marginal_cdf(values, log_density, low, high)
    return float(np.interp(truth, fine, cdf))


def marginal_quantiles(twin: dict[str, Any], low: float, high: float,
                       levels: Sequence[float] = (0.05, 0.5, 0.95)) -> list[float]:
    """The quantiles of a checked twin's evidence marginal (a twin of the study's record:
    its ``values``, ``log_prior`` and ``log_z`` at them)."""
    fine, cdf = marginal_cdf(np.array(twin["values"]),
                             np.array(twin["log_prior"]) + np.array(twin["log_z"]), low, high)
    return [float(np.interp(q, cdf, fine)) for q in levels]
