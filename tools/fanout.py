"""Many independent runs over worker processes or a cluster: dask.distributed.

``fan_out(function, tasks, ...)`` runs ``function(task)`` for each task and
hands each result to ``on_result(i, result)`` as it arrives; the list it
returns is in task order (None where a task did not finish), so what the
caller builds from it does not depend on how many workers there were, of which
kind, or in which order they finished.  Where it runs:

* ``workers=1`` and no scheduler: in this process, one task after another (no
  cluster to start; a stop request reaches the running task through
  ``stop_requested``);
* ``workers=K``: a ``LocalCluster`` started here, K single-threaded worker
  processes, closed at the end;
* ``scheduler="tcp://HOST:PORT"``: the workers of an existing cluster
  (``dask scheduler`` / ``dask worker``); they must have this package
  installed, since tasks are sent by reference to its functions.

Each task runs single-threaded: the batch kernel's thread count is set to 1
in the worker when the kernel offers a setting (``sim.batch.set_kernel_threads``),
so K workers use K cores, not K times all of them.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from crashrecon.tools.output import UsageError

CONNECT_TIMEOUT = 5.0  # [s] how long a --scheduler address may take to answer
POLL = 0.5  # [s] how often the main process looks at the stop flag while tasks run

_local_stop: Callable[[], bool] | None = None


def stop_requested() -> bool:
    """True once an in-process fan-out has been asked to stop; False in cluster workers."""
    return _local_stop is not None and _local_stop()


def single_threaded() -> None:
    """One kernel thread per worker process, where the batch engine has the setting."""
    import crashrecon.sim.batch

    if hasattr(crashrecon.sim.batch, "set_kernel_threads"):
        crashrecon.sim.batch.set_kernel_threads(1)


def _call(function: Callable[[Any], Any], task: Any) -> Any:
    single_threaded()
    return function(task)


@dataclass(frozen=True)
class FanOutInfo:
    """Where the tasks ran (for the timings record, never for the results)."""

    kind: str  # "in-process", "local-cluster" or "scheduler"
    workers: int  # worker processes (threads for in-process: 1)
    address: str | None


def check_scheduler_address(address: str) -> None:
    """A --scheduler value must look like PROTOCOL://HOST:PORT."""
    protocol, sep, rest = address.partition("://")
    host, colon, port = rest.rpartition(":")
    if not sep or protocol not in ("tcp", "tls", "inproc", "ucx", "ws", "wss") or not colon \
            or not host or not port.isdigit():
        raise UsageError(f"--scheduler {address!r}: expected an address like "
                         "tcp://HOST:PORT (what `dask scheduler` prints)")


def probe_scheduler(address: str) -> int:
    """The number of workers of the scheduler at ``address``, or a UsageError."""
    client, _, info = connect(workers=0, scheduler=address)
    client.close()
    return info.workers


def connect(*, workers: int, scheduler: str | None) -> tuple[Any, Any, FanOutInfo]:
    """A dask Client (and the LocalCluster it owns, or None), or a UsageError."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise UsageError("--workers > 1 and --scheduler need dask.distributed: pip install "
                         "'crashrecon[cluster]'") from None
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler is not None:
        check_scheduler_address(scheduler)
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except Exception as exc:  # OSError, TimeoutError, and whatever comm raises for a bad host
            raise UsageError(f"--scheduler {scheduler}: no dask scheduler answered within "
                             f"{CONNECT_TIMEOUT:g} s ({type(exc).__name__}: {exc}); start one "
                             "with `dask scheduler` or check the address") from None
        count = len(client.scheduler_info().get("workers", {}))
        return client, None, FanOutInfo("scheduler", count, scheduler)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster)
    return client, cluster, FanOutInfo("local-cluster", workers, None)


def fan_out(
    function: Callable[[Any], Any],
    tasks: Sequence[Any],
    *,
    workers: int = 1,
    scheduler: str | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    on_result: Callable[[int, Any], None] = lambda i, result: None,
    label: str = "task",
) -> tuple[list[Any], FanOutInfo]:
    """Run ``function`` on every task; results in task order, None where not finished.

    ``function`` must be a module-level function (it is sent to the workers by
    reference) and a pure function of its task, so any worker gives the same
    result.  After a stop request no new result is accepted: tasks still
    running are cancelled (a LocalCluster's workers are ended with it; an
    existing cluster's workers finish the task they are on and drop it).
    """
    global _local_stop
    results: list[Any] = [None] * len(tasks)
    if scheduler is None and workers <= 1:
        _local_stop = should_stop
        try:
            for i, task in enumerate(tasks):
                if should_stop():
                    break
                result = _call(function, task)
                if should_stop() or result is None:  # a task cut short is not a result
                    break
                results[i] = result
                on_result(i, result)
        finally:
            _local_stop = None
        return results, FanOutInfo("in-process", 1, None)
    if not tasks:
        return results, FanOutInfo("scheduler" if scheduler else "local-cluster", workers,
                                   scheduler)

    from distributed import wait

    client, cluster, info = connect(workers=workers, scheduler=scheduler)
    run = uuid.uuid4().hex[:8]  # keys unique on a shared scheduler
    index: dict[Any, int] = {}
    try:
        for i, task in enumerate(tasks):
            future = client.submit(_call, function, task, key=f"{label}-{i:05d}-{run}", pure=False)
            index[future] = i
        pending = set(index)
        while pending and not should_stop():
            try:
                done, pending = wait(pending, timeout=POLL, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            for future in sorted(done, key=index.__getitem__):
                i = index[future]
                results[i] = future.result()  # a task's own error is a bug: let it surface
                on_result(i, results[i])
        if pending:
            client.cancel(list(pending))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return results, info
