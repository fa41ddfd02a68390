"""The convergence diagnostics (R-hat, bulk ESS, MC error of the median), by their old name.

They are arviz's, ported: ``identify.ported.diagnostics`` holds the code and its upstream
notice.  This module only re-exports them for the callers that still import this name
(``identify.posterior.importance``, ``tools/studies/nested_calibration.py``,
``tools/studies/sampler_comparison.py``); new code imports ``identify.ported.diagnostics``.
"""

from crashrecon.identify.ported.diagnostics import ess_bulk, mcse_median, rhat_rank

__all__ = ["ess_bulk", "mcse_median", "rhat_rank"]
