"""Which sampler a posterior runs, and the options that belong to one sampler only.

``crashrecon posterior`` and ``crashrecon calibrate`` both offer the three samplers.
Each sampler's own options default to None on the command line, so that one given
to another sampler (``--walkers`` to the nested sampler, ``--live-points`` to
emcee, ``--repeats`` to either) is an error naming it rather than silently ignored;
once checked, the chosen sampler's own options get their defaults.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from crashrecon.tools.output import UsageError

SAMPLERS = ("nested", "emcee", "importance")
DEFAULT_SAMPLER = "nested"
SAMPLER_HELP = ("nested (default): independent dynesty runs, merged and checked against each "
                "other, with the evidence log Z (posterior.nested); emcee: an ensemble MCMC "
                "chain (posterior.emcee_sampler); importance: adaptive importance sampling, "
                "independent repeats merged, with Pareto k-hat, ESS, R-hat and log Z, handed "
                "to the nested sampler when not converged (posterior.importance)")


def add_sampler_argument(parser) -> None:
    parser.add_argument("--sampler", choices=SAMPLERS, default=DEFAULT_SAMPLER, help=SAMPLER_HELP)


def settle_sampler_options(args: argparse.Namespace,
                           own: Mapping[str, Mapping[str, tuple[str, Any]]]) -> None:
    """Refuse the other sampler's options; give the chosen sampler's their defaults.

    ``own[sampler]`` maps each option's flag to (its dest on ``args``, its default).
    """
    for sampler, options in own.items():
        if sampler == args.sampler:
            continue
        given = [flag for flag, (dest, _) in options.items() if getattr(args, dest) is not None]
        if given:
            raise UsageError(f"{', '.join(given)}: an option of --sampler {sampler}, not of "
                             f"--sampler {args.sampler}; add --sampler {sampler} or drop "
                             f"{'it' if len(given) == 1 else 'them'}")
        for dest, default in options.values():
            setattr(args, dest, default)
    for dest, default in own[args.sampler].values():
        if getattr(args, dest) is None:
            setattr(args, dest, default)
