"""Code ported from other libraries, each module under its upstream licence notice.

nelder_mead   scipy's Nelder-Mead as a generator (SciPy, BSD-3-Clause)
truncnorm     scipy's truncated-normal quantiles for fixed columns (SciPy, BSD-3-Clause)
batched_walk  dynesty's random walk for a queue of walks at once (dynesty, MIT)
diagnostics   arviz's rank-normalised R-hat, bulk ESS and MC error of the median
              (ArviZ, Apache-2.0)

README.md in this folder says, for each, what was ported from which version, why (what it
saves, measured) and how it is tested against the library; the LICENSE-* files hold the
upstream licences.  The rest of crashrecon is under the repository's LICENSE.
"""
