"""Compiled batch kernel (numba): one vehicle per loop iteration, both step schemes.

Imported only when numba is installed (see ``sim.batch.run_out_batch``).  The
tyre law is ``sim.tyres.wheel_force_lean`` itself, compiled (tests prove it
equals ``sim.tyres.wheel_force``); the loop body repeats ``sim.tyres.body_force``
and the step of ``sim.engine_pymunk`` operation for operation, so the results
match the pymunk engine to round-off.

Two entry points share one inlined vehicle loop: ``_advance_serial`` and
``_advance_parallel`` (``prange`` over vehicles, numba's thread pool).  Each
vehicle is advanced by itself, in the same arithmetic, so the result does not
depend on the thread count; tests check it bit for bit.

Every function is compiled with ``error_model="numpy"``: numba's default ("python")
tests each float division for a zero divisor to raise ZeroDivisionError, and those
branches kept the serial loop from being optimised (291 against 131 ns per
vehicle-step on one thread, bit-identical results).  No divisor here can be zero:
masses, inertias and v_eps are checked positive when a scenario is loaded.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sim.settings import INTEGRATORS, RunoutSettings
from sim.tyres import wheel_force_lean

_wheel_force = numba.njit(cache=True, inline="always", error_model="numpy")(wheel_force_lean)
_TRAPEZOID = INTEGRATORS.index("trapezoid")


@numba.njit(cache=True, inline="always", error_model="numpy")
def _body_force(k, pa, ux, uy, w, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu,
                rolling, alpha_max, v_eps):  # fmt: skip
    """sim.tyres.body_force for vehicle k: ground-frame force [N] and yaw moment [N m]."""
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
        )  # fmt: skip
        fx += wfx
        fy += wfy
        mz += rx * wfy - ry * wfx
    return c * fx - s * fy, s * fx + c * fy, mz


@numba.njit(cache=True, inline="always", error_model="numpy")
def _run_one(
    k, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out, rest_out,
):  # fmt: skip
    px, py, pa = x[k], y[k], yaw[k]
    ux, uy, w = vx[k], vy[k], omega[k]
    inv_m = 1.0 / mass[k]
    inv_j = 1.0 / inertia[k]
    rest = False
    stop = max_steps
    # trapezoid: the acceleration at the start (then each step's end-of-step one, reused)
    fx, fy, mz = _body_force(k, pa, ux, uy, w, wheel_x, wheel_y, cos_steer, sin_steer,
                             load, blocked, mu, rolling, alpha_max, v_eps)  # fmt: skip
    ax = fx * inv_m
    ay = fy * inv_m
    aw = mz * inv_j
    for step in range(1, max_steps + 1):
        if scheme == _TRAPEZOID:
            qx = ux + ax * dt  # predicted velocity
            qy = uy + ay * dt
            qw = w + aw * dt
            px = px + ((ux + qx) * 0.5) * dt
            py = py + ((uy + qy) * 0.5) * dt
            pa = pa + ((w + qw) * 0.5) * dt
            fx, fy, mz = _body_force(k, pa, qx, qy, qw, wheel_x, wheel_y, cos_steer, sin_steer,
                                     load, blocked, mu, rolling, alpha_max, v_eps)  # fmt: skip
            bx = fx * inv_m
            by = fy * inv_m
            bw = mz * inv_j
            ux = ux + ((ax + bx) * 0.5) * dt
            uy = uy + ((ay + by) * 0.5) * dt
            w = w + ((aw + bw) * 0.5) * dt
            ax = bx
            ay = by
            aw = bw
        else:
            px = px + ux * dt
            py = py + uy * dt
            pa = pa + w * dt
            fx, fy, mz = _body_force(k, pa, ux, uy, w, wheel_x, wheel_y, cos_steer, sin_steer,
                                     load, blocked, mu, rolling, alpha_max, v_eps)  # fmt: skip
            ux = ux + (fx * inv_m) * dt
            uy = uy + (fy * inv_m) * dt
            w = w + (mz * inv_j) * dt
        if math.sqrt(ux * ux + uy * uy) < rest_speed and abs(w) < rest_yaw_rate:
            rest = True
            stop = step
            break
    x[k], y[k], yaw[k] = px, py, pa
    time_out[k] = stop * dt
    rest_out[k] = rest


@numba.njit(cache=True, error_model="numpy")
def _advance_serial(
    wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out, rest_out,
):  # fmt: skip
    for k in range(x.shape[0]):
        _run_one(k, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling,
                 alpha_max, mass, inertia, x, y, yaw, vx, vy, omega, dt, max_steps, rest_speed,
                 rest_yaw_rate, v_eps, scheme, time_out, rest_out)  # fmt: skip


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _advance_parallel(
    wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, scheme, time_out, rest_out,
):  # fmt: skip
    for k in numba.prange(x.shape[0]):
        _run_one(k, wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling,
                 alpha_max, mass, inertia, x, y, yaw, vx, vy, omega, dt, max_steps, rest_speed,
                 rest_yaw_rate, v_eps, scheme, time_out, rest_out)  # fmt: skip


def run_out_numba(setups, starts, settings: RunoutSettings, threads: int = 1):
    """Every vehicle to rest; ``threads`` > 1 runs the vehicles on that many threads."""
    from sim.batch import BatchRest

    x, y, yaw = (np.array(a, dtype=np.float64) for a in (starts.x, starts.y, starts.yaw))
    n = x.shape[0]
    time = np.empty(n)
    at_rest = np.zeros(n, dtype=np.bool_)
    if threads > 1:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
        advance = _advance_parallel
    else:
        advance = _advance_serial
    c = np.ascontiguousarray
    advance(
        c(setups.wheel_x, np.float64), c(setups.wheel_y, np.float64),
        c(setups.cos_steer, np.float64), c(setups.sin_steer, np.float64),
        c(setups.load, np.float64), c(setups.blocked, np.float64), c(setups.mu, np.float64),
        c(setups.rolling, np.float64), c(setups.alpha_max, np.float64),
        c(setups.mass, np.float64), c(setups.yaw_inertia, np.float64), x, y, yaw,
        c(starts.vx, np.float64), c(starts.vy, np.float64), c(starts.omega, np.float64),
        float(settings.dt), int(settings.max_steps), float(settings.rest_speed),
        float(settings.rest_yaw_rate), float(settings.regularisation_speed),
        INTEGRATORS.index(settings.integrator), time, at_rest,
    )  # fmt: skip
    # the time cap is reported as max_time exactly, as the other engines do
    time = np.where(at_rest, time, settings.max_time)
    return BatchRest(x=x, y=y, yaw=yaw, time=time, at_rest=at_rest)


def compile_kernels() -> None:
    """Compile (or load from numba's cache) both kernels for float64 arrays, running neither."""
    f2, f1 = numba.types.float64[:, ::1], numba.types.float64[::1]
    signature = (f2, f2, f2, f2, f2, f2, f1, f1, f1, f1, f1, f1, f1, f1, f1, f1, f1,
                 numba.types.float64, numba.types.int64, numba.types.float64,
                 numba.types.float64, numba.types.float64, numba.types.int64, f1,
                 numba.types.boolean[::1])  # fmt: skip
    _advance_serial.compile(signature)
    _advance_parallel.compile(signature)
