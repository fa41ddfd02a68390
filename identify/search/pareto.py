"""Sorting the sampled cases (paper Table 1, step 5): Pareto set, nearest to utopia."""

from __future__ import annotations

import numpy as np


def pareto_front(objectives: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of ``objectives`` (N, k), all minimised.

    Row i is dominated when some row j is <= in every objective and < in one.
    Exact duplicates are all kept.

    Two passes, exact because dominance is transitive: the rows with the
    smallest objective sums (likely dominators) first remove most of the rest;
    a survivor dominated by a removed row is also dominated by whichever row
    removed it, so the survivors need only be compared with each other.
    """
    objectives = np.asarray(objectives, float)
    n = objectives.shape[0]
    if n == 0:
        return np.zeros(0, dtype=int)
    with np.errstate(invalid="ignore"):  # inf - inf in the sums only orders the probes
        probes = objectives[np.argsort(objectives.sum(axis=1), kind="stable")[:PROBES]]
    survivors = np.flatnonzero(~_dominated_by(objectives, probes))
    kept = ~_dominated_by(objectives[survivors], objectives[survivors])
    return survivors[kept]


PROBES = 256  # rows of the first pass


def _dominated_by(rows: np.ndarray, others: np.ndarray, block: int = 512) -> np.ndarray:
    """For each of ``rows``: is it dominated by one of ``others``?  O(N M k) in blocks."""
    dominated = np.zeros(rows.shape[0], dtype=bool)
    for start in range(0, rows.shape[0], block):
        part = rows[start : start + block]
        le = np.all(others[None, :, :] <= part[:, None, :], axis=2)
        lt = np.any(others[None, :, :] < part[:, None, :], axis=2)
        dominated[start : start + block] = np.any(le & lt, axis=1)
    return dominated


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
