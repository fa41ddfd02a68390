"""The threaded numba kernel and the lean setup path of sim.batch.

* the rest of every vehicle is the same bit for bit with 1 or 2 kernel threads;
* ``BatchSetups.repeat`` builds the arrays ``BatchSetups.stack`` builds from
  one setup per friction value (what the forward model used to do);
* after the parent has run the threaded kernel, forked workers
  (identify.parallel) still finish and give the parent's numbers: they run
  the serial kernel, never numba's thread pool, which is not fork-safe.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from crashrecon.identify.parallel import run_ordered
from crashrecon.sim.batch import (
    BatchSetups,
    BatchStarts,
    kernel_threads,
    numba_available,
    run_out_batch,
    set_kernel_threads,
)
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.tyres import TyreSetup
from crashrecon.sim.vehicle import WHEELS

pytestmark = pytest.mark.skipif(not numba_available(), reason="numba is not installed")
SETTINGS = RunoutSettings(max_time=4.0)


def fleet(make_vehicle, count: int, seed: int = 5) -> tuple[BatchSetups, BatchStarts]:
    rng = np.random.default_rng(seed)
    setups = []
    for _ in range(count):
        blocked = tuple(w for w in WHEELS if rng.random() < 0.5)
        vehicle = make_vehicle(blocked=blocked, friction=rng.uniform(0.5, 1.0),
                               steer=(rng.uniform(-0.3, 0.3),) * 2)
        setups.append(TyreSetup.from_vehicle(vehicle))
    speed, heading = rng.uniform(2.0, 9.0, count), rng.uniform(-math.pi, math.pi, count)
    starts = BatchStarts(rng.uniform(-3, 3, count), rng.uniform(-3, 3, count),
                         rng.uniform(-math.pi, math.pi, count), speed * np.cos(heading),
                         speed * np.sin(heading), rng.uniform(-3, 3, count))
    return BatchSetups.stack(setups), starts


def same(a, b) -> None:
    for field in ("x", "y", "yaw", "time", "at_rest"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


@pytest.mark.parametrize("integrator", ["trapezoid", "euler"])
@pytest.mark.parametrize("count", [64, 13])  # groups of 4 on both; of 1 on two threads
def test_one_and_two_threads_give_the_same_bits(make_vehicle, integrator, count):
    setups, starts = fleet(make_vehicle, count)
    settings = replace(SETTINGS, integrator=integrator)
    same(run_out_batch(setups, starts, settings, threads=1),
         run_out_batch(setups, starts, settings, threads=2))


def test_alternate_builds_the_arrays_of_stack(make_vehicle):
    a = make_vehicle(blocked=("FL",), cg_offset=(0.1, -0.05), steer=(0.1, 0.08))
    b = make_vehicle(blocked=("RL", "RR"), cg_offset=(-0.2, 0.03), steer=(0.0, 0.0))
    frictions = np.array([[0.55, 0.6], [0.7, 0.81], [0.93, 0.4]])  # (rows, sides)
    stacked = BatchSetups.stack([TyreSetup.from_vehicle(v.with_friction(f)) for row in frictions
                                 for v, f in zip((a, b), row, strict=True)])
    alternated = BatchSetups.alternate([TyreSetup.from_vehicle(a), TyreSetup.from_vehicle(b)],
                                       frictions)
    for name in BatchSetups.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(alternated, name), getattr(stacked, name))
        assert getattr(alternated, name).flags.c_contiguous


def test_kernel_threads_is_settable_and_checked():
    before = kernel_threads()
    try:
        set_kernel_threads(1)
        assert kernel_threads() == 1
        set_kernel_threads(None)
        assert kernel_threads() >= 1
    finally:
        set_kernel_threads(before)
    for bad in (0, -2, 1.5, True):
        with pytest.raises(ValueError, match=r"kernel threads must be a positive integer or None"):
            set_kernel_threads(bad)


def _run_chunk(task):
    setups, starts = task
    return run_out_batch(setups, starts, SETTINGS)


def test_forked_workers_finish_after_the_parent_ran_the_threaded_kernel(make_vehicle):
    setups, starts = fleet(make_vehicle, 48, seed=9)
    whole = run_out_batch(setups, starts, SETTINGS, threads=2)  # starts numba's thread pool
    parts = [np.arange(0, 24), np.arange(24, 48)]
    tasks = [(setups.take(p), BatchStarts(*(getattr(starts, f)[p] for f in
                                            ("x", "y", "yaw", "vx", "vy", "omega"))))
             for p in parts]
    results = run_ordered(_run_chunk, tasks, workers=2, should_stop=lambda: False,
                          on_result=lambda i, r: None)
    for p, result in zip(parts, results, strict=True):
        np.testing.assert_array_equal(result.x, whole.x[p])
        np.testing.assert_array_equal(result.yaw, whole.yaw[p])
