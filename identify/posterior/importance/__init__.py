"""``--sampler importance``: adaptive importance sampling with its own diagnostics.

``sampler`` (the rounds, the checks, the handover to the nested sampler), ``mixture``
(the Student-t mixture proposal) and ``psis`` (Pareto-smoothed weights and k-hat).
"""

from crashrecon.identify.posterior.importance.sampler import (
    IMPORTANCE_REVISION,
    ImportancePosterior,
    importance_sample,
    sample_importance,
)

__all__ = ["IMPORTANCE_REVISION", "ImportancePosterior", "importance_sample",
           "sample_importance"]
