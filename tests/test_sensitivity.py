"""Mass-property sensitivity (paper Section 5): the variation, both studies and the command.

Everything runs on the synthetic ``tests/data/twin.yaml``, never on the JARI
scenarios, with tiny identification options where an identification is needed.
"""

from __future__ import annotations

import csv
import dataclasses
import doctest
import json
import math
import re
from pathlib import Path

import crashrecon.sim.variation
import pytest
from crashrecon.identify.search.driver import IdentifyOptions
from crashrecon.identify.search.sensitivity import (
    REPORTED,
    cost_ratio,
    cost_study,
    percent_change,
    reference_case,
    reidentify_study,
    study_values,
)
from crashrecon.sim.case import simulate_case
from crashrecon.sim.scenario import load_scenario
from crashrecon.sim.variation import vary_mass_property
from crashrecon.sim.vehicle import wheel_loads
from crashrecon.tools.cli import main

TWIN = "tests/data/twin.yaml"

# an arbitrary, physically consistent twin case (A +x into B's left side)
CASE = {
    "a_deg": 4.0, "e": 0.2, "lambda": 0.4, "K_A": 0.0, "K_B": 0.0, "f_A": 0.8, "f_B": 0.85,
    "V_A": 12.0, "V_B": 6.0, "dir_A_deg": 1.0, "dir_B_deg": -92.0, "omega_A": 0.1,
    "omega_B": -0.1,
}
TINY = ["--samples", "64", "--starts", "1", "--max-evaluations", "20", "--workers", "1"]


@pytest.fixture(scope="module")
def twin():
    return load_scenario(TWIN)


# ---- sim.variation ----------------------------------------------------------------------------


def test_module_doctests():
    assert doctest.testmod(crashrecon.sim.variation).failed == 0


def test_cg_x_moves_the_cg_forward_in_both_phases_and_nothing_else(twin):
    varied = vary_mass_property(twin, "A", "cg_x", 100.0)
    a = varied.vehicles["A"]
    assert a.pre.cg_offset == pytest.approx((0.1, 0.0), abs=1e-15)
    assert a.post.cg_offset == pytest.approx((0.1, 0.0), abs=1e-15)
    assert a.pre.yaw_inertia == a.post.yaw_inertia == twin.vehicles["A"].pre.yaw_inertia
    assert varied.vehicles["B"] == twin.vehicles["B"]
    # R's poses are untouched: the CG moves inside the body
    assert varied.at_impact == twin.at_impact and varied.measured_rest == twin.measured_rest
    assert a.cg_to_front_axle == twin.vehicles["A"].cg_to_front_axle
    # forward: 0.1 m closer to the front axle loads the front axle by m g 0.1 / l
    intact = twin.vehicles["A"]
    front = sum(wheel_loads(a, a.post)[:2]) - sum(wheel_loads(intact, intact.post)[:2])
    assert front == pytest.approx(1200.0 * 9.81 * 0.1 / 2.6, rel=1e-12)


def test_cg_y_moves_the_cg_to_the_left(twin):
    b = vary_mass_property(twin, "B", "cg_y", -50.0).vehicles["B"]
    assert b.pre.cg_offset == b.post.cg_offset == pytest.approx((0.0, -0.05), abs=1e-15)
    loads = wheel_loads(b, b.post)
    assert loads[1] > loads[0] and loads[3] > loads[2]  # right wheels carry more


def test_yaw_inertia_scales_pre_and_post_each_from_its_own_value(twin):
    crashed = dataclasses.replace(twin.vehicles["A"].post, yaw_inertia=1500.0)
    scenario = dataclasses.replace(
        twin, vehicles={**twin.vehicles, "A": twin.vehicles["A"].with_post(crashed)})
    a = vary_mass_property(scenario, "A", "yaw_inertia", 10.0).vehicles["A"]
    assert a.pre.yaw_inertia == pytest.approx(1900.0 * 1.1, rel=1e-15)
    assert a.post.yaw_inertia == pytest.approx(1500.0 * 1.1, rel=1e-15)
    assert a.pre.cg_offset == a.post.cg_offset == (0.0, 0.0)


def test_phase_chooses_the_impulse_or_the_run_out(twin):
    post = vary_mass_property(twin, "A", "yaw_inertia", -30.0, phase="post").vehicles["A"]
    assert post.pre == twin.vehicles["A"].pre
    assert post.post.yaw_inertia == pytest.approx(1330.0)
    pre = vary_mass_property(twin, "A", "cg_x", 50.0, phase="pre").vehicles["A"]
    assert pre.post == twin.vehicles["A"].post and pre.pre.cg_offset == pytest.approx((0.05, 0))


def test_zero_variation_is_the_scenario_itself(twin):
    for param in crashrecon.sim.variation.PARAMETERS:
        assert vary_mass_property(twin, "B", param, 0.0) == twin


@pytest.mark.parametrize(("vehicle", "param", "value", "match"), [
    ("A", "cg_z", 10.0, r"param 'cg_z': expected one of cg_x, cg_y, yaw_inertia"),
    ("C", "cg_x", 10.0, r"vehicle 'C': expected one of A, B"),
    ("A", "cg_x", math.nan, r"cg_x = nan \[mm\]: must be a finite number"),
    ("A", "cg_x", 1200.0, r"cg_x = \+1200 mm moves the pre-impact CG outside the wheelbase: "
                          r"-0.100 m behind the front axle, wheelbase 2.6 m"),
    ("A", "cg_x", -1600.0, r"outside the wheelbase: 2.700 m behind the front axle"),
    ("A", "cg_y", 800.0, r"cg_y = \+800 mm moves the pre-impact CG outside the track: "
                         r"\+0.800 m from R, half track 0.725 m"),
    ("B", "yaw_inertia", -100.0, r"yaw_inertia = -100 %: the pre-impact yaw inertia becomes 0 "
                                 r"kg m2; it must stay positive"),
])
def test_impossible_variations_are_refused(twin, vehicle, param, value, match):
    with pytest.raises(ValueError, match=match):
        vary_mass_property(twin, vehicle, param, value)


def test_post_only_variation_is_checked_on_the_post_impact_vehicle(twin):
    with pytest.raises(ValueError, match="moves the post-impact CG outside the wheelbase"):
        vary_mass_property(twin, "A", "cg_x", 1200.0, phase="post")
    with pytest.raises(ValueError, match=r"phase 'run-out': expected one of both, pre, post"):
        vary_mass_property(twin, "A", "cg_x", 10.0, phase="run-out")


# ---- the studies' small steps -----------------------------------------------------------------


def test_study_values_put_the_reference_first_once():
    assert study_values([10.0, 0.0, -10.0, 10.0, 50]) == (0.0, 10.0, -10.0, 50.0)
    with pytest.raises(ValueError, match="variation value inf: must be a finite number"):
        study_values([1.0, math.inf])


def test_cost_ratio_and_percent_change():
    assert cost_ratio(3.0, 1.5) == 2.0
    assert cost_ratio(0.0, 0.0) == 1.0 and cost_ratio(0.2, 0.0) == math.inf
    # the paper's Table 6, omega_B: 0.18 -> -0.43 rad/s reads as -338.9 %
    assert percent_change(-0.43, 0.18) == pytest.approx(-338.9, abs=0.05)
    assert percent_change(11.8, 13.6) == pytest.approx(-13.2, abs=0.05)
    assert percent_change(0.2, -0.4) == pytest.approx(150.0)  # up, from a negative reference
    assert math.isnan(percent_change(1.0, 0.0))


# ---- Tables 4, 5, 7: cost study ---------------------------------------------------------------


@pytest.fixture(scope="module")
def inertia_study(twin):
    return cost_study(twin, CASE, param="yaw_inertia", vehicle="A", values=[-30, 10, 30, 10])


def test_cost_study_shape_and_normalisation(twin, inertia_study):
    study = inertia_study
    assert [r.value for r in study.rows] == [0.0, -30.0, 10.0, 30.0]
    assert [r.label for r in study.rows] == ["reference", "-30 %", "+10 %", "+30 %"]
    assert study.rows[0].ratio == 1.0 and study.rows[0].cost == study.reference.cost
    assert study.reference.cost == simulate_case(twin, CASE).cost
    assert study.reference.cost > 0.1  # a ratio of a meaningful cost, not of round-off
    for row in study.rows:
        assert row.ratio == row.cost / study.reference.cost
    assert len({r.cost for r in study.rows}) == 4  # each variation changes the rest positions


def test_cost_study_raw_cost_is_a_direct_simulation_of_the_varied_scenario(twin, inertia_study):
    for row in inertia_study.rows[1:]:
        direct = simulate_case(vary_mass_property(twin, "A", "yaw_inertia", row.value), CASE)
        assert row.cost == direct.cost
        assert row.case.rest == direct.rest


def test_post_only_variation_keeps_the_impulse_and_changes_the_run_out(twin):
    both = cost_study(twin, CASE, param="cg_x", vehicle="B", values=[100.0])
    post = cost_study(twin, CASE, param="cg_x", vehicle="B", values=[100.0], phase="post")
    reference = both.reference.case
    assert post.rows[1].case.impact["impulse_on_B"] == reference.impact["impulse_on_B"]
    assert both.rows[1].case.impact["impulse_on_B"] != reference.impact["impulse_on_B"]
    assert post.rows[1].case.rest != reference.rest


def test_cost_study_validates_every_value_before_simulating(twin):
    with pytest.raises(ValueError, match="outside the wheelbase"):
        cost_study(twin, CASE, param="cg_x", vehicle="A", values=[10.0, 5000.0])
    with pytest.raises(ValueError, match="reference parameters missing: V_A"):
        cost_study(twin, {k: v for k, v in CASE.items() if k != "V_A"}, param="cg_x",
                   vehicle="A", values=[10.0])


# ---- Tables 6, 8: re-identification study -----------------------------------------------------


def test_reidentify_study_rows_and_changes(twin):
    options = IdentifyOptions(samples=64, seed=3, starts=1, workers=1, max_evaluations=20)
    reference = reference_case(twin, CASE)
    seen = []
    study = reidentify_study(twin, reference, param="yaw_inertia", vehicle="B", values=[20.0],
                             options=options, on_variation=lambda i, n, v: seen.append((i, n, v)))
    assert seen == [(1, 1, 20.0)]
    assert [r.label for r in study.rows] == ["reference", "+20 %"]
    first, again = study.rows
    assert first.parameters == reference.parameters and first.ratio == 1.0
    assert first.change_pct == {name: 0.0 for name in REPORTED}
    for name in REPORTED:
        assert again.change_pct[name] == percent_change(again.parameters[name], CASE[name])
    varied = vary_mass_property(twin, "B", "yaw_inertia", 20.0)
    assert again.cost == simulate_case(varied, again.parameters).cost
    assert again.fixed_cost == simulate_case(varied, CASE).cost
    assert again.ratio == again.cost / reference.cost
    assert study.bounds == twin.bounds and not again.partial
    json.dumps(study.to_dict())  # JSON-ready


# ---- the command ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def result_file(tmp_path_factory) -> Path:
    """A result-like file (replay.json carries ``parameters``) made in a fraction of a second."""
    out = tmp_path_factory.mktemp("replay")
    sets = [f"--set={k}={v}" for k, v in CASE.items()]
    assert main(["replay", TWIN, *sets, "--out", str(out)]) == 0
    return out / "replay.json"


def read_csv(path: Path) -> list[dict]:
    with path.open(encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_command_writes_tables_and_pictures(tmp_path, result_file, twin, capsys):
    out = tmp_path / "yaw"
    code = main(["sensitivity", TWIN, "--param", "yaw_inertia", "--vehicle", "A",
                 "--values", "-50,10", "--from", str(result_file), "--out", str(out)])
    assert code == 0
    rows = read_csv(out / "sensitivity.csv")
    assert [r["label"] for r in rows] == ["reference", "-50 %", "+10 %"]
    assert float(rows[0]["ratio"]) == 1.0
    direct = simulate_case(vary_mass_property(twin, "A", "yaw_inertia", -50.0), CASE).cost
    assert float(rows[1]["cost"]) == direct
    assert float(rows[1]["ratio"]) == direct / float(rows[0]["cost"])
    md = (out / "sensitivity.md").read_text()
    assert "| reference | " in md and "| -50 % | " in md and "| +10 % | " in md
    record = json.loads((out / "sensitivity.json").read_text())
    assert record["study"] == "cost" and record["unit"] == "%" and len(record["rows"]) == 3
    for picture in ("rest_positions.png", "cost.png"):
        assert (out / picture).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "cost / reference" in capsys.readouterr().out


def test_command_reidentifies_after_identifying_the_reference(tmp_path):
    out = tmp_path / "cg"
    code = main(["sensitivity", TWIN, "--param", "cg_x", "--vehicle", "B", "--values", "-100",
                 "--reidentify", *TINY, "--out", str(out), "--quiet"])
    assert code == 0
    reference = json.loads((out / "reference" / "result.json").read_text())
    rows = read_csv(out / "sensitivity.csv")
    assert [r["label"] for r in rows] == ["reference", "-100 mm"]
    assert float(rows[0]["V_A"]) == reference["parameters"]["V_A"]
    assert float(rows[0]["V_A_change_pct"]) == 0.0
    va = float(rows[1]["V_A"])
    assert float(rows[1]["V_A_change_pct"]) == pytest.approx(
        percent_change(va, reference["parameters"]["V_A"]), rel=1e-12)
    assert "omega_B [rad/s]" in (out / "sensitivity.md").read_text()
    assert (out / "rest_positions.png").exists() and (out / "cost.png").exists()


@pytest.mark.parametrize(("options", "match"), [
    (["--param", "cg_z", "--vehicle", "A", "--values", "10"], "--param 'cg_z': expected one of"),
    (["--param", "cg_x", "--vehicle", "C", "--values", "10"], "--vehicle 'C': expected one of A"),
    (["--param", "cg_x", "--vehicle", "A", "--values", "10,,20"], "expected comma-separated"),
    (["--param", "cg_x", "--vehicle", "A", "--values", "10,abc"], "'abc' is not a number"),
    (["--param", "cg_x", "--vehicle", "A", "--values", "nan"], "'nan' is not a finite number"),
    (["--param", "cg_x", "--vehicle", "A", "--values", "-50,1200"],
     r"vehicle A: cg_x = \+1200 mm moves the pre-impact CG outside the wheelbase"),
    (["--param", "yaw_inertia", "--vehicle", "B", "--values", "-120"], "must stay positive"),
])
def test_command_refuses_bad_options_with_exit_2(tmp_path, result_file, capsys, options, match):
    code = main(["sensitivity", TWIN, *options, "--from", str(result_file),
                 "--out", str(tmp_path / "x")])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    assert re.search(match, err), err
    assert not (tmp_path / "x").exists()


def test_command_refuses_a_result_without_parameters(tmp_path, capsys):
    bad = tmp_path / "incomplete.json"
    bad.write_text(json.dumps({"parameters": {k: v for k, v in CASE.items() if k != "omega_B"}}))
    code = main(["sensitivity", TWIN, "--param", "cg_x", "--vehicle", "A", "--values", "50",
                 "--from", str(bad), "--out", str(tmp_path / "x")])
    assert code == 2
    assert "parameters.omega_B = None: expected a finite number" in capsys.readouterr().err
    code = main(["sensitivity", TWIN, "--param", "cg_x", "--vehicle", "A", "--values", "50",
                 "--from", str(tmp_path / "missing.json")])
    assert code == 2
    assert "cannot read the result file" in capsys.readouterr().err


def test_command_default_output_folder(tmp_path, result_file, monkeypatch):
    twin = str(Path(TWIN).resolve())
    monkeypatch.chdir(tmp_path)
    assert main(["sensitivity", twin, "--param", "cg_x", "--vehicle", "A", "--values", "20",
                 "--from", str(result_file), "--quiet"]) == 0
    assert (tmp_path / "out" / "sensitivity" / "twin-cg_x-A" / "sensitivity.csv").exists()
