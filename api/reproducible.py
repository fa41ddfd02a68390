"""Same seed, same answer on any x86-64 machine: the pins set before numpy loads.

Imported first by ``crashrecon/__init__.py``, so before numpy, scipy or numba when a
program imports crashrecon first (the ``crashrecon`` command always does).  It sets,
in ``os.environ``, what makes the numerical libraries choose their code by the CPU
they run on (docs/reproducibility.md has the measurements):

- ``OPENBLAS_CORETYPE``: OpenBLAS (numpy's and scipy's BLAS/LAPACK) picks its kernels
  by CPU; the nested sampler's bounding ellipsoids go through it and turn a last-bit
  difference into another chain.  Pinned to ``Nehalem`` (SSE4.2, no AVX: runs on
  every x86-64-v2 CPU, i.e. every CPU numpy 2.4's wheels run on).
- ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``: 1 (a threaded BLAS may split a sum
  differently with another core count; the matrices here are small anyway).
- ``NPY_DISABLE_CPU_FEATURES``: numpy's loops dispatched above its x86-64-v2 baseline
  (AVX2, AVX-512: ``exp``, ``log``, ... differ from the SSE ones in the last bit) are
  switched off; what the user listed there is kept.
- ``NUMBA_CPU_NAME=generic`` (with ``NUMBA_CPU_FEATURES`` empty, numba's default for
  it): the batch kernel compiled for a generic x86-64, not for the host CPU.

The pins replace what the environment held for these variables (the record names
the values replaced): a forensic result must not change with a variable someone left
set.  ``CRASHRECON_PINS=off`` keeps the machine's own kernels (faster on some CPUs,
not reproducible across them); the record says so.  When numpy (or numba) was
imported before crashrecon, its pins cannot take effect in this process: the record
lists them under ``not_applied``.

``record()`` is the ``reproducibility`` entry of every record's provenance.
"""

from __future__ import annotations

import json
import os
import platform
import sys

OPT_OUT = "CRASHRECON_PINS"
OPENBLAS_KERNEL = "Nehalem"
# numpy's dispatch targets above the x86-64-v2 baseline: numpy >= 2.4's names
# (X86_V3 = AVX2+FMA3..., X86_V4 = AVX-512 SKX, ...), then the older releases' ones
# (numpy tolerates names it does not dispatch; none of these is a baseline feature).
NUMPY_DISABLED = ("X86_V3", "X86_V4", "AVX512_ICL", "AVX512_SPR",
                  "AVX", "F16C", "FMA3", "AVX2", "AVX512F", "AVX512CD", "AVX512_KNL",
                  "AVX512_KNM", "AVX512_SKX", "AVX512_CLX", "AVX512_CNL")  # fmt: skip
NUMBA_CPU = "generic"
# glibc's hardware capabilities hidden from its libm's ifunc choice: the SSE2/AVX
# variants of exp, log, pow, sin, cos, atan... (bit-identical to each other) instead of
# the FMA/FMA4 ones; the names of glibc >= 2.33, then of 2.26-2.32 (unknown names are
# ignored).
LIBM_MASKED = ("-AVX2", "-FMA", "-FMA4", "-AVX2_Usable", "-FMA_Usable", "-FMA4_Usable")
_REEXEC = "CRASHRECON_REEXEC"
_START_TUNABLES = os.environ.get("GLIBC_TUNABLES", "")
PINNED_NAMES = ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES", "NUMBA_CPU_NAME",
                "NUMBA_CPU_FEATURES", "GLIBC_TUNABLES", _REEXEC)  # fmt: skip

# what apply() did: the values pinned, the ones they replaced, the pins too late to act
_state: dict = {"pins": {}, "replaced": {}, "not_applied": {}, "opted_out": False}


def _x86_64() -> bool:
    return platform.machine().lower() in ("x86_64", "amd64")


def _set(name: str, value: str, module: str | None) -> None:
    """Pin ``name``; note the user's value it replaces, or that ``module`` was loaded."""
    before = os.environ.get(name)
    if before is not None and before != value:
        _state["replaced"][name] = before
    os.environ[name] = value
    _state["pins"][name] = value
    if module is not None and module in sys.modules:
        _state["not_applied"][name] = f"{module} was imported before crashrecon"


def apply() -> None:
    """Set the pins (once per process; a child process inherits them)."""
    if os.environ.get(OPT_OUT, "").strip().lower() in ("off", "0", "no", "false"):
        _state["opted_out"] = True
        return
    try:  # re-executed by _pin_libm: the first process's environment and replacements
        inherited = json.loads(os.environ.get(_REEXEC) or "{}")
        _state["replaced"].update(inherited.get("replaced", {}))
        _ORIGINAL.update(inherited.get("original", {}))
    except (ValueError, TypeError, AttributeError):
        pass
    _set("OPENBLAS_NUM_THREADS", "1", "numpy")
    _set("MKL_NUM_THREADS", "1", "numpy")
    if _x86_64():
        _set("OPENBLAS_CORETYPE", OPENBLAS_KERNEL, "numpy")
        user = os.environ.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split()
        wanted = [*user, *(name for name in NUMPY_DISABLED if name not in user)]
        _set("NPY_DISABLE_CPU_FEATURES", " ".join(wanted), "numpy")
        if user:  # a union, not a replacement: what the user switched off stays off
            _state["replaced"].pop("NPY_DISABLE_CPU_FEATURES", None)
        if "NPY_ENABLE_CPU_FEATURES" in os.environ:  # numpy refuses both at once
            _state["replaced"]["NPY_ENABLE_CPU_FEATURES"] = os.environ.pop(
                "NPY_ENABLE_CPU_FEATURES")
        _set("NUMBA_CPU_NAME", NUMBA_CPU, None)
        _set("NUMBA_CPU_FEATURES", "", None)
        if "numba" in sys.modules:  # numba re-reads its environment before compiling
            pin_numba(sys.modules["numba"])
        _pin_libm()


def _glibc() -> bool:
    try:
        return os.confstr("CS_GNU_LIBC_VERSION").startswith("glibc")
    except (AttributeError, ValueError, OSError):
        return False


def _with_libm_mask(tunables: str) -> str:
    """``GLIBC_TUNABLES`` with ``LIBM_MASKED`` added to its ``glibc.cpu.hwcaps`` item."""
    items = [item for item in tunables.split(":") if item]
    for i, item in enumerate(items):
        if item.startswith("glibc.cpu.hwcaps="):
            have = item.removeprefix("glibc.cpu.hwcaps=").split(",")
            items[i] = "glibc.cpu.hwcaps=" + ",".join(
                [*filter(None, have), *(m for m in LIBM_MASKED if m not in have)])
            break
    else:
        items.append("glibc.cpu.hwcaps=" + ",".join(LIBM_MASKED))
    return ":".join(items)


def _cli_program() -> bool:
    """Whether this process is the ``crashrecon`` command (not a program importing it)."""
    argv = list(getattr(sys, "orig_argv", None) or [])
    if "-m" in argv[1:]:
        i = argv.index("-m", 1)
        return i + 1 < len(argv) and argv[i + 1] in ("crashrecon.tools.cli", "crashrecon")
    scripts = [a for a in argv[1:] if not a.startswith("-")]
    return bool(scripts) and os.path.basename(scripts[0]) in ("crashrecon", "crashrecon.exe")


def _pin_libm() -> None:
    """glibc's libm picks exp/log/sin/pow... by CPU (FMA variants differ in the last bit).

    ld.so reads ``GLIBC_TUNABLES`` once, when the process starts: the ``crashrecon``
    command re-executes itself with the mask (the same process id, arguments and
    streams; nothing has run yet); a program that imports crashrecon gets it only if
    started with it (``not_applied`` says so).
    """
    if not _glibc():
        return
    tunables = os.environ.get("GLIBC_TUNABLES", "")
    wanted = _with_libm_mask(tunables)
    if _with_libm_mask(_START_TUNABLES) == _START_TUNABLES:  # set when this process started
        _state["pins"]["GLIBC_TUNABLES"] = _START_TUNABLES
        return
    if _cli_program() and os.environ.get(_REEXEC) is None:
        os.environ["GLIBC_TUNABLES"] = wanted
        # never twice; the values the pins replaced, for the record of the new process
        os.environ[_REEXEC] = json.dumps({"replaced": _state["replaced"],
                                          "original": _ORIGINAL})
        argv = [sys.executable, *sys.orig_argv[1:]]
        try:
            sys.stdout.flush()
            sys.stderr.flush()
            os.execv(sys.executable, argv)
        except OSError:
            os.environ["GLIBC_TUNABLES"] = tunables
    _state["pins"]["GLIBC_TUNABLES"] = wanted
    _state["not_applied"]["GLIBC_TUNABLES"] = (
        "read by ld.so at start-up only: start the program with "
        f"GLIBC_TUNABLES={wanted} to pin libm")


def unpinned_environment() -> dict[str, str]:
    """``os.environ`` as the user gave it, without the pins (for a child run unpinned)."""
    env = {name: value for name, value in os.environ.items() if name not in PINNED_NAMES}
    env.update(_state["replaced"])
    for name in ("NPY_DISABLE_CPU_FEATURES", "GLIBC_TUNABLES"):  # extended, not replaced
        if _ORIGINAL.get(name) is not None and name not in _state["replaced"]:
            env[name] = _ORIGINAL[name]
    return env


def pin_numba(numba) -> None:
    """Make numba compile for the pinned target even if it was imported already."""
    config = getattr(numba, "config", None)
    if config is None or _state["opted_out"] or "NUMBA_CPU_NAME" not in _state["pins"]:
        return
    config.CPU_NAME = _state["pins"]["NUMBA_CPU_NAME"]
    config.CPU_FEATURES = _state["pins"]["NUMBA_CPU_FEATURES"]


def _cpu() -> dict:
    model = flags = None
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as file:
            for line in file:
                key, _, value = line.partition(":")
                key = key.strip()
                if key == "model name" and model is None:
                    model = value.strip()
                elif key == "flags" and flags is None:
                    flags = " ".join(sorted(value.split()))
                if model is not None and flags is not None:
                    break
    except OSError:
        pass
    return {"machine": platform.machine(), "model": model or platform.processor() or None,
            "flags": flags}


def _blas() -> list[dict]:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return []
    keys = ("internal_api", "version", "architecture", "num_threads", "threading_layer")
    pools = [{key: pool.get(key) for key in keys} for pool in threadpool_info()
             if pool.get("user_api") == "blas"]
    return sorted(pools, key=lambda pool: (str(pool["internal_api"]), str(pool["version"])))


def _numpy_simd() -> dict:
    try:
        from numpy._core._multiarray_umath import (
            __cpu_baseline__,
            __cpu_dispatch__,
            __cpu_features__,
        )
    except ImportError:  # numpy < 2
        try:
            from numpy.core._multiarray_umath import (  # type: ignore[no-redef]
                __cpu_baseline__,
                __cpu_dispatch__,
                __cpu_features__,
            )
        except ImportError:
            return {}
    return {"baseline": list(__cpu_baseline__),
            "dispatch_enabled": [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]}


def _numba_target() -> dict | None:
    if "numba" not in sys.modules:  # not used by this run: the target it would get
        name = os.environ.get("NUMBA_CPU_NAME")
        return {"cpu_name": name or "host", "cpu_features": os.environ.get(
            "NUMBA_CPU_FEATURES", "" if name == "generic" else "host"), "loaded": False}
    config = sys.modules["numba"].config
    if config.CPU_NAME is None:
        import llvmlite.binding as ll

        return {"cpu_name": ll.get_host_cpu_name(), "cpu_features": "host", "loaded": True}
    return {"cpu_name": config.CPU_NAME, "cpu_features": config.CPU_FEATURES, "loaded": True}


def record() -> dict:
    """What a re-run on another machine needs to know: the CPU, the kernels, the pins."""
    import numpy  # noqa: F401  (loads OpenBLAS, so that threadpoolctl sees it)

    return {
        "pins": dict(_state["pins"]),
        "replaced": dict(_state["replaced"]),
        "not_applied": dict(_state["not_applied"]),
        "opted_out": _state["opted_out"],
        "cpu": _cpu(),
        "blas": _blas(),
        "numpy_simd": _numpy_simd(),
        "numba_target": _numba_target(),
    }


_ORIGINAL = {name: os.environ.get(name) for name in PINNED_NAMES}
apply()
