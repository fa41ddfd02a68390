"""Batch run-out: many vehicles advanced at once, the same physics as pymunk.

The tyre forces come from ``sim.tyres.wheel_force`` (the function the pymunk
callback calls) and every step follows Chipmunk's order and arithmetic:

    position += velocity * dt          (cpBodyUpdatePosition, old velocity)
    velocity += (force * (1/m)) * dt   (cpBodyUpdateVelocity, force at the new pose)
    rest test on the new velocity      (sim.engine_pymunk._TyreCallback)

so both engines give the same rest positions to round-off.  Two kernels:
numba (compiled, one vehicle at a time) when numba is installed, and a pure
numpy one (all vehicles in lock-step, finished ones dropped every few
hundred steps) that is always available.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.settings import RunoutSettings
from sim.tyres import TyreSetup, wheel_force

_COMPACT_EVERY = 200  # [steps] how often the numpy kernel drops vehicles at rest


@dataclass(frozen=True)
class BatchSetups:
    """Struct-of-arrays form of N ``TyreSetup`` (wheel arrays are (N, 4))."""

    mass: np.ndarray
    yaw_inertia: np.ndarray
    wheel_x: np.ndarray
    wheel_y: np.ndarray
    cos_steer: np.ndarray
    sin_steer: np.ndarray
    load: np.ndarray
    blocked: np.ndarray
    mu: np.ndarray
    rolling: np.ndarray
    alpha_max: np.ndarray

    @classmethod
    def stack(cls, setups: list[TyreSetup]) -> BatchSetups:
        def column(name: str) -> np.ndarray:
            return np.ascontiguousarray([getattr(s, name) for s in setups], dtype=float)

        return cls(**{name: column(name) for name in cls.__dataclass_fields__})

    def __len__(self) -> int:
        return len(self.mass)

    def take(self, idx: np.ndarray) -> BatchSetups:
        """The setups of the vehicles ``idx``, in that order."""
        return BatchSetups(**{name: getattr(self, name)[idx] for name in self.__dataclass_fields__})


@dataclass(frozen=True)
class BatchStarts:
    """Post-impact CG states, each an (N,) array."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    omega: np.ndarray


@dataclass(frozen=True)
class BatchRest:
    """Rest of N vehicles: CG [m], yaw [rad] (unwrapped), time [s], at_rest flags."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    time: np.ndarray
    at_rest: np.ndarray


def numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def warm_up(kernel: str = "auto") -> None:
    """Compile (or load from cache) the batch kernel now, in this process.

    Worker processes forked afterwards inherit the compiled code instead of
    each importing numba and loading the kernel again (about a second each).
    """
    if kernel == "auto":
        kernel = "numba" if numba_available() else "numpy"
    if kernel == "numba":
        from sim._batch_numba import run_out_numba

        one = np.ones((1, 4))
        setups = BatchSetups(mass=np.ones(1), yaw_inertia=np.ones(1), wheel_x=one, wheel_y=one,
                             cos_steer=one, sin_steer=0 * one, load=one, blocked=one,
                             mu=np.ones(1), rolling=np.zeros(1), alpha_max=np.ones(1))  # fmt: skip
        zero = np.zeros(1)
        run_out_numba(setups, BatchStarts(zero, zero, zero, zero, zero, zero), RunoutSettings())


def run_out_batch(
    setups: BatchSetups,
    starts: BatchStarts,
    settings: RunoutSettings,
    *,
    kernel: str = "auto",
) -> BatchRest:
    """Advance every vehicle to rest or to the time cap.

    ``kernel`` is ``"numba"``, ``"numpy"`` or ``"auto"`` (numba when installed).
    """
    if kernel == "auto":
        kernel = "numba" if numba_available() else "numpy"
    if kernel == "numba":
        from sim._batch_numba import run_out_numba

        return run_out_numba(setups, starts, settings)
    if kernel == "numpy":
        return _run_out_numpy(setups, starts, settings)
    raise ValueError(f"unknown batch kernel {kernel!r}: expected 'auto', 'numba' or 'numpy'")


def body_force_arrays(s: BatchSetups, yaw, vx, vy, omega, v_eps):
    """Vectorised ``sim.tyres.body_force`` for every vehicle of ``s``: same sums, same order."""
    c, sn = np.cos(yaw), np.sin(yaw)
    vbx = c * vx + sn * vy
    vby = c * vy - sn * vx
    rx, ry = s.wheel_x, s.wheel_y
    wfx, wfy = wheel_force(
        vbx[:, None] - omega[:, None] * ry,
        vby[:, None] + omega[:, None] * rx,
        s.cos_steer,
        s.sin_steer,
        s.load,
        s.mu[:, None],
        s.rolling[:, None],
        s.alpha_max[:, None],
        s.blocked,
        v_eps,
    )
    fx = fy = mz = 0.0
    for i in range(4):  # left-to-right sum, as the scalar loop does
        fx = fx + wfx[:, i]
        fy = fy + wfy[:, i]
        mz = mz + (rx[:, i] * wfy[:, i] - ry[:, i] * wfx[:, i])
    return c * fx - sn * fy, sn * fx + c * fy, mz


def _run_out_numpy(setups: BatchSetups, starts: BatchStarts, settings: RunoutSettings) -> BatchRest:
    n = len(setups)
    x, y, yaw = (np.array(a, dtype=float) for a in (starts.x, starts.y, starts.yaw))
    vx, vy, omega = (np.array(a, dtype=float) for a in (starts.vx, starts.vy, starts.omega))
    time = np.full(n, settings.max_time)
    at_rest = np.zeros(n, dtype=bool)
    dt = settings.dt

    # the moving vehicles' setups, re-taken only when finished ones are dropped, so the
    # step loop does no fancy indexing
    active = np.arange(n)
    moving = setups
    inv_mass, inv_inertia = 1.0 / moving.mass, 1.0 / moving.yaw_inertia
    ax, ay, ayaw = x.copy(), y.copy(), yaw.copy()
    avx, avy, aom = vx.copy(), vy.copy(), omega.copy()
    arest = np.zeros(n, dtype=bool)
    for step in range(1, settings.max_steps + 1):
        ax = ax + avx * dt
        ay = ay + avy * dt
        ayaw = ayaw + aom * dt
        fx, fy, mz = body_force_arrays(moving, ayaw, avx, avy, aom, settings.regularisation_speed)
        avx = avx + (fx * inv_mass) * dt
        avy = avy + (fy * inv_mass) * dt
        aom = aom + (mz * inv_inertia) * dt
        stopped = (np.sqrt(avx * avx + avy * avy) < settings.rest_speed) & (
            np.abs(aom) < settings.rest_yaw_rate
        )
        # a vehicle at zero velocity feels zero tyre force, so it stays exactly put
        newly = stopped & ~arest
        if newly.any():
            time[active[newly]] = step * dt
            arest |= newly
            avx = np.where(stopped, 0.0, avx)
            avy = np.where(stopped, 0.0, avy)
            aom = np.where(stopped, 0.0, aom)
        last = step == settings.max_steps
        if step % _COMPACT_EVERY == 0 or arest.all() or last:
            x[active], y[active], yaw[active] = ax, ay, ayaw
            at_rest[active] = arest
            keep = ~arest
            active = active[keep]
            ax, ay, ayaw = ax[keep], ay[keep], ayaw[keep]
            avx, avy, aom = avx[keep], avy[keep], aom[keep]
            arest = arest[keep]
            if active.size == 0:
                break
            moving = setups.take(active)
            inv_mass, inv_inertia = 1.0 / moving.mass, 1.0 / moving.yaw_inertia
    return BatchRest(x=x, y=y, yaw=yaw, time=time, at_rest=at_rest)
