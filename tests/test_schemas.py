"""The schemas of docs/schema/ (issue 15, item 4): valid schemas, the files they describe.

Outputs of the suite are checked by the hook in conftest.py; here: the schema files
themselves, the scenario files, the posterior format (spec of issue 15, before the
command exists), and a reader refusing a file of another kind or a newer version.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml
from crashrecon.tools.cli import main
from crashrecon.tools.output import SCHEMA_VERSIONS
from jsonschema import Draft202012Validator
from schemas import (
    SCHEMA_FOLDER,
    assert_valid_output,
    assert_valid_scenario,
    check_outputs_under,
    problems,
)

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml")) + sorted((ROOT / "tests" / "data").glob(
    "*.yaml"))
NAMES = ["a_deg", "e", "lambda", "K_A", "K_B", "f_A", "f_B", "V_A", "V_B", "dir_A_deg",
         "dir_B_deg", "omega_A", "omega_B"]


@pytest.mark.parametrize("path", sorted(SCHEMA_FOLDER.glob("*.schema.json")), ids=lambda p: p.name)
def test_schema_files_are_valid_draft_2020_12(path):
    schema = json.loads(path.read_text(encoding="utf-8"))
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    Draft202012Validator.check_schema(schema)


def test_every_output_kind_has_a_schema():
    present = {p.name.removesuffix(".schema.json") for p in SCHEMA_FOLDER.glob("*.schema.json")}
    assert set(SCHEMA_VERSIONS) - present == set()


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_scenario_files_match_the_scenario_schema(path):
    assert_valid_scenario(yaml.safe_load(path.read_text(encoding="utf-8")), str(path))


def test_scenario_schema_knows_priors_and_uncertainty(twin_document):
    twin_document["priors"] = {"V_A": "uniform", "omega_A": {"normal": [0.0, 0.1]},
                               "notes": "staged test: driven straight"}
    twin_document["uncertainty"] = {"position_sd_m": 0.5, "yaw_sd_deg": 8.5, "notes": "eq. 6 / 2"}
    assert_valid_scenario(twin_document)
    bad = copy.deepcopy(twin_document)
    bad["priors"]["omega_A"] = {"normal": [0.0, -0.1]}
    bad["priors"]["speed"] = "uniform"
    bad["uncertainty"]["yaw_sd_deg"] = 0
    found = problems("scenario", bad)
    assert any(p.startswith("priors/omega_A") for p in found)
    assert any(p.startswith("priors") and "speed" in p for p in found)
    assert any(p.startswith("uncertainty/yaw_sd_deg") for p in found)


def test_scenario_schema_refuses_what_the_loader_refuses_by_type(twin_document):
    twin_document["vehicles"]["A"]["mass_kg"] = "1200 kg"
    twin_document["vehicles"]["B"]["mass_kgs"] = 1000
    del twin_document["rest"]
    found = problems("scenario", twin_document)
    assert any(p.startswith("vehicles/A/mass_kg") for p in found)
    assert any("mass_kgs" in p for p in found)
    assert any("'rest' is a required property" in p for p in found)


def posterior_example() -> dict:
    """A posterior.json as issue 15 specifies it, by hand."""
    free = {"median": 13.6, "mean": 13.7, "sd": 0.8, "interval_50": [13.1, 14.2],
            "interval_90": [12.4, 15.0], "interval_95": [12.2, 15.3], "ess": 512.0,
            "r_hat": 1.004, "mc_se_median": 0.044}
    return {
        "kind": "posterior", "schema": "crashrecon/posterior/1",
        "parameters": {n: ({"value": 0.0} if n in ("K_A", "K_B") else free) for n in NAMES},
        "exceedance": {"V_A>13.89": 0.41},
        "fit": {"best_cost": 0.28, "median_cost": 0.9, "fraction_admissible": 0.55,
                "misfit": False, "message": None},
        "diagnostics": {"sampler": "emcee", "walkers": 32, "steps": 2000, "burn_in": 500,
                        "thin": 5, "evaluations": 64000, "acceptance": 0.31,
                        "autocorr_time": {"V_A": 41.0}, "ess_min": 420.0, "r_hat_max": 1.009,
                        "converged": True},
        "priors": {"V_A": "uniform", "omega_A": {"normal": [0.0, 0.1]}},
        "uncertainty": {"position_sd_m": 0.5, "yaw_sd_deg": 8.5},
        "wall_s": 120.5, "partial": False,
        "warnings": [{"code": "multimodal", "message": "two clusters", "value": 2}],
        "version": "0.1.0", "versions": {"python": "3.11.7", "numba": None}, "seed": 0,
        "command_line": ["crashrecon", "posterior", "scenarios/jari1.yaml"],
        "scenario": "scenarios/jari1.yaml", "scenario_sha256": "0" * 64,
        "scenario_document": {"name": "JARI 1"},
    }


def test_posterior_schema_takes_the_specified_record_and_names_what_is_missing():
    record = posterior_example()
    assert assert_valid_output(record) == "posterior"
    del record["diagnostics"]["r_hat_max"]
    record["parameters"]["V_A"]["interval_90"] = [12.4]
    record["exceedance"]["V_A>13.89"] = 1.5
    found = problems("posterior", record)
    assert any(p.startswith("diagnostics") and "r_hat_max" in p for p in found)
    assert any(p.startswith("parameters/V_A") for p in found)
    assert any(p.startswith("exceedance/V_A>13.89") for p in found)


def test_the_hook_finds_an_output_without_schema_and_a_broken_one(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "result.json").write_text('{"parameters": null}')
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "replay.json").write_text('{"kind": "replay", "schema": "crashrecon/re')
    found = check_outputs_under(tmp_path)
    assert len(found) == 2 and "names no schema" in found[0] and "not valid JSON" in found[1]
    for path in (tmp_path / "a" / "result.json", tmp_path / "b" / "replay.json"):
        path.unlink()  # the hook of conftest.py checks this folder after the test


@pytest.fixture
def replay_json(tmp_path) -> Path:
    assert main(["replay", str(ROOT / "tests" / "data" / "twin.yaml"), "--engine", "batch",
                 "--out", str(tmp_path / "replay")]) == 0
    path = tmp_path / "replay" / "replay.json"
    assert assert_valid_output(path) == "replay"
    return path


@pytest.mark.parametrize("schema, message", [
    ("crashrecon/posterior/1", r"a posterior file \(crashrecon/posterior/1\); expected a result "
     "or replay file"),
    ("crashrecon/replay/99", "crashrecon/replay/99 was written by a newer crashrecon; this one "
     r"\(.*\) reads replay files up to version 1"),
    ("other/thing", "schema = 'other/thing': not a crashrecon schema name "
     r"\(crashrecon/<kind>/<version>\)"),
])
def test_from_refuses_another_kind_and_a_newer_version(tmp_path, capsys, replay_json, schema,
                                                       message):
    record = json.loads(replay_json.read_text())
    record["schema"] = schema
    given = tmp_path / "input-given.json"
    given.write_text(json.dumps(record))
    capsys.readouterr()
    assert main(["replay", str(ROOT / "tests" / "data" / "twin.yaml"), "--from", str(given),
                 "--out", str(tmp_path / "again")]) == 2
    import re

    assert re.fullmatch(f"error: {re.escape(str(given))}: {message}\n", capsys.readouterr().err)
