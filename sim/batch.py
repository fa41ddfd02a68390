"""Batch run-out: many vehicles advanced at once, the same physics as pymunk.

The tyre forces are ``sim.tyres``' law and every step repeats the step of
``sim.engine_pymunk`` operation for operation, in the scheme the settings name
(``sim.settings.INTEGRATORS``).  With ``"euler"`` that is Chipmunk's order:

    position += velocity * dt          (cpBodyUpdatePosition, old velocity)
    velocity += (force * (1/m)) * dt   (cpBodyUpdateVelocity, force at the new pose)
    rest test on the new velocity      (sim.engine_pymunk)

so both engines give the same rest positions to round-off.  Two kernels:
numba (compiled, a few vehicles side by side per loop, on several threads for big
batches) when numba is installed, and a pure numpy one (all vehicles in
lock-step, finished ones dropped every few hundred steps) that is always
available.

Threads.  The numba kernel runs the vehicles of one call on
``kernel_threads()`` threads (default: every core numba sees); each vehicle is
advanced alone, so the result is the same bit for bit whatever the count.
``set_kernel_threads(1)`` makes this process use the serial kernel only; do
that in worker processes (Dask workers, the forked workers of
``identify.parallel``, which do it themselves): numba's default thread pool
("workqueue") is neither fork- nor thread-safe, and processes already use the
cores.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from crashrecon.sim.marks import BatchMarks
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.tyres import TyreSetup, wheel_force

_COMPACT_EVERY = 200  # [steps] how often the numpy kernel drops vehicles at rest
_PARALLEL_FROM = 8  # [vehicles] smaller batches run serially (thread start-up costs more)

_kernel_threads: int | None = None  # None: every core numba sees


def set_kernel_threads(threads: int | None) -> None:
    """Threads of the numba kernel in this process: 1 = serial only, None = every core.

    The result of a batch does not depend on it.  Set 1 in worker processes.
    """
    global _kernel_threads
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)
                                or threads < 1):
        raise ValueError(f"kernel threads must be a positive integer or None, got {threads!r}")
    _kernel_threads = threads


def kernel_threads() -> int:
    """Threads the numba kernel uses for a big batch in this process."""
    if _kernel_threads is not None:
        return _kernel_threads
    if not numba_available():
        return 1
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


_WHEEL_FIELDS = ("wheel_x", "wheel_y", "cos_steer", "sin_steer", "load", "blocked")


@functools.lru_cache(maxsize=64)
def _wheel_table(setup: TyreSetup) -> np.ndarray:
    """(6, 4) wheel arrays of one setup, in _WHEEL_FIELDS order (cached: setups are frozen)."""
    return np.array([getattr(setup, name) for name in _WHEEL_FIELDS], dtype=float)


def _interleave(arrays: list[np.ndarray]) -> np.ndarray:
    """(n, ...) arrays to one C-contiguous (k n, ...) array, row i of part j at i k + j."""
    return np.stack(arrays, axis=1).reshape((-1,) + arrays[0].shape[1:])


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

    @classmethod
    def alternate(cls, setups: list[TyreSetup], mu: np.ndarray) -> BatchSetups:
        """Vehicle ``i k + j`` is ``setups[j]`` with friction ``mu[i, j]`` (``mu``: (n, k)).

        The same arrays ``stack`` builds from ``replace(setups[j], mu=mu[i, j])`` for every
        i and j, without a dataclass per vehicle: the forward model's rows differ only in
        friction, and its two sides go in interleaved (A0, B0, A1, B1, ...).
        """
        mu = np.array(mu, dtype=float).reshape(-1, len(setups))
        n, k = mu.shape
        wheels = np.empty((len(_WHEEL_FIELDS), n, k, 4))
        wheels[:] = np.stack([_wheel_table(setup) for setup in setups], axis=1)[:, None]
        wheels = wheels.reshape(len(_WHEEL_FIELDS), n * k, 4)  # each [i] a C-contiguous block
        scalars = np.empty((4, n, k))  # mass, yaw_inertia, rolling, alpha_max
        scalars[:] = np.array([[s.mass, s.yaw_inertia, s.rolling, s.alpha_max]
                               for s in setups]).T[:, None, :]
        scalars = scalars.reshape(4, n * k)
        return cls(mass=scalars[0], yaw_inertia=scalars[1], rolling=scalars[2],
                   alpha_max=scalars[3], mu=mu.reshape(-1),
                   **{name: wheels[i] for i, name in enumerate(_WHEEL_FIELDS)})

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

    @classmethod
    def interleave(cls, parts: list[BatchStarts]) -> BatchStarts:
        """Equal-sized parts merged vehicle by vehicle: p0[0], p1[0], ..., p0[1], p1[1], ..."""
        return cls(**{name: _interleave([getattr(p, name) for p in parts])
                      for name in cls.__dataclass_fields__})


@dataclass(frozen=True)
class BatchRest:
    """Rest of N vehicles: CG [m], yaw [rad] (unwrapped), time [s], at_rest flags."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    time: np.ndarray
    at_rest: np.ndarray
    # [m] (N, M) nearest distance of each mark to its point (sim.marks); None without marks
    mark_distance: np.ndarray | None = None


def numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def warm_up(kernel: str = "auto", *, marks: bool = False) -> None:
    """Compile (or load from cache) the batch kernel now, in this process.

    Worker processes forked afterwards inherit the compiled code instead of
    each importing numba and loading the kernel again.
    Both the serial and the threaded kernel are loaded; the threaded one is
    not run, so no thread pool is started here.  ``marks``: the kernels with mark
    points too (sim.marks).
    """
    if kernel == "auto":
        kernel = "numba" if numba_available() else "numpy"
    if kernel == "numba":
        from crashrecon.sim._batch_numba import compile_kernels

        compile_kernels(marks=marks)


def run_out_batch(
    setups: BatchSetups,
    starts: BatchStarts,
    settings: RunoutSettings,
    *,
    kernel: str = "auto",
    threads: int | None = None,
    marks: BatchMarks | None = None,
) -> BatchRest:
    """Advance every vehicle to rest or to the time cap.

    ``kernel`` is ``"numba"``, ``"numpy"`` or ``"auto"`` (numba when installed);
    ``threads`` overrides ``kernel_threads()`` for this call (numba only); ``marks``
    (one row per vehicle) adds each mark's nearest distance, ``BatchRest.mark_distance``.
    """
    if kernel == "auto":
        kernel = "numba" if numba_available() else "numpy"
    if kernel == "numba":
        from crashrecon.sim._batch_numba import run_out_numba

        count = kernel_threads() if threads is None else threads
        if len(setups) < _PARALLEL_FROM:
            count = 1
        return run_out_numba(setups, starts, settings, threads=count, marks=marks)
    if kernel == "numpy":
        return _run_out_numpy(setups, starts, settings, marks)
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


def _run_out_numpy(setups: BatchSetups, starts: BatchStarts, settings: RunoutSettings,
                   marks: BatchMarks | None = None) -> BatchRest:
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
    trapezoid = settings.integrator == "trapezoid"
    v_eps = settings.regularisation_speed
    # marks (sim.marks): the nearest squared distance so far, and the moving vehicles' marks
    d2 = None if marks is None else marks.squared_distances(ax, ay, ayaw)
    moving_marks = marks
    if trapezoid:  # the acceleration at the start; then each step's end-of-step one
        fx, fy, mz = body_force_arrays(moving, ayaw, avx, avy, aom, v_eps)
        bx, by, bw = fx * inv_mass, fy * inv_mass, mz * inv_inertia
    for step in range(1, settings.max_steps + 1):
        if trapezoid:  # sim.settings.INTEGRATORS, as in sim._batch_numba
            qx, qy, qw = avx + bx * dt, avy + by * dt, aom + bw * dt
            ax = ax + ((avx + qx) * 0.5) * dt
            ay = ay + ((avy + qy) * 0.5) * dt
            ayaw = ayaw + ((aom + qw) * 0.5) * dt
            fx, fy, mz = body_force_arrays(moving, ayaw, qx, qy, qw, v_eps)
            cx, cy, cw = fx * inv_mass, fy * inv_mass, mz * inv_inertia
            avx = avx + ((bx + cx) * 0.5) * dt
            avy = avy + ((by + cy) * 0.5) * dt
            aom = aom + ((bw + cw) * 0.5) * dt
            bx, by, bw = cx, cy, cw
        else:
            ax = ax + avx * dt
            ay = ay + avy * dt
            ayaw = ayaw + aom * dt
            fx, fy, mz = body_force_arrays(moving, ayaw, avx, avy, aom, v_eps)
            avx = avx + (fx * inv_mass) * dt
            avy = avy + (fy * inv_mass) * dt
            aom = aom + (mz * inv_inertia) * dt
        if d2 is not None and moving_marks is not None:  # at rest, its distances stay
            d2[active] = np.minimum(d2[active], moving_marks.squared_distances(ax, ay, ayaw))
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
            if trapezoid:  # and no acceleration either, so the next step moves it by 0
                bx, by, bw = (np.where(stopped, 0.0, b) for b in (bx, by, bw))
        last = step == settings.max_steps
        if step % _COMPACT_EVERY == 0 or arest.all() or last:
            x[active], y[active], yaw[active] = ax, ay, ayaw
            at_rest[active] = arest
            keep = ~arest
            active = active[keep]
            ax, ay, ayaw = ax[keep], ay[keep], ayaw[keep]
            avx, avy, aom = avx[keep], avy[keep], aom[keep]
            arest = arest[keep]
            if trapezoid:
                bx, by, bw = bx[keep], by[keep], bw[keep]
            if active.size == 0:
                break
            moving = setups.take(active)
            inv_mass, inv_inertia = 1.0 / moving.mass, 1.0 / moving.yaw_inertia
            if marks is not None:
                moving_marks = marks.take(active)
    distance = None
    if marks is not None and d2 is not None:
        distance = np.where(marks.unused(), np.nan, np.sqrt(d2))
    return BatchRest(x=x, y=y, yaw=yaw, time=time, at_rest=at_rest, mark_distance=distance)
