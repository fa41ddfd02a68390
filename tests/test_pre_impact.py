"""Before the impact (issue 30): the pre_impact keys, V0 and the test at the limit by hand,
the posterior's pre_impact record and draws.csv columns, and bad input.

Hand numbers (g = 9.81 m/s2), V = 12 m/s, d = 10 m, mu = 0.7, limit 50 km/h = 13.889 m/s:
V0 = sqrt(144 + 2 * 0.7 * 9.81 * 10) = sqrt(281.34) = 16.773 m/s (60.4 km/h), speeding;
the braking part of S is 13.889^2 / (2 * 0.7 * 9.81) = 192.90 / 13.734 = 14.045 m.
t_r = 1.0 s: D = 16.773 + 10 = 26.773 m < S = 13.889 + 14.045 = 27.934 m: not avoidable.
t_r = 2.0 s: D = 33.546 + 10 = 43.546 m > S = 27.778 + 14.045 = 41.823 m: avoidable.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from crashrecon.identify.posterior.pre_impact import (
    perception_distance,
    probability_error,
    sample_quantity,
    speed_at_braking_onset,
    stopping_distance,
)
from crashrecon.sim.scenario import ScenarioError, load_scenario
from crashrecon.sim.scenario_pre_impact import QuantitySpec
from crashrecon.tools.cli import main

LIMIT = 50 / 3.6  # [m/s]
SECTION = {"braking_distance_m": {"normal": [14.0, 0.5]},
           "drag_factor": {"uniform": [0.55, 0.75]},
           "reaction_time_s": {"lognormal": [1.5, 0.25]},
           "speed_limit_kmh": 50}
# CI-sized nested posterior (as tests/test_reproducible.py): seconds, not minutes
SMALL = ["--live-points", "24", "--max-runs", "2", "--walks", "25", "--target-ess", "10",
         "--draws", "200", "--seed", "3", "--workers", "1", "--quiet"]


# ---- the formulas, by hand --------------------------------------------------------------------


def test_speed_at_braking_onset_by_hand():
    assert speed_at_braking_onset(12.0, 0.7, 10.0) == pytest.approx(16.7732, abs=1e-4)
    assert speed_at_braking_onset(12.0, 0.7, 0.0) == 12.0  # no braking: V0 is V


def test_perception_and_stopping_distances_by_hand():
    v0 = speed_at_braking_onset(12.0, 0.7, 10.0)
    assert perception_distance(v0, 1.0, 10.0) == pytest.approx(26.7732, abs=1e-4)
    assert stopping_distance(LIMIT, 1.0, 0.7) == pytest.approx(27.9344, abs=1e-4)
    assert perception_distance(v0, 2.0, 10.0) == pytest.approx(43.5464, abs=1e-4)
    assert stopping_distance(LIMIT, 2.0, 0.7) == pytest.approx(41.8233, abs=1e-4)


def test_priors_are_sampled_by_their_inverse_cdf():
    u = np.array([1e-9, 0.5, 1 - 1e-9])
    assert sample_quantity(QuantitySpec("drag_factor", "fixed", 0.7, 0.7), u).tolist() == [0.7] * 3
    uniform = sample_quantity(QuantitySpec("drag_factor", "uniform", 0.55, 0.75), u)
    assert uniform[1] == pytest.approx(0.65) and 0.55 <= uniform.min() < uniform.max() <= 0.75
    lognormal = sample_quantity(QuantitySpec("reaction_time_s", "lognormal", 1.5, 0.25), u)
    assert lognormal[1] == pytest.approx(1.5)  # the median
    # a normal of a distance near 0 is cut at 0: no negative distance, however unlikely
    normal = sample_quantity(QuantitySpec("braking_distance_m", "normal", 0.5, 2.0), u)
    assert normal.min() >= 0.0 and normal[1] > 0.5  # the cut moves the median up


def test_probability_error_never_claims_zero():
    assert probability_error(0.5, 100) == pytest.approx(math.sqrt(0.25 / 100))
    # 0 of 1000 moves to q = 1/1002: sqrt(q (1 - q) / 1000) = 9.985e-4
    assert probability_error(0.0, 1000) == pytest.approx(9.985e-4, rel=1e-3)
    assert probability_error(1.0, 1000) == pytest.approx(probability_error(0.0, 1000))


# ---- the scenario keys ------------------------------------------------------------------------


def test_section_is_read_with_every_kind(twin_document, write_variant):
    twin_document["pre_impact"] = {"A": SECTION, "B": {**SECTION, "drag_factor": 0.7,
                                                       "notes": "assumed"}}
    scenario = load_scenario(write_variant(twin_document))
    a, b = scenario.pre_impact["A"], scenario.pre_impact["B"]
    assert (a.braking_distance.kind, a.drag_factor.kind, a.reaction_time.kind) == (
        "normal", "uniform", "lognormal")
    assert b.drag_factor.to_dict() == {"kind": "fixed", "value": 0.7}
    assert a.speed_limit == pytest.approx(13.8889, abs=1e-4)
    assert "lognormal, median 1.5 s" in a.reaction_time.in_words()


def test_without_section_no_vehicle_has_one(twin):
    assert twin.pre_impact == {}


@pytest.mark.parametrize(("edit", "key", "message"), [
    ({"brake_distance_m": 3}, "pre_impact.A.brake_distance_m", "unknown pre_impact key"),
    ({"braking_distance_m": -2.0}, "pre_impact.A.braking_distance_m = -2.0", "a distance"),
    ({"reaction_time_s": {"uniform": [-0.5, 1.0]}}, "pre_impact.A.reaction_time_s.uniform[0]",
     "a time"),
    ({"drag_factor": 0}, "pre_impact.A.drag_factor = 0", "must lie in (0, 1.5]"),
    ({"drag_factor": {"uniform": [0.5, 1.6]}}, "pre_impact.A.drag_factor.uniform[1] = 1.6",
     "must lie in (0, 1.5]"),
    ({"drag_factor": {"uniform": [0.75, 0.55]}}, "pre_impact.A.drag_factor.uniform",
     "inverted bounds"),
    ({"braking_distance_m": float("nan")}, "pre_impact.A.braking_distance_m = nan",
     "finite number"),
    ({"reaction_time_s": {"lognormal": [1.5, 0]}}, "pre_impact.A.reaction_time_s.lognormal[1]",
     "sigma_of_log must be positive"),
    ({"reaction_time_s": {"lognormal": [1.5, -0.2]}}, "lognormal[1] = -0.2",
     "sigma_of_log must be positive"),
    ({"braking_distance_m": {"normal": [14, 0]}}, "braking_distance_m.normal[1] = 0",
     "sd must be positive"),
    ({"reaction_time_s": {"gamma": [2, 1]}}, "pre_impact.A.reaction_time_s.gamma",
     "unknown prior kind"),
    ({"speed_limit_kmh": {"uniform": [40, 60]}}, "pre_impact.A.speed_limit_kmh",
     "expected a number"),
    ({"speed_limit_kmh": -50}, "pre_impact.A.speed_limit_kmh = -50", "must be positive"),
])
def test_bad_input_is_one_clear_error_with_exit_2(twin_document, write_variant, capsys, edit,
                                                   key, message):
    twin_document["pre_impact"] = {"A": {**SECTION, **edit}}
    path = write_variant(twin_document)
    assert main(["check", str(path)]) == 2
    out = capsys.readouterr().out
    errors = [line for line in out.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, out
    assert str(path) in errors[0] and key in errors[0] and message in errors[0]
    with pytest.raises(ScenarioError):
        load_scenario(path)


def test_missing_key_and_unknown_vehicle(twin_document, write_variant):
    twin_document["pre_impact"] = {"C": SECTION, "A": {"braking_distance_m": 3.0,
                                                       "drag_factor": 0.7,
                                                       "speed_limit_kmh": 50}}
    with pytest.raises(ScenarioError) as caught:
        load_scenario(write_variant(twin_document))
    shown = [str(p) for p in caught.value.problems]
    assert any("pre_impact.C" in p and "expected A or B" in p for p in shown)
    assert any("pre_impact.A.reaction_time_s = <missing>" in p for p in shown)


def test_posterior_refuses_a_bad_section_before_any_work(twin_document, write_variant, capsys,
                                                          tmp_path):
    twin_document["pre_impact"] = {"A": {**SECTION, "drag_factor": 2.0}}
    out = tmp_path / "never"
    assert main(["posterior", str(write_variant(twin_document)), *SMALL, "--out", str(out)]) == 2
    assert "pre_impact.A.drag_factor = 2.0" in capsys.readouterr().err
    assert not (out / "posterior.json").exists()


def test_check_names_the_section(twin_document, write_variant, capsys):
    twin_document["pre_impact"] = {"A": SECTION}
    assert main(["check", str(write_variant(twin_document))]) == 0
    assert "pre_impact A" in capsys.readouterr().out


# ---- end to end: avoidability by hand on near-exact evidence ---------------------------------


def exact_case(twin_document, reaction_time: float) -> dict:
    """twin.yaml with A's speed at impact fixed at 12 m/s and exact d, mu and t_r."""
    twin_document["parameters"]["V_A"] = 12.0
    twin_document["pre_impact"] = {"A": {"braking_distance_m": 10.0, "drag_factor": 0.7,
                                         "reaction_time_s": reaction_time,
                                         "speed_limit_kmh": 50}}
    return twin_document


def read_draws(path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], rows[1:]


@pytest.mark.parametrize(("reaction_time", "avoidable"), [(1.0, 0), (2.0, 1)])
def test_avoidability_by_hand_is_0_or_1(twin_document, write_variant, tmp_path, reaction_time,
                                        avoidable):
    path = write_variant(exact_case(twin_document, reaction_time))
    out = tmp_path / "run"
    assert main(["posterior", str(path), *SMALL, "--out", str(out), "--exceed", "V0_A=16.7",
                 "--exceed", "V_B=6", "--exceed", "perception_distance_A_m=35"]) == 0
    record = json.loads((out / "posterior.json").read_text())
    a = record["pre_impact"]["A"]
    assert "B" not in record["pre_impact"]  # B has no section: none of this
    assert a["speed_at_braking_onset_mps"]["median"] == pytest.approx(16.7732, abs=1e-4)
    assert a["speed_at_braking_onset_mps"]["interval_95"] == pytest.approx([16.7732] * 2,
                                                                           abs=1e-4)
    assert a["p_speeding"] == 1.0
    assert a["p_avoidable_at_limit"] == avoidable
    assert a["p_necessity"] == avoidable
    assert 0 < a["mc_error"]["p_necessity"] < 0.01
    # the errors come from the nested runs' replicates; V0 is exact in every one of them
    assert a["mc_error_method"] == "replicates"
    assert a["speed_at_braking_onset_mps"]["mc_se"]["median"] == pytest.approx(0, abs=1e-9)
    assert set(record["exceedance_mc_se"]) >= {"V0_A>16.7", "V_B>6"}
    assert list(record["exceedance"]) == ["V0_A>16.7", "V_B>6", "perception_distance_A_m>35"]
    assert record["exceedance"]["V0_A>16.7"] == 1.0  # V0 is 16.773 in every draw
    # D is 26.8 m (t_r = 1 s) or 43.5 m (2 s)
    assert record["exceedance"]["perception_distance_A_m>35"] == avoidable
    header, rows = read_draws(out / "draws.csv")
    assert header[-6:] == ["braking_distance_A_m", "drag_factor_A", "reaction_time_A_s", "V0_A",
                           "perception_distance_A_m", "avoidable_A"]
    assert {row[-1] for row in rows} == {str(avoidable)}
    assert any("speed limit v_L: 50 km/h" in line for line in a["assumptions"])
    page = tmp_path / "report.html"
    assert main(["report", str(out), "--out", str(page)]) == 0
    html = page.read_text()
    assert '<section id="before-the-impact"><h2>Before the impact</h2>' in html
    assert "When A began to brake it was doing about <b>60 km/h</b>" in html  # 16.77 m/s
    assert f"would have stopped before the point of impact is <b>{avoidable}.0" in html
    assert "Distance of A before the point of impact O" in html  # the diagram's caption


def test_pre_impact_changes_nothing_else_and_repeats_bit_for_bit(twin_document, write_variant,
                                                                  tmp_path):
    plain = tmp_path / "plain"
    assert main(["posterior", str(write_variant(twin_document, "plain.yaml")), *SMALL, "--out",
                 str(plain)]) == 0
    twin_document["pre_impact"] = {"B": SECTION}
    path = write_variant(twin_document, "with.yaml")
    runs = [tmp_path / "with1", tmp_path / "with2"]
    for out, workers in zip(runs, ("1", "2"), strict=True):
        assert main(["posterior", str(path), *SMALL, "--workers", workers, "--out",
                     str(out)]) == 0
    plain_header, plain_rows = read_draws(plain / "draws.csv")
    header, rows = read_draws(runs[0] / "draws.csv")
    assert "pre_impact" not in json.loads((plain / "posterior.json").read_text())
    assert not any("V0" in name for name in plain_header)
    assert header[:len(plain_header)] == plain_header
    assert [row[:len(plain_header)] for row in rows] == plain_rows
    # the pre-impact draws come from the seed alone: the same bytes with 2 workers
    assert (runs[0] / "draws.csv").read_bytes() == (runs[1] / "draws.csv").read_bytes()
    b = json.loads((runs[0] / "posterior.json").read_text())["pre_impact"]["B"]
    d = np.array([float(row[header.index("braking_distance_B_m")]) for row in rows])
    assert abs(np.mean(d) - 14.0) < 0.2 and d.min() > 0  # the normal [14, 0.5] prior
    assert b["p_necessity"] is None or 0 <= b["p_necessity"] <= 1
    # V0 spreads over d, mu and V: a positive error, far below its interval's width
    v0 = b["speed_at_braking_onset_mps"]
    width = v0["interval_90"][1] - v0["interval_90"][0]
    assert 0 < v0["mc_se"]["median"] < 0.1 * width
    assert b["mc_error"]["p_speeding"] > 0


def test_a_point_carries_its_own_pre_impact_draws():
    # the same row gets the same d, mu and t_r wherever it appears (kept twice, in a run and
    # in the merged runs), another row or seed other ones; all in (0, 1)
    from crashrecon.identify.posterior.pre_impact import row_uniforms

    rows = np.random.default_rng(4).normal(size=(5, 13))
    doubled = np.vstack([rows, rows[::-1]])
    u = row_uniforms(doubled, seed=0, vehicle=0)
    assert u.shape == (10, 3) and np.all((u > 0) & (u < 1))
    np.testing.assert_array_equal(u[:5], u[5:][::-1])
    assert len({tuple(r) for r in u}) == 5
    assert not np.any(row_uniforms(rows, seed=1, vehicle=0) == u[:5])
    assert not np.any(row_uniforms(rows, seed=0, vehicle=1) == u[:5])


def test_exceed_refuses_a_pre_impact_name_the_scenario_lacks(twin_document, write_variant,
                                                             capsys, tmp_path):
    twin_document["pre_impact"] = {"A": SECTION}
    code = main(["posterior", str(write_variant(twin_document)), *SMALL, "--out",
                 str(tmp_path / "x"), "--exceed", "V0_B=13.89"])
    assert code == 2
    assert "unknown parameter 'V0_B'" in capsys.readouterr().err


def test_distance_to_o_by_hand():
    from crashrecon.identify.posterior.pre_impact import distance_to_o

    # D = 26.773 m, V0 = 16.773 m/s, t_r = 1 s, mu = 0.7: after 1 s the car is 10 m before
    # O; it brakes for (16.773 - 12) / 6.867 = 0.695 s to reach O at 12 m/s and stays there
    t = np.array([0.0, 1.0, 1.0 + (16.7732 - 12.0) / 6.867, 5.0])
    x = distance_to_o(t, np.array([26.7732]), np.array([16.7732]), np.array([1.0]),
                      np.array([0.7]), np.array([12.0]))
    assert x[0] == pytest.approx([26.7732, 10.0, 0.0, 0.0], abs=1e-3)
    # at the limit: 13.889 m in the reaction second, then 14.045 m to rest: D - S = -1.161 m
    at_limit = distance_to_o(np.array([5.0]), np.array([26.7732]), LIMIT, np.array([1.0]),
                             np.array([0.7]), 0.0)
    assert at_limit[0, 0] == pytest.approx(26.7732 - 27.9344, abs=1e-3)
