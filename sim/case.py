"""The forward model of one reconstruction: conditions -> impulse -> run-out -> rest.

``simulate_cases`` does it for many candidate conditions at once (the
identification's samples), ``simulate_case`` for one, with the full record a
replay needs.  Both go through the same functions, so a case gives the same
numbers whichever way it is run.

Parameter matrices have one row per case and one column per name of
``sim.conditions.PARAMETER_NAMES``, in the names' own units (degrees where the
name says ``_deg``); ``np.radians`` is applied here and nowhere else.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from crashrecon.sim import engine_pymunk
from crashrecon.sim.batch import BatchSetups, BatchStarts, run_out_batch
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.impact import BodyState, ImpactArrays, collide, crush_energy
from crashrecon.sim.impact_quantities import ImpactQuantities, impact_quantities, quantities_record
from crashrecon.sim.marks import BatchMarks, MarkLayout
from crashrecon.sim.scenario import SIDES, Scenario
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.tyres import TyreSetup
from crashrecon.sim.vehicle import Vehicle, reference_from_cg

ENGINES = ("batch", "pymunk")
COLUMN = {name: i for i, name in enumerate(PARAMETER_NAMES)}


def named_to_row(values: Mapping[str, float]) -> np.ndarray:
    """One parameter row from a name -> value mapping (every name required)."""
    return np.array([float(values[name]) for name in PARAMETER_NAMES])


def row_to_named(row: np.ndarray) -> dict[str, float]:
    return {name: float(row[i]) for i, name in enumerate(PARAMETER_NAMES)}


@dataclass(frozen=True)
class PreImpact:
    """CG states [m, rad, m/s, rad/s] of both vehicles just before impact, (N,) arrays."""

    cg: dict[str, np.ndarray]  # side -> (N, 2)
    yaw: dict[str, np.ndarray]  # side -> (N,)
    velocity: dict[str, np.ndarray]  # side -> (N, 2)
    omega: dict[str, np.ndarray]  # side -> (N,)


def pre_impact(scenario: Scenario, params: np.ndarray) -> PreImpact:
    """Pre-impact CG states from the poses at impact and each row's speeds and directions."""
    n = params.shape[0]
    cg, yaw, velocity, omega = {}, {}, {}, {}
    for side in SIDES:
        pose = scenario.at_impact[side]
        dx, dy = scenario.vehicles[side].pre.cg_offset
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        cg[side] = np.tile([pose.x + c * dx - s * dy, pose.y + s * dx + c * dy], (n, 1))
        yaw[side] = np.full(n, pose.yaw)
        direction = np.radians(params[:, COLUMN[f"dir_{side}_deg"]])
        speed = params[:, COLUMN[f"V_{side}"]]
        velocity[side] = np.stack([speed * np.cos(direction), speed * np.sin(direction)], axis=-1)
        omega[side] = params[:, COLUMN[f"omega_{side}"]].copy()
    return PreImpact(cg=cg, yaw=yaw, velocity=velocity, omega=omega)


def apply_impact(scenario: Scenario, params: np.ndarray, pre: PreImpact) -> ImpactArrays:
    """The impulse at O for every row (intact mass properties, docs/model.md)."""
    point = np.asarray(scenario.impact_point, float)
    va, vb = scenario.vehicles["A"], scenario.vehicles["B"]
    return collide(
        r_a=point - pre.cg["A"],
        r_b=point - pre.cg["B"],
        v_a=pre.velocity["A"],
        v_b=pre.velocity["B"],
        omega_a=pre.omega["A"],
        omega_b=pre.omega["B"],
        mass_a=va.pre.mass,
        mass_b=vb.pre.mass,
        inertia_a=va.pre.yaw_inertia,
        inertia_b=vb.pre.yaw_inertia,
        angle=np.radians(params[:, COLUMN["a_deg"]]),
        restitution=params[:, COLUMN["e"]],
        impulse_ratio=params[:, COLUMN["lambda"]],
    )


def deformation_energy(scenario: Scenario, params: np.ndarray) -> np.ndarray:
    """[J] E_def,A + E_def,B of each row, paper eq. (1); zero without crush data."""
    if not scenario.has_crush_data():
        return np.zeros(params.shape[0])
    return crush_energy(params[:, COLUMN["K_A"]], scenario.crush["A"]) + crush_energy(
        params[:, COLUMN["K_B"]], scenario.crush["B"]
    )


def is_consistent(scenario: Scenario, params: np.ndarray, impact: ImpactArrays) -> np.ndarray:
    """Physical consistency, paper eqs. (2)-(4): the bodies approach at O, the normal
    impulse pushes them apart (a large lambda can make D < 0 and P_n < 0, an impulse
    that pulls them together), and the kinetic energy lost covers the crush energy
    (>= 0 without crush data)."""
    lost = impact.energy_lost
    # round-off guard: an elastic, frictionless impact loses exactly zero
    tolerance = 1e-9 * impact.energy_before
    return (
        (impact.approach_speed > 0.0)
        & (impact.impulse_normal > 0.0)
        & (lost >= deformation_energy(scenario, params) - tolerance)
    )


def quantities_of_rows(scenario: Scenario, params: np.ndarray) -> ImpactQuantities:
    """delta-V, PDOF, EES and the common-velocity gap of every row (sim.impact_quantities),
    from the impulse alone: no run-out.  For a posterior's draws, say."""
    params = np.atleast_2d(np.asarray(params, float))
    pre = pre_impact(scenario, params)
    return impact_quantities(scenario, params, pre, apply_impact(scenario, params, pre))


@dataclass(frozen=True)
class PostImpact:
    """Run-out start of each vehicle: post-impact CG states, (N,) arrays per field."""

    states: dict[str, BatchStarts]


def post_impact(scenario: Scenario, pre: PreImpact, impact: ImpactArrays) -> PostImpact:
    """Post-impact states of the run-out bodies.

    The impulse acts on the intact vehicle; the run-out uses the crashed one,
    whose CG may sit elsewhere in the body.  The body's velocity field is
    continuous, so the new CG starts with the velocity of that material point.
    """
    states = {}
    new_v = {"A": (impact.v_a, impact.omega_a), "B": (impact.v_b, impact.omega_b)}
    for side in SIDES:
        vehicle = scenario.vehicles[side]
        v, omega = new_v[side]
        yaw = pre.yaw[side]
        shift = np.subtract(vehicle.post.cg_offset, vehicle.pre.cg_offset)
        c, s = np.cos(yaw), np.sin(yaw)
        ox, oy = c * shift[0] - s * shift[1], s * shift[0] + c * shift[1]  # ground frame
        states[side] = BatchStarts(
            x=pre.cg[side][:, 0] + ox,
            y=pre.cg[side][:, 1] + oy,
            yaw=yaw.copy(),
            vx=v[:, 0] - omega * oy,
            vy=v[:, 1] + omega * ox,
            omega=omega.copy(),
        )
    return PostImpact(states=states)


def runout_vehicle(scenario: Scenario, side: str, friction: float) -> Vehicle:
    """The post-impact vehicle of ``side`` with this case's tyre-road friction."""
    return scenario.vehicles[side].with_friction(float(friction))


@functools.lru_cache(maxsize=64)
def _runout_setup(vehicle: Vehicle) -> TyreSetup:
    """The run-out setup of ``vehicle`` (its friction is replaced row by row)."""
    return TyreSetup.from_vehicle(vehicle)


@dataclass(frozen=True)
class RestArrays:
    """Computed rest of the reference points, (N,) arrays per side."""

    x: dict[str, np.ndarray]  # [m]
    y: dict[str, np.ndarray]  # [m]
    yaw: dict[str, np.ndarray]  # [rad], unwrapped
    time: dict[str, np.ndarray]  # [s]
    at_rest: dict[str, np.ndarray]  # bool
    # [m] (N, marks) nearest approach to each mark point, the file's order; None: not asked
    mark_distance: np.ndarray | None = None


def run_outs(
    scenario: Scenario,
    params: np.ndarray,
    post: PostImpact,
    *,
    engine: str = "batch",
    settings: RunoutSettings | None = None,
    kernel: str = "auto",
    marks: MarkLayout | None = None,
) -> tuple[RestArrays, dict[str, list]]:
    """Every vehicle of every row from its post-impact state to rest.

    Returns the rest of the reference points and, for the pymunk engine, each
    vehicle's ``RunoutResult`` (with its trace) per side; empty lists for batch.
    ``marks`` (sim.marks) adds the nearest approach to each mark point.
    """
    settings = scenario.settings if settings is None else settings
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}: expected one of {', '.join(ENGINES)}")
    rest: dict[str, dict[str, np.ndarray]] = {k: {} for k in ("x", "y", "yaw", "time", "at_rest")}
    details: dict[str, list] = {side: [] for side in SIDES}
    distance: dict[str, np.ndarray] = {}
    if engine == "batch":
        cg_rest = _batch_run_outs(scenario, params, post, settings, kernel, marks, distance)
    else:
        cg_rest = {}
        for j, side in enumerate(SIDES):
            side_marks = None if marks is None else marks.per_side[j]
            details[side] = _pymunk_run_outs(scenario, side, params, post, settings, side_marks)
            distance[side] = np.array([r.mark_distances for r in details[side]],
                                      dtype=float).reshape(len(details[side]), -1)
            cg_rest[side] = tuple(
                np.array([getattr(r, name) for r in details[side]], dtype=dtype)
                for name, dtype in (("x", float), ("y", float), ("yaw", float), ("time", float),
                                    ("at_rest", bool))
            )
    for side in SIDES:
        cx, cy, cyaw, time, at_rest = cg_rest[side]
        # back from the CG to the reference point, docs/model.md: rest = position of R
        dx, dy = scenario.vehicles[side].post.cg_offset
        c, s = np.cos(cyaw), np.sin(cyaw)
        rest["x"][side] = cx - (c * dx - s * dy)
        rest["y"][side] = cy - (s * dx + c * dy)
        rest["yaw"][side] = cyaw
        rest["time"][side] = time
        rest["at_rest"][side] = at_rest
    mark_distance = None if marks is None else marks.in_file_order([distance[s] for s in SIDES])
    return RestArrays(**rest, mark_distance=mark_distance), details


def _batch_run_outs(scenario, params, post, settings, kernel, marks=None,
                    distance=None) -> dict[str, tuple]:
    """CG rest (x, y, yaw, time, at_rest) of both sides, in one batch-engine call.

    One call for both sides pays the per-call cost once.  The vehicles go in
    interleaved (A0, B0, A1, B1, ...): the kernel's threads take contiguous
    shares, and the two sides' run-outs differ in length (their post-impact speeds differ),
    so side-by-side halves would leave one thread waiting.
    Each vehicle is advanced by itself, so the numbers are those of one call per
    side.  With ``marks``, each side's (N, M) nearest distances go into ``distance``.
    """
    # rows differ only in friction: one setup per side, with each row's friction (the arrays
    # of BatchSetups.stack over runout_vehicle(scenario, side, f) for every row and side)
    setups = BatchSetups.alternate([_runout_setup(scenario.vehicles[side]) for side in SIDES],
                                   params[:, [COLUMN[f"f_{side}"] for side in SIDES]])
    starts = BatchStarts.interleave([post.states[side] for side in SIDES])
    batch_marks = (None if marks is None
                   else BatchMarks.alternate(marks.per_side, params.shape[0]))
    out = run_out_batch(setups, starts, settings, kernel=kernel, marks=batch_marks)
    if out.mark_distance is not None and distance is not None:
        for i, side in enumerate(SIDES):
            distance[side] = out.mark_distance[i :: len(SIDES)]
    return {
        side: tuple(a[i :: len(SIDES)] for a in (out.x, out.y, out.yaw, out.time, out.at_rest))
        for i, side in enumerate(SIDES)
    }


def _pymunk_run_outs(scenario, side, params, post, settings, marks=None) -> list:
    """Each vehicle of ``side`` through the pymunk engine, one body at a time (with traces)."""
    start = post.states[side]
    results = []
    for i, f in enumerate(params[:, COLUMN[f"f_{side}"]]):
        setup = TyreSetup.from_vehicle(runout_vehicle(scenario, side, f))
        state = BodyState(
            float(start.x[i]), float(start.y[i]), float(start.yaw[i]),
            float(start.vx[i]), float(start.vy[i]), float(start.omega[i]),
        )
        results.append(engine_pymunk.run_out([setup], [state], settings,
                                             None if marks is None else [marks])[0])
    return results


def wrap_degrees(angle_deg: np.ndarray) -> np.ndarray:
    """Wrap to (-180, 180] degrees."""
    wrapped = np.mod(angle_deg + 180.0, 360.0) - 180.0
    return np.where(wrapped == -180.0, 180.0, wrapped)


@dataclass(frozen=True)
class ErrorArrays:
    """Rest-position errors, paper eq. (5): measured minus computed, (N,) per side."""

    x: dict[str, np.ndarray]  # [m]
    y: dict[str, np.ndarray]  # [m]
    yaw_deg: dict[str, np.ndarray]  # [deg], wrapped to (-180, 180]

    def as_matrix(self) -> np.ndarray:
        """(N, 6) columns e_xA, e_yA, e_thA, e_xB, e_yB, e_thB (yaw in degrees)."""
        return np.stack(
            [self.x["A"], self.y["A"], self.yaw_deg["A"], self.x["B"], self.y["B"],
             self.yaw_deg["B"]], axis=-1)


def rest_errors(scenario: Scenario, rest: RestArrays) -> ErrorArrays:
    ex, ey, eyaw = {}, {}, {}
    for side in SIDES:
        measured = scenario.measured_rest[side]
        ex[side] = measured.x - rest.x[side]
        ey[side] = measured.y - rest.y[side]
        eyaw[side] = wrap_degrees(np.degrees(measured.yaw - rest.yaw[side]))
    return ErrorArrays(x=ex, y=ey, yaw_deg=eyaw)


def cost(scenario: Scenario, errors: ErrorArrays) -> np.ndarray:
    """Scalar normalised cost, paper eq. (6)."""
    position = sum(np.hypot(errors.x[s], errors.y[s]) for s in SIDES)
    yaw = sum(np.abs(errors.yaw_deg[s]) for s in SIDES)
    return position / scenario.admissible_position + yaw / math.degrees(scenario.admissible_yaw)


@dataclass(frozen=True)
class CaseBatch:
    """Everything computed for N rows; ``consistent`` rows alone were run out."""

    params: np.ndarray  # (N, 13)
    impact: ImpactArrays
    consistent: np.ndarray  # bool (N,)
    rest: RestArrays | None  # for the consistent rows, in their order
    errors: ErrorArrays | None
    cost: np.ndarray  # (N,), inf for inconsistent rows


def simulate_cases(
    scenario: Scenario,
    params: np.ndarray,
    *,
    engine: str = "batch",
    settings: RunoutSettings | None = None,
    kernel: str = "auto",
    marks: MarkLayout | None = None,
) -> CaseBatch:
    """Impulse, consistency filter and run-out of every consistent row (with ``marks``, the
    nearest approach to each mark point too: ``rest.mark_distance``)."""
    params = np.atleast_2d(np.asarray(params, float))
    pre = pre_impact(scenario, params)
    impact = apply_impact(scenario, params, pre)
    consistent = is_consistent(scenario, params, impact)
    costs = np.full(params.shape[0], np.inf)
    if not consistent.any():
        return CaseBatch(params, impact, consistent, None, None, costs)
    keep = np.flatnonzero(consistent)
    if keep.size == consistent.size:  # lean path (every row, e.g. a refinement step): no copies
        sub_pre, sub_impact, sub_params = pre, impact, params
    else:
        sub_pre = PreImpact(
            cg={s: pre.cg[s][keep] for s in SIDES},
            yaw={s: pre.yaw[s][keep] for s in SIDES},
            velocity={s: pre.velocity[s][keep] for s in SIDES},
            omega={s: pre.omega[s][keep] for s in SIDES},
        )
        sub_impact, sub_params = _take(impact, keep), params[keep]
    post = post_impact(scenario, sub_pre, sub_impact)
    rest, _ = run_outs(scenario, sub_params, post, engine=engine, settings=settings,
                       kernel=kernel, marks=marks)
    errors = rest_errors(scenario, rest)
    costs[keep] = cost(scenario, errors)
    return CaseBatch(params, impact, consistent, rest, errors, costs)


def _take(impact: ImpactArrays, keep: np.ndarray) -> ImpactArrays:
    return ImpactArrays(**{f: getattr(impact, f)[keep] for f in impact.__dataclass_fields__})


@dataclass(frozen=True)
class CaseRecord:
    """One case, fully recorded: what ``replay`` writes and ``identify`` re-checks."""

    parameters: dict[str, float]  # named units
    consistent: bool
    impact: dict  # JSON-ready: point, normal, impulse_on_b, energies, pre/post states
    rest: dict[str, dict]  # side -> x, y, yaw_deg, at_rest, time
    errors: dict[str, dict] | None  # side -> x, y, yaw_deg
    cost: float
    traces: dict[str, list[tuple[float, float, float, float]]]  # side -> (t, x, y, yaw) of R


def simulate_case(
    scenario: Scenario,
    parameters: Mapping[str, float],
    *,
    engine: str = "pymunk",
    settings: RunoutSettings | None = None,
) -> CaseRecord:
    """Simulate one case and keep every intermediate value (pymunk by default)."""
    params = named_to_row(parameters)[None, :]
    pre = pre_impact(scenario, params)
    impact = apply_impact(scenario, params, pre)
    consistent = bool(is_consistent(scenario, params, impact)[0])
    post = post_impact(scenario, pre, impact)
    # a replay runs even an inconsistent case, so the user can see why it fails
    rest, details = run_outs(scenario, params, post, engine=engine, settings=settings)
    errors = rest_errors(scenario, rest)
    case_cost = float(cost(scenario, errors)[0])
    after = {"A": (impact.v_a, impact.omega_a), "B": (impact.v_b, impact.omega_b)}
    impact_record = {
        "point": list(scenario.impact_point),
        "normal": impact.normal[0].tolist(),
        "approach_speed": float(impact.approach_speed[0]),
        "sliding_speed": float(impact.sliding_speed[0]),
        "impulse_normal": float(impact.impulse_normal[0]),
        "impulse_on_B": impact.impulse_on_b[0].tolist(),
        "energy_before": float(impact.energy_before[0]),
        "energy_after": float(impact.energy_after[0]),
        "energy_lost": float(impact.energy_lost[0]),
        "deformation_energy": float(deformation_energy(scenario, params)[0]),
        "consistent": consistent,
        "pre": {
            s: {
                "cg": pre.cg[s][0].tolist(),
                "yaw_deg": math.degrees(float(pre.yaw[s][0])),
                "v": pre.velocity[s][0].tolist(),
                "omega": float(pre.omega[s][0]),
            }
            for s in SIDES
        },
        "post": {
            s: {
                "cg": [float(post.states[s].x[0]), float(post.states[s].y[0])],
                "yaw_deg": math.degrees(float(post.states[s].yaw[0])),
                "v": [float(post.states[s].vx[0]), float(post.states[s].vy[0])],
                "omega": float(post.states[s].omega[0]),
                "v_impulse_cg": after[s][0][0].tolist(),  # velocity of the intact CG
            }
            for s in SIDES
        },
        # delta-V, PDOF, EES, common velocity at O (sim.impact_quantities)
        "quantities": quantities_record(impact_quantities(scenario, params, pre, impact)),
    }
    rest_record = {
        s: {
            "x": float(rest.x[s][0]),
            "y": float(rest.y[s][0]),
            "yaw_deg": math.degrees(float(rest.yaw[s][0])),
            "at_rest": bool(rest.at_rest[s][0]),
            "time": float(rest.time[s][0]),
            "speed_at_cap": None if rest.at_rest[s][0] else _final_speed(details[s]),
        }
        for s in SIDES
    }
    error_record = {
        s: {
            "x": float(errors.x[s][0]),
            "y": float(errors.y[s][0]),
            "yaw_deg": float(errors.yaw_deg[s][0]),
        }
        for s in SIDES
    }
    traces = {}
    for side in SIDES:
        dx, dy = scenario.vehicles[side].post.cg_offset
        traces[side] = [
            (t, *reference_from_cg(x, y, a, scenario.vehicles[side].post), a)
            for t, x, y, a in (details[side][0].trace if details[side] else ())
        ]
    return CaseRecord(
        parameters={k: float(v) for k, v in parameters.items()},
        consistent=consistent,
        impact=impact_record,
        rest=rest_record,
        errors=error_record,
        cost=case_cost,
        traces=traces,
    )


def _final_speed(results: list) -> float | None:
    """[m/s] mean CG speed over the last 10 ms or more of the trace of a vehicle stopped by the
    time cap (pymunk engine; the batch engine keeps no trace: None)."""
    trace = results[0].trace if results else ()
    if not trace:
        return None
    t1, x1, y1, _ = trace[-1]
    for t0, x0, y0, _ in reversed(trace[:-1]):
        if t1 - t0 >= 0.01:  # [s] round-off in the step times cannot dominate the interval
            return math.hypot(x1 - x0, y1 - y0) / (t1 - t0)
    return None
