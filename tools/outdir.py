"""Output folders: checked before any work, and held by one command at a time.

Every command that writes a folder claims it first, in one line::

    from crashrecon.tools.outdir import claim_output_folder

    with claim_output_folder(out, "posterior"):   # out: the --out Path
        ...all the work and every write_json / save_figure into out...

Claim it after the inputs are validated (a refused scenario leaves nothing behind)
and before anything is written.  What the claim does:

* ``out`` that is a file, that lies under a file, or that cannot be created or
  written (permissions, a read-only disk): ``UsageError`` naming it, exit code 2.
  Missing folders, parents included, are created (``--out out/jari1`` in a fresh
  checkout); the ones it created are removed again if the command leaves them empty
  (a run refused after the claim leaves no empty folder behind).
* A lock file ``out/.crashrecon.lock`` holds the process id, the command, the host
  and the start time for as long as the command runs, and is removed when it ends
  (normally, by an error, or by Ctrl-C).
* A second command on the same folder is refused: ``UsageError`` "DIR: in use by
  process N (crashrecon identify) since T".
* A lock file whose process is gone (killed with SIGKILL, a power cut) is stale: one
  line on stderr says so and the new command takes the folder over.

The lock is an ``fcntl.flock`` on the lock file, which the kernel releases when the
holding process ends however it ends, so "stale" never depends on guessing from a
process id (ids are reused); the process id and time in the file are for the
message.  Worker processes forked by the command share the lock and do not release
it.  A folder inside a claimed one (sensitivity's ``DIR/reference``) needs no claim
of its own.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from crashrecon.tools.output import UsageError

__all__ = ["LOCK_NAME", "claim_output_folder", "check_output_folder"]

LOCK_NAME = ".crashrecon.lock"


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def check_output_folder(path: Path) -> list[Path]:
    """Make ``path`` a writable folder; the folders it created, deepest first.

    ``UsageError`` when ``path`` is a file, lies under a file, or cannot be created
    or written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out {path}: is a file, not a folder; give a folder (it is "
                         "created if missing)")
    missing = []
    for folder in (path, *path.parents):
        if folder.exists():
            if not folder.is_dir():
                raise UsageError(f"--out {path}: {folder} is a file, so no folder can be made "
                                 "under it")
            break
        missing.append(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {path}: cannot create the folder: {_reason(exc)}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        _remove_empty(missing)
        raise UsageError(f"--out {path}: the folder is not writable")
    return missing


def _remove_empty(created: list[Path]) -> None:
    for folder in created:  # deepest first
        try:
            folder.rmdir()
        except OSError:
            return  # not empty (or gone): keep it and its parents


def _describe(holder: dict) -> str:
    pid = holder.get("pid", "?")
    command = holder.get("command")
    started = holder.get("started", "an unknown time")
    host = holder.get("host")
    where = f" on {host}" if host and host != socket.gethostname() else ""
    what = f" (crashrecon {command})" if command else ""
    return f"process {pid}{where}{what} since {started}"


def _read_holder(fd: int) -> dict:
    """The lock file's record; {} when it is empty or not a record (a crash while writing)."""
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        data = os.read(fd, 4096)
        holder = json.loads(data.decode("utf-8"))
    except (OSError, ValueError):
        return {}
    return holder if isinstance(holder, dict) else {}


def _open_locked(lock: Path, shown: Path) -> tuple[int, dict]:
    """Open and flock the lock file; its previous record (stale, if any). Refuse a held one."""
    for _ in range(100):  # the holder may remove the file between our open and our flock
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise UsageError(f"--out {shown}: cannot create the lock file {lock.name}: "
                             f"{_reason(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = _read_holder(fd)
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise UsageError(f"{shown}: in use by {_describe(holder)}; wait for it to "
                                 "finish, or choose another --out") from None
            raise UsageError(f"--out {shown}: cannot lock {lock.name}: {_reason(exc)}") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except OSError:
            same = False
        if same:
            return fd, _read_holder(fd)
        os.close(fd)  # we locked a file its holder had just removed: try the new one
    raise UsageError(f"--out {shown}: could not take the lock {lock.name}")


@contextlib.contextmanager
def claim_output_folder(path: str | Path, command: str) -> Iterator[Path]:
    """Check ``path``, hold its lock while the block runs, release it on leaving.

    Yields the folder as a ``Path``.  See the module docstring for what is refused.
    """
    path = Path(path)
    created = check_output_folder(path)
    lock = path / LOCK_NAME
    try:
        fd, previous = _open_locked(lock, path)
    except UsageError:
        _remove_empty(created)
        raise
    if previous:
        print(f"warning: {path}: taking over a stale lock: {_describe(previous)}, which is no "
              "longer running (it was killed or crashed; its outputs may be partial)",
              file=sys.stderr)
    record = {"pid": os.getpid(), "command": command, "host": socket.gethostname(),
              "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(record) + "\n").encode(), 0)
    except OSError as exc:
        os.close(fd)
        _remove_empty(created)
        raise UsageError(f"--out {path}: cannot write the lock file: {_reason(exc)}") from None
    try:
        yield path
    finally:
        if os.getpid() == record["pid"]:  # never a forked child leaving the block
            with contextlib.suppress(OSError):
                lock.unlink()
            os.close(fd)
            _remove_empty(created)
