# Ported from ArviZ 0.23.4 (https://github.com/arviz-devs/arviz), by the ArviZ developers:
# arviz/stats/diagnostics.py (_rhat_rank, _ess_bulk, _mcse_median, _mcse_quantile, _mcse_mean
# and the helpers they call)
# and arviz/stats/stats_utils.py (autocov).  Changed by the crashrecon authors: one parameter's
# (chains, draws) numpy array in and a float out, no xarray, no relative ESS, and R-hat inf
# (not nan) when every chain is constant; the arithmetic is arviz's.  identify/ported/README.md
# says what was ported and how it is tested against ArviZ.
#
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file
# except in compliance with the License.  You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# (a copy is identify/ported/LICENSE-arviz.txt).  Unless required by applicable law or agreed
# to in writing, software distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.  See the License
# for the specific language governing permissions and limitations under the License.

"""Convergence diagnostics of a Markov chain sample, as arviz computes them.

Rank-normalised split R-hat, bulk effective sample size and the Monte Carlo
standard error of the median, after Vehtari, Gelman, Simpson, Carpenter and
Buerkner (2021), "Rank-normalization, folding, and localization: an improved
R-hat for assessing convergence of MCMC", Bayesian Analysis 16(2).

These follow arviz 0.23 (``arviz.rhat(method="rank")``, ``arviz.ess(method=
"bulk")``, ``arviz.mcse(method="median")``) step for step, and
``tests/test_diagnostics.py`` holds them equal to arviz on random chains.
They are written out, not imported: arviz is a dependency of the tests only, and
importing it loads xarray and pandas, seconds that every posterior command would pay
(measured in identify/ported/README.md).

Every function takes one parameter's draws as an array (chains, draws); an
ensemble sampler's walkers are the chains.
"""

from __future__ import annotations

import numpy as np
from scipy import stats
from scipy.fft import next_fast_len


def _split_chains(ary: np.ndarray) -> np.ndarray:
    """Each chain cut in two halves, stacked as twice the chains (split R-hat)."""
    half = ary.shape[1] // 2
    return np.vstack((ary[:, :half], ary[:, -half:]))


def _z_scale(ary: np.ndarray) -> np.ndarray:
    """Rank-normalisation: ranks over all chains, Blom's offset 3/8, normal quantiles."""
    rank = stats.rankdata(ary, method="average").reshape(ary.shape)
    return stats.norm.ppf((rank - 0.375) / (ary.size - 0.75 + 1.0))


def _rhat(ary: np.ndarray) -> float:
    """Gelman-Rubin potential scale reduction of (chains, draws)."""
    n = ary.shape[1]
    between = n * np.var(np.mean(ary, axis=1), ddof=1)
    within = np.mean(np.var(ary, axis=1, ddof=1))
    if not within > 0:
        # every chain constant (an equal-weight resample of a handful of importance draws):
        # nothing says the chains agree, so not converged (arviz: nan, with a warning)
        return float("inf")
    return float(np.sqrt((between / within + n - 1) / n))


def rhat_rank(ary: np.ndarray) -> float:
    """Rank-normalised split R-hat: the larger of the bulk and the folded (tail) values."""
    ary = np.asarray(ary, float)
    if ary.shape[0] < 2 or ary.shape[1] < 4 or np.isnan(ary).any():
        return float("nan")
    split = _split_chains(ary)
    bulk = _rhat(_z_scale(split))
    tail = _rhat(_z_scale(np.abs(split - np.median(split))))
    return max(bulk, tail)


def _autocov(ary: np.ndarray) -> np.ndarray:
    """Autocovariance of every chain at every lag, by FFT."""
    n = ary.shape[1]
    m = next_fast_len(2 * n)
    centred = ary - ary.mean(axis=1, keepdims=True)
    spectrum = np.fft.rfft(centred, n=m, axis=1)
    spectrum *= np.conjugate(spectrum)
    return np.fft.irfft(spectrum, n=m, axis=1)[:, :n] / n


def _ess(ary: np.ndarray) -> float:
    """Effective sample size of (chains, draws): Geyer's initial monotone sequence."""
    ary = np.asarray(ary, float)
    if np.max(ary) - np.min(ary) < np.finfo(float).resolution:
        return float(ary.size)
    n_chain, n_draw = ary.shape
    acov = _autocov(ary)
    mean_var = np.mean(acov[:, 0]) * n_draw / (n_draw - 1.0)
    var_plus = mean_var * (n_draw - 1.0) / n_draw
    if n_chain > 1:
        var_plus += np.var(ary.mean(axis=1), ddof=1)
    rho = np.zeros(n_draw)
    rho_even, rho_odd = 1.0, 1.0 - (mean_var - np.mean(acov[:, 1])) / var_plus
    rho[0], rho[1] = rho_even, rho_odd
    t = 1  # Geyer's initial positive sequence
    while t < n_draw - 3 and rho_even + rho_odd > 0.0:
        rho_even = 1.0 - (mean_var - np.mean(acov[:, t + 1])) / var_plus
        rho_odd = 1.0 - (mean_var - np.mean(acov[:, t + 2])) / var_plus
        if rho_even + rho_odd >= 0:
            rho[t + 1], rho[t + 2] = rho_even, rho_odd
        t += 2
    max_t = t - 2
    if rho_even > 0:
        rho[max_t + 1] = rho_even
    t = 1  # Geyer's initial monotone sequence
    while t <= max_t - 2:
        if rho[t + 1] + rho[t + 2] > rho[t - 1] + rho[t]:
            rho[t + 1] = rho[t + 2] = (rho[t - 1] + rho[t]) / 2.0
        t += 2
    size = n_chain * n_draw
    tau = -1.0 + 2.0 * np.sum(rho[: max_t + 1]) + np.sum(rho[max_t + 1 : max_t + 2])
    tau = max(tau, 1.0 / np.log10(size))
    return float("nan") if np.isnan(rho).any() else float(size / tau)


def ess_bulk(ary: np.ndarray) -> float:
    """Bulk effective sample size: ESS of the rank-normalised split chains."""
    ary = np.asarray(ary, float)
    if ary.shape[1] < 4 or np.isnan(ary).any():
        return float("nan")
    return _ess(_z_scale(_split_chains(ary)))


def mcse_median(ary: np.ndarray) -> float:
    """Monte Carlo standard error of the median (arviz's ``_mcse_median``)."""
    return mcse_quantile(ary, 0.5)


def mcse_quantile(ary: np.ndarray, prob: float) -> float:
    """Monte Carlo standard error of the ``prob`` quantile (from the ESS of x <= quantile)."""
    ary = np.asarray(ary, float)
    if ary.shape[1] < 4 or np.isnan(ary).any():
        return float("nan")
    if np.max(ary) - np.min(ary) < np.finfo(float).resolution:
        return 0.0
    quantile = np.quantile(ary, prob)
    ess = _ess(_split_chains((ary <= quantile).astype(float)))
    with np.errstate(invalid="ignore"):
        ppf = stats.beta.ppf([0.1586553, 0.8413447], ess * prob + 1, ess * (1 - prob) + 1)
    ordered = np.sort(ary.ravel())
    size = ordered.size
    where = ppf * size - 1
    low = ordered[int(np.floor(np.nanmax((where[0], 0))))]
    high = ordered[int(np.ceil(np.nanmin((where[1], size - 1))))]
    return float((high - low) / 2)


def mcse_mean(ary: np.ndarray) -> float:
    """Monte Carlo standard error of the mean: sd / sqrt(ESS of the split chains)."""
    ary = np.asarray(ary, float)
    if ary.shape[1] < 4 or np.isnan(ary).any():
        return float("nan")
    if np.max(ary) - np.min(ary) < np.finfo(float).resolution:
        return 0.0
    return float(np.std(ary, ddof=1) / np.sqrt(_ess(_split_chains(ary))))
