"""The inverse run-out: the post-impact velocity whose run-out ends at the measured rest pose.

For one vehicle, its tyre-road friction, its pose at impact and its measured
rest pose, find the CG velocity ``(vx, vy)`` and yaw rate ``omega`` just after
the impact whose run-out, simulated by the project's own batch engine
(``sim.batch.run_out_batch``, the model the identification uses), stops with
the reference point at the rest position and the body at the rest yaw:
three equations (x, y, yaw at rest) in three unknowns.

The method, each step a small function below:

1. ``default_starts``: a few first guesses per vehicle along the straight line
   to rest, both senses of turn (a vehicle can reach the same final heading
   turning either way round); ``_LINE_OFFSETS`` can add approach lines either
   side of it, for the curve a yawing vehicle follows (identify.estimates.momentum,
   "Straight run-out").
2. ``solve_runouts``: Levenberg-Marquardt on the rest-pose residual from
   every start of every problem at once, each iteration *one* batch call.
   The first call runs every start and its three forward-difference
   Jacobian columns; after that a start costs one run-out per iteration
   (its trial point), its Jacobian kept up to date by Broyden's rank-one
   update, and only a start whose step failed on an updated Jacobian gets
   fresh columns (three run-outs) in the next call: one run-out per iteration
   where fresh columns every iteration would take four, for the same solutions
   (docs/performance.md, "Where the figures in the code went").
3. ``_distinct``: converged starts that landed on the same velocity are one
   solution; every distinct one is returned with its residual, the reachable
   ones (within ``POSITION_TOLERANCE`` and ``YAW_TOLERANCE``) first.  A pose
   no start reaches is reported as unreachable with the closest reach found,
   never raised.

Why it can be solved to round-off although the run-out stops on a time step:
the rest pose is a piecewise smooth function of the start velocity, with
jumps of one time step's motion at the rest thresholds (0.05 m/s x 1 ms =
0.05 mm, sim.settings.RunoutSettings) where the stopping step changes.  The
forward-difference step (``FD_STEP``) spans such jumps now and then, which
costs the Jacobian a few per cent of accuracy and the iteration nothing but a
slightly slower (linear) final convergence; the final steps stay inside one
smooth piece and converge to its exact root.

Units: SI, angles in radians.  Velocities are those of the *run-out* body's
CG (the post-impact mass properties, ``vehicle.post``), as
``sim.case.post_impact`` hands them to the run-out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from crashrecon.sim.batch import BatchSetups, BatchStarts, run_out_batch
from crashrecon.sim.scenario import Pose
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.tyres import TyreSetup
from crashrecon.sim.vehicle import G, Vehicle, cg_world

__all__ = [
    "FD_STEP",
    "POSITION_TOLERANCE",
    "YAW_LENGTH",
    "YAW_TOLERANCE",
    "InverseRunout",
    "RunoutProblem",
    "RunoutSolution",
    "default_starts",
    "solve_runout",
    "solve_runouts",
]

POSITION_TOLERANCE = 1e-3  # [m] a rest position reached closer than this counts as reached
YAW_TOLERANCE = math.radians(0.1)  # [rad] and a rest yaw within this
YAW_LENGTH = 1.0  # [m/rad] weight of the yaw residual: 0.1 deg counts as 1.7 mm
FD_STEP = 2e-3  # [m/s, m/s, rad/s] forward-difference step of the Jacobian columns
SOLVE_TOLERANCE = 1e-9  # [m] residual norm at which a start stops: far below the tolerances
MAX_ITERATIONS = 100  # [-] Levenberg-Marquardt iterations (batch calls) at most
_DAMPING_START = 1e-3  # [-] Marquardt's lambda, relative to diag(J^T J)
_DAMPING_MAX = 1e10  # [-] a start whose damping grows past this has stalled
_SAME_SOLUTION = 1e-4  # [-] relative distance under which two converged velocities are one
_BACKTRACKS = 8  # [-] halvings of a start that does not stop before the time cap
_MERGE = 1e-2  # [-] relative distance under which a worse live start is dropped
# [rad] start directions off the line to rest: the line alone; each further offset adds a
# start per sense of turn (what more offsets found: docs/performance.md)
_LINE_OFFSETS = (0.0,)


@dataclass(frozen=True)
class RunoutProblem:
    """One vehicle's run-out to invert.

    ``vehicle`` carries the friction (``Vehicle.with_friction``) and the
    run-out mass properties (``vehicle.post``); ``start`` and ``rest`` are
    poses of the reference point R (``sim.scenario.Pose``) at impact and the
    measured rest.
    """

    vehicle: Vehicle
    start: Pose
    rest: Pose
    label: str = ""

    @property
    def start_cg(self) -> tuple[float, float]:
        """[m] the run-out body's CG at impact."""
        return cg_world(self.start.x, self.start.y, self.start.yaw, self.vehicle.post)

    @property
    def rest_cg(self) -> tuple[float, float]:
        """[m] where that CG sits at the measured rest pose."""
        return cg_world(self.rest.x, self.rest.y, self.rest.yaw, self.vehicle.post)


@dataclass(frozen=True)
class RunoutSolution:
    """One post-impact state and where its run-out ends."""

    velocity: tuple[float, float]  # [m/s] run-out CG, ground frame, just after impact
    yaw_rate: float  # [rad/s] just after impact
    rest: Pose  # reached rest pose of R (yaw unwrapped: start yaw + turn)
    position_error: float  # [m] |reached - measured| of R
    yaw_error: float  # [rad] reached minus measured, wrapped to (-pi, pi]
    at_rest: bool  # False: still moving at the time cap
    turn: float  # [rad] yaw change over the run-out, unwrapped (its sign: the spin sense)
    duration: float  # [s] of the run-out

    @property
    def speed(self) -> float:
        """[m/s] of the run-out CG just after impact."""
        return math.hypot(*self.velocity)

    @property
    def reached(self) -> bool:
        return (
            self.at_rest
            and self.position_error <= POSITION_TOLERANCE
            and abs(self.yaw_error) <= YAW_TOLERANCE
        )

    def to_dict(self) -> dict:
        return {
            "velocity_mps": list(self.velocity),
            "speed_mps": self.speed,
            "yaw_rate_radps": self.yaw_rate,
            "turn_deg": math.degrees(self.turn),
            "duration_s": self.duration,
            "rest": {
                "x_m": self.rest.x,
                "y_m": self.rest.y,
                "yaw_deg": math.degrees(self.rest.yaw),
            },
            "position_error_m": self.position_error,
            "yaw_error_deg": math.degrees(self.yaw_error),
            "at_rest": self.at_rest,
            "reached": self.reached,
        }


@dataclass(frozen=True)
class InverseRunout:
    """Every distinct solution found for one problem, reached ones first, then by residual."""

    problem: RunoutProblem
    solutions: tuple[RunoutSolution, ...]  # reached ones only (may be empty)
    closest: RunoutSolution  # the best reach of all, reached or not
    starts: int
    evaluations: int  # run-outs simulated for this problem
    messages: tuple[str, ...] = field(default=())

    @property
    def reachable(self) -> bool:
        return bool(self.solutions)

    @property
    def message(self) -> str:
        """One plain sentence: what was found."""
        label = self.problem.label or "the vehicle"
        if self.reachable:
            senses = ", ".join(
                f"{s.speed:.2f} m/s, {s.yaw_rate:+.2f} rad/s (turns "
                f"{math.degrees(s.turn):+.0f} deg)"
                for s in self.solutions
            )
            count = len(self.solutions)
            return f"{label}: rest pose reached by {count} post-impact state(s): {senses}"
        c = self.closest
        moving = "" if c.at_rest else ", still moving at the time cap"
        return (
            f"{label}: the rest pose cannot be reached by this run-out (friction "
            f"{self.problem.vehicle.friction:g}); the closest reach stops "
            f"{c.position_error:.3f} m and {math.degrees(c.yaw_error):+.2f} deg from it{moving}, "
            f"from {c.speed:.2f} m/s and {c.yaw_rate:+.2f} rad/s"
        )

    def to_dict(self) -> dict:
        return {
            "label": self.problem.label,
            "friction": self.problem.vehicle.friction,
            "reachable": self.reachable,
            "message": self.message,
            "solutions": [s.to_dict() for s in self.solutions],
            "closest": self.closest.to_dict(),
            "starts": self.starts,
            "evaluations": self.evaluations,
        }


def _wrap(angle: np.ndarray) -> np.ndarray:
    """[rad] to (-pi, pi]."""
    wrapped = np.mod(angle + math.pi, 2.0 * math.pi) - math.pi
    return np.where(wrapped == -math.pi, math.pi, wrapped)


def default_starts(problem: RunoutProblem) -> np.ndarray:
    """(K, 3) first guesses ``(vx, vy, omega)``: both senses of turn along the line to rest.

    Each guess makes the vehicle slide with every wheel at full friction
    (deceleration mu g) over a path of ``d + k |dpsi|`` (``k`` the radius of
    gyration: a turn costs work like a slide of that length), CG speed and
    yaw rate stopping together: ``v0 = sqrt(2 mu g s)``, run-out time
    ``T = 2 s / v0``, so ``|v| = 2 d / T`` and ``omega = 2 dpsi / T``.  A
    crude guess (free-rolling wheels dissipate less), only a start.
    """
    (x0, y0), (x1, y1) = problem.start_cg, problem.rest_cg
    d = math.hypot(x1 - x0, y1 - y0)
    line = math.atan2(y1 - y0, x1 - x0) if d > 0.0 else problem.start.yaw
    props = problem.vehicle.post
    gyration = math.sqrt(props.yaw_inertia / props.mass)  # [m]
    dpsi = float(_wrap(np.array(problem.rest.yaw - problem.start.yaw)))
    turns = [dpsi]
    if abs(dpsi) > 1e-9:
        turns.append(dpsi - math.copysign(2.0 * math.pi, dpsi))  # the other way round
    else:
        turns += [2.0 * math.pi, -2.0 * math.pi]
    guesses = []
    for turn in turns:
        path = d + gyration * abs(turn)  # [m]
        if path <= 0.0:
            continue
        v0 = math.sqrt(2.0 * problem.vehicle.friction * G * path)
        time = 2.0 * path / v0
        speed, omega = 2.0 * d / time, 2.0 * turn / time
        for offset in _LINE_OFFSETS:
            guesses.append(
                (speed * math.cos(line + offset), speed * math.sin(line + offset), omega)
            )
    if not guesses:  # rest pose = pose at impact: the vehicle never moved
        guesses.append((0.0, 0.0, 0.0))
    return np.array(guesses, float).reshape(-1, 3)


@dataclass
class _Starts:
    """The live state of every start of every problem (row i: start i)."""

    problem: np.ndarray  # (K,) int, index into the problems
    x: np.ndarray  # (K, 3) current point (vx, vy, omega)
    residual: np.ndarray  # (K, 3) [m] at x: ex, ey, YAW_LENGTH * eyaw
    jacobian: np.ndarray  # (K, 3, 3)
    cost: np.ndarray  # (K,) |residual|^2, inf when the run-out did not stop
    damping: np.ndarray  # (K,)
    active: np.ndarray  # (K,) bool


def _evaluate(
    setups: BatchSetups,
    problems: Sequence[RunoutProblem],
    owner: np.ndarray,
    points: np.ndarray,
    settings: RunoutSettings,
    kernel: str,
) -> dict:
    """Run out ``points`` (M, 3) of the problems ``owner`` (M,) in one batch call."""
    start = np.array([(*p.start_cg, p.start.yaw) for p in problems])[owner]
    starts = BatchStarts(
        x=start[:, 0].copy(),
        y=start[:, 1].copy(),
        yaw=start[:, 2].copy(),
        vx=points[:, 0].copy(),
        vy=points[:, 1].copy(),
        omega=points[:, 2].copy(),
    )
    out = run_out_batch(setups.take(owner), starts, settings, kernel=kernel)
    # back from the CG to R (sim.case.run_outs): R = CG - rot(yaw) cg_offset
    offset = np.array([p.vehicle.post.cg_offset for p in problems])[owner]
    c, s = np.cos(out.yaw), np.sin(out.yaw)
    rx = out.x - (c * offset[:, 0] - s * offset[:, 1])
    ry = out.y - (s * offset[:, 0] + c * offset[:, 1])
    target = np.array([(p.rest.x, p.rest.y, p.rest.yaw) for p in problems])[owner]
    residual = np.stack(
        [rx - target[:, 0], ry - target[:, 1], YAW_LENGTH * _wrap(out.yaw - target[:, 2])], axis=-1
    )
    return {
        "residual": residual,
        "at_rest": np.asarray(out.at_rest, bool),
        "x": rx,
        "y": ry,
        "yaw": out.yaw,
        "time": out.time,
        "turn": out.yaw - start[:, 2],
    }


def _with_columns(points: np.ndarray) -> np.ndarray:
    """(K, 3) -> (4K, 3): each point, then it + FD_STEP along each unknown."""
    steps = np.concatenate([np.zeros((1, 3)), FD_STEP * np.eye(3)])  # (4, 3)
    return (points[:, None, :] + steps[None, :, :]).reshape(-1, 3)


def _split(values: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Residuals of ``_with_columns`` points -> (K, 3) at the points and (K, 3, 3) Jacobians."""
    grouped = values.reshape(count, 4, 3)
    at = grouped[:, 0, :]
    jacobian = (grouped[:, 1:, :] - at[:, None, :]).transpose(0, 2, 1) / FD_STEP  # J[k, i, j]
    return at, jacobian


def _cost(residual: np.ndarray, at_rest: np.ndarray) -> np.ndarray:
    return np.where(at_rest, np.einsum("ki,ki->k", residual, residual), np.inf)


def _step(state: _Starts, rows: np.ndarray) -> np.ndarray:
    """Levenberg-Marquardt steps (Marquardt's diagonal scaling) of the starts ``rows``."""
    jac, res = state.jacobian[rows], state.residual[rows]
    jtj = np.einsum("kia,kib->kab", jac, jac)
    jtr = np.einsum("kia,ki->ka", jac, res)
    diag = np.einsum("kaa->ka", jtj)
    scale = np.maximum(diag, 1e-12 * (1.0 + diag.max(axis=1, keepdims=True)))
    system = jtj + state.damping[rows, None, None] * np.eye(3)[None] * scale[:, :, None]
    try:
        return -np.linalg.solve(system, jtr[..., None])[..., 0]
    except np.linalg.LinAlgError:  # a singular system: fall back to start by start
        steps = np.zeros_like(jtr)
        for k in range(len(rows)):
            steps[k] = -np.linalg.lstsq(system[k], jtr[k], rcond=None)[0]
        return steps


def solve_runouts(
    problems: Sequence[RunoutProblem],
    settings: RunoutSettings,
    *,
    starts: Sequence[np.ndarray | None] | None = None,
    kernel: str = "auto",
    max_iterations: int = MAX_ITERATIONS,
) -> list[InverseRunout]:
    """Invert every problem's run-out, all starts of all problems together.

    ``starts[i]`` (K_i, 3) are problem i's first guesses ``(vx, vy, omega)``
    [m/s, m/s, rad/s]; ``None`` (or no ``starts``) takes ``default_starts``.
    Every iteration is one ``run_out_batch`` call over every live start: a
    trial point (one run-out) for a start whose Jacobian is fresh enough, or
    the three forward-difference columns at its current point for one whose
    last step failed on a Broyden-updated Jacobian.  A start stops when its
    residual is below ``SOLVE_TOLERANCE``, when it stalls, or when it comes
    within ``_SAME_SOLUTION`` of a better live start of the same problem (it
    would find the same solution).  Never raises on an unreachable pose: its
    result has no solutions and names the closest reach.
    """
    if not problems:
        return []
    guesses = [
        default_starts(p)
        if starts is None or starts[i] is None
        else np.asarray(starts[i], float).reshape(-1, 3)
        for i, p in enumerate(problems)
    ]
    setups = BatchSetups.stack([TyreSetup.from_vehicle(p.vehicle) for p in problems])
    owner = np.concatenate([np.full(len(g), i) for i, g in enumerate(guesses)]).astype(int)
    k = len(owner)
    evaluations = np.zeros(len(problems), int)

    def run(owners: np.ndarray, points: np.ndarray) -> dict:
        np.add.at(evaluations, owners, 1)
        return _evaluate(setups, problems, owners, points, settings, kernel)

    x = np.concatenate(guesses)
    first = run(np.repeat(owner, 4), _with_columns(x))
    for _ in range(_BACKTRACKS):  # a start still moving at the time cap: slower until it stops
        moving = np.flatnonzero(~first["at_rest"][::4])
        if moving.size == 0:
            break
        x[moving] *= 0.5
        again = run(np.repeat(owner[moving], 4), _with_columns(x[moving]))
        rows = (4 * moving[:, None] + np.arange(4)[None, :]).ravel()
        for key, value in again.items():
            first[key][rows] = value
    residual, jacobian = _split(first["residual"], k)
    state = _Starts(
        problem=owner,
        x=x,
        residual=residual,
        jacobian=jacobian,
        cost=_cost(residual, first["at_rest"][::4]),
        damping=np.full(k, _DAMPING_START),
        active=np.ones(k, bool),
    )
    fresh = np.ones(k, bool)  # the Jacobian is a finite-difference one, not Broyden-updated
    state.active &= ~(state.cost <= SOLVE_TOLERANCE**2)
    for _ in range(max_iterations):
        _drop_duplicates(state)
        rows = np.flatnonzero(state.active)
        if rows.size == 0:
            break
        # a Broyden-updated Jacobian whose step just failed gets new columns instead of a trial
        refresh, trial_rows = rows[~fresh[rows]], rows[fresh[rows]]
        step = _step(state, trial_rows) if trial_rows.size else np.zeros((0, 3))
        trial = state.x[trial_rows] + step
        points = np.concatenate(
            [trial, _with_columns(state.x[refresh]).reshape(-1, 4, 3)[:, 1:, :].reshape(-1, 3)]
        )
        owners = np.concatenate([owner[trial_rows], np.repeat(owner[refresh], 3)])
        out = run(owners, points)
        n = trial_rows.size
        if refresh.size:
            cols = out["residual"][n:].reshape(-1, 3, 3)  # [start, column j, residual i]
            state.jacobian[refresh] = (cols - state.residual[refresh][:, None, :]).transpose(
                0, 2, 1
            ) / FD_STEP
            fresh[refresh] = True
        if n:
            _take_trial(state, fresh, trial_rows, step, out["residual"][:n], out["at_rest"][:n])
    final = run(owner, state.x)  # the records
    records = [_solution(state.x[i], final, i) for i in range(k)]
    return [
        _result(
            p,
            [r for r, o in zip(records, owner, strict=True) if o == i],
            int(evaluations[i]),
            len(guesses[i]),
        )
        for i, p in enumerate(problems)
    ]


def _take_trial(
    state: _Starts,
    fresh: np.ndarray,
    rows: np.ndarray,
    step: np.ndarray,
    residual: np.ndarray,
    at_rest: np.ndarray,
) -> None:
    """Accept or reject each trial; Broyden's rank-one update of the Jacobian either way."""
    cost = _cost(residual, at_rest)
    better = cost < state.cost[rows]
    moved = at_rest & np.all(np.isfinite(residual), axis=1)
    # Broyden (1965), "good" update: J += (dr - J s) s^T / (s^T s), from any finite trial
    ss = np.einsum("ka,ka->k", step, step)
    use = moved & (ss > 0.0)
    if use.any():
        r, s_, d = rows[use], step[use], residual[use] - state.residual[rows[use]]
        predicted = np.einsum("kia,ka->ki", state.jacobian[r], s_)
        state.jacobian[r] += np.einsum("ki,ka->kia", d - predicted, s_) / ss[use][:, None, None]
    good, bad = rows[better], rows[~better]
    state.x[good], state.residual[good], state.cost[good] = (
        state.x[good] + step[better],
        residual[better],
        cost[better],
    )
    state.damping[good] = np.maximum(state.damping[good] / 3.0, 1e-12)
    state.damping[bad] *= 4.0
    fresh[rows[use]] = False
    fresh[bad] = False  # a failed step: fresh columns before the next one
    tiny = np.sqrt(ss) <= 1e-13 * (1.0 + np.linalg.norm(state.x[rows], axis=1))
    state.active[rows] = ~(
        (state.cost[rows] <= SOLVE_TOLERANCE**2) | (state.damping[rows] > _DAMPING_MAX) | tiny
    )


def _drop_duplicates(state: _Starts) -> None:
    """Stop a live start that has come close to a better live (or solved) start of the same
    problem: it is in the same basin and would only find the same solution again."""
    rows = np.flatnonzero(state.active | (state.cost <= SOLVE_TOLERANCE**2))  # live or solved
    for i in sorted(rows, key=lambda r: state.cost[r]):
        if not (state.active[i] or state.cost[i] <= SOLVE_TOLERANCE**2):
            continue
        same = rows[(state.problem[rows] == state.problem[i]) & (rows != i) & state.active[rows]]
        if same.size == 0:
            continue
        gap = np.linalg.norm(state.x[same] - state.x[i], axis=1)
        close = same[
            (gap <= _MERGE * (1.0 + np.linalg.norm(state.x[i])))
            & (state.cost[same] >= state.cost[i])
        ]
        state.active[close] = False


def _solution(x: np.ndarray, out: dict, i: int) -> RunoutSolution:
    ex, ey, eyaw = out["residual"][i]
    return RunoutSolution(
        velocity=(float(x[0]), float(x[1])),
        yaw_rate=float(x[2]),
        rest=Pose(float(out["x"][i]), float(out["y"][i]), float(out["yaw"][i])),
        position_error=math.hypot(float(ex), float(ey)),
        yaw_error=float(eyaw) / YAW_LENGTH,
        at_rest=bool(out["at_rest"][i]),
        turn=float(out["turn"][i]),
        duration=float(out["time"][i]),
    )


def _badness(s: RunoutSolution) -> float:
    if not s.at_rest:
        return math.inf
    return math.hypot(s.position_error, YAW_LENGTH * s.yaw_error)


def _distinct(found: list[RunoutSolution]) -> list[RunoutSolution]:
    """One of each group of solutions that landed on the same velocity (the best of it)."""
    kept: list[RunoutSolution] = []
    for s in sorted(found, key=_badness):
        v = np.array([*s.velocity, s.yaw_rate])
        if all(
            np.linalg.norm(v - np.array([*o.velocity, o.yaw_rate]))
            > _SAME_SOLUTION * (1.0 + np.linalg.norm(v))
            for o in kept
        ):
            kept.append(s)
    return kept


def _result(
    problem: RunoutProblem, found: list[RunoutSolution], evaluations: int, starts: int
) -> InverseRunout:
    reached = _distinct([s for s in found if s.reached])
    reached.sort(key=lambda s: abs(s.turn))  # the least turning first
    closest = min(found, key=lambda s: (_badness(s), s.position_error))
    return InverseRunout(
        problem=problem,
        solutions=tuple(reached),
        closest=reached[0] if reached else closest,
        starts=starts,
        evaluations=evaluations,
    )


def solve_runout(
    problem: RunoutProblem,
    settings: RunoutSettings,
    *,
    starts: np.ndarray | None = None,
    kernel: str = "auto",
) -> InverseRunout:
    """``solve_runouts`` for one problem."""
    return solve_runouts([problem], settings, starts=[starts], kernel=kernel)[0]
