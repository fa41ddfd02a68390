"""Ordered task execution over worker processes, stoppable, deterministic.

Results come back in task order whatever the number of workers, and each
task is a pure function of its inputs, so 1 and N workers give the same
answer bit for bit.  Workers ignore SIGINT (Ctrl-C): the main process decides
when to stop.  It then raises a shared stop event, which long tasks poll
(``stop_requested``) to return their best so far, collects what arrives within
``STOP_GRACE`` seconds and terminates the rest (with SIGTERM, which workers
therefore obey).

Forked workers run the batch kernel serially (``sim.batch.set_kernel_threads(1)``):
the processes already use the cores, and numba's default thread pool is not
fork-safe (a pool started in the parent before the fork would hang a child that
used it).  The result does not depend on the kernel's thread count.
"""

from __future__ import annotations

import multiprocessing
import signal
import time
from collections.abc import Callable, Sequence
from typing import Any

from crashrecon.sim.batch import set_kernel_threads

STOP_GRACE = 10.0  # [s] how long stopped workers may take to hand in their partial results

_counter: Any = None  # shared evaluation counter, inherited by forked workers
_stop_event: Any = None  # set by the main process when the user asks to stop


def _ignore_signals(counter: Any, stop_event: Any) -> None:
    global _counter, _stop_event
    _counter, _stop_event = counter, stop_event
    set_kernel_threads(1)  # serial kernel: never touch numba's thread pool after a fork
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group
    # SIGTERM keeps its default: Pool.terminate() ends the workers with it, and a worker that
    # ignored it would block forever on the queue lock terminate() holds (the run would hang)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def stop_requested() -> bool:
    """True in a worker once the main process has been asked to stop; False outside a pool."""
    return _stop_event is not None and _stop_event.is_set()


def count_evaluation(count: int = 1) -> None:
    """Called by tasks for progress reporting; a no-op outside a pool."""
    if _counter is not None:
        with _counter.get_lock():
            _counter.value += count


def run_ordered(
    function: Callable[[Any], Any],
    tasks: Sequence[Any],
    *,
    workers: int,
    should_stop: Callable[[], bool],
    on_result: Callable[[int, Any], None],
    on_tick: Callable[[int], None] = lambda evaluations: None,
) -> list[Any]:
    """Run ``function`` on each task; results in task order, None where not finished.

    ``on_result(i, result)`` is called as each result arrives (checkpointing,
    progress); ``on_tick(evaluations)`` a few times a second with the shared
    evaluation count of the workers.
    """
    results: list[Any] = [None] * len(tasks)
    if workers <= 1 or len(tasks) <= 1:
        for i, task in enumerate(tasks):
            if should_stop():
                break
            results[i] = function(task)
            on_result(i, results[i])
        return results

    context = multiprocessing.get_context("fork")
    counter = context.Value("q", 0)
    stop_event = context.Event()
    pool = context.Pool(min(workers, len(tasks)), initializer=_ignore_signals,
                        initargs=(counter, stop_event))

    def collect(pending: dict) -> None:
        for i in [i for i, handle in pending.items() if handle.ready()]:
            result = pending.pop(i).get()
            if not isinstance(result, _Skipped):
                results[i] = result
                on_result(i, result)

    try:
        pending = {i: pool.apply_async(_guarded, (function, task)) for i, task in enumerate(tasks)}
        while pending and not should_stop():
            collect(pending)
            on_tick(counter.value)
            if pending:
                time.sleep(0.05)
        if pending:  # stopped: running tasks hand in their best so far, queued ones skip
            stop_event.set()
            deadline = time.monotonic() + STOP_GRACE
            while pending and time.monotonic() < deadline:
                collect(pending)
                time.sleep(0.02)
    finally:
        pool.terminate()
        pool.join()
    return results


class _Skipped:
    """A worker's answer for a task it did not start because the run was stopped."""


def _guarded(function: Callable[[Any], Any], task: Any) -> Any:
    """Run a task in a worker unless the run has been stopped before it started."""
    if stop_requested():
        return _Skipped()
    return function(task)
