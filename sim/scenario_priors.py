"""The statistical part of a scenario: ``priors:`` and ``uncertainty:`` (docs/posterior.md).

Only the *reading* lives here, like the rest of the format: what a prior or an
error model *does* (densities, sampling) is ``identify.posterior.priors`` and
``identify.posterior``.  Both keys are optional:

* ``priors:`` maps parameter names to ``uniform`` (the default: flat on the
  parameter's bounds) or ``{normal: [mean, sd]}``, a normal truncated to the
  bounds.  A prior on a fixed parameter is ignored with a warning.
* ``uncertainty:`` gives the sd of the rest-pose errors of the likelihood,
  ``position_sd_m`` (on x and on y) and ``yaw_sd_deg``.  Default: half the
  admissible errors, so that "within the admissible errors" is about "within
  two sd" (docs/posterior.md, "The statistical model").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario_reader import Reader
from scipy.special import ndtr

PRIOR_KINDS = ("uniform", "normal")
DEFAULT_SD_SHARE = 0.5  # [-] default sd as a share of the admissible error
# a truncated normal that keeps less than this share of its mass inside the bounds says
# "the parameter lies outside its bounds": a contradiction, not a prior
MIN_MASS_INSIDE = 1e-6


@dataclass(frozen=True)
class PriorSpec:
    """One parameter's prior, in the parameter's named units (degrees where named)."""

    kind: str  # "uniform" or "normal"
    mean: float | None = None  # normal only
    sd: float | None = None  # normal only, > 0

    def to_dict(self) -> dict:
        if self.kind == "uniform":
            return {"kind": "uniform"}
        return {"kind": "normal", "mean": self.mean, "sd": self.sd}


@dataclass(frozen=True)
class Uncertainty:
    """Error model of the measured rest poses: independent normal errors."""

    position_sd: float  # [m] sd of the x error and of the y error
    yaw_sd: float  # [rad] sd of the (wrapped) yaw error
    source: str  # "scenario" or "default (half the admissible errors)"

    def to_dict(self) -> dict:
        return {"position_sd_m": self.position_sd, "yaw_sd_deg": math.degrees(self.yaw_sd),
                "source": self.source}


def default_uncertainty(admissible_position: float, admissible_yaw: float) -> Uncertainty:
    return Uncertainty(DEFAULT_SD_SHARE * admissible_position, DEFAULT_SD_SHARE * admissible_yaw,
                       "default (half the admissible errors)")


def read_priors(r: Reader, node: dict | None,
                bounds: dict[str, tuple[float, float]] | None) -> dict[str, PriorSpec]:
    """Every parameter's prior (uniform where not given); problems recorded in ``r``."""
    priors = {name: PriorSpec("uniform") for name in PARAMETER_NAMES}
    if node is None:
        return priors
    r.known_keys(node, "priors", (*PARAMETER_NAMES, "notes"), "parameter")
    for name, value in node.items():
        if name not in PARAMETER_NAMES:
            continue
        key = f"priors.{name}"
        spec = _prior(r, value, key)
        if spec is None:
            continue
        if bounds is not None and name in bounds:
            low, high = bounds[name]
            if low == high:
                r.warn(key, value, f"ignored: parameters.{name} is fixed at {low}")
                continue
            if spec.kind == "normal" and not _enough_mass(spec, low, high):
                r.fail(key, value, f"keeps almost none of its mass inside the bounds "
                       f"parameters.{name} = [{low}, {high}]: move the mean or widen the "
                       "bounds")
                continue
        priors[name] = spec
    return priors


def _prior(r: Reader, value, key: str) -> PriorSpec | None:
    if value == "uniform":
        return PriorSpec("uniform")
    if isinstance(value, dict):
        r.known_keys(value, key, ("uniform", "normal", "notes"), "prior kind")
        kinds = [k for k in value if k in PRIOR_KINDS]
        if len(kinds) != 1:
            r.fail(key, value, "expected exactly one of uniform, {normal: [mean, sd]}")
            return None
        if kinds[0] == "uniform":
            if value["uniform"] not in (None, True):
                r.fail(f"{key}.uniform", value["uniform"], "takes no value: the uniform prior "
                       "lies on the parameter's bounds")
                return None
            return PriorSpec("uniform")
        pair = value["normal"]
        if not isinstance(pair, list) or len(pair) != 2:
            r.fail(f"{key}.normal", pair, "expected [mean, sd]")
            return None
        mean = r.check_number(pair[0], f"{key}.normal[0]")
        sd = r.check_number(pair[1], f"{key}.normal[1]", positive=True)
        if mean is None or sd is None:
            return None
        return PriorSpec("normal", mean, sd)
    r.fail(key, value, "expected uniform or {normal: [mean, sd]}")
    return None


def _enough_mass(spec: PriorSpec, low: float, high: float) -> bool:
    assert spec.mean is not None and spec.sd is not None  # a normal spec always has both
    mass = ndtr((high - spec.mean) / spec.sd) - ndtr((low - spec.mean) / spec.sd)
    return bool(mass >= MIN_MASS_INSIDE)


def read_uncertainty(r: Reader, node: dict | None, admissible_position: float | None,
                     admissible_yaw_deg: float | None) -> Uncertainty | None:
    """The error model as given, else half the admissible errors; None if unreadable."""
    if admissible_position is None or admissible_yaw_deg is None:
        return None
    default = default_uncertainty(admissible_position, math.radians(admissible_yaw_deg))
    if node is None:
        return default
    r.known_keys(node, "uncertainty", ("position_sd_m", "yaw_sd_deg", "notes"))
    position = r.number(node, "position_sd_m", "uncertainty.position_sd_m", optional=True,
                        default=default.position_sd, positive=True, high=1000.0)
    yaw_deg = r.number(node, "yaw_sd_deg", "uncertainty.yaw_sd_deg", optional=True,
                       default=math.degrees(default.yaw_sd), positive=True,
                       high=180.0)
    if position is None or yaw_deg is None:
        return None
    return Uncertainty(position, math.radians(yaw_deg), "scenario")
