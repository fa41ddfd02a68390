"""Quasi-random sampling of the feasible domain (paper Table 1, step 4).

Sobol' (LP-tau) points, scrambled and seeded, a power of two of them
(``scipy.stats.qmc.Sobol.random_base2``): the first 2^m points of a Sobol'
sequence are balanced, an arbitrary count is not.
"""

from __future__ import annotations

import numpy as np
from crashrecon.identify.space import ParameterSpace
from scipy.stats import qmc

# 2**24 rows of 13 float64 are 1.7 GB and days of simulation: beyond it a
# count is a typing error, and refusing it early beats a MemoryError later.
MAX_SAMPLES_LOG2 = 24


def check_sample_count(samples: int) -> int:
    """log2 of ``samples``; a ValueError unless it is a power of two in [2, 2**24]."""
    if samples < 2 or samples & (samples - 1):
        # Integer arithmetic: a count typed with 25 digits must not overflow a float.
        below = 1 << max(1, min(MAX_SAMPLES_LOG2, max(samples, 2).bit_length() - 1))
        nearest = below if below >= samples or 2 * below - samples > samples - below else 2 * below
        raise ValueError(
            f"the number of samples must be a power of two (Sobol' balance), got {samples}; "
            f"nearest: {min(nearest, 1 << MAX_SAMPLES_LOG2)}"
        )
    if samples.bit_length() - 1 > MAX_SAMPLES_LOG2:
        raise ValueError(f"the number of samples must be at most 2**{MAX_SAMPLES_LOG2}, "
                         f"got {samples}")
    return samples.bit_length() - 1


def sobol_samples(space: ParameterSpace, samples: int, seed: int) -> np.ndarray:
    """``samples`` parameter rows spread uniformly over the free parameters' box."""
    m = check_sample_count(samples)
    if space.dimension == 0:
        return space.from_unit(np.zeros((samples, 0)))
    sampler = qmc.Sobol(d=space.dimension, scramble=True, rng=np.random.default_rng(seed))
    return space.from_unit(sampler.random_base2(m))
