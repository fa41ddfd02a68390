"""What ``pip install .`` installs: one import name, crashrecon, and no research scripts.

The wheel is built from this checkout (no build isolation: the test extra brings a
setuptools that builds wheels offline) and its file list is compared with the folders of
the repository that pyproject.toml maps under ``crashrecon``.
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# repository folder -> the import name it is installed as (pyproject's package-dir)
INSTALLED = {"api": "crashrecon", "sim": "crashrecon.sim", "identify": "crashrecon.identify",
             "tools": "crashrecon.tools"}
NOT_INSTALLED = ("tools/studies",)  # research scripts, run from a checkout


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    out = tmp_path_factory.mktemp("wheel")
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                           "--no-build-isolation", "-q", "-w", str(out), str(ROOT)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    (built,) = out.glob("crashrecon-*.whl")
    return zipfile.ZipFile(built)


@pytest.fixture(scope="module")
def wheel_names(wheel) -> list[str]:
    return wheel.namelist()


def expected_modules() -> set[str]:
    """Every .py file of the installed folders, as its path inside the wheel."""
    names = set()
    for folder, package in INSTALLED.items():
        for path in (ROOT / folder).rglob("*.py"):
            relative = path.relative_to(ROOT).as_posix()
            if "__pycache__" in relative or relative.startswith(NOT_INSTALLED):
                continue
            inside = path.relative_to(ROOT / folder).as_posix()
            names.add(f"{package.replace('.', '/')}/{inside}")
    return names


def test_the_wheel_holds_only_crashrecon_and_its_dist_info(wheel_names):
    top = {name.split("/")[0] for name in wheel_names}
    assert top == {"crashrecon", next(t for t in top if t.endswith(".dist-info"))}
    assert not [n for n in wheel_names if "/studies/" in n]


def test_every_module_of_the_repository_is_in_the_wheel(wheel_names):
    missing = expected_modules() - set(wheel_names)
    assert not missing, f"not installed (add the package to pyproject.toml): {sorted(missing)}"


def test_the_report_assets_are_installed(wheel_names):
    assert {"crashrecon/tools/render/report.css",
            "crashrecon/tools/render/player.js"} <= set(wheel_names)


def test_the_console_script_points_into_crashrecon(wheel, wheel_names, tmp_path):
    entry = next(n for n in wheel_names if n.endswith(".dist-info/entry_points.txt"))
    lines = wheel.read(entry).decode().split("\n")
    assert "crashrecon = crashrecon.tools.cli:main" in lines
    done = subprocess.run([sys.executable, "-m", "crashrecon.tools.cli", "--version"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0 and done.stdout.startswith("crashrecon ")
