"""Same seed, same bytes on another x86-64 machine (issue 28, item 2).

This machine stands in for others: each variation below makes the libraries choose
the code another CPU would get (OpenBLAS's kernel, numpy's SIMD level, numba's target
and 2 workers instead of 1, glibc's libm variant), and a posterior on the default code path (the
nested sampler, a CI-sized budget) and an identification, each run as the
``crashrecon`` command in a subprocess, must give the same bytes as under the default
environment.  Without crashrecon's pins (``CRASHRECON_PINS=off pytest
tests/test_reproducible.py``) the OpenBLAS, numpy and glibc variations change the
draws on an AVX-512 machine (docs/reproducibility.md has the record of that run).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from crashrecon import reproducible

ROOT = Path(__file__).resolve().parent.parent
TWIN = ROOT / "tests" / "data" / "twin.yaml"
POSTERIOR = ["posterior", str(TWIN), "--live-points", "24", "--max-runs", "2", "--walks", "25",
             "--target-ess", "10", "--draws", "200", "--seed", "3", "--workers", "1", "--quiet"]
IDENTIFY = ["identify", str(TWIN), "--samples", "512", "--starts", "1", "--max-evaluations",
            "120", "--seed", "5", "--workers", "1", "--quiet"]  # fmt: skip
ENVIRONMENT_KEYS = ("reproducibility", "command_line", "workers")  # differ by design

PROBE = """
import json
import numpy
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
from threadpoolctl import threadpool_info
out = {"blas": sorted({p.get("architecture") for p in threadpool_info()
                       if p.get("internal_api") == "openblas"}),
       "dispatch": [d for d in __cpu_dispatch__ if __cpu_features__.get(d)]}
try:
    import llvmlite.binding as ll
    out["host_cpu"] = ll.get_host_cpu_name()
    out["host_features"] = ll.get_host_cpu_features().flatten()
except ImportError:
    pass
print(json.dumps(out))
"""


def unpinned(**changes: str) -> dict[str, str]:
    """The environment the tests were started with, without the pins, plus ``changes``."""
    return {**reproducible.unpinned_environment(), **changes}


def probe(env: dict[str, str]) -> dict:
    """What numpy, OpenBLAS and llvmlite choose under ``env`` (crashrecon not imported)."""
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                          text=True, timeout=60, check=True)  # fmt: skip
    return json.loads(done.stdout)


def machine_variations() -> dict[str, tuple[dict[str, str], list[str]]]:
    """Name -> (environment changes, extra arguments) standing in for another machine."""
    if reproducible.platform.machine().lower() not in ("x86_64", "amd64"):
        pytest.skip("the variations are x86-64's")
    seen = probe(unpinned())
    variations: dict[str, tuple[dict[str, str], list[str]]] = {}
    for kernel in ("Sandybridge", "Haswell", "Core2"):  # another kernel this CPU runs
        if kernel not in seen["blas"] and probe(unpinned(OPENBLAS_CORETYPE=kernel))["blas"] == [
                kernel]:  # fmt: skip
            variations["openblas"] = ({"OPENBLAS_CORETYPE": kernel}, [])
            break
    if seen["dispatch"]:  # numpy's widest SIMD level off: all but the lowest, else that one
        off = seen["dispatch"][1:] or seen["dispatch"]
        variations["numpy"] = ({"NPY_DISABLE_CPU_FEATURES": " ".join(off)}, [])
    if "host_cpu" in seen:  # the host CPU's code (the pin is "generic"); another core count
        variations["numba"] = ({"NUMBA_CPU_NAME": seen["host_cpu"],
                                "NUMBA_CPU_FEATURES": seen["host_features"]}, ["--workers", "2"])
    if reproducible._glibc():  # a CPU without FMA, AVX2 or AVX-512 for glibc's libm
        variations["libm"] = ({"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4,-AVX512F"},
                              [])
    return variations


def run(argv: list[str], out: Path, env: dict[str, str]) -> Path:
    done = subprocess.run([sys.executable, "-m", "crashrecon.tools.cli", *argv, "--out", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert done.returncode in (0, 1), done.stderr  # 1: a posterior flagged not converged
    assert "Traceback" not in done.stderr, done.stderr
    return out


def without_environment(value):
    """A record less its wall times and the keys that describe the run's environment."""
    if isinstance(value, dict):
        return {key: without_environment(item) for key, item in value.items()
                if key not in ENVIRONMENT_KEYS and not key.startswith("wall")}
    if isinstance(value, list):
        return [without_environment(item) for item in value]
    return value


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, dict[str, Path]]:
    """Each command under the default environment and under each variation, 2 at a time."""
    folder = tmp_path_factory.mktemp("reproducible")
    variations = machine_variations()
    jobs = {("posterior", "default"): (POSTERIOR, unpinned()),
            ("identify", "default"): (IDENTIFY, unpinned()),
            ("identify", "all"): ([*IDENTIFY, "--workers", "2"], unpinned(**{
                k: v for changes, _ in variations.values() for k, v in changes.items()}))}
    for name, (changes, extra) in variations.items():
        jobs[("posterior", name)] = ([*POSTERIOR, *extra], unpinned(**changes))
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {key: pool.submit(run, argv, folder / "-".join(key), env)
                   for key, (argv, env) in jobs.items()}
        done = {key: future.result() for key, future in futures.items()}
    result: dict[str, dict[str, Path]] = {"posterior": {}, "identify": {}}
    for (command, name), path in done.items():
        result[command][name] = path
    return result


def test_the_variations_reach_the_libraries():
    """Each variation really makes numpy/OpenBLAS choose other code when unpinned."""
    variations = machine_variations()
    seen = probe(unpinned())
    if "openblas" in variations:
        kernel = variations["openblas"][0]["OPENBLAS_CORETYPE"]
        assert probe(unpinned(OPENBLAS_CORETYPE=kernel))["blas"] == [kernel] != seen["blas"]
    if "numpy" in variations:
        changed = probe(unpinned(**variations["numpy"][0]))["dispatch"]
        assert changed != seen["dispatch"]


def test_posterior_draws_are_the_same_bytes_under_every_variation(runs):
    default = (runs["posterior"]["default"] / "draws.csv").read_bytes()
    assert default.count(b"\n") == 201  # the header and --draws 200
    differ = [name for name, path in runs["posterior"].items()
              if (path / "draws.csv").read_bytes() != default]
    assert differ == [], f"draws.csv differs from the default environment's under {differ}"


def test_identification_is_the_same_under_every_variation(runs):
    records = {name: json.loads((path / "result.json").read_text(encoding="utf-8"))
               for name, path in runs["identify"].items()}
    assert records["default"]["cost"] is not None
    assert without_environment(records["all"]) == without_environment(records["default"])


def test_records_name_the_pins_and_what_they_replaced(runs):
    record = json.loads((runs["posterior"]["default"] / "posterior.json").read_text())
    info = record["reproducibility"]
    if info["opted_out"]:
        pytest.skip("CRASHRECON_PINS=off: nothing pinned")
    assert info["pins"]["OPENBLAS_CORETYPE"] == reproducible.OPENBLAS_KERNEL
    assert {pool["architecture"] for pool in info["blas"]} == {reproducible.OPENBLAS_KERNEL}
    assert all(pool["num_threads"] == 1 for pool in info["blas"])
    assert info["numpy_simd"]["dispatch_enabled"] == []
    assert info["numba_target"]["cpu_name"] == "generic"
    assert info["not_applied"] == {}
    assert info["cpu"]["machine"]
    if "openblas" in runs["posterior"]:
        varied = json.loads((runs["posterior"]["openblas"] / "posterior.json").read_text())
        kernel = varied["reproducibility"]["replaced"]["OPENBLAS_CORETYPE"]
        assert kernel != reproducible.OPENBLAS_KERNEL
        assert {pool["architecture"] for pool in varied["reproducibility"]["blas"]} == {
            reproducible.OPENBLAS_KERNEL}


def test_pins_too_late_are_reported():
    """numpy imported before crashrecon: its pins cannot act, and the record says so."""
    code = ("import numpy, json, crashrecon; "
            "print(json.dumps(crashrecon.reproducible.record()['not_applied']))")
    done = subprocess.run([sys.executable, "-c", code], env=unpinned(), capture_output=True,
                          text=True, timeout=60, check=True)  # fmt: skip
    not_applied = json.loads(done.stdout)
    if os.environ.get(reproducible.OPT_OUT, "").lower() in ("off", "0", "no", "false"):
        assert not_applied == {}
        return
    assert "OPENBLAS_CORETYPE" in not_applied
    assert "NPY_DISABLE_CPU_FEATURES" in not_applied


# ---- crashrecon verify (issue 28, item 3) ----------------------------------------------------


def verify(*argv: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "crashrecon.tools.cli", "verify", *argv],
                          cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip


def test_verify_says_identical_for_a_posterior_also_under_another_blas_kernel(runs):
    """The record of the default run, re-run in a shell with OpenBLAS's kernel set."""
    record = runs["posterior"]["default"] / "posterior.json"
    done = verify(str(record), "--workers", "2", env=unpinned(OPENBLAS_CORETYPE="Sandybridge"))
    if reproducible._state["opted_out"]:
        return  # unpinned, another kernel may give other draws
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip() == "identical"


def test_verify_names_the_first_difference_and_refuses_bad_input(tmp_path):
    out = tmp_path / "replay"
    done = subprocess.run([sys.executable, "-m", "crashrecon.tools.cli", "replay", str(TWIN),
                           "--set", "V_A=11.5", "--out", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    good = verify(str(out / "replay.json"))
    assert (good.returncode, good.stdout.strip()) == (0, "identical"), good.stderr
    record = json.loads((out / "replay.json").read_text(encoding="utf-8"))
    record["rest"]["A"]["x"] += 1e-9
    (tmp_path / "tampered.json").write_text(json.dumps(record), encoding="utf-8")
    bad = verify(str(tmp_path / "tampered.json"))
    assert bad.returncode == 1
    assert bad.stdout.startswith("differs: rest.A.x: "), bad.stdout
    (tmp_path / "broken.json").write_text("{", encoding="utf-8")
    (tmp_path / "other.json").write_text(json.dumps({"kind": "sensitivity"}), encoding="utf-8")
    for name in ("broken.json", "other.json", "missing.json"):
        refused = verify(str(tmp_path / name))
        assert refused.returncode == 2, (name, refused.stdout, refused.stderr)
        assert "Traceback" not in refused.stderr
