"""tools.interrupt: the first SIGINT / SIGTERM asks to stop, a second aborts, handlers come back."""

from __future__ import annotations

import os
import signal

import pytest
from crashrecon.tools.interrupt import stop_on_signals


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_first_signal_sets_the_flag_second_aborts_and_handlers_are_restored(sig, capsys):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with stop_on_signals() as stop:
        assert not stop() and stop.signal_name == ""
        os.kill(os.getpid(), sig)
        assert stop() and stop.signal_name == sig.name
        assert f"{sig.name}: stopping; writing the best result so far (send it again to " \
            "abort)" in capsys.readouterr().err
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), sig)
    assert {s: signal.getsignal(s) for s in before} == before
