# Ported from SciPy 1.17.1 (https://scipy.org): scipy/stats/_continuous_distns.py,
# truncnorm_gen._ppf and _log_gauss_mass.  Changed by the crashrecon authors: the terms that
# depend only on the distribution's parameters are computed once, for fixed columns; the
# arithmetic of each quantile is scipy's.  identify/ported/README.md says what was ported and
# how it is tested against SciPy.
#
# scipy/stats/_continuous_distns.py names its authors: Travis Oliphant 2002-2011 with
# contributions from SciPy Developers 2004-2011.
#
# Copyright (c) 2001-2002 Enthought, Inc. 2003, SciPy Developers.
# All rights reserved.
#
# Redistribution and use in source and binary forms, with or without
# modification, are permitted provided that the following conditions
# are met:
#
# 1. Redistributions of source code must retain the above copyright
#    notice, this list of conditions and the following disclaimer.
#
# 2. Redistributions in binary form must reproduce the above
#    copyright notice, this list of conditions and the following
#    disclaimer in the documentation and/or other materials provided
#    with the distribution.
#
# 3. Neither the name of the copyright holder nor the names of its
#    contributors may be used to endorse or promote products derived
#    from this software without specific prior written permission.
#
# THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS
# "AS IS" AND ANY EXPRESS OR IMPLIED WARRANTIES, INCLUDING, BUT NOT
# LIMITED TO, THE IMPLIED WARRANTIES OF MERCHANTABILITY AND FITNESS FOR
# A PARTICULAR PURPOSE ARE DISCLAIMED. IN NO EVENT SHALL THE COPYRIGHT
# OWNER OR CONTRIBUTORS BE LIABLE FOR ANY DIRECT, INDIRECT, INCIDENTAL,
# SPECIAL, EXEMPLARY, OR CONSEQUENTIAL DAMAGES (INCLUDING, BUT NOT
# LIMITED TO, PROCUREMENT OF SUBSTITUTE GOODS OR SERVICES; LOSS OF USE,
# DATA, OR PROFITS; OR BUSINESS INTERRUPTION) HOWEVER CAUSED AND ON ANY
# THEORY OF LIABILITY, WHETHER IN CONTRACT, STRICT LIABILITY, OR TORT
# (INCLUDING NEGLIGENCE OR OTHERWISE) ARISING IN ANY WAY OUT OF THE USE
# OF THIS SOFTWARE, EVEN IF ADVISED OF THE POSSIBILITY OF SUCH DAMAGE.

"""scipy's ``truncnorm.ppf`` for fixed columns of (a, b, loc, scale), bit for bit, cheaper.

A nested sampler maps every round of proposals through the prior's quantiles, and
scipy's ``truncnorm.ppf`` recomputes, on every call, what depends only on the
distribution (its argument checks, the Gaussian mass inside the bounds of every
element).  ``TruncatedNormalColumns`` computes that once per set of priors and then
does, for each quantile strictly inside (0, 1), the arithmetic of scipy 1.17's
``truncnorm_gen._ppf``; any other quantile goes to scipy itself.
``log_gauss_mass`` is scipy's ``_log_gauss_mass``, written out here with scipy's public
functions so that nothing private of scipy is imported.  ``tests/test_ported.py`` and
``tests/test_posterior.py`` check both against scipy bit for bit.
"""

from __future__ import annotations

import numpy as np
from scipy.special import log1p, log_ndtr, logsumexp, ndtr, ndtri_exp
from scipy.stats import truncnorm


def log_gauss_mass(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """log of the standard normal's mass in [a, b], elementwise (scipy's ``_log_gauss_mass``).

    The right tail is computed as the mirrored left tail, where it is accurate; an interval
    across 0 as one minus both tails.
    """
    a, b = np.broadcast_arrays(a, b)
    case_left = b <= 0
    case_right = a > 0
    case_central = ~(case_left | case_right)

    def mass_case_left(a, b):
        # log(Phi(b) - Phi(a)): the difference as a sum with -exp(x) = exp(x + pi i)
        return logsumexp([log_ndtr(b), log_ndtr(a) + np.pi * 1j], axis=0)

    def mass_case_right(a, b):
        return mass_case_left(-b, -a)

    def mass_case_central(a, b):
        return log1p(-ndtr(a) - ndtr(-b))

    out = np.full_like(a, fill_value=np.nan, dtype=np.complex128)
    if a[case_left].size:
        out[case_left] = mass_case_left(a[case_left], b[case_left])
    if a[case_right].size:
        out[case_right] = mass_case_right(a[case_right], b[case_right])
    if a[case_central].size:
        out[case_central] = mass_case_central(a[case_central], b[case_central])
    return np.real(out)


class TruncatedNormalColumns:
    """scipy's ``truncnorm.ppf`` for fixed columns of (a, b, loc, scale), bit for bit, cheaper."""

    def __init__(self, a: np.ndarray, b: np.ndarray, loc: np.ndarray, scale: np.ndarray) -> None:
        self.a, self.b, self.loc, self.scale = a, b, loc, scale
        self.left = a < 0  # scipy's case_left: work in the left tail; else mirror to it
        self.log_mass = log_gauss_mass(a, b)
        self.log_tail = np.where(self.left, log_ndtr(a), log_ndtr(-b))

    def ppf(self, q: np.ndarray) -> np.ndarray:
        """The quantiles ``q`` (n, columns) of each column's truncated normal."""
        q = np.asarray(q, dtype=float)
        if not np.all((q > 0) & (q < 1)):
            return truncnorm.ppf(q, self.a, self.b, loc=self.loc, scale=self.scale)
        log_q = np.where(self.left, np.log(q), np.log1p(-q))
        tail = np.broadcast_to(self.log_tail, log_q.shape)
        log_phi = logsumexp([tail, log_q + self.log_mass], axis=0)  # scipy's _log_sum
        z = np.where(self.left, ndtri_exp(log_phi), -ndtri_exp(log_phi))
        return z * self.scale + self.loc
