"""Shared fixtures of the simulation-core tests.

* ``twin_path`` / ``twin_document`` / ``twin``: the synthetic two-car scenario
  ``tests/data/twin.yaml`` as a path, as a fresh parsed dict (safe to mutate)
  and as a loaded ``Scenario``.
* ``write_variant``: writes a mutated copy of twin.yaml into ``tmp_path`` and
  returns its path, for the loader's error-message tests.
* ``make_vehicle``: builds a ``Vehicle`` with plain, JARI-like defaults
  (1000 kg, 2.5 m wheelbase) and keyword overrides, for the run-out tests.

Every JSON output a test writes is checked against its schema in docs/schema/
(``tests/schemas.py``): after each test that uses ``tmp_path``, the files under it;
at the end of the session, everything under pytest's temporary folder (what
``tmp_path_factory`` made too).  A new output is covered once its schema file exists.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml
from fuzzing import FORMS, OUTCOMES, PROFILE, TALLY
from schemas import check_outputs_under

from sim.scenario import Scenario, load_scenario
from sim.vehicle import MassProperties, Vehicle

DATA = Path(__file__).parent / "data"
TWIN = DATA / "twin.yaml"


@pytest.fixture(scope="session")
def twin_path() -> Path:
    return TWIN


@pytest.fixture
def twin_document() -> dict:
    """A fresh parsed copy of twin.yaml; each test may mutate its own."""
    with TWIN.open(encoding="utf-8") as handle:
        return copy.deepcopy(yaml.safe_load(handle))


@pytest.fixture(scope="session")
def twin() -> Scenario:
    return load_scenario(TWIN)


@pytest.fixture
def write_variant(tmp_path: Path) -> Callable[..., Path]:
    """``write_variant(document, name=...)`` -> path of that document as YAML in tmp_path.

    ``document`` may also be a ``str``: it is then written verbatim (for files
    that are not valid YAML, or not a mapping).
    """

    def write(document: dict | str, name: str = "variant.yaml") -> Path:
        path = tmp_path / name
        text = document if isinstance(document, str) else yaml.safe_dump(document, sort_keys=False)
        path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture(scope="session")
def make_vehicle() -> Callable[..., Vehicle]:
    """``make_vehicle(**overrides)`` -> a ``Vehicle``; SI units, angles in radians.

    Extra keywords beyond the ``Vehicle`` fields: ``mass`` [kg], ``yaw_inertia``
    [kg m2] and ``cg_offset`` [m] set the post-impact (run-out) mass properties;
    the pre-impact ones are the same unless ``pre`` is given.
    """

    def build(
        *,
        mass: float = 1000.0,
        yaw_inertia: float = 1500.0,
        cg_offset: tuple[float, float] = (0.0, 0.0),
        **fields,
    ) -> Vehicle:
        post = MassProperties(mass, yaw_inertia, cg_offset)
        values = {
            "wheelbase": 2.5,
            "track": 1.4,
            "cg_to_front_axle": 1.0,
            "length": 4.0,
            "width": 1.65,
            "pre": post,
            "post": post,
            "friction": 0.8,
            "rolling_resistance": 0.01,
            "max_slip_angle": math.radians(10.0),
            "steer": (0.0, 0.0),
            "blocked": frozenset(),
        }
        values.update(fields)
        values["blocked"] = frozenset(values["blocked"])
        return Vehicle(**values)

    return build


# ---- every output against its schema -----------------------------------------------------------


@pytest.fixture(autouse=True)
def _outputs_match_their_schemas(request):
    """After a test: each crashrecon JSON output under its ``tmp_path`` validates."""
    folder = request.getfixturevalue("tmp_path") if "tmp_path" in request.fixturenames else None
    yield
    if folder is not None:
        found = check_outputs_under(folder)
        if found:
            pytest.fail("\n".join(found), pytrace=False)


def pytest_sessionfinish(session, exitstatus):
    """The whole temporary tree once more: outputs made through ``tmp_path_factory``."""
    factory = getattr(session.config, "_tmp_path_factory", None)
    if factory is None or session.testscollected == 0:
        return
    try:
        base = factory.getbasetemp()
    except (OSError, ValueError):
        return
    found = check_outputs_under(Path(base))
    if found:
        print("\noutputs that break their schema (docs/schema/):\n" + "\n".join(found))
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter):
    """The fuzzed inputs by kind (tests/fuzzing.py tally)."""
    if not TALLY:
        return
    total = sum(TALLY.values())
    terminalreporter.write_line(f"fuzzed inputs ({PROFILE} profile): {total}")
    for kind, count in sorted(TALLY.items()):
        terminalreporter.write_line(f"  {kind}: {count}")
    if FORMS:
        terminalreporter.write_line("result files generated, by form (inside the examples):")
        for kind, count in sorted(FORMS.items()):
            terminalreporter.write_line(f"  {kind}: {count}")
    if OUTCOMES:
        terminalreporter.write_line("command lines by exit code:")
        for kind, count in sorted(OUTCOMES.items()):
            terminalreporter.write_line(f"  {kind}: {count}")
