"""The parameter space of an identification (paper Table 1, steps 2-3).

Free parameters (low < high) are searched in the unit cube; fixed ones
(low == high) keep their value.  ``to_unit`` / ``from_unit`` are the one
documented pair that maps between the optimiser's arrays and parameter rows.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from crashrecon.sim.conditions import PARAMETER_NAMES


@dataclass(frozen=True)
class ParameterSpace:
    """Bounds of the 13 parameters in their named units; rows follow PARAMETER_NAMES."""

    low: np.ndarray  # (13,)
    high: np.ndarray  # (13,)

    @classmethod
    def from_bounds(cls, bounds: Mapping[str, tuple[float, float]]) -> ParameterSpace:
        missing = [n for n in PARAMETER_NAMES if n not in bounds]
        if missing:
            raise ValueError(f"bounds missing for {', '.join(missing)}")
        low = np.array([float(bounds[n][0]) for n in PARAMETER_NAMES])
        high = np.array([float(bounds[n][1]) for n in PARAMETER_NAMES])
        if np.any(low > high):
            bad = [n for n, lo, hi in zip(PARAMETER_NAMES, low, high, strict=True) if lo > hi]
            raise ValueError(f"inverted bounds for {', '.join(bad)}")
        return cls(low=low, high=high)

    @property
    def free(self) -> np.ndarray:
        """Indices of the searched parameters."""
        return np.flatnonzero(self.high > self.low)

    @property
    def free_names(self) -> tuple[str, ...]:
        return tuple(PARAMETER_NAMES[i] for i in self.free)

    @property
    def dimension(self) -> int:
        return int(self.free.size)

    def from_unit(self, unit: np.ndarray) -> np.ndarray:
        """Rows of all 13 parameters from points of the free parameters' unit cube."""
        unit = np.atleast_2d(np.asarray(unit, float))
        rows = np.tile(self.low, (unit.shape[0], 1))
        free = self.free
        span = self.high[free] - self.low[free]
        rows[:, free] = self.low[free] + np.clip(unit, 0.0, 1.0) * span
        return rows

    def to_unit(self, rows: np.ndarray) -> np.ndarray:
        rows = np.atleast_2d(np.asarray(rows, float))
        free = self.free
        return (rows[:, free] - self.low[free]) / (self.high[free] - self.low[free])

    def to_dict(self) -> dict[str, list[float]]:
        return {n: [float(lo), float(hi)] for n, lo, hi in
                zip(PARAMETER_NAMES, self.low, self.high, strict=True)}
