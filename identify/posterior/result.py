"""What a sampler returns: the kept draws, their fit and their convergence.

Every sampler (``emcee_sampler``, ``nested``) fills the same ``Posterior``;
``summary.summarise`` turns it into posterior.json's content.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from crashrecon.identify.posterior.likelihood import BLOB_WIDTH
from crashrecon.identify.posterior.options import EmceeOptions, NestedOptions
from crashrecon.identify.posterior.priors import JointPrior
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.scenario_priors import Uncertainty

if TYPE_CHECKING:
    from crashrecon.identify.posterior.emcee_sampler import Chain, InitialWalkers
    from crashrecon.identify.posterior.mc_error import ChainErrors, Replicates

R_HAT_MAX = 1.01  # [-] convergence rule of docs/posterior.md (Vehtari et al. 2021)
ESS_MIN = 400  # [-] per free parameter, before calling a posterior converged


@dataclass(frozen=True)
class Convergence:
    burn_in: int
    ess: dict[str, float]  # bulk ESS per free parameter (post warm-up)
    r_hat: dict[str, float]
    mc_se_median: dict[str, float]

    @property
    def ess_min(self) -> float:
        return min(self.ess.values())

    @property
    def r_hat_max(self) -> float:
        return max(self.r_hat.values())

    @property
    def converged(self) -> bool:
        """docs/posterior.md: R-hat <= 1.01 and ESS >= 400 for every free parameter."""
        return self.r_hat_max <= R_HAT_MAX and self.ess_min >= ESS_MIN


@dataclass
class Posterior:
    """What a sampler found; ``summary.summarise`` turns it into posterior.json's content."""

    options: EmceeOptions | NestedOptions
    space: ParameterSpace
    prior: JointPrior
    uncertainty: Uncertainty
    chain: Chain | None  # emcee's; None for the nested sampler (identify.posterior.nested)
    convergence: Convergence | None
    start: InitialWalkers | None  # emcee's start; None for the nested sampler
    evaluations: int
    wall_s: float
    partial: bool
    draws: np.ndarray = field(default_factory=lambda: np.zeros((0, 13)))  # kept rows (N, 13)
    draw_blobs: np.ndarray = field(default_factory=lambda: np.zeros((0, BLOB_WIDTH)))
    thin: int = 1
    # the sampler's own diagnostics (posterior.json's "diagnostics"), made by the sampler
    sampler_record: dict[str, Any] | None = None
    # what the Monte Carlo error of each reported figure is measured from (mc_error.py)
    mc_errors: Replicates | ChainErrors | None = None
    # (N, items) each draw's predicted value of every evidence item (evidence_summary); None
    # without an evidence section
    evidence_predicted: np.ndarray | None = None
