"""Compiled batch kernel (numba): one vehicle at a time, Chipmunk's step order.

Imported only when numba is installed (see ``sim.batch.run_out_batch``).  The
tyre law is ``sim.tyres.wheel_force`` itself, compiled; the loop body repeats
``sim.tyres.body_force`` and ``sim.engine_pymunk._TyreCallback`` operation
for operation, so the results match the pymunk engine to round-off.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sim.settings import RunoutSettings
from sim.tyres import wheel_force

_wheel_force = numba.njit(cache=True, inline="always")(wheel_force)


@numba.njit(cache=True)
def _advance(
    wheel_x, wheel_y, cos_steer, sin_steer, load, blocked, mu, rolling, alpha_max,
    mass, inertia, x, y, yaw, vx, vy, omega,
    dt, max_steps, rest_speed, rest_yaw_rate, v_eps, time_out, rest_out,
):  # fmt: skip
    for k in range(x.shape[0]):
        px, py, pa = x[k], y[k], yaw[k]
        ux, uy, w = vx[k], vy[k], omega[k]
        inv_m = 1.0 / mass[k]
        inv_j = 1.0 / inertia[k]
        rest = False
        stop = max_steps
        for step in range(1, max_steps + 1):
            px = px + ux * dt
            py = py + uy * dt
            pa = pa + w * dt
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
            gx = c * fx - s * fy
            gy = s * fx + c * fy
            ux = ux + (gx * inv_m) * dt
            uy = uy + (gy * inv_m) * dt
            w = w + (mz * inv_j) * dt
            if math.sqrt(ux * ux + uy * uy) < rest_speed and abs(w) < rest_yaw_rate:
                rest = True
                stop = step
                break
        x[k], y[k], yaw[k] = px, py, pa
        time_out[k] = stop * dt
        rest_out[k] = rest


def run_out_numba(setups, starts, settings: RunoutSettings):
    from sim.batch import BatchRest

    x, y, yaw = (np.array(a, dtype=float) for a in (starts.x, starts.y, starts.yaw))
    n = x.shape[0]
    time = np.empty(n)
    at_rest = np.zeros(n, dtype=np.bool_)
    _advance(
        setups.wheel_x, setups.wheel_y, setups.cos_steer, setups.sin_steer, setups.load,
        setups.blocked, setups.mu, setups.rolling, setups.alpha_max,
        setups.mass, setups.yaw_inertia, x, y, yaw,
        np.asarray(starts.vx, float), np.asarray(starts.vy, float),
        np.asarray(starts.omega, float),
        settings.dt, settings.max_steps, settings.rest_speed, settings.rest_yaw_rate,
        settings.regularisation_speed, time, at_rest,
    )  # fmt: skip
    # the time cap is reported as max_time exactly, as the other engines do
    time = np.where(at_rest, time, settings.max_time)
    return BatchRest(x=x, y=y, yaw=yaw, time=time, at_rest=at_rest)
