"""Which reading of the same evidence is more probable: posterior odds from log Z.

docs/compare.md.  Two scenarios that differ only in how the evidence is read (B's front
wheels locked or rolling, a sign lost from a printed pose) are two models of the same data.
The nested sampler's evidence Z = integral of L(theta) p(theta) d theta of each gives

    posterior odds = prior odds x Z_1 / Z_2          (the Bayes factor B_12 = Z_1 / Z_2)

and, over several models with prior probabilities pi_k, P(k | data) = pi_k Z_k / sum pi_j Z_j.
log Z carries a Monte Carlo error (dynesty's, over the merged runs); the errors of different
runs are independent, so the error of log B_12 is sqrt(s_1^2 + s_2^2), and that of
P(k | data) follows from its derivatives dP_k / d log Z_j = P_k (delta_kj - P_j).

A Bayes factor compares readings of the *same* data: ``data_difference`` says where two
scenarios' data differ (rest poses, the error model of the likelihood, an ``evidence:``
section), and the likelihood leaves out its normalising constant, which only cancels when
the error model is the same.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from crashrecon.sim.scenario import SIDES, Scenario
from scipy.special import logsumexp

# Jeffreys (1961, Appendix B) on B = Z_1 / Z_2 >= 1: the upper ends of its grades
JEFFREYS_GRADES = ((3.0, "barely worth mentioning"), (10.0, "substantial"), (30.0, "strong"),
                   (100.0, "very strong"), (math.inf, "decisive"))
POSE_TOLERANCE = 1e-9  # [m, rad] two measured rest poses closer than this are the same data


def posterior_probabilities(log_evidence: Sequence[float], log_evidence_error: Sequence[float],
                            prior: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """P(model | data) of each model and its Monte Carlo error, from log Z and its error.

    ``prior`` are prior probabilities (or odds, any positive weights: they are normalised).
    """
    log_z = np.asarray(log_evidence, dtype=float)
    err = np.asarray(log_evidence_error, dtype=float)
    weights = np.asarray(prior, dtype=float)
    log_post = np.log(weights / weights.sum()) + log_z
    p = np.exp(log_post - logsumexp(log_post))
    jacobian = p[:, None] * (np.eye(p.size) - p[None, :])  # dP_k / d log Z_j
    return p, np.sqrt((jacobian**2) @ (err**2))


def bayes_factors(names: Sequence[str], log_evidence: Sequence[float],
                  log_evidence_error: Sequence[float]) -> list[dict[str, Any]]:
    """Each pair (i < j): log B_ij = log Z_i - log Z_j, its error, B and Jeffreys' grade."""
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            log_b = float(log_evidence[i] - log_evidence[j])
            error = math.hypot(log_evidence_error[i], log_evidence_error[j])
            pairs.append({"numerator": names[i], "denominator": names[j],
                          "log_bayes_factor": log_b, "log_bayes_factor_error": error,
                          "bayes_factor": math.exp(log_b) if log_b < 700 else math.inf,
                          "favours": names[i] if log_b >= 0 else names[j],
                          "grade": jeffreys_grade(log_b)})
    return pairs


def jeffreys_grade(log_b: float) -> str:
    """Jeffreys' words for a Bayes factor, whichever way it points."""
    b = math.exp(min(abs(log_b), 700.0))
    return next(words for upper, words in JEFFREYS_GRADES if b < upper)


def data_difference(first: Scenario, other: Scenario) -> str | None:
    """Where ``other``'s data differ from ``first``'s, in words; None when they are the same.

    The data are what the likelihood compares the model with: the measured rest poses, the
    error model (its sd; the likelihood's constant depends on it) and any ``evidence:``
    section.  Everything else (vehicles, impact poses, bounds, priors, pre_impact) is the
    reading, which is what a comparison is for.
    """
    for side in SIDES:
        a, b = first.measured_rest[side], other.measured_rest[side]
        if max(abs(a.x - b.x), abs(a.y - b.y), abs(a.yaw - b.yaw)) > POSE_TOLERANCE:
            return (f"rest.{side} differs ({_pose(b)} against {_pose(a)} in {first.path})")
    ua, ub = first.uncertainty, other.uncertainty
    if ua is None or ub is None or (ua.position_sd, ua.yaw_sd) != (ub.position_sd, ub.yaw_sd):
        return (f"the error model (uncertainty:) differs ({_sd(ub)} against {_sd(ua)} in "
                f"{first.path}): the likelihoods are not on one scale")
    if first.document.get("evidence") != other.document.get("evidence"):
        return f"the evidence: section differs from {first.path}'s"
    return None


def _pose(pose) -> str:
    return f"x {pose.x:g} m, y {pose.y:g} m, yaw {math.degrees(pose.yaw):g} deg"


def _sd(uncertainty) -> str:
    if uncertainty is None:
        return "none"
    return (f"position_sd_m {uncertainty.position_sd:g}, yaw_sd_deg "
            f"{math.degrees(uncertainty.yaw_sd):g}")
