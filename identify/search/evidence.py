"""The evidence set: what every case consistent with the evidence says about each unknown.

A case is *admissible* when its cost (paper eq. 6) is <= 1, i.e. its rest
positions lie within the admissible errors.  For each parameter the set keeps
the minimum and maximum over every admissible case that was evaluated, in the
sampling and in the refinement.  A wide range is the honest answer to "how sure
are you": the rest positions do not pin that unknown down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from crashrecon.sim.conditions import PARAMETER_NAMES

ADMISSIBLE_COST = 1.0


@dataclass
class EvidenceSet:
    """Running min / max of every parameter over admissible cases."""

    count: int = 0
    low: np.ndarray | None = None  # (13,)
    high: np.ndarray | None = None

    def add(self, params: np.ndarray, costs: np.ndarray) -> None:
        params = np.atleast_2d(params)
        keep = np.asarray(costs) <= ADMISSIBLE_COST
        if not keep.any():
            return
        rows = params[keep]
        low, high = rows.min(axis=0), rows.max(axis=0)
        self.low = low if self.low is None else np.minimum(self.low, low)
        self.high = high if self.high is None else np.maximum(self.high, high)
        self.count += int(keep.sum())

    def merge(self, other: EvidenceSet) -> None:
        if other.count == 0 or other.low is None or other.high is None:
            return
        self.low = other.low.copy() if self.low is None else np.minimum(self.low, other.low)
        self.high = other.high.copy() if self.high is None else np.maximum(self.high, other.high)
        self.count += other.count

    def to_dict(self) -> dict:
        ranges: dict[str, dict[str, float] | None] = {name: None for name in PARAMETER_NAMES}
        if self.low is not None and self.high is not None:
            for i, name in enumerate(PARAMETER_NAMES):
                ranges[name] = {"min": float(self.low[i]), "max": float(self.high[i])}
        return {"admissible_cost": ADMISSIBLE_COST, "count": self.count, "ranges": ranges}
