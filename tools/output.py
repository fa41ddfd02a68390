"""Writing results: atomic files and the provenance record every JSON carries."""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any


class UsageError(Exception):
    """A bad option value or file given on the command line (exit code 2)."""


def finite_number(text: str, context: str) -> float:
    """A finite number from the command line, else a ``UsageError`` naming ``context``."""
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{context}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise UsageError(f"{context}: {text!r} is not a finite number")
    return value


def parameter_assignments(texts: list[str], option: str, example: str = "",
                          names: tuple[str, ...] | None = None) -> dict[str, float]:
    """``NAME=VALUE`` texts of ``option`` (e.g. ``--set``) as {parameter: finite value};
    ``names`` the accepted names (default: the 13 parameters)."""
    from crashrecon.sim.conditions import PARAMETER_NAMES

    accepted = PARAMETER_NAMES if names is None else names
    values = {}
    for text in texts:
        name, sep, raw = text.partition("=")
        name = name.strip()
        if not sep:
            raise UsageError(f"{option} {text!r}: expected NAME=VALUE{example}")
        if name not in accepted:
            raise UsageError(f"{option} {text!r}: unknown parameter {name!r} (expected one of "
                             f"{', '.join(accepted)})")  # fmt: skip
        values[name] = finite_number(raw, f"{option} {text!r}")
    return values


def crashrecon_version() -> str:
    try:
        return metadata.version("crashrecon")
    except metadata.PackageNotFoundError:
        return "0+unknown"


_command_line: list[str] | None = None


def set_command_line(argv: list[str]) -> None:
    """Record the arguments this invocation was given (tools.cli.main calls it)."""
    global _command_line
    _command_line = list(argv)


# The format of every JSON output: ``"kind"`` and ``"schema": "crashrecon/<kind>/<version>"``,
# described by docs/schema/<kind>.schema.json.  Raise a version when a change would make an
# older reader misread a file (a key renamed, removed or given another meaning); new keys
# alone keep it.
SCHEMA_VERSIONS = {"result": 1, "replay": 1, "sensitivity": 1, "posterior": 1, "calibration": 1,
                   "compare": 1}


def schema_tag(kind: str) -> dict:
    """``{"kind": kind, "schema": "crashrecon/<kind>/<version>"}``, first keys of an output."""
    return {"kind": kind, "schema": f"crashrecon/{kind}/{SCHEMA_VERSIONS[kind]}"}


def check_schema(data: dict, path: str | Path, accepted: tuple[str, ...]) -> None:
    """Refuse a JSON file of another kind, or of a newer version than this crashrecon reads.

    A file without a ``schema`` (written before it existed) is read as it is.
    """
    tag = data.get("schema")
    if tag is None:
        return
    parts = tag.split("/") if isinstance(tag, str) else []
    if len(parts) != 3 or parts[0] != "crashrecon" or not parts[2].isdigit():
        raise UsageError(f"{path}: schema = {tag!r}: not a crashrecon schema name "
                         "(crashrecon/<kind>/<version>)")  # fmt: skip
    kind, version = parts[1], int(parts[2])
    wanted = " or ".join(accepted)
    if kind not in accepted:
        raise UsageError(f"{path}: a {kind} file ({tag}); expected a {wanted} file")
    if version > SCHEMA_VERSIONS.get(kind, 0):
        raise UsageError(f"{path}: {tag} was written by a newer crashrecon; this one "
                         f"({crashrecon_version()}) reads {kind} files up to version "
                         f"{SCHEMA_VERSIONS[kind]}")  # fmt: skip


def provenance(
    *, scenario_path: str | None, scenario_sha256: str | None, seed: int | None = None,
    kind: str | None = None, command_line: list[str] | None = None,
) -> dict:
    """What a third party needs to re-run a result: versions, command line, inputs.

    With ``kind`` ("result", "posterior", ...) the record also names its schema
    (``schema_tag``); ``write_json`` puts those two keys first.  ``command_line`` (the
    arguments after ``crashrecon``) is the command that makes the same record; by default
    the arguments this process was given.
    """

    def version_of(name: str) -> str | None:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    return {
        **(schema_tag(kind) if kind is not None else {}),
        "version": crashrecon_version(),
        "versions": {
            "python": sys.version.split()[0],
            **{name: version_of(name)
               for name in ("pymunk", "numpy", "scipy", "numba", "emcee", "dynesty")},
        },
        "command_line": ["crashrecon", *(command_line if command_line is not None
                                         else sys.argv[1:] if _command_line is None
                                         else _command_line)],
        "scenario": scenario_path,
        "scenario_sha256": scenario_sha256,
        "seed": seed,
        # the CPU, BLAS kernel, SIMD level and numba target of this run, and the pins that
        # make them not matter (crashrecon.reproducible; docs/reproducibility.md)
        "reproducibility": reproducibility_record(),
    }


def reproducibility_record() -> dict:
    from crashrecon import reproducible

    return reproducible.record()


def _clean(value: Any) -> Any:
    """JSON has no inf/nan: write them as null, never as invalid JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return _clean(value.item())
    return value


def _file_mode() -> int:
    """The mode an ordinary new file gets (0o666 less the umask); mkstemp's is 0o600."""
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o666 & ~umask


def write_atomic(path: Path, data: bytes) -> None:
    """Write through a temporary file in the same folder, then rename over ``path``.

    A reader sees the old file or the new one, never a part; after a crash at
    any point ``path`` is whole.  The file gets the usual permissions (umask),
    not the private ones of the temporary file.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            os.fchmod(handle.fileno(), _file_mode())
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _sync_folder(path.parent)


def _sync_folder(folder: Path) -> None:
    """Make the rename itself durable (POSIX); a no-op where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def json_text(record: dict) -> str:
    """``record`` as the indented JSON every result file holds, ``kind`` and ``schema`` first."""
    record = {**{k: record[k] for k in ("kind", "schema") if k in record}, **record}
    # default=str: a YAML value JSON has no type for (a date in a note) stays readable
    return json.dumps(_clean(record), indent=2, allow_nan=False, default=str) + "\n"


def write_json(path: Path, record: dict) -> None:
    """``record`` as indented JSON (``json_text``), atomically."""
    write_atomic(path, json_text(record).encode())


def save_figure(fig, path: Path, **kwargs) -> None:
    """Render a matplotlib figure to PNG bytes, then write them atomically."""
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", **kwargs)
    write_atomic(path, buffer.getvalue())


def read_json(path: str | Path, what: str = "result") -> dict:
    try:
        with open(path, encoding="utf-8") as handle:
            data = json.load(handle)
    except OSError as exc:
        raise UsageError(f"{path}: cannot read the {what} file: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: not a valid JSON {what} file: {exc}") from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise UsageError(f"{path}: not a usable JSON {what} file: {exc}") from None
    except RecursionError:
        raise UsageError(f"{path}: not a usable JSON {what} file: nested too deeply") from None
    if not isinstance(data, dict):
        raise UsageError(f"{path}: a {what} file must hold a JSON object")
    return data
