"""The posterior's budget and seed, light to import (the command line reads its defaults)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EmceeOptions:
    draws: int = 4000  # kept draws (draws.csv), thinned from the post-warm-up chain
    # 24 walkers, just above the 2 x 11 an ensemble needs: R-hat (walkers as chains) needs
    # every walker's own chain to be long, so fewer, longer walkers converge for less
    # (JARI 1: 24 walkers reach R-hat 1.011 at 8000 steps; 64 walkers were at 1.03 at 4000)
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
    falls short, up to 16 runs.  Random walks of 100 steps, not dynesty's d + 20: on JARI 1,
    8 runs of 64 live points reached R-hat 1.0064 across the runs with 100 steps and 1.0117
    with 31, and 16 runs with 31 steps were still at 1.028 (docs/samplers.md).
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
