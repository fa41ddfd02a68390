"""The posterior's budget and seed, light to import (the command line reads its defaults)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EmceeOptions:
    draws: int = 4000  # kept draws (draws.csv), thinned from the post-warm-up chain
    # 24 walkers, just above the 2 x 11 an ensemble needs: R-hat (walkers as chains) needs
    # every walker's own chain to be long, so fewer, longer walkers converge for less
    # (measured on JARI 1: docs/posterior.md, "Ensemble size")
    walkers: int = 24
    seed: int = 0
    workers: int = 1
    target_ess: float = 1000.0  # [-] bulk ESS every free parameter must reach
    max_steps: int = 12000  # budget of ensemble steps
    block: int = 200  # steps between convergence checks (and checkpoints)
    sobol_points: int = 4096  # the initial pass over the prior (a power of two)


@dataclass(frozen=True)
class NestedOptions:
    """``--sampler nested``: independent dynesty runs, merged (identify.posterior.nested).

    The defaults: 4 runs of 64 live points (256 in all, about the 250 of docs/samplers.md)
    per block, so R-hat has 4 chains to compare; blocks are added while R-hat or the ESS
    falls short, up to 16 runs.  Random walks of 100 steps, not dynesty's d + 20: a short
    walk does not make a new live point independent of its start in 11 dimensions, and the
    runs then disagree more than their weights say (measured on JARI 1: docs/samplers.md).
    """

    sampler: str = "dynesty"  # names these options in manifests, apart from emcee's
    draws: int = 4000  # kept draws (draws.csv), resampled with equal weights
    live_points: int = 64  # per run
    walks: int = 100  # steps of each random walk that makes a new live point
    runs: int = 4  # per block
    max_runs: int = 16
    seed: int = 0
    workers: int = 1
    target_ess: float = 1000.0  # [-] every free parameter, as for emcee


@dataclass(frozen=True)
class ImportanceOptions:
    """``--sampler importance``: adaptive importance sampling (identify.posterior.importance).

    ``repeats`` independent runs, each a scrambled Sobol' pass of ``start_points`` over the
    prior, then rounds of ``round_size`` proposals from a Student-t mixture of ``components``
    fitted to the weights so far (deterministic-mixture AMIS); a round of every repeat is one
    batch of the engine.  Rounds are added until the merged runs reach ``target_ess`` with
    Pareto k-hat <= 0.7 and R-hat <= 1.01 across the repeats, or the budget (``max_rounds``,
``max_evaluations``) is spent; then, unless
    ``handover`` is off, the nested sampler (``NestedOptions`` at its defaults) takes over.
    """

    sampler: str = "importance"  # names these options in manifests
    draws: int = 4000  # kept draws (draws.csv), resampled with equal weights
    repeats: int = 2  # independent runs, merged; R-hat and the Monte Carlo errors compare them
    start_points: int = 2048  # per repeat: the Sobol' pass over the prior (a power of two)
    round_size: int = 1000  # proposals per repeat and round (a quarter while annealing)
    max_rounds: int = 40
    # budget of simulated crashes (all repeats) before a handover: T-bone twin 0 reached ESS
    # 822 in 30,000 and its handover cost the nested sampler 196,000 more
    max_evaluations: int = 50000
    components: int = 3  # of the Student-t mixture
    seed: int = 0
    workers: int = 1  # threads of the batch kernel (the draws do not depend on it)
    target_ess: float = 1000.0  # [-] every free parameter, as for the other samplers
    handover: bool = True  # not converged: run the nested sampler instead, saying why
