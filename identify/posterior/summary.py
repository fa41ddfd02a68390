"""posterior.json's answer from the kept draws of any sampler.

Medians, central intervals, exceedance probabilities, the impact quantities,
the fit check (docs/posterior.md, "Fit check") and a check for separate
clusters; the sampler's own diagnostics are passed through as it made them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from crashrecon.identify.posterior.likelihood import ERROR_COLUMNS
from crashrecon.identify.posterior.result import Posterior
from crashrecon.identify.search.evidence import ADMISSIBLE_COST
from crashrecon.sim.case import quantities_of_rows
from crashrecon.sim.conditions import PARAMETER_NAMES, PARAMETER_UNITS
from crashrecon.sim.impact_quantities import PDOF_CONVENTION, clock_direction, scalar_columns
from crashrecon.sim.scenario import Scenario
from scipy.cluster.vq import kmeans2
from scipy.stats import chi2

INTERVALS = (0.50, 0.90, 0.95)
# two clusters whose centres lie this many pooled sd apart along the line joining them
# are separate modes (Ashman, Bird & Zepf 1994: D > 2 for a clean separation)
CLUSTER_SEPARATION = 2.0
MISFIT_P = 0.01  # [-] below it, the best fit's rest errors are not noise of the stated size
MIN_CLUSTER_SHARE = 0.05  # [-] a "cluster" of fewer draws is an outlier, not a mode


def summarise(posterior: Posterior, exceed: Mapping[str, float] | None = None) -> dict[str, Any]:
    """posterior.json's answer: parameters, exceedance, fit, clusters and diagnostics."""
    draws, conv = posterior.draws, posterior.convergence
    parameters: dict[str, dict] = {}
    for i, name in enumerate(PARAMETER_NAMES):
        if i not in posterior.space.free:
            parameters[name] = {"value": float(posterior.space.low[i]),
                                "unit": PARAMETER_UNITS[name]}
            continue
        x = draws[:, i]
        entry: dict[str, Any] = {"unit": PARAMETER_UNITS[name], "median": float(np.median(x)),
                                 "mean": float(np.mean(x)), "sd": float(np.std(x, ddof=1))}
        for level in INTERVALS:
            low, high = np.quantile(x, [(1 - level) / 2, (1 + level) / 2])
            entry[f"interval_{round(level * 100)}"] = [float(low), float(high)]
        entry["ess"] = conv.ess[name] if conv else None
        entry["r_hat"] = conv.r_hat[name] if conv else None
        entry["mc_se_median"] = conv.mc_se_median[name] if conv else None
        entry["mc_se"] = figure_errors(posterior, i)
        parameters[name] = entry
    return {
        "parameters": parameters,
        "exceedance": exceedance(posterior, exceed or {}),
        "exceedance_mc_se": exceedance_errors(posterior, exceed or {}),
        "fit": fit_check(posterior),
        "clusters": find_clusters(posterior),
        "diagnostics": posterior.sampler_record,
    }


def impact_summary(scenario: Scenario, posterior: Posterior) -> dict[str, Any]:
    """Median and 90 % interval of delta-V, PDOF, impulse, energy lost and EES over the draws.

    Undetermined quantities (per-vehicle EES without crush data) are None.
    PDOF is summarised on (-180, 180] (positive from the right), continuous
    through head-on; its median is also given as a clock direction.
    """
    columns = scalar_columns(quantities_of_rows(scenario, posterior.draws))
    summary: dict[str, Any] = {"pdof_convention": PDOF_CONVENTION + "; summarised as "
                               "pdof_signed in (-180, 180], positive from the right"}
    for name, values in columns.items():
        finite = values[np.isfinite(values)]
        if finite.size < max(1, values.size // 2):
            summary[name] = None
            continue
        low, median, high = np.quantile(finite, [0.05, 0.5, 0.95])
        summary[name] = {"median": float(median), "interval_90": [float(low), float(high)]}
    for side in ("A", "B"):
        entry = summary.get(f"pdof_signed_{side}_deg")
        if entry is not None:
            entry["median_clock"] = int(clock_direction(np.array([entry["median"] % 360.0]))[0])
    return summary


def representative_draw(posterior: Posterior) -> np.ndarray:
    """The kept draw of highest posterior density: one concrete case to replay and show."""
    log_p = posterior.prior.log_pdf(posterior.draws) + posterior.draw_blobs[:, 6]
    return posterior.draws[int(np.argmax(log_p))].copy()


def exceedance(posterior: Posterior, exceed: Mapping[str, float]) -> dict[str, float]:
    """P(name > value) for each question, from the kept draws."""
    column = {name: i for i, name in enumerate(PARAMETER_NAMES)}
    return {f"{name}>{value:g}": float(np.mean(posterior.draws[:, column[name]] > value))
            for name, value in exceed.items()}


def figure_errors(posterior: Posterior, column: int) -> dict[str, Any] | None:
    """The Monte Carlo error of the median and of each interval end (mc_error.py)."""
    if posterior.mc_errors is None:
        return None
    levels = [0.5, *[p for level in INTERVALS for p in ((1 - level) / 2, (1 + level) / 2)]]
    errors = [float(e) for e in posterior.mc_errors.quantile_errors(column, levels)]
    out: dict[str, Any] = {"median": errors[0]}
    for k, level in enumerate(INTERVALS):
        out[f"interval_{round(level * 100)}"] = errors[1 + 2 * k: 3 + 2 * k]
    return out


def exceedance_errors(posterior: Posterior, exceed: Mapping[str, float]) -> dict[str, float]:
    """The Monte Carlo error of each P(name > value) (mc_error.py); empty without a measure."""
    if posterior.mc_errors is None:
        return {}
    column = {name: i for i, name in enumerate(PARAMETER_NAMES)}
    return {f"{name}>{value:g}": posterior.mc_errors.exceedance_error(column[name], value)
            for name, value in exceed.items()}


def fit_check(posterior: Posterior) -> dict[str, Any]:
    """Posterior predictive rest errors and the plain verdict (docs/posterior.md, "Fit check")."""
    blobs = posterior.draw_blobs
    costs = blobs[:, 7]
    admissible = float(np.mean(costs <= ADMISSIBLE_COST)) if costs.size else 0.0
    misfit = not bool(np.any(costs <= ADMISSIBLE_COST))
    best = float(np.min(costs)) if costs.size else float("inf")
    noise = error_model_check(blobs[:, 6])
    if misfit and noise["consistent"]:
        message = (f"no posterior draw puts both vehicles within the admissible errors (best "
                   f"cost {best:.3g} > 1), but the best draw's errors are what the error model "
                   f"expects (chi-square {noise['chi2_best']:.3g} on 6, p = "
                   f"{noise['p_value']:.2g}): the allowance is exceeded by noise of the size "
                   "the uncertainty states, not shown to be a model failure")
    elif misfit:
        message = (f"no posterior draw puts both vehicles within the admissible errors (best "
                   f"cost {best:.3g} > 1), and the error model cannot explain the gap either "
                   f"(chi-square {noise['chi2_best']:.3g} on 6, p = {noise['p_value']:.2g}): "
                   "the data, the reading of the data or the model is wrong; the intervals "
                   "describe a model that does not fit")
    elif admissible < 0.5:
        message = (f"{100 * admissible:.0f} % of the draws reproduce both rest poses within the "
                   "admissible errors: the model fits, but only in part of the posterior")
    else:
        message = (f"{100 * admissible:.0f} % of the draws reproduce both rest poses within the "
                   "admissible errors: the model fits the evidence")
    quantiles = {column: [float(v) for v in np.quantile(blobs[:, k], [0.05, 0.5, 0.95])]
                 for k, column in enumerate(ERROR_COLUMNS)} if costs.size else {}
    return {"best_cost": best, "median_cost": float(np.median(costs)) if costs.size else None,
            "fraction_admissible": admissible, "misfit": misfit, "message": message,
            "error_model_check": noise, "rest_error_quantiles_5_50_95": quantiles}


def error_model_check(log_likelihood: np.ndarray) -> dict[str, Any]:
    """Could the error model alone explain the best fit's rest errors?

    At the true conditions -2 log L is a chi-square on the 6 normalised rest
    errors; the best of the draws fits at least about as well (11 unknowns
    adjust to the noise), so P(chi-square_6 > -2 max log L) over-states the p
    of a correct model: below ``MISFIT_P`` the gap is not noise.  ``misfit``
    (no draw within the admissible errors) fires on most correct models with
    the default sd (half the admissible errors: the cost of eq. 6 at the truth
    is above 1 in nearly every data set, docs/calibration.md); this test does not.
    """
    finite = log_likelihood[np.isfinite(log_likelihood)]
    if finite.size == 0:
        return {"chi2_best": None, "dof": 6, "p_value": None, "consistent": False}
    chi2_best = float(-2.0 * finite.max())
    p_value = float(chi2.sf(chi2_best, 6))
    return {"chi2_best": chi2_best, "dof": 6, "p_value": p_value,
            "consistent": p_value >= MISFIT_P}


def find_clusters(posterior: Posterior) -> dict[str, Any]:
    """Whether the draws fall into two separate groups (two ways to explain the crash).

    k-means (k = 2, seeded) on the standardised free parameters gives the line
    joining the two candidate groups; on the draws projected onto it, a
    two-component normal mixture is fitted by EM and Ashman's D of its
    components measures the separation.  (D of the raw k-means halves would
    be about 2.7 even for one normal cloud: a hard split always looks apart.)
    """
    free = posterior.space.free
    x = posterior.draws[:, free]
    if x.shape[0] < 50:
        return {"separate": False, "message": "too few draws to look for clusters"}
    sd = x.std(axis=0)
    z = (x - x.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
    centres, labels = kmeans2(z, 2, seed=np.random.default_rng([posterior.options.seed, 2]),
                              minit="++")
    axis = centres[1] - centres[0]
    if not np.any(axis):
        return {"separate": False, "separation": 0.0, "message": "the draws form one group"}
    along = z @ (axis / np.linalg.norm(axis))
    share, means, sds, member = _two_normal_mixture(along, labels == 1)
    separation = abs(means[1] - means[0]) / math.sqrt((sds[0] ** 2 + sds[1] ** 2) / 2)
    separate = bool(separation > CLUSTER_SEPARATION and min(share, 1 - share) >= MIN_CLUSTER_SHARE)
    column = {name: i for i, name in enumerate(PARAMETER_NAMES)}
    groups = [{"share": float(np.mean(member == k)),
               "median_V_A": float(np.median(posterior.draws[member == k, column["V_A"]])),
               "median_V_B": float(np.median(posterior.draws[member == k, column["V_B"]]))}
              for k in (0, 1) if np.any(member == k)]
    if separate:
        message = ("the draws fall into two separate clusters: " + "; ".join(
            f"{100 * g['share']:.0f} % around V_A {g['median_V_A']:.1f}, V_B "
            f"{g['median_V_B']:.1f} m/s" for g in groups) + ": the rest poses can be explained "
            "two ways")
    else:
        message = "the draws form one group (no separate clusters)"
    return {"separate": separate, "separation": float(separation), "groups": groups,
            "message": message}


def _two_normal_mixture(x: np.ndarray, start: np.ndarray,
                        iterations: int = 200) -> tuple[float, list, list, np.ndarray]:
    """EM for a two-component normal mixture of 1-D ``x``, started from the split ``start``.

    Returns the weight of component 1, both means and sds, and each point's component.
    """
    r = start.astype(float)
    for _ in range(iterations):
        w = np.clip(np.mean(r), 1e-6, 1 - 1e-6)
        m = [np.sum((1 - r) * x) / np.sum(1 - r), np.sum(r * x) / np.sum(r)]
        s = [math.sqrt(max(np.sum((1 - r) * (x - m[0]) ** 2) / np.sum(1 - r), 1e-12)),
             math.sqrt(max(np.sum(r * (x - m[1]) ** 2) / np.sum(r), 1e-12))]
        log0 = np.log(1 - w) - np.log(s[0]) - 0.5 * ((x - m[0]) / s[0]) ** 2
        log1 = np.log(w) - np.log(s[1]) - 0.5 * ((x - m[1]) / s[1]) ** 2
        r = np.exp(log1 - np.logaddexp(log0, log1))
        if np.sum(r) < 1.0 or np.sum(1 - r) < 1.0:  # one component took every point
            break
    return float(np.mean(r)), m, s, (r > 0.5).astype(int)
