"""Before the impact, per posterior draw: speed at braking onset and the test at the limit.

docs/pre_impact.md.  For each kept draw of the posterior, the pre-impact quantities of a
vehicle (braking distance d, drag factor mu, reaction time t_r: the scenario's
``pre_impact:`` section, ``sim.scenario_pre_impact``) are drawn from their priors: nothing in
the rest poses informs them, so their posterior is their prior, paired with the draw's speed
at impact V.  Then (Fricke & Baker, Traffic Accident Reconstruction; Davis 2003):

* speed at braking onset ``V0 = sqrt(V^2 + 2 mu g d)``;
* perception distance ``D = V0 t_r + d``: how far before O the driver perceived;
* stopping distance at the limit ``S = v_L t_r + v_L^2 / (2 mu g)``, from the same point
  with the same t_r and mu;
* ``avoidable`` when ``S < D``: at the limit the car would have stopped before O.

Each posterior point carries its own pre-impact draws, seeded from the posterior's seed, the
vehicle and the point itself (``row_uniforms``), so they depend on neither the sampler's
workers nor on anything else in the run, and their Monte Carlo errors come from the
sampler's own replicates (``approach_errors``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from crashrecon.identify.posterior.mc_error import Replicates
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import SIDES, Scenario
from crashrecon.sim.scenario_pre_impact import KMH, QuantitySpec, VehiclePreImpact
from scipy.special import ndtr, ndtri

G = 9.81  # [m/s2] as everywhere in the model (docs/model.md)
INTERVALS = (0.50, 0.90, 0.95)
# the pre-impact draws' own stream: "pre_" in ASCII, apart from every other stream of a run
PRE_IMPACT_STREAM = 0x7072655F
MEDIAN_MC_FACTOR = 1.25  # [-] MC error of a median ~ 1.25 sd / sqrt(ESS) (docs/posterior.md)


def speed_at_braking_onset(speed_at_impact, drag_factor, braking_distance, g: float = G):
    """[m/s] V0 = sqrt(V^2 + 2 mu g d): constant deceleration mu g over d (Fricke & Baker)."""
    return np.sqrt(np.square(speed_at_impact) + 2.0 * drag_factor * g * braking_distance)


def perception_distance(speed_at_onset, reaction_time, braking_distance):
    """[m] D = V0 t_r + d: the distance before O at which the driver perceived the danger."""
    return speed_at_onset * reaction_time + braking_distance


def stopping_distance(speed, reaction_time, drag_factor, g: float = G):
    """[m] S = v t_r + v^2 / (2 mu g): reaction at constant speed, then braking to a stop."""
    return speed * reaction_time + np.square(speed) / (2.0 * drag_factor * g)


@dataclass(frozen=True)
class VehicleApproach:
    """One vehicle's pre-impact draws, one per kept posterior draw (SI units)."""

    side: str
    spec: VehiclePreImpact
    braking_distance: np.ndarray  # [m] d
    drag_factor: np.ndarray  # [-] mu
    reaction_time: np.ndarray  # [s] t_r
    speed_at_impact: np.ndarray  # [m/s] V, the posterior draw's V_A or V_B
    speed_at_onset: np.ndarray  # [m/s] V0
    perception_distance: np.ndarray  # [m] D
    stopping_distance_at_limit: np.ndarray  # [m] S

    @property
    def avoidable(self) -> np.ndarray:
        return self.stopping_distance_at_limit < self.perception_distance

    @property
    def speeding(self) -> np.ndarray:
        return self.speed_at_onset > self.spec.speed_limit

    def columns(self) -> dict[str, np.ndarray]:
        """draws.csv's columns of this vehicle, in their fixed order and names."""
        s = self.side
        return {f"braking_distance_{s}_m": self.braking_distance,
                f"drag_factor_{s}": self.drag_factor,
                f"reaction_time_{s}_s": self.reaction_time,
                f"V0_{s}": self.speed_at_onset,
                f"perception_distance_{s}_m": self.perception_distance,
                f"avoidable_{s}": self.avoidable.astype(int)}


def vehicle_column_names(side: str) -> tuple[str, ...]:
    """A vehicle's draws.csv columns, in ``VehicleApproach.columns``'s order."""
    return (f"braking_distance_{side}_m", f"drag_factor_{side}", f"reaction_time_{side}_s",
            f"V0_{side}", f"perception_distance_{side}_m", f"avoidable_{side}")


def column_names(scenario: Scenario) -> list[str]:
    """The draws.csv columns (and --exceed names) the scenario's pre_impact section gives."""
    return [name for side in SIDES if side in scenario.pre_impact
            for name in vehicle_column_names(side)]


def approach_draws(scenario: Scenario, draws: np.ndarray,
                   seed: int) -> dict[str, VehicleApproach]:
    """Each pre_impact vehicle's draws for the kept posterior ``draws`` (N, 13)."""
    return {side: vehicle_approach(side, spec, draws, row_uniforms(draws, seed, k))
            for k, side in enumerate(SIDES)
            if (spec := scenario.pre_impact.get(side)) is not None}


def row_uniforms(rows: np.ndarray, seed: int, vehicle: int, count: int = 3) -> np.ndarray:
    """(N, count) uniforms in (0, 1): each row's from the seed, the vehicle and the row itself.

    A posterior point carries its own d, mu and t_r: the same row, wherever it appears (a
    kept draw, twice in a resample, in a nested run and in the runs merged), gets the same
    draws.  So the kept draws' pre-impact figures are a resample of the sampler's points as
    their parameters are, and their Monte Carlo errors come from the sampler's replicates
    as the parameters' do (``approach_errors``).  numpy's SeedSequence hashes the row's 64-bit
    words (its algorithm is fixed by numpy's stream-compatibility policy, NEP 19); the rows
    are bit for bit the same on every machine (docs/reproducibility.md), so are the draws.
    """
    bits = np.ascontiguousarray(rows, dtype=np.float64).view(np.uint64)
    unique, inverse = np.unique(bits, axis=0, return_inverse=True)
    states = np.array([np.random.SeedSequence([seed, PRE_IMPACT_STREAM, vehicle, *row.tolist()])
                       .generate_state(count, np.uint64) for row in unique])  # fmt: skip
    uniforms = ((states >> np.uint64(11)).astype(float) + 0.5) * 2.0**-53
    return uniforms.reshape(-1, count)[inverse.ravel()]


def vehicle_approach(side: str, spec: VehiclePreImpact, draws: np.ndarray,
                     uniforms: np.ndarray) -> VehicleApproach:  # fmt: skip
    """One vehicle's approach for the rows ``draws`` (N, 13): d, mu and t_r at ``uniforms``."""
    d, mu, t_r = (sample_quantity(q, uniforms[:, j]) for j, q in enumerate(spec.quantities()))
    v = draws[:, PARAMETER_NAMES.index(f"V_{side}")].astype(float)
    v0 = speed_at_braking_onset(v, mu, d)
    return VehicleApproach(
        side=side, spec=spec, braking_distance=d, drag_factor=mu, reaction_time=t_r,
        speed_at_impact=v, speed_at_onset=v0,
        perception_distance=perception_distance(v0, t_r, d),
        stopping_distance_at_limit=stopping_distance(spec.speed_limit, t_r, mu))


def sample_quantity(spec: QuantitySpec, u: np.ndarray) -> np.ndarray:
    """The quantity at the probabilities ``u`` in (0, 1): its prior's inverse CDF.

    Normal and lognormal are truncated to the quantity's physical range (a negative
    distance or a drag factor above 1.5 is not a possible value, however unlikely).
    """
    if spec.kind == "fixed":
        return np.full(u.shape, spec.a)
    if spec.kind == "uniform":
        return spec.a + u * (spec.b - spec.a)
    domain = spec.domain
    if spec.kind == "normal":
        centre, sd, low, high = spec.a, spec.b, domain.low, domain.high
        return _truncated_normal(centre, sd, low, high, u)
    low = math.log(domain.low) if domain.low > 0 else -math.inf
    return np.exp(_truncated_normal(math.log(spec.a), spec.b, low, math.log(domain.high), u))


def _truncated_normal(mean: float, sd: float, low: float, high: float,
                      u: np.ndarray) -> np.ndarray:
    lo, hi = ndtr((low - mean) / sd), ndtr((high - mean) / sd)
    x = mean + sd * ndtri(lo + u * (hi - lo))
    return np.clip(x, low, high)  # round-off at a cut must not leave the range


# ---- posterior.json's pre_impact ------------------------------------------------------------

# the columns of a vehicle's derived sample, for its Monte Carlo errors: draws.csv's six
# (``VehicleApproach.columns``), then S, V and the speeding indicator
ERROR_COLUMNS = ("braking_distance", "drag_factor", "reaction_time", "V0",
                 "perception_distance", "avoidable", "stopping_distance", "V", "speeding")


def effective_draws(posterior, side: str) -> float:
    """How many independent draws the vehicle's answers are worth.

    Its answers mix the posterior's V with fresh, independent pre-impact draws, so their
    effective size lies between the bulk ESS of V and the number of kept draws: the smaller
    is the honest one.  A fixed V, or a posterior without diagnostics, gives the kept draws.
    """
    n = float(posterior.draws.shape[0])
    conv = posterior.convergence
    ess = conv.ess.get(f"V_{side}") if conv is not None else None
    return n if ess is None or not math.isfinite(ess) else max(1.0, min(n, float(ess)))


def approach_errors(posterior, side: str, spec: VehiclePreImpact):
    """The vehicle's derived sample for its Monte Carlo errors (``mc_error``'s ``derived``):
    the sampler's replicates (or chain), every row with its own pre-impact draws
    (``row_uniforms``); None when the sampler gave no measure."""
    if posterior.mc_errors is None:
        return None
    k = SIDES.index(side)
    seed = posterior.options.seed

    def columns(rows: np.ndarray) -> np.ndarray:
        approach = vehicle_approach(side, spec, rows, row_uniforms(rows, seed, k))
        return np.column_stack([*approach.columns().values(),
                                approach.stopping_distance_at_limit,
                                approach.speed_at_impact, approach.speeding.astype(float)])

    return posterior.mc_errors.derived(columns, effective_draws(posterior, side))


def probability_error(p: float, n: float) -> float:
    """Monte Carlo error of a share p of n effective draws, with p moved to (k+1)/(n+2)
    so that a share of 0 or 1 does not claim an error of 0 (Laplace's rule).  The fallback
    where the sampler gave no replicates or chain to measure from."""
    q = (p * n + 1.0) / (n + 2.0)
    return math.sqrt(q * (1.0 - q) / n)


def summarise_approach(approach: VehicleApproach, n_eff: float, errors=None) -> dict[str, Any]:
    """posterior.json's ``pre_impact.A`` (or ``.B``): V0, D, the three probabilities.

    ``errors`` (``approach_errors``) gives the Monte Carlo errors from the sampler's own
    replication; without it they fall back to n_eff effective draws (``probability_error``,
    1.25 sd / sqrt(n_eff) for a median).
    """
    speeding, avoidable = approach.speeding, approach.avoidable
    p_speeding = float(np.mean(speeding))
    p_avoidable = float(np.mean(avoidable))
    # avoidable implies speeding (docs/pre_impact.md), so P(avoidable | speeding) is a ratio
    p_necessity = (float(np.mean(avoidable[speeding])) if np.any(speeding) else None)
    column = {name: i for i, name in enumerate(ERROR_COLUMNS)}
    if errors is None:
        mc_error = {"p_speeding": probability_error(p_speeding, n_eff),
                    "p_avoidable_at_limit": probability_error(p_avoidable, n_eff),
                    "p_necessity": (None if p_necessity is None
                                    else probability_error(p_necessity, n_eff * p_speeding))}
    else:
        necessity = errors.probability_error(column["avoidable"], column["speeding"])
        mc_error = {"p_speeding": errors.probability_error(column["speeding"]),
                    "p_avoidable_at_limit": errors.probability_error(column["avoidable"]),
                    "p_necessity": (None if p_necessity is None or not math.isfinite(necessity)
                                    else necessity)}

    def figures(x: np.ndarray, name: str) -> dict[str, Any]:
        return _quantiles(x, n_eff, None if errors is None else (errors, column[name]))

    spec = approach.spec
    return {
        "speed_at_braking_onset_mps": figures(approach.speed_at_onset, "V0"),
        "perception_distance_m": figures(approach.perception_distance, "perception_distance"),
        "stopping_distance_at_limit_m": figures(approach.stopping_distance_at_limit,
                                                "stopping_distance"),
        "speed_at_impact_mps": figures(approach.speed_at_impact, "V"),
        "speed_limit_mps": spec.speed_limit,
        "speed_limit_kmh": spec.speed_limit / KMH,
        "p_speeding": p_speeding,
        "p_avoidable_at_limit": p_avoidable,
        "p_necessity": p_necessity,
        "mc_error": mc_error,
        "mc_error_method": ("effective draws" if errors is None
                            else "replicates" if isinstance(errors, Replicates) else "chain"),
        "effective_draws": n_eff,
        "draws": int(approach.speed_at_onset.size),
        "priors": {q.name: q.to_dict() for q in spec.quantities()},
        "assumptions": assumptions(spec),
    }


def _quantiles(x: np.ndarray, n_eff: float, errors=None) -> dict[str, Any]:
    """Median and intervals of x; ``errors`` (derived sample, column) gives their Monte Carlo
    errors, ``mc_se`` as the parameters' and ``mc_se_median`` its median's."""
    entry: dict[str, Any] = {"median": float(np.median(x))}
    for level in INTERVALS:
        low, high = np.quantile(x, [(1 - level) / 2, (1 + level) / 2])
        entry[f"interval_{round(level * 100)}"] = [float(low), float(high)]
    if errors is None:
        sd = float(np.std(x, ddof=1)) if x.size > 1 else 0.0
        entry["mc_se_median"] = MEDIAN_MC_FACTOR * sd / math.sqrt(n_eff)
        return entry
    sample, column = errors
    levels = [0.5, *[p for level in INTERVALS for p in ((1 - level) / 2, (1 + level) / 2)]]
    se = [float(e) for e in sample.quantile_errors(column, levels)]
    entry["mc_se"] = {"median": se[0], **{f"interval_{round(level * 100)}": se[1 + 2 * k:3 + 2 * k]
                                          for k, level in enumerate(INTERVALS)}}
    entry["mc_se_median"] = se[0]
    return entry


def assumptions(spec: VehiclePreImpact) -> list[str]:
    """The model and its priors in words, for the record and the report."""
    d, mu, t_r = spec.quantities()
    limit = spec.speed_limit
    lines = [
        f"braking distance d before O: {d.in_words()}",
        f"drag factor mu (deceleration over g) on d: {mu.in_words()}",
        f"perception-reaction time t_r: {t_r.in_words()}",
        f"speed limit v_L: {limit / KMH:g} km/h ({limit:.2f} m/s)",
        "d, mu and t_r are drawn from these priors, independently of each other and of the "
        "posterior draw: the rest poses say nothing about them",
        "the car kept its speed V0 for t_r, then braked at a constant mu g over d down to its "
        "speed at impact V (the posterior's); V0 = sqrt(V^2 + 2 mu g d)",
        "at the limit: from the same perception point, with the same t_r and mu; avoidable "
        "when the stopping distance v_L t_r + v_L^2 / (2 mu g) is shorter than the perception "
        "distance V0 t_r + d (the car stops before O; where the other vehicle would then have "
        "been is not modelled)",
    ]
    if spec.notes:
        lines.append(f"scenario notes: {spec.notes}")
    return lines


def pre_impact_record(scenario: Scenario, posterior) -> dict[str, Any] | None:
    """posterior.json's ``pre_impact``; None when the scenario has no pre_impact section."""
    if not scenario.pre_impact or posterior.draws.shape[0] == 0:
        return None
    approaches = approach_draws(scenario, posterior.draws, posterior.options.seed)
    return {side: summarise_approach(a, effective_draws(posterior, side),
                                     approach_errors(posterior, side, a.spec))
            for side, a in approaches.items()}


def pre_impact_columns(scenario: Scenario, posterior) -> dict[str, np.ndarray]:
    """draws.csv's extra columns (none without a pre_impact section)."""
    if not scenario.pre_impact:
        return {}
    columns: dict[str, np.ndarray] = {}
    for approach in approach_draws(scenario, posterior.draws, posterior.options.seed).values():
        columns.update(approach.columns())
    return columns


def pre_impact_exceedance(scenario: Scenario, posterior,
                          questions: Mapping[str, float]) -> dict[str, float]:
    """P(name > value) for the questions about pre-impact columns (e.g. ``V0_A``)."""
    if not questions:
        return {}
    columns = pre_impact_columns(scenario, posterior)
    return {f"{name}>{value:g}": float(np.mean(columns[name] > value))
            for name, value in questions.items()}


def pre_impact_exceedance_errors(scenario: Scenario, posterior,
                                 questions: Mapping[str, float]) -> dict[str, float]:
    """The Monte Carlo error of each ``pre_impact_exceedance`` answer; empty without a
    measure (as the parameters' ``exceedance_mc_se``)."""
    if not questions or posterior.mc_errors is None:
        return {}
    out, samples = {}, {}
    for name, value in questions.items():
        side = next(side for side in SIDES if name in vehicle_column_names(side))
        if side not in samples:
            samples[side] = approach_errors(posterior, side, scenario.pre_impact[side])
        column = vehicle_column_names(side).index(name)  # ERROR_COLUMNS begins with these
        out[f"{name}>{value:g}"] = float(samples[side].exceedance_error(column, value))
    return out


# ---- the approach in time (the report's time-distance diagram) ------------------------------


def distance_to_o(t: np.ndarray, perception: np.ndarray, speed: np.ndarray | float,
                  reaction_time: np.ndarray, drag_factor: np.ndarray,
                  end_speed: np.ndarray | float, g: float = G) -> np.ndarray:
    """[m] distance before O at the times ``t`` [s] after perception, per draw (rows).

    The car is ``perception`` before O at t = 0, keeps ``speed`` for the reaction time, then
    brakes at mu g down to ``end_speed`` and holds its place from then on: the reconstructed
    approach ends at O with the speed at impact (``end_speed`` V), the approach at the limit
    ends at rest (``end_speed`` 0), D - S before O (behind O, negative, when S > D).
    Every argument but ``t`` is one value per draw; the result is (draws, times).
    """
    t = np.asarray(t, dtype=float)[None, :]
    v = np.broadcast_to(np.asarray(speed, dtype=float), np.shape(perception))[:, None]
    v_end = np.broadcast_to(np.asarray(end_speed, dtype=float), np.shape(perception))[:, None]
    t_r = np.asarray(reaction_time, dtype=float)[:, None]
    a = np.asarray(drag_factor, dtype=float)[:, None] * g
    braking = np.clip(t - t_r, 0.0, (v - v_end) / a)  # [s] time spent braking so far
    travelled = v * np.minimum(t, t_r) + v * braking - 0.5 * a * braking**2
    return np.asarray(perception, dtype=float)[:, None] - travelled
