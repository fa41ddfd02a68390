"""The classic linear-momentum first estimate of the pre-impact speeds.

Every reconstruction starts here (paper Section 3, Step 3: the ranges are set
"with a variation of about 20 % of the nominal values"): the estimate needs no
search, takes milliseconds and gives the nominal values the identification's
bounds are centred on.  It reads the scenario alone, never its ``reference``.

The steps, each a small function below:

1. ``runout_geometry``: each vehicle's run-out from its CG at impact to its CG
   at rest, a straight line, and its yaw change (measured values as given, the
   difference wrapped to (-180, 180] deg).
2. ``friction_work``: the work the tyres do along that run-out, with the
   run-out's own tyre law (``sim.tyres.wheel_force``: locked wheels slide with
   full mu, free-rolling ones give mu * clip(alpha / alpha_max) sideways and
   f_r lengthways) integrated over the path each wheel travels while the
   vehicle translates by ``d`` and turns by ``dpsi``.
3. ``post_impact_velocity``: speed and yaw rate just after the impact from
   1/2 m v^2 + 1/2 J omega^2 = W (work-energy theorem).
4. ``solve_momentum``: pre-impact speeds from conservation of linear momentum,
   paper eq. (A1), with the approach directions known: two equations, two
   unknowns, refused when the directions are (nearly) collinear.
5. ``estimate_momentum``: the driver, low / nominal / high over the scenario's
   friction ranges (f_A, f_B bounds), with the energy lost in the impact
   (paper eq. (2)) as a plausibility check.
6. ``estimates.bounds.auto_bounds`` (apart, as it takes either method's estimate):
   identification bounds centred on the estimate.

Approximations (documented here once; they are what makes it a *first*
estimate, which the identification then refines):

* Straight run-out.  The CG is taken to move on the straight line from impact
  to rest while the yaw changes in proportion to the distance travelled
  (yaw rate / speed constant during the run-out, so both stop together).  A
  rotating vehicle really follows a curved path and leaves "upstream" of the
  line to its rest (McHenry & McHenry, SAE 970949, "CRASH-97", on the
  straight-line assumption of simplified momentum methods); the direction
  error this causes is what the +/-10 deg direction bounds leave room for.
* Friction work along that kinematics.  With the yaw proportional to the
  distance, each wheel's contact point moves by ``d e + dpsi z x rho(psi)``
  per unit of run-out progress (``e`` the unit run-out direction, ``rho`` the
  wheel from the CG), so its path and its slip angle at every point follow
  from geometry alone, and the tyre law gives the work.  This is the
  "mu_eff m g (d + k |dpsi|)" idea of the classic spin-out analyses (Marquard,
  ATZ 1966, as used by CRASH's SPIN2 routine, SAE 970949 Appendix 1) with the
  lever ``k`` and the effective friction computed per wheel instead of
  assumed; translation and rotation are combined per wheel as vectors, not
  added, so the work is not overestimated when the vehicle both slides and
  spins (the additive form is its triangle-inequality upper bound).
* Energy split.  With omega / v = dpsi / d throughout, the start values are
  ``v0 = c d`` and ``omega0 = c dpsi`` with ``c^2 = 2 W / (m d^2 + J dpsi^2)``
  (post-impact mass properties, the run-out body).  Without rotation and with
  all wheels locked this is exactly ``v = sqrt(2 mu g d)``.
* No load transfer, flat road, constant friction: as the run-out model
  (docs/model.md, "Post-impact vehicle").
* Pre-impact yaw rates are taken as zero in the energy before the impact;
  linear momentum does not involve them.

Velocities are those of the intact CG (the impulse acts on the intact
vehicle, docs/model.md); the run-out CG's velocity is converted with the rigid-body
relation ``v_intact = v_runout - omega z x (G_post - G_pre)``, the inverse of
``sim.case.post_impact``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
from crashrecon.sim.impact import crush_energy
from crashrecon.sim.scenario import SIDES, Scenario
from crashrecon.sim.tyres import TyreSetup, wheel_force
from crashrecon.sim.vehicle import G, Vehicle, cg_world

__all__ = [
    "DIRECTION_SPREAD_DEG",
    "MAX_CONDITION",
    "SPEED_SPREAD",
    "YAW_RATE_SPREAD",
    "MomentumError",
    "MomentumEstimate",
    "PostImpactVelocity",
    "Range",
    "RunOut",
    "condition_number",
    "estimate_momentum",
    "friction_work",
    "implied_yaw_rate",
    "intact_velocity",
    "post_impact_velocity",
    "runout_geometry",
    "solve_momentum",
    "wrap_angle",
]

SPEED_SPREAD = 0.20  # [-] +/- share of the nominal speed, paper Section 3, Step 3
DIRECTION_SPREAD_DEG = 10.0  # [deg] +/- around the approach direction used
YAW_RATE_SPREAD = 0.2  # [rad/s] +/- around zero for the pre-impact yaw rates
MAX_CONDITION = 10.0  # [-] cond(U) above which the speeds are not separated (about 11.4 deg)
PATH_SAMPLES = 256  # [-] midpoint samples of the run-out progress for the wheel paths
_V_EPS = 1e-9  # [m] regularisation of wheel_force on displacements: Coulomb in effect


class MomentumError(ValueError):
    """The momentum estimate cannot be made for this scenario (collinear directions, ...)."""


@dataclass(frozen=True)
class Range:
    """A low / nominal / high triple, in the unit of the field that holds it."""

    low: float
    nominal: float
    high: float

    def to_dict(self) -> dict[str, float]:
        return {"low": self.low, "nominal": self.nominal, "high": self.high}


@dataclass(frozen=True)
class RunOut:
    """Measured run-out of one vehicle's (post-impact) CG, straight line from impact to rest."""

    start: tuple[float, float]  # [m] CG at impact
    end: tuple[float, float]  # [m] CG at rest
    distance: float  # [m] d
    direction: float  # [rad] of the line from start to end (the yaw at impact if d == 0)
    yaw_start: float  # [rad] yaw at impact, as given
    yaw_change: float  # [rad] rest yaw minus impact yaw, wrapped to (-pi, pi]


@dataclass(frozen=True)
class PostImpactVelocity:
    """One vehicle just after the impact, estimated from its run-out at one friction value."""

    friction: float  # [-] mu used
    work: float  # [J] friction work over the run-out
    mu_eff: float  # [-] work / (g * sum of wheel load masses x wheel path lengths)
    speed: float  # [m/s] of the run-out CG
    yaw_rate: float  # [rad/s]
    velocity: tuple[float, float]  # [m/s] of the intact CG (what momentum conserves)


class EnergyBalance:
    """Paper eqs. (2) and (4) of an estimate with these three fields (a dataclass mixin)."""

    energy_before: float
    energy_after: float
    crush_energy: tuple[float, float] | None

    @property
    def energy_lost(self) -> float:
        """[J] kinetic energy dissipated by the impact, nominal, paper eq. (2)."""
        return self.energy_before - self.energy_after

    @property
    def energy_consistent(self) -> bool:
        """Paper eq. (4) at the nominal values: the loss covers the least crush energy."""
        least = 0.0 if self.crush_energy is None else self.crush_energy[0]
        return self.energy_lost >= least


@dataclass(frozen=True)
class MomentumEstimate(EnergyBalance):
    """Result of ``estimate_momentum``; SI units, angles in radians unless named ``_deg``."""

    scenario: str  # path of the scenario file
    name: str
    directions: dict[str, float]  # [rad] approach direction of each vehicle's CG velocity
    direction_sources: dict[str, str]  # "yaw at impact", "given", "scenario (fixed)"
    angle_between: float  # [rad] between the two approach lines, in [0, pi/2]
    condition_number: float  # [-] 2-norm condition of U = [u_A u_B] (momenta p = m V)
    friction: dict[str, Range]  # [-] mu of each vehicle: scenario bounds and their middle
    speed: dict[str, Range]  # [m/s] V_A, V_B just before impact
    post_speed: dict[str, Range]  # [m/s] run-out CG speed just after impact
    post_yaw_rate: dict[str, Range]  # [rad/s] just after impact
    post_velocity: dict[str, tuple[float, float]]  # [m/s] intact CG, nominal
    runout: dict[str, RunOut]
    mu_eff: dict[str, float]  # [-] nominal effective friction of the run-out
    implied_yaw_rate: dict[str, float]  # [rad/s] pre-impact, from angular momentum about O
    energy_before: float  # [J] nominal, pre-impact yaw rates taken as zero
    energy_after: float  # [J] nominal
    crush_energy: tuple[float, float] | None  # [J] E_defA + E_defB over the K bounds, eq. (1)
    warnings: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict:
        """JSON-ready, lossless; units in the key names."""

        def by_side(values: Mapping[str, Range]) -> dict:
            return {s: values[s].to_dict() for s in SIDES}

        return {
            "scenario": self.scenario,
            "name": self.name,
            "directions_deg": {s: math.degrees(self.directions[s]) for s in SIDES},
            "direction_sources": dict(self.direction_sources),
            "angle_between_deg": math.degrees(self.angle_between),
            "condition_number": self.condition_number,
            "friction": by_side(self.friction),
            "pre_impact_speed_mps": by_side(self.speed),
            "post_impact_speed_mps": by_side(self.post_speed),
            "post_impact_yaw_rate_radps": by_side(self.post_yaw_rate),
            "post_impact_velocity_mps": {s: list(self.post_velocity[s]) for s in SIDES},
            "runout": {
                s: {
                    "start_m": list(r.start),
                    "end_m": list(r.end),
                    "distance_m": r.distance,
                    "direction_deg": math.degrees(r.direction),
                    "yaw_change_deg": math.degrees(r.yaw_change),
                    "mu_eff": self.mu_eff[s],
                }
                for s, r in self.runout.items()
            },
            "implied_pre_impact_yaw_rate_radps": dict(self.implied_yaw_rate),
            "energy_J": {
                "before": self.energy_before,
                "after": self.energy_after,
                "lost": self.energy_lost,
                "crush_low": None if self.crush_energy is None else self.crush_energy[0],
                "crush_high": None if self.crush_energy is None else self.crush_energy[1],
            },
            "energy_consistent": self.energy_consistent,
            "warnings": list(self.warnings),
        }


def wrap_angle(angle: float) -> float:
    """[rad] wrapped to (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)  # in [-pi, pi]
    return math.pi if wrapped == -math.pi else wrapped


def runout_geometry(scenario: Scenario, side: str) -> RunOut:
    """Straight run-out of the run-out body's CG from impact to rest (module docstring)."""
    props = scenario.vehicles[side].post
    impact, rest = scenario.at_impact[side], scenario.measured_rest[side]
    start = cg_world(impact.x, impact.y, impact.yaw, props)
    end = cg_world(rest.x, rest.y, rest.yaw, props)
    dx, dy = end[0] - start[0], end[1] - start[1]
    distance = math.hypot(dx, dy)
    direction = math.atan2(dy, dx) if distance > 0.0 else impact.yaw
    return RunOut(
        start=start,
        end=end,
        distance=distance,
        direction=direction,
        yaw_start=impact.yaw,
        yaw_change=wrap_angle(rest.yaw - impact.yaw),
    )


def friction_work(vehicle: Vehicle, runout: RunOut, friction: float) -> tuple[float, float]:
    """[J] tyre work over the run-out and [-] the effective friction mu_eff.

    Each wheel's contact point moves, per unit of run-out progress u in [0, 1],
    by ``w = d e + dpsi z x rho(psi(u))`` with ``psi(u) = psi_0 + dpsi u``
    (straight line, yaw proportional to distance); the work is
    ``-integral of F(w) . w du`` with F the run-out's own tyre law
    (``sim.tyres.wheel_force``, docs/model.md "Post-impact vehicle") evaluated on
    the displacement, which has the direction of the contact velocity.
    ``mu_eff = W / (g sum_i m_i s_i)``, ``m_i`` the wheel's load as a mass and
    ``s_i`` its path length: the share of full sliding friction the run-out
    develops on average (mu for all wheels locked; between f_r and mu free).
    """
    setup = TyreSetup.from_vehicle(vehicle.with_friction(friction))
    u = (np.arange(PATH_SAMPLES) + 0.5) / PATH_SAMPLES  # midpoint rule
    yaw = runout.yaw_start + runout.yaw_change * u
    # the CG displacement per du in the body frame: d e rotated by -psi
    relative = runout.direction - yaw
    cgx, cgy = runout.distance * np.cos(relative), runout.distance * np.sin(relative)
    work = 0.0
    path_load = 0.0  # [kg m] sum over wheels of load mass x path length
    for i in range(4):
        rx, ry = setup.wheel_x[i], setup.wheel_y[i]
        wx = cgx - runout.yaw_change * ry  # contact displacement per du, body frame
        wy = cgy + runout.yaw_change * rx
        fx, fy = wheel_force(wx, wy, setup.cos_steer[i], setup.sin_steer[i], setup.load[i],
                             setup.mu, setup.rolling, setup.alpha_max, setup.blocked[i],
                             _V_EPS)
        work += float(np.mean(-(fx * wx + fy * wy)))
        path_load += setup.load[i] / G * float(np.mean(np.hypot(wx, wy)))
    mu_eff = work / (G * path_load) if path_load > 0.0 else 0.0
    return work, mu_eff


def post_impact_velocity(scenario: Scenario, side: str, friction: float,
                         runout: RunOut | None = None) -> PostImpactVelocity:
    """Speed and yaw rate just after the impact from the run-out's friction work.

    ``1/2 m v0^2 + 1/2 J omega0^2 = W`` (work-energy theorem) with
    ``omega0 / v0 = dpsi / d``: ``v0 = c d``, ``omega0 = c dpsi``,
    ``c = sqrt(2 W / (m d^2 + J dpsi^2))``; m, J of the run-out (post-impact) body.
    """
    vehicle = scenario.vehicles[side]
    runout = runout_geometry(scenario, side) if runout is None else runout
    work, mu_eff = friction_work(vehicle, runout, friction)
    props = vehicle.post
    inertia_weight = props.mass * runout.distance**2 + props.yaw_inertia * runout.yaw_change**2
    rate = math.sqrt(2.0 * work / inertia_weight) if inertia_weight > 0.0 else 0.0  # c [1/s]
    speed = rate * runout.distance
    omega = rate * runout.yaw_change
    vx, vy = speed * math.cos(runout.direction), speed * math.sin(runout.direction)
    return PostImpactVelocity(
        friction=friction,
        work=work,
        mu_eff=mu_eff,
        speed=speed,
        yaw_rate=omega,
        velocity=intact_velocity(vehicle, runout.yaw_start, (vx, vy), omega),
    )


def intact_velocity(vehicle: Vehicle, yaw: float, velocity: tuple[float, float],
                    omega: float) -> tuple[float, float]:
    """[m/s] of the intact CG from the run-out CG's velocity and the yaw rate at impact.

    ``v_pre = v_post - omega z x s``, ``s = G_post - G_pre`` in the ground frame
    at the impact yaw [rad]: the inverse of ``sim.case.post_impact``.
    """
    sx = vehicle.post.cg_offset[0] - vehicle.pre.cg_offset[0]
    sy = vehicle.post.cg_offset[1] - vehicle.pre.cg_offset[1]
    c, s = math.cos(yaw), math.sin(yaw)
    ox, oy = c * sx - s * sy, s * sx + c * sy
    return velocity[0] + omega * oy, velocity[1] - omega * ox


def condition_number(direction_a: float, direction_b: float) -> float:
    """[-] 2-norm condition of U = [u_A u_B]: ``sqrt((1 + |cos g|) / (1 - |cos g|))``.

    ``g`` is the angle between the approach directions; 1 for perpendicular
    ones, infinite for collinear ones (same or opposite sense).
    """
    c = min(abs(math.cos(direction_b - direction_a)), 1.0)
    return math.inf if c >= 1.0 - 1e-15 else math.sqrt((1.0 + c) / (1.0 - c))


def solve_momentum(
    masses: Mapping[str, float],
    directions: Mapping[str, float],
    momentum: tuple[float, float],
    *,
    max_condition: float = MAX_CONDITION,
    source: str = "<scenario>",
) -> tuple[dict[str, float], float]:
    """Pre-impact speeds [m/s] from the total linear momentum [kg m/s], paper eq. (A1).

    ``m_A V_A u_A + m_B V_B u_B = P`` with ``u = (cos theta, sin theta)``: solved
    for the momenta ``p = m V`` the matrix is ``U = [u_A u_B]``, whose condition
    number depends on the directions alone.  Returns the speeds and cond(U);
    raises ``MomentumError`` when cond(U) > ``max_condition``.
    """
    theta_a, theta_b = directions["A"], directions["B"]
    cond = condition_number(theta_a, theta_b)
    if not cond <= max_condition:
        angle = math.degrees(_angle_between(theta_a, theta_b))
        raise MomentumError(
            f"{source}: the approach directions of A ({math.degrees(theta_a):.1f} deg) and "
            f"B ({math.degrees(theta_b):.1f} deg) are nearly collinear ({angle:.1f} deg between "
            f"the lines; condition number {cond:.3g} > {max_condition:g}): linear momentum "
            "then fixes only the combined momentum along that line, so the speeds of A and B "
            "cannot be separated; take one speed from other evidence (crush energy, a data "
            "recorder) or give directions that are not collinear"
        )
    u = np.array([[math.cos(theta_a), math.cos(theta_b)], [math.sin(theta_a), math.sin(theta_b)]])
    p_a, p_b = np.linalg.solve(u, np.asarray(momentum, float))
    return {"A": float(p_a) / masses["A"], "B": float(p_b) / masses["B"]}, cond


def _angle_between(theta_a: float, theta_b: float) -> float:
    """[rad] between two lines, in [0, pi/2]."""
    g = abs(wrap_angle(theta_b - theta_a))
    return min(g, math.pi - g)


def _directions(
    scenario: Scenario, given: Mapping[str, float] | None
) -> tuple[dict[str, float], dict[str, str]]:
    """Approach directions [rad]: given > fixed in the scenario bounds > yaw at impact."""
    directions, sources = {}, {}
    for side in SIDES:
        lo, hi = scenario.bounds[f"dir_{side}_deg"]
        if given is not None and side in given:
            directions[side], sources[side] = math.radians(given[side]), "given"
        elif lo == hi:
            directions[side], sources[side] = math.radians(lo), "scenario (fixed)"
        else:
            directions[side], sources[side] = scenario.at_impact[side].yaw, "yaw at impact"
    return directions, sources


def _friction_ranges(scenario: Scenario) -> dict[str, Range]:
    ranges = {}
    for side in SIDES:
        lo, hi = scenario.bounds[f"f_{side}"]
        ranges[side] = Range(lo, 0.5 * (lo + hi), hi)
    return ranges


def estimate_momentum(
    scenario: Scenario,
    *,
    directions_deg: Mapping[str, float] | None = None,
    max_condition: float = MAX_CONDITION,
) -> MomentumEstimate:
    """Low / nominal / high pre-impact speeds from the run-outs and linear momentum.

    ``directions_deg`` (side -> degrees, either or both) overrides the
    approach directions; otherwise a direction the scenario fixes (bounds
    low == high) is used, else the vehicle's yaw at impact (driving forwards).
    Nominal uses the middle of each friction range; low and high are the
    extremes over the four corners of the (f_A, f_B) box, where they lie
    because the speeds are linear in the post-impact velocities and each of
    those grows monotonically with its own friction.
    """
    directions, sources = _directions(scenario, directions_deg)
    runouts = {s: runout_geometry(scenario, s) for s in SIDES}
    friction = _friction_ranges(scenario)
    post = {
        s: {level: post_impact_velocity(scenario, s, getattr(friction[s], level), runouts[s])
            for level in ("low", "nominal", "high")}
        for s in SIDES
    }
    masses = {s: scenario.vehicles[s].pre.mass for s in SIDES}  # the impulse acts on the intact car

    def speeds(level_a: str, level_b: str) -> tuple[dict[str, float], float]:
        va, vb = post["A"][level_a].velocity, post["B"][level_b].velocity
        momentum = (masses["A"] * va[0] + masses["B"] * vb[0],
                    masses["A"] * va[1] + masses["B"] * vb[1])
        return solve_momentum(masses, directions, momentum, max_condition=max_condition,
                              source=scenario.path)

    nominal, cond = speeds("nominal", "nominal")
    corners = [speeds(a, b)[0] for a in ("low", "high") for b in ("low", "high")]
    speed = {
        s: Range(min(c[s] for c in [*corners, nominal]), nominal[s],
                 max(c[s] for c in [*corners, nominal]))
        for s in SIDES
    }

    post_nominal = {side: post[side]["nominal"] for side in SIDES}
    before, after = _impact_energies(scenario, nominal, post_nominal)
    implied = {}
    for side in SIDES:
        vehicle, pose = scenario.vehicles[side], scenario.at_impact[side]
        gx, gy = cg_world(pose.x, pose.y, pose.yaw, vehicle.pre)
        lever = (gx - scenario.impact_point[0], gy - scenario.impact_point[1])
        v1 = (nominal[side] * math.cos(directions[side]),
              nominal[side] * math.sin(directions[side]))
        implied[side] = implied_yaw_rate(vehicle.pre.mass, vehicle.pre.yaw_inertia, lever, v1,
                                         post_nominal[side].velocity,
                                         post_nominal[side].yaw_rate)
    crush: tuple[float, float] | None = None
    if scenario.has_crush_data():  # paper eq. (1) at both ends of the K bounds
        k_a, k_b = scenario.bounds["K_A"], scenario.bounds["K_B"]
        s_a, s_b = scenario.crush["A"], scenario.crush["B"]
        low = float(crush_energy(k_a[0], s_a) + crush_energy(k_b[0], s_b))
        high = float(crush_energy(k_a[1], s_a) + crush_energy(k_b[1], s_b))
        crush = (low, high)

    estimate = MomentumEstimate(
        scenario=scenario.path,
        name=scenario.name,
        directions=directions,
        direction_sources=sources,
        angle_between=_angle_between(directions["A"], directions["B"]),
        condition_number=cond,
        friction=friction,
        speed=speed,
        post_speed={
            s: Range(*(post[s][k].speed for k in ("low", "nominal", "high"))) for s in SIDES
        },
        post_yaw_rate={
            s: Range(*(post[s][k].yaw_rate for k in ("low", "nominal", "high"))) for s in SIDES
        },
        post_velocity={s: post[s]["nominal"].velocity for s in SIDES},
        runout=runouts,
        mu_eff={s: post[s]["nominal"].mu_eff for s in SIDES},
        implied_yaw_rate=implied,
        energy_before=before,
        energy_after=after,
        crush_energy=crush,
    )
    return _with_warnings(estimate)


def _impact_energies(
    scenario: Scenario,
    speeds: Mapping[str, float],
    post: Mapping[str, PostImpactVelocity],
) -> tuple[float, float]:
    """[J] kinetic energy before and after the impact, paper eq. (A2), intact vehicles.

    Before: the pre-impact yaw rates are taken as zero (linear momentum says
    nothing about them).  After: the intact CG's velocity and the yaw rate.
    """
    before = after = 0.0
    for side in SIDES:
        props, state = scenario.vehicles[side].pre, post[side]
        vx, vy = state.velocity
        before += 0.5 * props.mass * speeds[side] ** 2
        after += (
            0.5 * props.mass * (vx * vx + vy * vy) + 0.5 * props.yaw_inertia * state.yaw_rate**2
        )
    return before, after


def implied_yaw_rate(
    mass: float,
    inertia: float,
    lever: tuple[float, float],
    v_before: tuple[float, float],
    v_after: tuple[float, float],
    omega_after: float,
) -> float:
    """[rad/s] pre-impact yaw rate that angular momentum about O demands.

    The impulse acts at O, so each vehicle's angular momentum about O is
    conserved: ``J w1 + m r x v1 = J w2 + m r x v2`` with ``r = G - O``
    (``lever`` [m]), giving ``w1 = w2 + m r x (v2 - v1) / J``.  A diagnostic:
    a large value means the run-out estimates and the directions disagree.
    """
    dvx, dvy = v_after[0] - v_before[0], v_after[1] - v_before[1]
    return omega_after + mass * (lever[0] * dvy - lever[1] * dvx) / inertia


def _with_warnings(estimate: MomentumEstimate) -> MomentumEstimate:
    notes = []
    for s in SIDES:
        r = estimate.speed[s]
        if r.low < 0.0:
            notes.append(
                f"V_{s} comes out negative (low {r.low:.2f}, nominal {r.nominal:.2f} m/s): "
                f"momentum needs {s} moving against its approach direction "
                f"{math.degrees(estimate.directions[s]):.1f} deg; check the yaw readings and "
                "the directions"
            )
    if not estimate.energy_consistent:
        least = 0.0 if estimate.crush_energy is None else estimate.crush_energy[0]
        notes.append(
            f"the nominal estimate loses {estimate.energy_lost:.0f} J in the impact, less than "
            f"the {least:.0f} J the crush needs (paper eq. (4)): the run-outs and directions do "
            "not fit together"
        )
    return replace(estimate, warnings=tuple(notes))
