"""The evidence beside the rest poses (issue 29): the scenario keys and their bad inputs.

The example section is the issue's own, added to tests/data/twin.yaml.  Its CRASH3 energy
by hand: w = 1.5 m, A = 35000 N/m, B = 500000 N/m2, c = 0.05 0.12 0.20 0.24 0.18 0.09 m:
A/2 (c1 + 2c2 + 2c3 + 2c4 + 2c5 + c6) = 17500 * 1.62 = 28350;
B/6 (squares 0.2994 + products 0.1374 = 0.4368) = 36400; 5 A^2 / (2B) = 6125;
E = 1.5 / 5 * (28350 + 36400 + 6125) = 21262.5 J.
"""

from __future__ import annotations

import copy
import math
import re

import pytest
from crashrecon.sim.crash3 import crash3_energy
from crashrecon.sim.scenario import ScenarioError, load_scenario
from crashrecon.tools.cli import main

EXAMPLE = {
    "edr": {"B": {"speed_kmh": 30.6, "speed_sd_kmh": 1.0, "delta_v_kmh": [-28.0, 6.0],
                  "delta_v_sd_fraction": 0.10}},
    "marks": [{"vehicle": "A", "wheel": "FL", "x_m": 2.9, "y_m": 1.4, "sd_m": 0.3}],
    "crush": {"A": {"energy_J": 60000, "sd_J": 15000},
              "B": {"crash3": {"width_m": 1.5, "depths_m": [0.05, 0.12, 0.20, 0.24, 0.18, 0.09],
                               "A_N_per_m": 35000, "B_N_per_m2": 500000},
                    "sd_fraction": 0.2}},
}
CRASH3_B = 21262.5  # [J] by hand, above


@pytest.fixture
def with_evidence(twin_document):
    def make(evidence: dict | None = None) -> dict:
        document = copy.deepcopy(twin_document)
        document["evidence"] = copy.deepcopy(EXAMPLE if evidence is None else evidence)
        return document

    return make


def test_crash3_energy_by_hand():
    depths = EXAMPLE["crush"]["B"]["crash3"]["depths_m"]
    assert crash3_energy(1.5, depths, 35000.0, 500000.0) == pytest.approx(CRASH3_B, rel=1e-12)


def test_the_issues_example_becomes_five_items_in_the_fixed_order(with_evidence, write_variant):
    items = load_scenario(write_variant(with_evidence())).evidence.items()
    assert [(i.kind, i.vehicle, i.component) for i in items] == [
        ("edr_speed", "B", None), ("edr_delta_v", "B", "forward"), ("edr_delta_v", "B", "left"),
        ("mark", "A", None), ("crush_energy", "A+B", None)]
    speed, forward, left, mark, crush = items
    assert (speed.measured, speed.sd) == (30.6, 1.0)
    assert forward.sd == pytest.approx(2.8)  # 10 % of 28 km/h
    assert left.sd == 1.0  # 10 % of 6 km/h is 0.6: the 1 km/h floor
    assert (mark.measured, mark.sd, mark.mark.point, mark.mark.wheel) == (0.0, 0.3, (2.9, 1.4),
                                                                          "FL")
    assert crush.measured == pytest.approx(60000 + CRASH3_B)
    assert crush.sd == pytest.approx(math.hypot(15000, 0.2 * CRASH3_B))
    assert not crush.lower_bound


def test_defaults_and_one_vehicles_crush_is_a_lower_bound(with_evidence, write_variant):
    evidence = {"edr": {"A": {"speed_kmh": 50, "delta_v_kmh": [-20, 0]}},
                "crush": {"B": {"energy_J": 40000}}}
    items = load_scenario(write_variant(with_evidence(evidence))).evidence.items()
    assert [i.sd for i in items] == pytest.approx([1.0, 2.0, 1.0, 8000.0])
    assert items[-1].lower_bound and items[-1].vehicle == "B"


def test_without_the_section_the_scenario_has_no_evidence(twin):
    assert twin.evidence is None


def test_the_command_check_counts_the_items(with_evidence, write_variant, capsys):
    path = write_variant(with_evidence())
    assert main(["check", str(path)]) == 0
    assert ", 5 evidence items (edr_speed, edr_delta_v, mark, crush_energy);" in (
        capsys.readouterr().out)


def _edit(path: list, value):
    def apply(evidence: dict) -> None:
        node = evidence
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return apply


BAD = [
    (_edit(["lidar"], {"A": 1}), "evidence.lidar", r"unknown evidence kind"),
    (_edit(["marks", 0, "wheel"], "FX"), "evidence.marks[0].wheel", r"unknown wheel"),
    (_edit(["marks", 0, "vehicle"], "C"), "evidence.marks[0].vehicle", r"no such vehicle"),
    (_edit(["edr", "C"], {"speed_kmh": 30}), "evidence.edr.C", r"unknown vehicle"),
    (_edit(["edr", "B", "speed_sd_kmh"], -1.0), "evidence.edr.B.speed_sd_kmh",
     r"must be positive"),
    (_edit(["marks", 0, "sd_m"], -0.3), "evidence.marks[0].sd_m", r"must be positive"),
    (_edit(["crush", "A", "sd_J"], -5), "evidence.crush.A.sd_J", r"must be positive"),
    (_edit(["crush", "B", "crash3", "depths_m"], [0.1, 0.2, 0.1]),
     "evidence.crush.B.crash3.depths_m", r"expected a list of 6 crush depths"),
    (_edit(["edr", "B", "speed_kmh"], float("nan")), "evidence.edr.B.speed_kmh",
     r"must be a finite number"),
    (_edit(["marks", 0, "x_m"], float("nan")), "evidence.marks[0].x_m", r"must be a finite number"),
    (_edit(["crush", "A", "crash3"], {"width_m": 1}), "evidence.crush.A",
     r"exactly one of energy_J, crash3"),
    (_edit(["edr", "B", "delta_v_kmh"], [-28.0]), "evidence.edr.B.delta_v_kmh",
     r"expected a list of two numbers"),
]


@pytest.mark.parametrize(("edit", "key", "message"), BAD, ids=[b[1] for b in BAD])
def test_bad_evidence_names_file_key_and_value_and_exits_2(with_evidence, write_variant, capsys,
                                                           edit, key, message):
    document = with_evidence()
    edit(document["evidence"])
    path = write_variant(document)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    shown = [str(p) for p in caught.value.problems]
    assert any(line.startswith(f"{path}: {key} = ") for line in shown), shown
    assert any(f"{key} = " in line and re.search(message, line) for line in shown), shown
    assert main(["check", str(path)]) == 2
    out, err = capsys.readouterr()
    assert f"error: {path}: {key} = " in out and "Traceback" not in out + err


def test_the_scenario_schema_knows_the_evidence_keys(with_evidence):
    from schemas import assert_valid_scenario, problems

    assert_valid_scenario(with_evidence())
    bad = with_evidence()
    bad["evidence"]["marks"][0]["wheel"] = "FX"
    bad["evidence"]["crush"]["B"]["crash3"]["depths_m"] = [0.1, 0.2]
    bad["evidence"]["edr"]["B"]["speed_sd_kmh"] = -1
    found = problems("scenario", bad)
    assert any(p.startswith("evidence/marks/0/wheel") for p in found), found
    assert any(p.startswith("evidence/crush/B/crash3/depths_m") for p in found), found
    assert any(p.startswith("evidence/edr/B/speed_sd_kmh") for p in found), found
