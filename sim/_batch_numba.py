"""Compiled batch kernel (numba): a few vehicles side by side per loop, both step schemes.

Imported only when numba is installed (see ``sim.batch.run_out_batch``).  The
tyre law is ``sim.tyres.wheel_force_lean`` itself, compiled (tests prove it
equals ``sim.tyres.wheel_force``); the loop body repeats ``sim.tyres.body_force``
and the step of ``sim.engine_pymunk`` operation for operation, so the results
match the pymunk engine to round-off.

Two entry points share one loop over a small group of vehicles
(``_run_group``): ``_advance_serial`` and ``_advance_parallel`` (``prange`` over
groups, numba's thread pool).  Each vehicle is advanced by itself, in the same
arithmetic, so the result does not depend on the thread count or the grouping;
tests check it bit for bit.

Every function is compiled with ``error_model="numpy"``: numba's default ("python")
tests each float division for a zero divisor to raise ZeroDivisionError, and those
branches keep the loop from being optimised; the results are the same bit for bit
(docs/performance.md, "Where the figures in the code went").  No divisor here can be
zero: masses, inertias and v_eps are checked positive when a scenario is loaded.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from crashrecon.sim.settings import INTEGRATORS, RunoutSettings
from crashrecon.sim.tyres import wheel_force_lean

_wheel_force = numba.njit(cache=True, inline="always", error_model="numpy")(wheel_force_lean)
_TRAPEZOID = INTEGRATORS.index("trapezoid")


@numba.njit(cache=True, inline="always", error_model="numpy")
def _body_force(k, pa, ux, uy, w, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu,
                rolling, alpha_max, v_eps):
    """sim.tyres.body_force for vehicle k: ground-frame force [N] and yaw moment [N m],
    and the cosine and sine of the yaw ``pa`` it turned them with (the marks reuse them)."""
    c = math.cos(pa)
    s = math.sin(pa)
    vbx = c * ux + s * uy
    vby = c * uy - s * ux
    fx = 0.0
    fy = 0.0
    mz = 0.0
    for i in range(4):
        rx = wheel_x[k, i]
        ry = wheel_y[k, i]
        wfx, wfy = _wheel_force(
            vbx - w * ry, vby + w * rx, cos_steer[k, i], sin_steer[k, i],
            load[k, i], mu[k], rolling[k], alpha_max[k], blocked[k, i], v_eps,
        )
        fx += wfx
        fy += wfy
        mz += rx * wfy - ry * wfx
    return c * fx - s * fy, s * fx + c * fy, mz, c, s


# columns of a group's state array: pose, velocity, acceleration (trapezoid), 1/m, 1/J
_X, _Y, _YAW, _VX, _VY, _OMEGA, _AX, _AY, _AW, _INV_M, _INV_J = range(11)
GROUP = 4  # [vehicles] advanced side by side in one step loop (see _run_group)
_COS, _SIN = 11, 12  # the marked kernel's two more columns: cos and sin of the new yaw


@numba.njit(cache=True, inline="always", error_model="numpy")
def _trapezoid_step(s, g, k, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling,
                    alpha_max, dt, v_eps):
    """One "trapezoid" step of vehicle k, row g of the state ``s``, in sim.engine_pymunk's order.

    Returns cos and sin of the new yaw (computed for the tyre forces anyway).
    """
    ux, uy, w = s[g, _VX], s[g, _VY], s[g, _OMEGA]
    ax, ay, aw = s[g, _AX], s[g, _AY], s[g, _AW]
    qx = ux + ax * dt  # predicted velocity
    qy = uy + ay * dt
    qw = w + aw * dt
    px = s[g, _X] + ((ux + qx) * 0.5) * dt
    py = s[g, _Y] + ((uy + qy) * 0.5) * dt
    pa = s[g, _YAW] + ((w + qw) * 0.5) * dt
    fx, fy, mz, cos_pa, sin_pa = _body_force(k, pa, qx, qy, qw, wheel_x, wheel_y, cos_steer,
                                             sin_steer, load, blocked, mu, rolling, alpha_max,
                                             v_eps)
    bx = fx * s[g, _INV_M]
    by = fy * s[g, _INV_M]
    bw = mz * s[g, _INV_J]
    s[g, _VX] = ux + ((ax + bx) * 0.5) * dt
    s[g, _VY] = uy + ((ay + by) * 0.5) * dt
    s[g, _OMEGA] = w + ((aw + bw) * 0.5) * dt
    s[g, _AX], s[g, _AY], s[g, _AW] = bx, by, bw  # the next step's start acceleration
    s[g, _X], s[g, _Y], s[g, _YAW] = px, py, pa
    return cos_pa, sin_pa


@numba.njit(cache=True, inline="always", error_model="numpy")
def _euler_step(s, g, k, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling,
                alpha_max, dt, v_eps):
    """One "euler" step (Chipmunk's order) of vehicle k, row g of the state ``s``; returns
    cos and sin of the new yaw, as ``_trapezoid_step``."""
    ux, uy, w = s[g, _VX], s[g, _VY], s[g, _OMEGA]
    px = s[g, _X] + ux * dt
    py = s[g, _Y] + uy * dt
    pa = s[g, _YAW] + w * dt
    fx, fy, mz, cos_pa, sin_pa = _body_force(k, pa, ux, uy, w, wheel_x, wheel_y, cos_steer,
                                             sin_steer, load, blocked, mu, rolling, alpha_max,
                                             v_eps)
    s[g, _VX] = ux + (fx * s[g, _INV_M]) * dt
    s[g, _VY] = uy + (fy * s[g, _INV_M]) * dt
    s[g, _OMEGA] = w + (mz * s[g, _INV_J]) * dt
    s[g, _X], s[g, _Y], s[g, _YAW] = px, py, pa
    return cos_pa, sin_pa


@numba.njit(cache=True, error_model="numpy")
def _run_group(
    first, count, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out, rest_out,
):
    """Vehicles first .. first + count - 1 to rest, side by side.

    One vehicle's steps form a chain (each needs the last one's velocity), so the
    CPU waits on its latencies; the steps of a few independent vehicles in one loop
    (``GROUP``) fill those waits.  Each vehicle still takes its own steps in its own
    arithmetic, so its result is the same bit for bit.  The scheme is a flag tested
    here, beside each step, where the compiler can hoist it out of the loop; inside
    one step function for both schemes it would be tested at every step.  (The
    measured gains: docs/performance.md, "What makes it fast".)
    """
    s = np.empty((count, 11))
    live = np.ones(count, dtype=np.bool_)
    stop = np.full(count, max_steps)
    for g in range(count):
        k = first + g
        s[g, _X], s[g, _Y], s[g, _YAW] = x[k], y[k], yaw[k]
        s[g, _VX], s[g, _VY], s[g, _OMEGA] = vx[k], vy[k], omega[k]
        s[g, _INV_M], s[g, _INV_J] = 1.0 / mass[k], 1.0 / inertia[k]
        # trapezoid: the acceleration at the start (then each step's end-of-step one, reused)
        fx, fy, mz, _, _ = _body_force(k, yaw[k], vx[k], vy[k], omega[k], wheel_x, wheel_y,
                                       cos_steer, sin_steer, load, blocked, mu, rolling,
                                       alpha_max, v_eps)
        s[g, _AX], s[g, _AY], s[g, _AW] = fx * s[g, _INV_M], fy * s[g, _INV_M], mz * s[g, _INV_J]
    trapezoid = scheme == _TRAPEZOID
    moving = count
    for step in range(1, max_steps + 1):
        for g in range(count):
            if live[g] and trapezoid:
                _trapezoid_step(s, g, first + g, wheel_x, wheel_y, cos_steer, sin_steer, load,
                                blocked, mu, rolling, alpha_max, dt, v_eps)
            elif live[g]:
                _euler_step(s, g, first + g, wheel_x, wheel_y, cos_steer, sin_steer, load,
                            blocked, mu, rolling, alpha_max, dt, v_eps)
        for g in range(count):
            ux, uy = s[g, _VX], s[g, _VY]
            if live[g] and (math.sqrt(ux * ux + uy * uy) < rest_speed
                            and abs(s[g, _OMEGA]) < rest_yaw_rate):
                live[g] = False
                stop[g] = step
                moving -= 1
        if moving == 0:
            break
    for g in range(count):
        k = first + g
        x[k], y[k], yaw[k] = s[g, _X], s[g, _Y], s[g, _YAW]
        time_out[k] = stop[g] * dt
        rest_out[k] = not live[g]


@numba.njit(cache=True, error_model="numpy")
def _advance_serial(
    wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out, rest_out, group,
):
    n = x.shape[0]
    for first in range(0, n, group):
        _run_group(first, min(group, n - first), wheel_x, wheel_y, cos_steer, sin_steer, load,
                   blocked, mu, rolling, alpha_max, mass, inertia, x, y, yaw, vx, vy, omega, dt,
                   max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out,
                   rest_out)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _advance_parallel(
    wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out, rest_out, group,
):
    n = x.shape[0]
    for j in numba.prange((n + group - 1) // group):
        first = j * group
        _run_group(first, min(group, n - first), wheel_x, wheel_y, cos_steer, sin_steer, load,
                   blocked, mu, rolling, alpha_max, mass, inertia, x, y, yaw, vx, vy, omega, dt,
                   max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out,
                   rest_out)


# ---- the same loop with mark points (sim.marks): a kernel of its own, so that a run-out
# without marks runs the code above unchanged and pays nothing for them


@numba.njit(cache=True, inline="always", error_model="numpy")
def _nearest_marks(x, y, c, sn, k, mark_bx, mark_by, mark_gx, mark_gy, mark_count, mark_d2):
    """Keep the smallest squared distance of each mark of vehicle k at CG (x, y), yaw of
    cosine c and sine sn.

    The arithmetic of sim.marks.ground_point and BatchMarks.squared_distances, in their order.
    """
    for m in range(mark_count[k]):
        dx = x + c * mark_bx[k, m] - sn * mark_by[k, m] - mark_gx[k, m]
        dy = y + sn * mark_bx[k, m] + c * mark_by[k, m] - mark_gy[k, m]
        d2 = dx * dx + dy * dy
        if d2 < mark_d2[k, m]:
            mark_d2[k, m] = d2


@numba.njit(cache=True, error_model="numpy")
def _run_group_marked(
    first, count, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out, rest_out,
    mark_bx, mark_by, mark_gx, mark_gy, mark_count, mark_d2,
):
    """``_run_group`` step for step, and after every step (and at the start) the marks."""
    s = np.empty((count, 13))  # _run_group's columns, then cos and sin of the yaw
    live = np.ones(count, dtype=np.bool_)
    stop = np.full(count, max_steps)
    for g in range(count):
        k = first + g
        s[g, _X], s[g, _Y], s[g, _YAW] = x[k], y[k], yaw[k]
        s[g, _VX], s[g, _VY], s[g, _OMEGA] = vx[k], vy[k], omega[k]
        s[g, _INV_M], s[g, _INV_J] = 1.0 / mass[k], 1.0 / inertia[k]
        fx, fy, mz, _, _ = _body_force(k, yaw[k], vx[k], vy[k], omega[k], wheel_x, wheel_y,
                                       cos_steer, sin_steer, load, blocked, mu, rolling,
                                       alpha_max, v_eps)
        s[g, _AX], s[g, _AY], s[g, _AW] = fx * s[g, _INV_M], fy * s[g, _INV_M], mz * s[g, _INV_J]
        _nearest_marks(x[k], y[k], math.cos(yaw[k]), math.sin(yaw[k]), k, mark_bx, mark_by,
                       mark_gx, mark_gy, mark_count, mark_d2)
    trapezoid = scheme == _TRAPEZOID
    moving = count
    for step in range(1, max_steps + 1):
        for g in range(count):
            if live[g] and trapezoid:
                s[g, _COS], s[g, _SIN] = _trapezoid_step(
                    s, g, first + g, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu,
                    rolling, alpha_max, dt, v_eps)
            elif live[g]:
                s[g, _COS], s[g, _SIN] = _euler_step(
                    s, g, first + g, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu,
                    rolling, alpha_max, dt, v_eps)
        # the marks in a loop of their own: inside the one above, their stores would keep
        # the group's steps from overlapping (measured: 3 times the time of the plain kernel)
        for g in range(count):
            if live[g]:
                _nearest_marks(s[g, _X], s[g, _Y], s[g, _COS], s[g, _SIN], first + g, mark_bx,
                               mark_by, mark_gx, mark_gy, mark_count, mark_d2)
        for g in range(count):
            ux, uy = s[g, _VX], s[g, _VY]
            if live[g] and (math.sqrt(ux * ux + uy * uy) < rest_speed
                            and abs(s[g, _OMEGA]) < rest_yaw_rate):
                live[g] = False
                stop[g] = step
                moving -= 1
        if moving == 0:
            break
    for g in range(count):
        k = first + g
        x[k], y[k], yaw[k] = s[g, _X], s[g, _Y], s[g, _YAW]
        time_out[k] = stop[g] * dt
        rest_out[k] = not live[g]


@numba.njit(cache=True, error_model="numpy")
def _advance_serial_marked(
    wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out, rest_out, group,
    mark_bx, mark_by, mark_gx, mark_gy, mark_count, mark_d2,
):
    n = x.shape[0]
    for first in range(0, n, group):
        _run_group_marked(first, min(group, n - first), wheel_x, wheel_y, cos_steer, sin_steer,
                          load, blocked, mu, rolling, alpha_max, mass, inertia, x, y, yaw, vx, vy,
                          omega, dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme,
                          time_out, rest_out, mark_bx, mark_by, mark_gx, mark_gy, mark_count,
                          mark_d2)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _advance_parallel_marked(
    wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out, rest_out, group,
    mark_bx, mark_by, mark_gx, mark_gy, mark_count, mark_d2,
):
    n = x.shape[0]
    for j in numba.prange((n + group - 1) // group):
        first = j * group
        _run_group_marked(first, min(group, n - first), wheel_x, wheel_y, cos_steer, sin_steer,
                          load, blocked, mu, rolling, alpha_max, mass, inertia, x, y, yaw, vx, vy,
                          omega, dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme,
                          time_out, rest_out, mark_bx, mark_by, mark_gx, mark_gy, mark_count,
                          mark_d2)


def _group_size(vehicles: int, threads: int) -> int:
    """GROUP, or fewer vehicles per group so each thread gets at least four groups.

    prange hands each thread an equal count of groups; with few groups per thread,
    one long run-out in a thread's share holds the whole call up.
    """
    return max(1, min(GROUP, vehicles // (4 * threads))) if threads > 1 else GROUP


def run_out_numba(setups, starts, settings: RunoutSettings, threads: int = 1, marks=None):
    """Every vehicle to rest; ``threads`` > 1 runs the vehicles on that many threads.

    ``marks`` (``sim.marks.BatchMarks``) switches to the kernel that also keeps each mark's
    nearest distance (``BatchRest.mark_distance``); without, the plain kernel runs.
    """
    from crashrecon.sim.batch import BatchRest

    x, y, yaw = (np.array(a, dtype=np.float64) for a in (starts.x, starts.y, starts.yaw))
    n = x.shape[0]
    time = np.empty(n)
    at_rest = np.zeros(n, dtype=np.bool_)
    if threads > 1:
        threads = min(threads, numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        numba.set_num_threads(threads)
    c = np.ascontiguousarray
    arguments = (
        c(setups.wheel_x, np.float64), c(setups.wheel_y, np.float64),
        c(setups.cos_steer, np.float64), c(setups.sin_steer, np.float64),
        c(setups.load, np.float64), c(setups.blocked, np.float64), c(setups.mu, np.float64),
        c(setups.rolling, np.float64), c(setups.alpha_max, np.float64),
        c(setups.mass, np.float64), c(setups.yaw_inertia, np.float64), x, y, yaw,
        c(starts.vx, np.float64), c(starts.vy, np.float64), c(starts.omega, np.float64),
        float(settings.dt), int(settings.max_steps), float(settings.rest_speed),
        float(settings.rest_yaw_rate), float(settings.regularisation_speed),
        INTEGRATORS.index(settings.integrator), time, at_rest, _group_size(n, threads),
    )
    distance = None
    if marks is None:
        (_advance_parallel if threads > 1 else _advance_serial)(*arguments)
    else:
        d2 = np.full(marks.body_x.shape, np.inf)
        (_advance_parallel_marked if threads > 1 else _advance_serial_marked)(
            *arguments, c(marks.body_x, np.float64), c(marks.body_y, np.float64),
            c(marks.ground_x, np.float64), c(marks.ground_y, np.float64),
            c(marks.count, np.int64), d2)
        distance = np.where(marks.unused(), np.nan, np.sqrt(d2))
    # the time cap is reported as max_time exactly, as the other engines do
    time = np.where(at_rest, time, settings.max_time)
    return BatchRest(x=x, y=y, yaw=yaw, time=time, at_rest=at_rest, mark_distance=distance)


def compile_kernels(*, marks: bool = False) -> None:
    """Compile (or load from numba's cache) both kernels for float64 arrays, running neither;
    with ``marks``, the two kernels with mark points as well."""
    f2, f1 = numba.types.float64[:, ::1], numba.types.float64[::1]
    signature = (f2, f2, f2, f2, f2, f2, f1, f1, f1, f1, f1, f1, f1, f1, f1, f1, f1,
                 numba.types.float64, numba.types.int64, numba.types.float64,
                 numba.types.float64, numba.types.float64, numba.types.int64, f1,
                 numba.types.boolean[::1], numba.types.int64)
    _advance_serial.compile(signature)
    _advance_parallel.compile(signature)
    if marks:
        marked = (*signature, f2, f2, f2, f2, numba.types.int64[::1], f2)
        _advance_serial_marked.compile(marked)
        _advance_parallel_marked.compile(marked)
