"""The answer as a distribution: p(unknowns | evidence), sampled (docs/posterior.md).

``run.sample_posterior`` is the one entry point; the options it is given choose the
sampler (``NestedOptions``: dynesty's nested sampling, the default; ``EmceeOptions``:
emcee's ensemble).  Kept light: importing a sub-module does not load the samplers.
"""
