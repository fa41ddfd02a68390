"""The ``runout`` momentum estimate: post-impact velocities solved from the rest poses.

``identify.estimates.momentum`` (the ``straight`` method) takes each run-out as a
straight line with the yaw proportional to the distance; a spinning vehicle
follows a curve instead, and that assumption alone can put its speed far off (an
example in docs/performance.md, "Where the figures in the code went").  This method asks
the run-out model itself instead (``identify.estimates.inverse_runout``): for each
vehicle the post-impact CG velocity and yaw rate whose simulated run-out
stops at the measured rest pose.  Then, as the straight method:

1. pre-impact speeds from linear momentum along the approach directions,
   paper eq. (A1) (``identify.estimates.momentum.solve_momentum``), low / nominal /
   high over the friction range (the four corners of the (f_A, f_B) box);
2. the pre-impact yaw rate of each vehicle that angular momentum about O
   implies (the impulse acts at O, so each vehicle's angular momentum about
   O is conserved: ``identify.estimates.momentum.implied_yaw_rate``);
3. the impulse on B, ``P = m_B (v_B' - v_B)`` [N s], and the restitution
   and impulse ratio it implies on the impact surface at the middle of the
   scenario's ``a_deg`` bounds (docs/model.md, "Impact": ``g_n' = -e g_n``,
   ``P = P_n (n + lambda_t t)``);
4. plain-language flags where this evidence and a straight approach
   disagree: a pre-impact yaw rate the approach does not have, or the
   velocity direction that would do without it (the 4 x 4 linear system of
   linear momentum and each vehicle's angular momentum about O with both
   pre-impact yaw rates zero), a straight estimate outside +/-20 % of this
   one, an impulse the impact model cannot produce, a rest pose the run-out
   cannot reach.  The other spin senses are listed apart (``alternatives``,
   ``describe_alternatives``): they are other readings of the evidence, not a
   disagreement with the straight approach.

Which solution when a rest pose is reached spinning either way: the pair
(one per vehicle) whose implied pre-impact yaw rates are smallest (the
largest of the two in magnitude), among pairs with positive speeds if any.
The method assumes a straight approach, which has no yaw before the impact,
so that pair is the one consistent with its own assumption; the others are
kept, with their speeds, as alternatives.  Only the two senses of turn are
candidates (less than a full turn each way): a solution with an extra full
spin, when a start happens to find one, is reported among the alternatives
but not chosen, so the choice does not depend on which starts found what.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
from crashrecon.identify.estimates.inverse_runout import (
    InverseRunout,
    RunoutProblem,
    RunoutSolution,
    default_starts,
    solve_runouts,
)
from crashrecon.identify.estimates.momentum import (
    DIRECTION_SPREAD_DEG,
    MAX_CONDITION,
    SPEED_SPREAD,
    YAW_RATE_SPREAD,
    EnergyBalance,
    MomentumEstimate,
    Range,
    _directions,
    _friction_ranges,
    estimate_momentum,
    implied_yaw_rate,
    intact_velocity,
    post_impact_velocity,
    runout_geometry,
    solve_momentum,
    wrap_angle,
)
from crashrecon.sim.impact import crush_energy
from crashrecon.sim.scenario import SIDES, Scenario
from crashrecon.sim.vehicle import cg_world

__all__ = [
    "LEVELS",
    "ImpactImplied",
    "RunoutEstimate",
    "describe_alternatives",
    "estimate_runout",
    "flags",
]

LEVELS = ("low", "nominal", "high")
_MAX_SYSTEM_CONDITION = 1e8  # [-] the zero-yaw-rate approach system is refused above this


@dataclass(frozen=True)
class ImpactImplied:
    """What the pre- and post-impact states imply for the impulse, at one surface angle."""

    angle: float  # [rad] a of the impact surface
    impulse_normal: float  # [N s] P . n (> 0: pushes the bodies apart)
    impulse_tangential: float  # [N s] P . t
    restitution: float  # [-] -g_n' / g_n
    impulse_ratio: float  # [-] |P_t| / P_n, the lambda of docs/model.md
    opposes_sliding: bool  # the tangential impulse opposes B's sliding relative to A at O
    approach_speed: float  # [m/s] g_n before the impact (> 0: the bodies approach)

    def to_dict(self) -> dict:
        """JSON-ready; a ratio that does not exist (no approach, no push) is None."""
        return {
            "a_deg": math.degrees(self.angle),
            "impulse_normal_Ns": self.impulse_normal,
            "impulse_tangential_Ns": self.impulse_tangential,
            "restitution": _finite(self.restitution),
            "impulse_ratio": _finite(self.impulse_ratio),
            "opposes_sliding": self.opposes_sliding,
            "approach_speed_mps": self.approach_speed,
        }


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class RunoutEstimate(EnergyBalance):
    """Result of ``estimate_runout``; SI units, angles in radians unless named ``_deg``.

    ``speed`` and ``directions`` / ``direction_sources`` have the meaning
    they have in ``MomentumEstimate`` (``identify.estimates.momentum.auto_bounds``
    reads either).
    """

    scenario: str
    name: str
    straight: MomentumEstimate  # the straight method, for the side-by-side comparison
    directions: dict[str, float]  # [rad] approach directions (as the straight method's)
    direction_sources: dict[str, str]
    condition_number: float  # [-] of the 2 x 2 momentum system
    friction: dict[str, Range]
    inverse: dict[str, dict[str, InverseRunout]]  # side -> level -> every solution found
    chosen: dict[str, dict[str, RunoutSolution]]  # side -> level -> the one used
    speed: dict[str, Range]  # [m/s] pre-impact
    post_speed: dict[str, Range]  # [m/s] run-out CG just after impact
    post_yaw_rate: dict[str, Range]  # [rad/s]
    post_velocity: dict[str, tuple[float, float]]  # [m/s] intact CG, nominal
    implied_yaw_rate: dict[str, float]  # [rad/s] pre-impact, nominal
    impulse_on_b: tuple[float, float]  # [N s] nominal
    impact: dict[
        str, ImpactImplied
    ]  # "low" / "nominal" / "high": at a's lower bound, middle, upper
    zero_yaw_approach: dict[str, tuple[float, float]] | None  # side -> ([m/s] speed, [rad] dir)
    energy_before: float  # [J] nominal, with the implied pre-impact yaw rates
    energy_after: float  # [J]
    crush_energy: tuple[float, float] | None  # [J] over the K bounds, paper eq. (1)
    alternatives: tuple[dict, ...]  # other spin-sense pairs at nominal friction
    flags: tuple[str, ...] = field(default=())

    @property
    def reachable(self) -> dict[str, bool]:
        return {s: self.inverse[s]["nominal"].reachable for s in SIDES}

    def to_dict(self) -> dict:
        """JSON-ready; units in the key names.  ``straight`` holds the straight method."""

        def by_side(values: Mapping[str, Range]) -> dict:
            return {s: values[s].to_dict() for s in SIDES}

        return {
            "method": "runout",
            "scenario": self.scenario,
            "name": self.name,
            "directions_deg": {s: math.degrees(self.directions[s]) for s in SIDES},
            "direction_sources": dict(self.direction_sources),
            "condition_number": self.condition_number,
            "friction": by_side(self.friction),
            "pre_impact_speed_mps": by_side(self.speed),
            "post_impact_speed_mps": by_side(self.post_speed),
            "post_impact_yaw_rate_radps": by_side(self.post_yaw_rate),
            "post_impact_velocity_mps": {s: list(self.post_velocity[s]) for s in SIDES},
            "implied_pre_impact_yaw_rate_radps": dict(self.implied_yaw_rate),
            "impulse_on_B_Ns": list(self.impulse_on_b),
            "impact_implied": {k: v.to_dict() for k, v in self.impact.items()},
            "zero_yaw_rate_approach": None
            if self.zero_yaw_approach is None
            else {
                s: {"speed_mps": v, "direction_deg": math.degrees(d)}
                for s, (v, d) in self.zero_yaw_approach.items()
            },
            "inverse_runout": {
                s: {k: r.to_dict() for k, r in self.inverse[s].items()} for s in SIDES
            },
            "chosen": {s: {k: r.to_dict() for k, r in self.chosen[s].items()} for s in SIDES},
            "alternatives": list(self.alternatives),
            "energy_J": {
                "before": self.energy_before,
                "after": self.energy_after,
                "lost": self.energy_lost,
                "crush_low": None if self.crush_energy is None else self.crush_energy[0],
                "crush_high": None if self.crush_energy is None else self.crush_energy[1],
            },
            "energy_consistent": self.energy_consistent,
            "flags": list(self.flags),
            "straight": self.straight.to_dict(),
        }


# ---- the inverse run-outs ----------------------------------------------------------------------


def _problem(scenario: Scenario, side: str, friction: float) -> RunoutProblem:
    return RunoutProblem(
        vehicle=scenario.vehicles[side].with_friction(friction),
        start=scenario.at_impact[side],
        rest=scenario.measured_rest[side],
        label=side,
    )


def _straight_starts(scenario: Scenario, side: str, friction: float) -> np.ndarray:
    """The straight method's post-impact state as a first guess, both senses of turn.

    ``identify.estimates.momentum.post_impact_velocity`` on the straight line, once with
    the wrapped yaw change and once the other way round (``dpsi - 2 pi``);
    the crude guesses of ``inverse_runout.default_starts`` follow them.
    """
    base = runout_geometry(scenario, side)
    guesses = []
    other = base.yaw_change - math.copysign(2.0 * math.pi, base.yaw_change or 1.0)
    for turn in (base.yaw_change, other):
        geometry = type(base)(
            start=base.start,
            end=base.end,
            distance=base.distance,
            direction=base.direction,
            yaw_start=base.yaw_start,
            yaw_change=turn,
        )
        post = post_impact_velocity(scenario, side, friction, geometry)
        guesses.append(
            (
                post.speed * math.cos(base.direction),
                post.speed * math.sin(base.direction),
                post.yaw_rate,
            )
        )
    return np.concatenate([np.array(guesses), default_starts(_problem(scenario, side, friction))])


def solve_levels(
    scenario: Scenario, friction: Mapping[str, Range], *, kernel: str = "auto"
) -> dict[str, dict[str, InverseRunout]]:
    """Inverse run-outs of both vehicles at the nominal friction, then at low and high.

    Two batch solves: the nominal one from the straight-method and crude
    starts, then low and high from every nominal solution (each friction
    level moves a solution only a little, so one start per solution finds it).
    """
    settings = scenario.settings
    nominal_problems = [_problem(scenario, s, friction[s].nominal) for s in SIDES]
    starts = [_straight_starts(scenario, s, friction[s].nominal) for s in SIDES]
    nominal = solve_runouts(nominal_problems, settings, starts=starts, kernel=kernel)
    levels: dict[str, dict[str, InverseRunout]] = {
        s: {"nominal": r} for s, r in zip(SIDES, nominal, strict=True)
    }
    problems, seeds, keys = [], [], []
    for s, r in zip(SIDES, nominal, strict=True):
        found = r.solutions or (r.closest,)
        seed = np.array([(*x.velocity, x.yaw_rate) for x in found])
        for level in ("low", "high"):
            value = getattr(friction[s], level)
            if value == friction[s].nominal:
                levels[s][level] = r
                continue
            problems.append(_problem(scenario, s, value))
            # every friction force scales with mu: scaling all velocities by sqrt(mu'/mu)
            # and time by its inverse keeps the path (up to rolling resistance and the
            # low-speed ramp), so that is where the solution at mu' nearly is
            seeds.append(seed * math.sqrt(value / friction[s].nominal))
            keys.append((s, level))
    for (s, level), result in zip(
        keys, solve_runouts(problems, settings, starts=seeds, kernel=kernel), strict=True
    ):
        levels[s][level] = result
    return levels


def _candidates(result: InverseRunout) -> tuple[RunoutSolution, ...]:
    return result.solutions or (result.closest,)


def _nearest(result: InverseRunout, like: RunoutSolution) -> RunoutSolution:
    """The solution at another friction that continues ``like``: the same spin sense, nearest."""

    def distance(s: RunoutSolution) -> tuple[bool, float]:
        return (
            math.copysign(1.0, s.turn) != math.copysign(1.0, like.turn),
            math.dist((*s.velocity, s.yaw_rate), (*like.velocity, like.yaw_rate)),
        )

    return min(_candidates(result), key=distance)


# ---- momentum, angular momentum, the impulse ---------------------------------------------


@dataclass(frozen=True)
class _Pair:
    """Pre-impact speeds and implied yaw rates from one post-impact solution per vehicle."""

    solutions: dict[str, RunoutSolution]
    post_velocity: dict[str, tuple[float, float]]  # [m/s] intact CG
    speeds: dict[str, float]  # [m/s]
    implied: dict[str, float]  # [rad/s]
    condition: float


def _pair(
    scenario: Scenario,
    directions: Mapping[str, float],
    solutions: dict[str, RunoutSolution],
    max_condition: float,
) -> _Pair:
    masses = {s: scenario.vehicles[s].pre.mass for s in SIDES}
    post = {
        s: intact_velocity(
            scenario.vehicles[s],
            scenario.at_impact[s].yaw,
            solutions[s].velocity,
            solutions[s].yaw_rate,
        )
        for s in SIDES
    }
    momentum = (
        sum(masses[s] * post[s][0] for s in SIDES),
        sum(masses[s] * post[s][1] for s in SIDES),
    )
    speeds, cond = solve_momentum(
        masses, directions, momentum, max_condition=max_condition, source=scenario.path
    )  # paper eq. (A1)
    implied = {}
    for s in SIDES:
        props, lever = scenario.vehicles[s].pre, _lever(scenario, s)
        before = (speeds[s] * math.cos(directions[s]), speeds[s] * math.sin(directions[s]))
        implied[s] = implied_yaw_rate(
            props.mass, props.yaw_inertia, lever, before, post[s], solutions[s].yaw_rate
        )
    return _Pair(
        solutions=solutions, post_velocity=post, speeds=speeds, implied=implied, condition=cond
    )


def _lever(scenario: Scenario, side: str) -> tuple[float, float]:
    """[m] G - O of the intact vehicle at impact."""
    pose, props = scenario.at_impact[side], scenario.vehicles[side].pre
    gx, gy = cg_world(pose.x, pose.y, pose.yaw, props)
    return gx - scenario.impact_point[0], gy - scenario.impact_point[1]


def _choose(pairs: list[_Pair]) -> _Pair:
    """Less than a full turn each, positive speeds, then the least pre-impact yaw (module
    docstring)."""

    def key(p: _Pair) -> tuple[bool, bool, float]:
        return (
            any(abs(s.turn) > 2.0 * math.pi for s in p.solutions.values()),
            min(p.speeds.values()) <= 0.0,
            max(abs(w) for w in p.implied.values()),
        )

    return min(pairs, key=key)


def _why_not(pair: _Pair) -> str:
    if any(abs(s.turn) > 2.0 * math.pi for s in pair.solutions.values()):
        return "more than a full turn"
    if min(pair.speeds.values()) <= 0.0:
        return "a speed not positive"
    return "more yaw before impact"


def _impact_implied(
    scenario: Scenario, pair: _Pair, directions: Mapping[str, float], angle: float
) -> ImpactImplied:
    """Restitution and impulse ratio of the impulse on the surface at ``angle`` (docs/model.md)."""
    n = np.array([math.cos(angle), math.sin(angle)])
    t = np.array([-math.sin(angle), math.cos(angle)])
    w_before, w_after = {}, {}
    for s in SIDES:
        gx, gy = _lever(scenario, s)  # G - O, so r = O - G = (-gx, -gy)
        v1 = np.array(
            [pair.speeds[s] * math.cos(directions[s]), pair.speeds[s] * math.sin(directions[s])]
        )
        v2 = np.array(pair.post_velocity[s])
        spin = np.array([gy, -gx])  # z x r with r = O - G
        w_before[s] = v1 + pair.implied[s] * spin  # docs/model.md: w = v + omega (-r_y, r_x)
        w_after[s] = v2 + pair.solutions[s].yaw_rate * spin
    mass_b = scenario.vehicles["B"].pre.mass
    impulse = mass_b * (
        np.array(pair.post_velocity["B"])
        - np.array(
            [
                pair.speeds["B"] * math.cos(directions["B"]),
                pair.speeds["B"] * math.sin(directions["B"]),
            ]
        )
    )
    g_n = float((w_before["A"] - w_before["B"]) @ n)
    g_n_after = float((w_after["A"] - w_after["B"]) @ n)
    sliding = float((w_before["A"] - w_before["B"]) @ t)
    p_n, p_t = float(impulse @ n), float(impulse @ t)
    return ImpactImplied(
        angle=angle,
        impulse_normal=p_n,
        impulse_tangential=p_t,
        restitution=-g_n_after / g_n if g_n != 0.0 else math.nan,
        impulse_ratio=abs(p_t) / p_n if p_n > 0.0 else math.nan,
        opposes_sliding=p_t * sliding >= 0.0,  # lambda_t = lambda sign((w_A - w_B) . t)
        approach_speed=g_n,
    )


def _zero_yaw_approach(scenario: Scenario, pair: _Pair) -> dict[str, tuple[float, float]] | None:
    """Pre-impact velocities with no pre-impact yaw: linear momentum (2 equations) and each
    vehicle's angular momentum about O (1 each), ``m r x v1 = J w2 + m r x v2`` (r = G - O),
    four linear equations for (v_A, v_B); None when they do not determine them."""
    matrix = np.zeros((4, 4))
    rhs = np.zeros(4)
    for k, s in enumerate(SIDES):
        props = scenario.vehicles[s].pre
        rx, ry = _lever(scenario, s)
        vx, vy = pair.post_velocity[s]
        matrix[0, 2 * k], matrix[1, 2 * k + 1] = props.mass, props.mass
        rhs[0] += props.mass * vx
        rhs[1] += props.mass * vy
        matrix[2 + k, 2 * k : 2 * k + 2] = (-props.mass * ry, props.mass * rx)
        rhs[2 + k] = props.yaw_inertia * pair.solutions[s].yaw_rate + props.mass * (
            rx * vy - ry * vx
        )
    if not np.linalg.cond(matrix) < _MAX_SYSTEM_CONDITION:
        return None
    v = np.linalg.solve(matrix, rhs)
    return {
        s: (float(math.hypot(v[2 * k], v[2 * k + 1])), float(math.atan2(v[2 * k + 1], v[2 * k])))
        for k, s in enumerate(SIDES)
    }


# ---- the driver ---------------------------------------------------------------------------------


def estimate_runout(
    scenario: Scenario,
    *,
    directions_deg: Mapping[str, float] | None = None,
    max_condition: float = MAX_CONDITION,
    straight: MomentumEstimate | None = None,
    kernel: str = "auto",
) -> RunoutEstimate:
    """The ``runout`` estimate (module docstring), with the straight one beside it.

    Raises ``identify.estimates.momentum.MomentumError`` where the straight method does
    (collinear approach directions); an unreachable rest pose is a flag, not
    an error: the closest reach stands in for it.
    """
    if straight is None:
        straight = estimate_momentum(
            scenario, directions_deg=directions_deg, max_condition=max_condition
        )
    directions, sources = _directions(scenario, directions_deg)
    friction = _friction_ranges(scenario)
    inverse = solve_levels(scenario, friction, kernel=kernel)
    nominal = inverse_pairs(scenario, directions, inverse, max_condition)
    best = _choose(nominal)
    chosen = {s: {"nominal": best.solutions[s]} for s in SIDES}
    for s in SIDES:
        for level in ("low", "high"):
            chosen[s][level] = _nearest(inverse[s][level], best.solutions[s])
    corners = [
        _pair(
            scenario, directions, {"A": chosen["A"][a], "B": chosen["B"][b]}, max_condition
        ).speeds
        for a in ("low", "high")
        for b in ("low", "high")
    ]
    everything = [*corners, best.speeds]
    speed = {
        s: Range(min(c[s] for c in everything), best.speeds[s], max(c[s] for c in everything))
        for s in SIDES
    }
    a_lo, a_hi = scenario.bounds["a_deg"]
    angles = {"low": a_lo, "nominal": 0.5 * (a_lo + a_hi), "high": a_hi}
    impact = {
        k: _impact_implied(scenario, best, directions, math.radians(v)) for k, v in angles.items()
    }
    before = after = 0.0
    for s in SIDES:
        props = scenario.vehicles[s].pre
        vx, vy = best.post_velocity[s]
        before += (
            0.5 * props.mass * best.speeds[s] ** 2 + 0.5 * props.yaw_inertia * best.implied[s] ** 2
        )
        after += (
            0.5 * props.mass * (vx * vx + vy * vy)
            + 0.5 * props.yaw_inertia * best.solutions[s].yaw_rate ** 2
        )
    crush: tuple[float, float] | None = None
    if scenario.has_crush_data():
        k_a, k_b = scenario.bounds["K_A"], scenario.bounds["K_B"]
        s_a, s_b = scenario.crush["A"], scenario.crush["B"]
        crush = (
            float(crush_energy(k_a[0], s_a) + crush_energy(k_b[0], s_b)),
            float(crush_energy(k_a[1], s_a) + crush_energy(k_b[1], s_b)),
        )
    alternatives = tuple(
        {
            "turn_deg": {s: math.degrees(p.solutions[s].turn) for s in SIDES},
            "post_yaw_rate_radps": {s: p.solutions[s].yaw_rate for s in SIDES},
            "pre_impact_speed_mps": dict(p.speeds),
            "implied_pre_impact_yaw_rate_radps": dict(p.implied),
            "not_chosen": _why_not(p),
        }
        for p in nominal
        if p is not best
    )
    estimate = RunoutEstimate(
        scenario=scenario.path,
        name=scenario.name,
        straight=straight,
        directions=directions,
        direction_sources=sources,
        condition_number=best.condition,
        friction=friction,
        inverse=inverse,
        chosen=chosen,
        speed=speed,
        post_speed={s: Range(*(chosen[s][k].speed for k in LEVELS)) for s in SIDES},
        post_yaw_rate={s: Range(*(chosen[s][k].yaw_rate for k in LEVELS)) for s in SIDES},
        post_velocity=dict(best.post_velocity),
        implied_yaw_rate=dict(best.implied),
        impulse_on_b=_impulse_on_b(scenario, best, directions),
        impact=impact,
        zero_yaw_approach=_zero_yaw_approach(scenario, best),
        energy_before=before,
        energy_after=after,
        crush_energy=crush,
        alternatives=alternatives,
    )
    return _with_flags(scenario, estimate)


def inverse_pairs(
    scenario: Scenario,
    directions: Mapping[str, float],
    inverse: Mapping[str, Mapping[str, InverseRunout]],
    max_condition: float,
) -> list[_Pair]:
    """Every combination of the nominal solutions of A and B, through momentum."""
    return [
        _pair(scenario, directions, {"A": a, "B": b}, max_condition)
        for a, b in itertools.product(
            _candidates(inverse["A"]["nominal"]), _candidates(inverse["B"]["nominal"])
        )
    ]


def _impulse_on_b(
    scenario: Scenario, pair: _Pair, directions: Mapping[str, float]
) -> tuple[float, float]:
    mass = scenario.vehicles["B"].pre.mass
    v1 = (
        pair.speeds["B"] * math.cos(directions["B"]),
        pair.speeds["B"] * math.sin(directions["B"]),
    )
    v2 = pair.post_velocity["B"]
    return mass * (v2[0] - v1[0]), mass * (v2[1] - v1[1])


# ---- the flags ---------------------------------------------------------------------------------


def _with_flags(scenario: Scenario, e: RunoutEstimate) -> RunoutEstimate:
    return replace(e, flags=tuple(flags(scenario, e)))


def flags(scenario: Scenario, e: RunoutEstimate) -> list[str]:
    """Plain statements where the rest poses and a straight approach disagree."""
    notes = []
    for s in SIDES:
        result = e.inverse[s]["nominal"]
        if not result.reachable:
            notes.append(result.message + "; the estimate below uses that closest reach")
    for s in SIDES:
        omega = e.implied_yaw_rate[s]
        lo, hi = scenario.bounds[f"omega_{s}"]
        if abs(omega) > YAW_RATE_SPREAD:
            heading = math.degrees(scenario.at_impact[s].yaw)
            alt = ""
            if e.zero_yaw_approach is not None:
                speed, direction = e.zero_yaw_approach[s]
                off = math.degrees(wrap_angle(direction - scenario.at_impact[s].yaw))
                alt = (
                    f", or its velocity to point {off:+.0f} deg off its heading "
                    f"{heading:.0f} deg (at {speed:.1f} m/s, with no yaw before impact)"
                )
            outside = (
                ""
                if lo <= omega <= hi
                else (f"; that is outside the scenario's omega_{s} bounds [{lo:g}, {hi:g}]")
            )
            notes.append(
                f"the rest poses need {s} to yaw at {omega:+.2f} rad/s before impact"
                f"{alt}: a straight approach (yaw rate near zero, velocity along the "
                f"heading +/-{DIRECTION_SPREAD_DEG:g} deg) does not fit{outside}"
            )
    for s in SIDES:
        mine, other = e.speed[s].nominal, e.straight.speed[s].nominal
        if mine > 0.0 and abs(other - mine) > SPEED_SPREAD * mine:
            notes.append(
                f"the straight run-out puts V_{s} at {other:.2f} m/s, "
                f"{100 * (other - mine) / mine:+.0f} % off this estimate's {mine:.2f}: "
                f"a +/-{100 * SPEED_SPREAD:g} % box around either excludes the other"
            )
        if e.speed[s].low <= 0.0:
            notes.append(
                f"V_{s} comes out negative or zero (low {e.speed[s].low:.2f} m/s): "
                f"momentum needs {s} moving against its approach direction"
            )
    mid = e.impact["nominal"]
    a = math.degrees(mid.angle)
    if mid.impulse_normal <= 0.0:
        notes.append(
            f"on the impact surface at a = {a:.0f} deg the impulse would pull the "
            "vehicles together (P . n <= 0): the impact model cannot produce it"
        )
    else:
        e_lo, e_hi = scenario.bounds["e"]
        l_lo, l_hi = scenario.bounds["lambda"]
        if not e_lo <= mid.restitution <= e_hi:
            notes.append(
                f"the implied restitution at a = {a:.0f} deg is {mid.restitution:.2f}, "
                f"outside the scenario's e bounds [{e_lo:g}, {e_hi:g}]"
            )
        if not l_lo <= mid.impulse_ratio <= l_hi:
            notes.append(
                f"the implied impulse ratio at a = {a:.0f} deg is {mid.impulse_ratio:.2f}, "
                f"outside the scenario's lambda bounds [{l_lo:g}, {l_hi:g}]"
            )
        if not mid.opposes_sliding:
            notes.append(
                f"at a = {a:.0f} deg the tangential impulse helps B slide past A "
                "instead of opposing it (docs/model.md's friction-like lambda cannot)"
            )
    if not e.energy_consistent:
        least = 0.0 if e.crush_energy is None else e.crush_energy[0]
        notes.append(
            f"the impact would lose {e.energy_lost / 1e3:.1f} kJ, less than the "
            f"{least / 1e3:.1f} kJ the crush needs (paper eq. (4))"
        )
    return notes


def describe_alternatives(e: RunoutEstimate) -> list[str]:
    """One sentence per other pair of spin senses that also reaches both rest poses."""
    lines = []
    for alt_pair in e.alternatives:
        turn, speed, yaw = (
            alt_pair[k]
            for k in ("turn_deg", "pre_impact_speed_mps", "implied_pre_impact_yaw_rate_radps")
        )
        turns = ", ".join(f"{s} turning {turn[s]:+.0f} deg" for s in SIDES)
        speeds = ", ".join(f"V_{s} {speed[s]:.2f}" for s in SIDES)
        yaws = ", ".join(f"{yaw[s]:+.2f}" for s in SIDES)
        lines.append(
            f"{turns}: {speeds} m/s, pre-impact yaw rates {yaws} rad/s "
            f"(not chosen: {alt_pair['not_chosen']})"
        )
    return lines
