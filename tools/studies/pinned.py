"""A study run as ``python -m tools.studies.X`` pinned as the ``crashrecon`` command is.

The command re-executes itself with glibc's libm mask (``crashrecon.reproducible``: ld.so
reads ``GLIBC_TUNABLES`` at start-up only); a study that runs posteriors in its own process
must do the same, or its records say ``not_applied`` and its numbers are those of this
machine's libm (its FMA variants of exp and log), not the pinned ones another machine
re-runs: JARI 1's default posterior is 85,004 crashes unpinned here, 79,912 pinned.
"""

from __future__ import annotations

import os
import sys

from crashrecon import reproducible

_REEXEC = "CRASHRECON_STUDY_REEXEC"


def restart_pinned() -> None:
    """Start this program again with libm pinned, once; nothing when it already is."""
    missing = reproducible.record().get("not_applied", {})
    if "GLIBC_TUNABLES" in missing and not os.environ.get(_REEXEC):
        wanted = reproducible.record()["pins"]["GLIBC_TUNABLES"]
        sys.stdout.flush()
        sys.stderr.flush()
        os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]],
                  {**os.environ, "GLIBC_TUNABLES": wanted, _REEXEC: "1"})
