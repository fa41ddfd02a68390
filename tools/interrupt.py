"""Stopping a long command cleanly on SIGINT (Ctrl-C) and SIGTERM.

A long command (identify, sensitivity, and the posterior, calibration and
report commands) polls a ``StopFlag`` between pieces of work; the first
signal sets it, the command finishes the piece it is on, writes what it has
with ``"partial": true`` and exits 130; a second signal aborts at once
(``KeyboardInterrupt``, which ``tools.cli`` turns into exit 130).

Use in a command, one line around the work::

    from crashrecon.tools.interrupt import stop_on_signals

    with stop_on_signals() as stop:          # handlers restored on leaving
        found = identify(..., should_stop=stop)   # stop() is True once asked
        ...write the outputs, "partial": stop() ...
    return 130 if stop() else 0

``stop.signal_name`` is ``"SIGINT"`` / ``"SIGTERM"`` once a signal came (record it as
``interrupted_by``).  Worker processes forked from the command must not run the
handler: ``identify.parallel`` makes its workers ignore SIGINT and take SIGTERM's
default action; a worker forked before its initializer ran gets the default action
from the handler itself.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["SIGNALS", "StopFlag", "stop_on_signals"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopFlag:
    """SIGINT / SIGTERM ask the run to stop and write what it has; a second one aborts.

    Callable: ``stop()`` is True once a signal arrived, so it can be passed as any
    ``should_stop`` callback.
    """

    def __init__(self, message: str = "stopping; writing the best result so far") -> None:
        self.requested = False
        self.signal_name = ""
        self.message = message
        self.pid = os.getpid()

    def __call__(self) -> bool:
        return self.requested

    def handle(self, signum, frame) -> None:
        if os.getpid() != self.pid:
            # a worker forked before its initializer ran: the default action, quietly
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        if self.requested:
            signal.signal(signum, signal.SIG_DFL)
            raise KeyboardInterrupt
        self.requested = True
        self.signal_name = signal.Signals(signum).name
        print(f"\n{self.signal_name}: {self.message} (send it again to abort)", file=sys.stderr)

    def install(self) -> StopFlag:
        for sig in SIGNALS:
            signal.signal(sig, self.handle)
        return self


@contextmanager
def stop_on_signals(message: str = "stopping; writing the best result so far"
                    ) -> Iterator[StopFlag]:
    """A ``StopFlag`` installed for SIGINT and SIGTERM; the previous handlers come back on exit."""
    previous = {sig: signal.getsignal(sig) for sig in SIGNALS}
    flag = StopFlag(message).install()
    try:
        yield flag
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
