"""The evidence beside the rest poses (issue 29): the scenario keys and their bad inputs.

The example section is the issue's own, added to tests/data/twin.yaml.  Its CRASH3 energy
by hand: w = 1.5 m, A = 35000 N/m, B = 500000 N/m2, c = 0.05 0.12 0.20 0.24 0.18 0.09 m:
A/2 (c1 + 2c2 + 2c3 + 2c4 + 2c5 + c6) = 17500 * 1.62 = 28350;
B/6 (squares 0.2994 + products 0.1374 = 0.4368) = 36400; 5 A^2 / (2B) = 6125;
E = 1.5 / 5 * (28350 + 36400 + 6125) = 21262.5 J.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import math
import re
from pathlib import Path

import numpy as np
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


# ---- the likelihood terms (identify.posterior.evidence_terms) ---------------------------------


def _consistent_rows(scenario, count=6, seed=1):
    """``count`` physically consistent rows drawn from the bounds."""
    from crashrecon.sim.case import apply_impact, is_consistent, pre_impact

    rng = np.random.default_rng(seed)
    low = np.array([lo for lo, _ in scenario.bounds.values()])
    high = np.array([hi for _, hi in scenario.bounds.values()])
    rows = low + (high - low) * rng.random((200, len(low)))
    ok = is_consistent(scenario, rows, apply_impact(scenario, rows, pre_impact(scenario, rows)))
    return rows[ok][:count]


def test_each_term_against_a_hand_computation(with_evidence, write_variant):
    from crashrecon.identify.posterior.evidence_terms import mark_layout, predict
    from crashrecon.identify.posterior.likelihood import RestLikelihood
    from crashrecon.sim.case import COLUMN, apply_impact, pre_impact, simulate_cases

    scenario = load_scenario(write_variant(with_evidence()))
    plain = load_scenario(write_variant(with_evidence({}), "plain.yaml"))  # evidence: {} -> none
    assert plain.evidence is None
    rows = _consistent_rows(scenario)
    pre = pre_impact(scenario, rows)
    impact = apply_impact(scenario, rows, pre)
    batch = simulate_cases(scenario, rows, marks=mark_layout(scenario))
    # by hand: speed in km/h; delta-V of B = P / m_B turned into B's body frame at impact
    speed_kmh = rows[:, COLUMN["V_B"]] * 3.6
    dv = impact.impulse_on_b / scenario.vehicles["B"].pre.mass
    yaw = pre.yaw["B"]
    forward = (np.cos(yaw) * dv[:, 0] + np.sin(yaw) * dv[:, 1]) * 3.6
    left = (-np.sin(yaw) * dv[:, 0] + np.cos(yaw) * dv[:, 1]) * 3.6
    # kinetic energy before minus after, both vehicles, intact mass properties
    def kinetic(v_a, w_a, v_b, w_b):
        a, b = scenario.vehicles["A"].pre, scenario.vehicles["B"].pre
        return (0.5 * a.mass * np.sum(v_a**2, axis=1) + 0.5 * a.yaw_inertia * w_a**2
                + 0.5 * b.mass * np.sum(v_b**2, axis=1) + 0.5 * b.yaw_inertia * w_b**2)

    lost = (kinetic(pre.velocity["A"], pre.omega["A"], pre.velocity["B"], pre.omega["B"])
            - kinetic(impact.v_a, impact.omega_a, impact.v_b, impact.omega_b))
    distance = batch.rest.mark_distance[:, 0]
    predicted = predict(scenario, rows, batch.rest.mark_distance)
    np.testing.assert_allclose(predicted, np.column_stack([speed_kmh, forward, left, distance,
                                                           lost]), rtol=1e-9, atol=1e-9)
    crush = 60000 + CRASH3_B
    by_hand = -0.5 * (((speed_kmh - 30.6) / 1.0) ** 2 + ((forward + 28.0) / 2.8) ** 2
                      + ((left - 6.0) / 1.0) ** 2 + (distance / 0.3) ** 2
                      + ((lost - crush) / math.hypot(15000, 0.2 * CRASH3_B)) ** 2)
    with_ev = RestLikelihood(scenario, scenario.uncertainty).evaluate(rows).log_likelihood
    rest_only = RestLikelihood(plain, plain.uncertainty).evaluate(rows).log_likelihood
    np.testing.assert_allclose(with_ev - rest_only, by_hand, rtol=1e-9)


def test_one_vehicles_crush_is_a_soft_lower_bound_by_hand():
    from crashrecon.identify.posterior.evidence_terms import item_log_likelihood
    from crashrecon.sim.evidence import EvidenceItem
    from scipy.stats import norm

    item = EvidenceItem("crush_energy", "A", 60000.0, 15000.0, "J", lower_bound=True)
    lost = np.array([30000.0, 60000.0, 120000.0, 1e6])
    # the other vehicle's share flat on [0, dE]: integral of N(m; dE - e_B, sd) over e_B
    by_hand = np.log(norm.cdf((lost - 60000) / 15000) - norm.cdf(-60000 / 15000))
    np.testing.assert_allclose(item_log_likelihood(item, lost), by_hand, rtol=1e-12)
    assert item_log_likelihood(item, np.array([1e7]))[0] == pytest.approx(0.0, abs=1e-4)


# ---- the mark distance in the engines (sim.marks) ---------------------------------------------


def _marked(with_evidence, write_variant):
    evidence = copy.deepcopy(EXAMPLE)
    evidence["marks"] = [{"vehicle": "A", "wheel": "FL", "x_m": 2.9, "y_m": 1.4, "sd_m": 0.3},
                         {"vehicle": "B", "wheel": "cg", "x_m": 1.0, "y_m": 2.0, "sd_m": 0.3},
                         {"vehicle": "A", "wheel": "RR", "x_m": 0.5, "y_m": -0.5, "sd_m": 0.3},
                         {"vehicle": "B", "wheel": "RL", "x_m": 3.0, "y_m": 3.0, "sd_m": 0.3}]
    return load_scenario(write_variant(with_evidence(evidence)))


def test_the_batch_engines_mark_distance_equals_pymunks(with_evidence, write_variant):
    from crashrecon.identify.posterior.evidence_terms import mark_layout
    from crashrecon.sim.case import simulate_cases

    scenario = _marked(with_evidence, write_variant)
    rows = _consistent_rows(scenario, count=5)
    layout = mark_layout(scenario)
    numba_kernel = simulate_cases(scenario, rows, marks=layout).rest
    numpy_kernel = simulate_cases(scenario, rows, marks=layout, kernel="numpy").rest
    pymunk = simulate_cases(scenario, rows, marks=layout, engine="pymunk").rest
    assert numba_kernel.mark_distance.shape == (5, 4)
    assert np.all(np.isfinite(numba_kernel.mark_distance))
    np.testing.assert_allclose(numba_kernel.mark_distance, pymunk.mark_distance, rtol=0,
                               atol=1e-9)
    np.testing.assert_allclose(numpy_kernel.mark_distance, pymunk.mark_distance, rtol=0,
                               atol=1e-9)
    plain = simulate_cases(scenario, rows).rest  # the rest itself does not change with marks
    assert plain.mark_distance is None
    for side in ("A", "B"):
        assert np.array_equal(plain.x[side], numba_kernel.x[side])
        assert np.array_equal(plain.yaw[side], numba_kernel.yaw[side])


def test_the_mark_distance_is_the_nearest_vertex_of_the_wheels_path(make_vehicle):
    from crashrecon.sim import engine_pymunk
    from crashrecon.sim.evidence import MarkPoint
    from crashrecon.sim.impact import BodyState
    from crashrecon.sim.marks import body_point, mark_geometry
    from crashrecon.sim.settings import RunoutSettings
    from crashrecon.sim.tyres import TyreSetup

    vehicle = make_vehicle(blocked=frozenset({"FL", "FR", "RL", "RR"}))
    settings = RunoutSettings(trace_every=1)
    start = BodyState(0.0, 0.0, 0.3, 8.0, 1.0, 1.5)  # sliding and spinning
    marks = [MarkPoint("A", "FL", (3.0, 1.0), 0.3), MarkPoint("A", "cg", (-1.0, 0.0), 0.3)]
    result = engine_pymunk.run_out([TyreSetup.from_vehicle(vehicle)], [start], settings,
                                   [mark_geometry(vehicle, marks)])[0]
    bx, by = body_point(vehicle, "FL")
    trace = np.array([(x, y, a) for _, x, y, a in result.trace])
    wheel_x = trace[:, 0] + np.cos(trace[:, 2]) * bx - np.sin(trace[:, 2]) * by
    wheel_y = trace[:, 1] + np.sin(trace[:, 2]) * bx + np.cos(trace[:, 2]) * by
    assert result.mark_distances[0] == pytest.approx(
        np.min(np.hypot(wheel_x - 3.0, wheel_y - 1.0)), abs=1e-12)
    assert result.mark_distances[1] == pytest.approx(
        np.min(np.hypot(trace[:, 0] + 1.0, trace[:, 1])), abs=1e-12)
    assert result.mark_distances[1] == pytest.approx(1.0, abs=1e-12)  # the start is nearest


# ---- without evidence, nothing changes ---------------------------------------------------------

# sha256 of draws.csv of the command below, made with the code of commit 296822a (before the
# evidence existed) by the same command line; draws.csv holds every draw and its fit
DRAWS_BEFORE_EVIDENCE = "3b5cfc04642c9204f0e157c3df7fe499a9e37c84f77521f9ca7ece84c2a699cf"
POSTERIOR = ["posterior", "--live-points", "24", "--max-runs", "2", "--walks", "25",
             "--target-ess", "10", "--draws", "200", "--seed", "3", "--workers", "1", "--quiet"]


def test_a_scenario_without_evidence_gives_the_draws_of_before(twin_path, tmp_path):
    """In a subprocess, as test_reproducible runs the command: there every pin applies."""
    import hashlib
    import subprocess
    import sys

    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "crashrecon.tools.cli", POSTERIOR[0],
                           str(twin_path), *POSTERIOR[1:], "--out", str(out)],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode in (0, 1), done.stderr  # 1: flagged not converged (a tiny budget)
    digest = hashlib.sha256((out / "draws.csv").read_bytes()).hexdigest()
    assert digest == DRAWS_BEFORE_EVIDENCE


# ---- the outputs: posterior.json's evidence, draws.csv's ev_<i>, the report ------------------

ROOT = Path(__file__).resolve().parent.parent
TBONE_EVIDENCE = ROOT / "scenarios" / "tbone_evidence.yaml"
BASE_TBONE = ROOT / "scenarios" / "tbone.yaml"
TRUTH = {"a_deg": 0.0, "e": 0.15, "lambda": 0.3, "K_A": 0.0, "K_B": 0.0, "f_A": 0.8,
         "f_B": 0.8, "V_A": 13.0, "V_B": 8.0, "dir_A_deg": 0.0, "dir_B_deg": 90.0,
         "omega_A": 0.0, "omega_B": 0.0}  # the known case of tbone.yaml's source
CI_BUDGET = ["--live-points", "24", "--max-runs", "2", "--walks", "25", "--target-ess", "10",
             "--draws", "120", "--seed", "2", "--quiet"]


@pytest.fixture(scope="module")
def evidence_posteriors(tmp_path_factory):
    """The committed scenario with every kind of evidence, at a CI budget, on 1 and 2 workers."""
    folders = {}
    for workers in (1, 2):
        out = tmp_path_factory.mktemp(f"evidence_w{workers}")
        code = main(["posterior", str(TBONE_EVIDENCE), *CI_BUDGET, "--workers", str(workers),
                     "--out", str(out)])
        assert code in (0, 1)  # 1: not converged at this budget
        folders[workers] = out
    return folders


def test_posterior_json_lists_every_item_with_the_fixed_keys(evidence_posteriors):
    import json

    from crashrecon.identify.posterior.evidence_terms import predictive_p_value

    record = json.loads((evidence_posteriors[1] / "posterior.json").read_text())
    items = load_scenario(TBONE_EVIDENCE).evidence.items()
    entries = record["evidence"]
    assert [(e["kind"], e["vehicle"]) for e in entries] == [(i.kind, i.vehicle) for i in items]
    rows = list(csv.DictReader((evidence_posteriors[1] / "draws.csv").open()))
    for i, (entry, item) in enumerate(zip(entries, items, strict=True)):
        assert {"kind", "vehicle", "measured", "predicted", "z", "p_value"} <= set(entry)
        predicted = np.array([float(r[f"ev_{i}"]) for r in rows])
        assert entry["measured"] == item.measured
        assert entry["predicted"]["median"] == pytest.approx(np.median(predicted), rel=1e-12)
        assert entry["predicted"]["interval_90"] == pytest.approx(
            list(np.quantile(predicted, [0.05, 0.95])), rel=1e-12)
        assert entry["z"] == pytest.approx(np.median((predicted - item.measured) / item.sd))
        assert entry["p_value"] == pytest.approx(predictive_p_value(item, predicted))
    speed = np.array([float(r["V_A"]) for r in rows]) * 3.6  # ev_0 is A's EDR speed
    np.testing.assert_allclose([float(r["ev_0"]) for r in rows], speed, rtol=1e-12)


def test_evidence_draws_are_the_same_whatever_the_workers(evidence_posteriors):
    one, two = (evidence_posteriors[w] / "draws.csv" for w in (1, 2))
    assert one.read_bytes() == two.read_bytes()
    assert "ev_7" in one.read_text().splitlines()[0]


def test_the_report_shows_each_items_fit(evidence_posteriors, tmp_path):
    page = tmp_path / "report.html"
    assert main(["report", str(evidence_posteriors[1]), "--out", str(page)]) == 0
    html = page.read_text()
    assert "The evidence beside the rest poses" in html
    for name in ("EDR speed of A", "EDR delta-V forward of B", "mark of A FL at (0.5, 1.55) m",
                 "crush energy of A+B"):
        assert name in html


def test_a_mark_no_path_passes_near_is_named():
    from crashrecon.identify.posterior.evidence_summary import item_summary, misfits
    from crashrecon.sim.evidence import EvidenceItem, MarkPoint

    mark = MarkPoint("B", "RR", (4.0, 2.0), 0.25)
    item = EvidenceItem("mark", "B", 0.0, 0.25, "m", mark=mark)
    near = item_summary(item, np.linspace(0.0, 0.3, 101))
    far = item_summary(item, np.linspace(1.0, 1.5, 101))  # 4 sd and more from every path
    # p = 2 mean Phi(-d / sd): d = 1 m at sd 0.25 m gives 2 Phi(-4) = 6.3e-5 at most
    assert far["p_value"] < 2 * 3.2e-5 * 1.01 and near["p_value"] > 0.5
    assert far["z"] == pytest.approx(1.25 / 0.25)
    found = misfits([near, far])
    assert len(found) == 1 and found[0][0].startswith("evidence item 1 (mark of B RR at (4, 2) m)")


# ---- calibration twins: their evidence drawn from their truth ----------------------------------


def test_a_twins_evidence_is_its_truth_plus_the_stated_noise():
    from crashrecon.identify.checks.evidence_twins import twin_evidence
    from crashrecon.sim.case import named_to_row, quantities_of_rows

    scenario = load_scenario(TBONE_EVIDENCE)
    unmarked = dataclasses.replace(scenario, evidence=dataclasses.replace(scenario.evidence,
                                                                          marks=()))
    truth = named_to_row(TRUTH)
    q = quantities_of_rows(scenario, truth[None, :])
    items = unmarked.evidence.items()
    true = np.array([TRUTH["V_A"] * 3.6, *q.delta_v_body["A"][0] * 3.6,
                     *q.delta_v_body["B"][0] * 3.6, q.energy_lost[0]])
    # the sd of the noise: stated (speed, crush sd_J and 20 % of the CRASH3 energy), and
    # 10 % of each true delta-V component, at least 1 km/h
    sd = np.array([1.0, *np.maximum(0.1 * np.abs(true[1:5]), 1.0),
                   math.hypot(*(c.sd for c in scenario.evidence.crush.values()))])
    n = 2000
    measured = np.array([[item.measured for item in twin_evidence(
        unmarked, truth, np.random.default_rng([7, k])).items()] for k in range(n)])
    assert [i.kind for i in items] == ["edr_speed"] + ["edr_delta_v"] * 4 + ["crush_energy"]
    z = (measured - true) / sd
    assert np.all(np.abs(z.mean(axis=0)) < 4 / math.sqrt(n))  # 4 standard errors
    assert np.all(np.abs(z.std(axis=0) - 1.0) < 0.06)
    marked = twin_evidence(scenario, truth, np.random.default_rng(3))
    assert [m.wheel for m in marked.marks] == ["FL", "RR"]
    assert all(m.point != o.point for m, o in zip(marked.marks, scenario.evidence.marks,
                                                   strict=True))


def test_calibration_twins_carry_evidence_of_their_own_truth():
    from crashrecon.identify.checks.calibration import make_twin
    from crashrecon.identify.posterior.evidence_terms import mark_layout
    from crashrecon.sim.case import simulate_cases

    scenario = load_scenario(TBONE_EVIDENCE)
    twin = make_twin(scenario, 0, seed=1)
    again = make_twin(scenario, 0, seed=1)
    assert twin.scenario.evidence == again.scenario.evidence  # from (seed, i) alone
    speed = twin.scenario.evidence.items()[0]
    assert abs(speed.measured - twin.truth[7] * 3.6) < 5.0  # 5 sd: its own truth, not 46.4
    batch = simulate_cases(twin.scenario, twin.truth[None, :], marks=mark_layout(twin.scenario))
    assert np.all(batch.rest.mark_distance < 5 * 0.25)  # its marks lie by its true paths
    plain = load_scenario(BASE_TBONE)
    assert make_twin(plain, 0, seed=1).scenario.evidence is None
