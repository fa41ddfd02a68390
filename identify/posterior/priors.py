"""Priors of the free parameters: densities, quantiles and draws (docs/posterior.md).

A prior is a dict from parameter name to a prior object, as in bilby; a fixed
parameter (low == high) has none.  Every prior lives on its parameter's bounds:
``uniform`` is flat there, ``normal`` is a normal truncated to them.  Values
are in the parameters' named units (degrees where the name says so).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from crashrecon.identify.ported.truncnorm import TruncatedNormalColumns
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario_priors import PriorSpec
from scipy.special import ndtr
from scipy.stats import truncnorm


@dataclass(frozen=True)
class Uniform:
    low: float
    high: float

    def log_pdf(self, x: np.ndarray) -> np.ndarray:
        inside = (x >= self.low) & (x <= self.high)
        return np.where(inside, -np.log(self.high - self.low), -np.inf)

    def ppf(self, q: np.ndarray) -> np.ndarray:
        return self.low + np.asarray(q) * (self.high - self.low)

    def cdf(self, x: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(x) - self.low) / (self.high - self.low), 0.0, 1.0)

    def to_dict(self) -> dict:
        return {"kind": "uniform", "low": self.low, "high": self.high}


@dataclass(frozen=True)
class TruncatedNormal:
    mean: float
    sd: float
    low: float
    high: float

    @cached_property
    def _dist(self):
        a, b = (self.low - self.mean) / self.sd, (self.high - self.mean) / self.sd
        return truncnorm(a, b, loc=self.mean, scale=self.sd)

    @cached_property
    def _log_norm(self) -> float:
        """log of sd * sqrt(2 pi) * (mass inside the bounds): the truncated density's divisor."""
        return float(np.log(self.sd) + 0.5 * np.log(2 * np.pi) + np.log(
            ndtr((self.high - self.mean) / self.sd) - ndtr((self.low - self.mean) / self.sd)))

    def log_pdf(self, x: np.ndarray) -> np.ndarray:
        # written out rather than truncnorm.logpdf: the sampler calls it for every proposal
        z = (np.asarray(x) - self.mean) / self.sd
        inside = (x >= self.low) & (x <= self.high)
        return np.where(inside, -0.5 * z * z - self._log_norm, -np.inf)

    def ppf(self, q: np.ndarray) -> np.ndarray:
        return self._dist.ppf(q)

    def cdf(self, x: np.ndarray) -> np.ndarray:
        return self._dist.cdf(x)

    def to_dict(self) -> dict:
        return {"kind": "normal", "mean": self.mean, "sd": self.sd, "low": self.low,
                "high": self.high, "truncated_to_bounds": True}


Prior = Uniform | TruncatedNormal


def build_priors(space: ParameterSpace, specs: Mapping[str, PriorSpec]) -> dict[str, Prior]:
    """The prior object of every free parameter of ``space`` (uniform where unspecified)."""
    priors: dict[str, Prior] = {}
    for i in space.free:
        name = PARAMETER_NAMES[i]
        low, high = float(space.low[i]), float(space.high[i])
        spec = specs.get(name, PriorSpec("uniform"))
        if spec.kind == "normal" and spec.mean is not None and spec.sd is not None:
            priors[name] = TruncatedNormal(spec.mean, spec.sd, low, high)
        else:
            priors[name] = Uniform(low, high)
    return priors


@dataclass(frozen=True)
class JointPrior:
    """Independent priors of the free parameters of ``space``, on parameter rows (N, 13)."""

    space: ParameterSpace
    priors: dict[str, Prior]

    @classmethod
    def from_specs(cls, space: ParameterSpace, specs: Mapping[str, PriorSpec]) -> JointPrior:
        return cls(space, build_priors(space, specs))

    def log_pdf(self, rows: np.ndarray) -> np.ndarray:
        rows = np.atleast_2d(rows)
        total = np.zeros(rows.shape[0])
        for i in self.space.free:
            total = total + self.priors[PARAMETER_NAMES[i]].log_pdf(rows[:, i])
        return total

    def rows_from_quantiles(self, q: np.ndarray) -> np.ndarray:
        """Rows whose free parameters sit at the prior quantiles ``q`` (N, d) in (0, 1).

        Uniform points of the unit cube become prior draws (inverse-CDF transform):
        how the Sobol' pass and the calibration's true values follow the prior.
        """
        q = np.atleast_2d(q)
        rows = np.tile(self.space.low, (q.shape[0], 1))
        normal_k, normal_i, a, b, mean, sd = self._normals
        for k, i in enumerate(self.space.free):
            if i not in normal_i:
                rows[:, i] = self.priors[PARAMETER_NAMES[i]].ppf(q[:, k])
        if normal_i:
            rows[:, normal_i] = self._normal_columns.ppf(q[:, normal_k])
        return rows

    @cached_property
    def _normals(self) -> tuple[list[int], list[int], np.ndarray, np.ndarray, np.ndarray,
                                np.ndarray]:
        """Columns of the quantiles and of the rows, and scipy's a, b, loc, scale, of the
        truncated-normal priors."""
        chosen: list[tuple[int, int, TruncatedNormal]] = []
        for k, i in enumerate(self.space.free):
            prior = self.priors[PARAMETER_NAMES[i]]
            if isinstance(prior, TruncatedNormal):
                chosen.append((k, i, prior))
        return ([k for k, _, _ in chosen], [i for _, i, _ in chosen],
                np.array([(p.low - p.mean) / p.sd for _, _, p in chosen]),
                np.array([(p.high - p.mean) / p.sd for _, _, p in chosen]),
                np.array([p.mean for _, _, p in chosen]), np.array([p.sd for _, _, p in chosen]))

    @cached_property
    def _normal_columns(self) -> TruncatedNormalColumns:
        _, _, a, b, mean, sd = self._normals
        return TruncatedNormalColumns(a, b, mean, sd)

    def draw(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` independent rows drawn from the prior."""
        return self.rows_from_quantiles(rng.random((count, self.space.dimension)))

    def to_dict(self) -> dict:
        return {name: prior.to_dict() for name, prior in self.priors.items()}
