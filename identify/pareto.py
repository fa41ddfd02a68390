"""Sorting the sampled cases (paper Table 1, step 5): Pareto set, nearest to utopia."""

from __future__ import annotations

import numpy as np


def pareto_front(objectives: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of ``objectives`` (N, k), all minimised.

    Row i is dominated when some row j is <= in every objective and < in one.
    Exact duplicates are all kept.  O(N^2 k) in blocks: fine for 10^4 rows.
    """
    objectives = np.asarray(objectives, float)
    n = objectives.shape[0]
    dominated = np.zeros(n, dtype=bool)
    block = 512
    for start in range(0, n, block):
        rows = objectives[start : start + block]
        le = np.all(objectives[None, :, :] <= rows[:, None, :], axis=2)
        lt = np.any(objectives[None, :, :] < rows[:, None, :], axis=2)
        dominated[start : start + block] = np.any(le & lt, axis=1)
    return np.flatnonzero(~dominated)


def nearest_to_utopia(objectives: np.ndarray, front: np.ndarray, count: int) -> np.ndarray:
    """Up to ``count`` members of ``front`` closest to the utopia point.

    The utopia point is the best value of each objective over the front; the
    distance is Euclidean in the objectives as given (normalise them first).
    Ties are broken by index, so the choice is deterministic.
    """
    members = objectives[front]
    utopia = members.min(axis=0)
    distance = np.sqrt(np.sum((members - utopia) ** 2, axis=1))
    order = np.lexsort((front, distance))
    return front[order[:count]]
