"""Ordered task execution over worker processes, stoppable, deterministic.

Results come back in task order whatever the number of workers, and each
task is a pure function of its inputs, so 1 and N workers give the same
answer bit for bit.  Workers ignore SIGINT (Ctrl-C): the main process decides
when to stop, keeps every finished task and terminates the rest (with
SIGTERM, which workers therefore obey).
"""

from __future__ import annotations

import multiprocessing
import signal
import time
from collections.abc import Callable, Sequence
from typing import Any

_counter: Any = None  # shared evaluation counter, inherited by forked workers


def _ignore_signals(counter: Any) -> None:
    global _counter
    _counter = counter
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group
    # SIGTERM keeps its default: Pool.terminate() ends the workers with it, and a worker that
    # ignored it would block forever on the queue lock terminate() holds (the run would hang)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def count_evaluation() -> None:
    """Called by tasks for progress reporting; a no-op outside a pool."""
    if _counter is not None:
        with _counter.get_lock():
            _counter.value += 1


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
    pool = context.Pool(min(workers, len(tasks)), initializer=_ignore_signals, initargs=(counter,))
    try:
        pending = {i: pool.apply_async(function, (task,)) for i, task in enumerate(tasks)}
        while pending and not should_stop():
            for i in [i for i, handle in pending.items() if handle.ready()]:
                results[i] = pending.pop(i).get()
                on_result(i, results[i])
            on_tick(counter.value)
            if pending:
                time.sleep(0.05)
    finally:
        pool.terminate()
        pool.join()
    return results
