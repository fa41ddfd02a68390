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
from crashrecon.sim.scenario import Scenario, load_scenario
from crashrecon.sim.vehicle import MassProperties, Vehicle
from fuzzing import FORMS, OUTCOMES, PROFILE, TALLY
from schemas import check_outputs_under
from scipy.stats import chi2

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


# ---- records for the report and animation tests ----------------------------------------------

PROVENANCE_KEYS = ("version", "versions", "seed", "command_line", "scenario", "scenario_sha256",
                   "scenario_document")


def posterior_record(identified: dict, *, converged: bool = True, misfit: bool = False,
                     noise_p: float = 0.0001) -> dict:
    """A posterior.json of the lead's schema (docs/posterior.md), around an identify result.

    Hand-made (the sampler is another issue): the report must render whatever
    numbers it holds, so these are plain values near the identified point.
    """
    free, fixed = {}, {}
    for name, value in identified["parameters"].items():
        low, high = identified["bounds"][name]
        if low == high:
            fixed[name] = {"value": low}
            continue
        sd = 0.1 * (high - low)
        free[name] = {"median": value, "mean": value, "sd": sd,
                      "interval_50": [value - 0.67 * sd, value + 0.67 * sd],
                      "interval_90": [value - 1.64 * sd, value + 1.64 * sd],
                      "interval_95": [value - 1.96 * sd, value + 1.96 * sd],
                      "ess": 812.0 if converged else 41.0,
                      "r_hat": 1.003 if converged else 1.21, "mc_se_median": 1.25 * sd / 28.5}
    record = {
        "kind": "posterior",
        "schema": "crashrecon/posterior/1",
        "partial": False,
        "parameters": {**free, **fixed},
        "exceedance": {"V_A>13.89": 0.31, "V_B>8.33": 0.07},
        "fit": {"best_cost": 3.1 if misfit else 0.4, "median_cost": 5.2 if misfit else 0.9,
                "fraction_admissible": 0.0 if misfit else 0.62, "misfit": misfit,
                "message": "no draw within the admissible errors" if misfit else "ok",
                "error_model_check": {"chi2_best": float(chi2.isf(noise_p, 6)), "dof": 6,
                                      "p_value": noise_p, "consistent": noise_p >= 0.01}},
        "diagnostics": {"sampler": "emcee", "walkers": 32, "steps": 2000, "burn_in": 500,
                        "thin": 5, "evaluations": 64000, "acceptance": 0.31,
                        "autocorr_time": 48.0, "ess_min": 812.0 if converged else 41.0,
                        "r_hat_max": 1.004 if converged else 1.21, "converged": converged},
        "priors": {name: {"kind": "uniform", "low": identified["bounds"][name][0],
                          "high": identified["bounds"][name][1]} for name in free},
        "uncertainty": {"position_sd_m": 0.5, "yaw_sd_deg": 8.5},
        "impact": {"delta_v_A": {"median": 6.1, "interval_90": [5.2, 7.0]}},
        "warnings": [] if converged else [{"code": "not_converged",
                                           "message": "R-hat above 1.01", "value": 1.21}],
        "wall_s": 12.5,
    }
    record.update({key: identified[key] for key in PROVENANCE_KEYS})
    return record


@pytest.fixture(scope="session")
def report_inputs(tmp_path_factory) -> dict[str, Path]:
    """Output folders of a quick identify and a replay of twin.yaml, and a posterior folder
    (posterior.json of the lead's schema, pictures) beside them: kind -> folder."""
    import json

    import matplotlib.pyplot as plt
    from crashrecon.tools.cli import main

    root = tmp_path_factory.mktemp("records")
    folders = {kind: root / kind for kind in ("identify", "replay", "posterior")}
    assert main(["identify", str(TWIN), "--samples", "64", "--starts", "1",
                 "--max-evaluations", "20", "--workers", "1", "--quiet",
                 "--out", str(folders["identify"])]) == 0
    assert main(["replay", str(TWIN), "--out", str(folders["replay"])]) == 0
    identified = json.loads((folders["identify"] / "result.json").read_text(encoding="utf-8"))
    folders["posterior"].mkdir()
    (folders["posterior"] / "posterior.json").write_text(
        json.dumps(posterior_record(identified)), encoding="utf-8")
    for name in ("posterior.png", "rest_cloud.png"):
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.plot([0, 1], [1, 0])
        fig.savefig(folders["posterior"] / name, dpi=40)
        plt.close(fig)
    return folders


# ---- every output against its schema -----------------------------------------------------------


_EXEMPT: set[str] = set()  # tmp_path folders of tests marked broken_outputs


@pytest.fixture(autouse=True)
def _outputs_match_their_schemas(request):
    """After a test: each crashrecon JSON output under its ``tmp_path`` validates."""
    folder = request.getfixturevalue("tmp_path") if "tmp_path" in request.fixturenames else None
    if folder is not None and request.node.get_closest_marker("broken_outputs"):
        _EXEMPT.add(str(folder))  # the test writes malformed records on purpose
        folder = None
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
    found = [f for f in check_outputs_under(Path(base))
             if not any(f.startswith(exempt) for exempt in _EXEMPT)]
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
