"""Quasi-random sampling of the feasible domain (paper Table 1, step 4).

Sobol' (LP-tau) points, scrambled and seeded, a power of two of them
(``scipy.stats.qmc.Sobol.random_base2``): the first 2^m points of a Sobol'
sequence are balanced, an arbitrary count is not.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from identify.space import ParameterSpace


def check_sample_count(samples: int) -> int:
    """log2 of ``samples``; a ValueError unless it is a power of two >= 2."""
    if samples < 2 or samples & (samples - 1):
        raise ValueError(
            f"the number of samples must be a power of two (Sobol' balance), got {samples}; "
            f"nearest: {1 << max(1, round(np.log2(max(samples, 2))))}"
        )
    return samples.bit_length() - 1


def sobol_samples(space: ParameterSpace, samples: int, seed: int) -> np.ndarray:
    """``samples`` parameter rows spread uniformly over the free parameters' box."""
    m = check_sample_count(samples)
    if space.dimension == 0:
        return space.from_unit(np.zeros((samples, 0)))
    sampler = qmc.Sobol(d=space.dimension, scramble=True, rng=np.random.default_rng(seed))
    return space.from_unit(sampler.random_base2(m))
