# Ported from SciPy 1.17.1 (https://scipy.org): scipy/optimize/_optimize.py,
# _minimize_neldermead.  Changed by the crashrecon authors: the objective is not called but
# yielded to (a generator), and only the options identify.search.refine passes are kept.
# identify/ported/README.md says what was ported and how it is tested against SciPy.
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
#
# scipy/optimize/_optimize.py also carries this notice:
#
# ******NOTICE***************
# optimize.py module by Travis E. Oliphant
#
# You may copy and use this module as you see fit with no
# guarantee implied provided you keep this notice in all copies.
# *****END NOTICE************

"""scipy's Nelder-Mead as a generator: it yields each point to evaluate and is sent its value.

``scipy.optimize.minimize(method="Nelder-Mead")`` calls the objective itself, one
point at a time, so searches run side by side would need a thread each and a thread
hand-off per point.  As a generator, a search is advanced by whoever holds it:
``identify.search.refine`` advances every search by one point per round and evaluates
the round in one batch call, in one thread.

``nelder_mead`` mirrors ``scipy.optimize._optimize._minimize_neldermead`` (scipy
1.17) line for line, for the options ``identify.search.refine`` uses (an initial simplex,
bounds, ``maxfev``, ``xatol``, ``fatol``, ``adaptive``), so it asks for the same
points in the same order and ends with the same ``nit`` and message;
``tests/test_nelder_mead.py`` checks it against scipy bit for bit.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass

import numpy as np

# scipy.optimize's messages (_status_message), so a result reads as it did with scipy
MAXFEV_MESSAGE = "Maximum number of function evaluations has been exceeded."
SUCCESS_MESSAGE = "Optimization terminated successfully."


@dataclass(frozen=True)
class SearchEnd:
    """How a search ended: scipy's ``nit`` and ``message``."""

    nit: int
    message: str


class _OutOfEvaluations(Exception):
    """scipy's _MaxFuncCallError: the next evaluation would exceed ``maxfev``."""


def nelder_mead(
    initial_simplex: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    maxfev: int,
    xatol: float = 1e-4,
    fatol: float = 1e-4,
    adaptive: bool = False,
) -> Generator[np.ndarray, float, SearchEnd]:
    """Minimise from ``initial_simplex`` ((N + 1, N), vertex 0 the start) inside the bounds.

    Yields a copy of each point to evaluate; ``send`` it the point's value.  The
    generator's return value (``StopIteration.value``) is the ``SearchEnd``.
    """
    sim = np.asarray(np.atleast_2d(initial_simplex), dtype=float).copy()
    n = sim.shape[1]
    if adaptive:
        dim = float(n)
        rho, chi, psi, sigma = 1, 1 + 2 / dim, 0.75 - 1 / (2 * dim), 1 - 1 / dim
    else:
        rho, chi, psi, sigma = 1, 2, 0.5, 0.5
    # scipy reflects vertices beyond the upper bound into the box, then clips
    sim = np.clip(np.where(sim > upper, 2 * upper - sim, sim), lower, upper)
    fsim = np.full((n + 1,), np.inf, dtype=float)
    calls = 0

    def evaluate(x: np.ndarray) -> Generator[np.ndarray, float, float]:
        nonlocal calls
        if calls >= maxfev:
            raise _OutOfEvaluations
        calls += 1
        return (yield np.copy(x))

    try:
        for k in range(n + 1):
            fsim[k] = yield from evaluate(sim[k])
    except _OutOfEvaluations:
        pass
    finally:
        ind = np.argsort(fsim)
        sim = np.take(sim, ind, 0)
        fsim = np.take(fsim, ind, 0)
    ind = np.argsort(fsim)
    fsim = np.take(fsim, ind, 0)
    sim = np.take(sim, ind, 0)

    iterations = 1
    while calls < maxfev:
        try:
            if (np.max(np.ravel(np.abs(sim[1:] - sim[0]))) <= xatol
                    and np.max(np.abs(fsim[0] - fsim[1:])) <= fatol):
                break
            xbar = np.add.reduce(sim[:-1], 0) / n
            xr = np.clip((1 + rho) * xbar - rho * sim[-1], lower, upper)
            fxr = yield from evaluate(xr)
            shrink = False
            if fxr < fsim[0]:
                xe = np.clip((1 + rho * chi) * xbar - rho * chi * sim[-1], lower, upper)
                fxe = yield from evaluate(xe)
                if fxe < fxr:
                    sim[-1], fsim[-1] = xe, fxe
                else:
                    sim[-1], fsim[-1] = xr, fxr
            elif fxr < fsim[-2]:
                sim[-1], fsim[-1] = xr, fxr
            elif fxr < fsim[-1]:  # outside contraction
                xc = np.clip((1 + psi * rho) * xbar - psi * rho * sim[-1], lower, upper)
                fxc = yield from evaluate(xc)
                if fxc <= fxr:
                    sim[-1], fsim[-1] = xc, fxc
                else:
                    shrink = True
            else:  # inside contraction
                xcc = np.clip((1 - psi) * xbar + psi * sim[-1], lower, upper)
                fxcc = yield from evaluate(xcc)
                if fxcc < fsim[-1]:
                    sim[-1], fsim[-1] = xcc, fxcc
                else:
                    shrink = True
            if shrink:
                for j in range(1, n + 1):
                    sim[j] = np.clip(sim[0] + sigma * (sim[j] - sim[0]), lower, upper)
                    fsim[j] = yield from evaluate(sim[j])
            iterations += 1
        except _OutOfEvaluations:
            pass
        ind = np.argsort(fsim)
        sim = np.take(sim, ind, 0)
        fsim = np.take(fsim, ind, 0)
    return SearchEnd(nit=iterations, message=MAXFEV_MESSAGE if calls >= maxfev
                     else SUCCESS_MESSAGE)
