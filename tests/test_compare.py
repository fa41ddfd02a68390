"""crashrecon compare (issue 30): posterior probabilities and Bayes factors by hand from given
log Z, the refusals (different data, a record without evidence), and one run end to end.

Hand arithmetic for log Z = (-10, -11, -13) with errors (0.1, 0.2, 0.3):
equal prior odds: P proportional to (1, e^-1, e^-3) = (1, 0.367879, 0.049787), sum 1.417666,
so P = (0.705385, 0.259496, 0.035119); prior odds 1:2:1 give (1, 0.735759, 0.049787) / 1.785546
= (0.560053, 0.412064, 0.027883).  log B_12 = 1 +- sqrt(0.01 + 0.04) = 0.223607, B = 2.718
(barely worth mentioning); log B_13 = 3 +- 0.316228, B = 20.09 (strong); log B_23 = 2 +-
0.360555, B = 7.389 (substantial).
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
from crashrecon.identify.posterior.model_comparison import (
    bayes_factors,
    jeffreys_grade,
    posterior_probabilities,
)
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.cli import main
from crashrecon.tools.commands import compare

LOG_Z = [-10.0, -11.0, -13.0]
ERRORS = [0.1, 0.2, 0.3]


def test_posterior_probabilities_by_hand():
    p, _ = posterior_probabilities(LOG_Z, ERRORS, [1, 1, 1])
    assert p == pytest.approx([0.705385, 0.259496, 0.035119], abs=1e-6)
    p, _ = posterior_probabilities(LOG_Z, ERRORS, [1, 2, 1])
    assert p == pytest.approx([0.560053, 0.412064, 0.027883], abs=1e-6)


def test_probability_error_of_two_models_by_hand():
    # two models: P_1 = 1 / (1 + e^-d), dP_1/dd = P_1 (1 - P_1); d = log Z_1 - log Z_2 has the
    # error sqrt(0.1^2 + 0.2^2), so the error of P_1 is P_1 (1 - P_1) sqrt(0.05)
    p, error = posterior_probabilities(LOG_Z[:2], ERRORS[:2], [1, 1])
    assert error[0] == pytest.approx(p[0] * p[1] * math.sqrt(0.05), rel=1e-9)
    assert error[1] == pytest.approx(error[0], rel=1e-9)


def test_bayes_factors_by_hand():
    pairs = bayes_factors(["a", "b", "c"], LOG_Z, ERRORS)
    assert [(x["numerator"], x["denominator"]) for x in pairs] == [("a", "b"), ("a", "c"),
                                                                   ("b", "c")]
    assert [x["log_bayes_factor"] for x in pairs] == pytest.approx([1.0, 3.0, 2.0])
    assert [x["log_bayes_factor_error"] for x in pairs] == pytest.approx(
        [0.223607, 0.316228, 0.360555], abs=1e-6)
    assert [x["bayes_factor"] for x in pairs] == pytest.approx([2.718282, 20.085537, 7.389056])
    assert [x["grade"] for x in pairs] == ["barely worth mentioning", "strong", "substantial"]
    assert jeffreys_grade(-3.0) == "strong"  # the grade whichever way B points


# ---- the command ------------------------------------------------------------------------------


@pytest.fixture
def readings(twin_document, write_variant):
    """twin.yaml (B's rear wheels locked) and the same data read with B's wheels rolling."""
    locked = write_variant(twin_document, "locked.yaml")
    twin_document["vehicles"]["B"]["blocked_wheels"] = []
    twin_document["name"] = "twin rolling"
    rolling = write_variant(twin_document, "rolling.yaml")
    return locked, rolling


def fake_posterior(tmp_path, scenario_path, log_z: float, error: float, *,
                   sampler: str = "nested", partial: bool = False, name: str = "") -> str:
    """A posterior record carrying just what compare reads (an input, not an output)."""
    record = {"kind": "posterior", "schema": "crashrecon/posterior/1",
              "scenario_sha256": load_scenario(scenario_path).sha256, "partial": partial,
              "options": {"sampler": sampler},
              "diagnostics": {"log_evidence": log_z, "log_evidence_error": error,
                              "converged": True}}
    path = tmp_path / f"input-{name or scenario_path.stem}.json"
    path.write_text(json.dumps(record))
    return str(path)


def test_compare_from_records_by_hand(readings, tmp_path, capsys):
    locked, rolling = readings
    out = tmp_path / "cmp"
    code = main(["compare", str(locked), str(rolling), "--from",
                 fake_posterior(tmp_path, rolling, -11.0, 0.2), "--from",
                 fake_posterior(tmp_path, locked, -10.0, 0.1), "--prior-odds", "1,2",
                 "--out", str(out)])
    assert code == 0
    record = json.loads((out / "compare.json").read_text())
    first, second = record["models"]
    assert (first["name"], second["name"]) == ("twin", "twin rolling")
    assert first["scenario_sha256"] == load_scenario(locked).sha256
    # prior odds 1:2: P_1 = e^0 / (e^0 + 2 e^-1) = 1 / 1.735759 = 0.576117
    assert first["posterior_probability"] == pytest.approx(0.576117, abs=1e-6)
    assert second["posterior_probability"] == pytest.approx(0.423883, abs=1e-6)
    (pair,) = record["bayes_factors"]
    assert pair["log_bayes_factor"] == pytest.approx(1.0)
    assert pair["log_bayes_factor_error"] == pytest.approx(0.223607, abs=1e-6)
    assert record["seed"] == 0 and record["version"] and record["scenario"] == [str(locked),
                                                                                 str(rolling)]
    shown = capsys.readouterr().out
    assert "B(twin : twin rolling) = exp(1.00 +- 0.22) = 2.72" in shown
    assert {m["sampler"] for m in record["models"]} == {"nested"}


def test_compare_reads_the_importance_samplers_evidence(readings, tmp_path):
    # issue 31: an importance record's log Z compares as a nested one's; one handed over to
    # the nested sampler says so in its diagnostics.sampler
    locked, rolling = readings
    handed = fake_posterior(tmp_path, rolling, -12.0, 0.3, sampler="importance")
    data = json.loads(open(handed).read())
    data["diagnostics"]["sampler"] = "nested"
    open(handed, "w").write(json.dumps(data))
    out = tmp_path / "cmp"
    assert main(["compare", str(locked), str(rolling), "--from",
                 fake_posterior(tmp_path, locked, -10.0, 0.1, sampler="importance"),
                 "--from", handed, "--out", str(out)]) == 0
    record = json.loads((out / "compare.json").read_text())
    assert [m["sampler"] for m in record["models"]] == ["importance", "nested"]
    (pair,) = record["bayes_factors"]
    assert pair["log_bayes_factor"] == pytest.approx(2.0)


def refused(argv: list[str], capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_compare_refuses_different_rest_poses(readings, twin_document, write_variant,
                                              tmp_path, capsys):
    locked, _ = readings
    twin_document["rest"]["B"]["x_m"] = 4.5
    moved = write_variant(twin_document, "moved.yaml")
    out = tmp_path / "cmp"
    err = refused(["compare", str(locked), str(moved), "--out", str(out)], capsys)
    assert f"{moved}: rest.B differs" in err and "same data" in err
    assert not (out / "compare.json").exists()


def test_compare_refuses_a_different_error_model(readings, twin_document, write_variant,
                                                 tmp_path, capsys):
    locked, _ = readings
    twin_document["uncertainty"] = {"position_sd_m": 0.3, "yaw_sd_deg": 8.5}
    other = write_variant(twin_document, "sd.yaml")
    err = refused(["compare", str(locked), str(other), "--out", str(tmp_path / "c")], capsys)
    assert "error model (uncertainty:) differs" in err


@pytest.mark.parametrize(("kind", "message"), [
    ("emcee", "options.sampler = 'emcee': only the nested and the importance samplers"),
    ("partial", "partial = true"),
    ("other", "the posterior of none of the scenarios"),
    ("no_z", "diagnostics.log_evidence = None"),
])
def test_compare_refuses_a_record_without_evidence(readings, tmp_path, capsys, kind, message):
    locked, rolling = readings
    if kind == "other":
        record = fake_posterior(tmp_path, locked, -10.0, 0.1)
        data = json.loads(open(record).read())
        data["scenario_sha256"] = "0" * 64
        open(record, "w").write(json.dumps(data))
    elif kind == "no_z":
        record = fake_posterior(tmp_path, locked, -10.0, 0.1)
        data = json.loads(open(record).read())
        data["diagnostics"]["log_evidence"] = None
        open(record, "w").write(json.dumps(data))
    else:
        record = fake_posterior(tmp_path, locked, -10.0, 0.1, sampler=(
            "emcee" if kind == "emcee" else "nested"), partial=kind == "partial")
    out = tmp_path / "cmp"
    err = refused(["compare", str(locked), str(rolling), "--from", record,
                   "--from", fake_posterior(tmp_path, rolling, -11.0, 0.2),
                   "--out", str(out)], capsys)
    assert record in err and message in err
    assert not (out / "compare.json").exists()


@pytest.mark.parametrize(("extra", "message"), [
    (["--prior-odds", "1,2,3"], "3 value(s) for 2 scenarios"),
    (["--prior-odds", "1,-2"], "must be positive"),
    (["--prior-odds", "1,nan"], "--prior-odds '1,nan'"),
    (["--seed", "-1"], "--seed -1"),
])
def test_compare_refuses_bad_options(readings, tmp_path, capsys, extra, message):
    locked, rolling = readings
    err = refused(["compare", str(locked), str(rolling), *extra, "--out", str(tmp_path / "c")],
                  capsys)
    assert message in err


def test_compare_needs_two_different_scenarios(readings, tmp_path, capsys):
    locked, _ = readings
    assert "at least two scenarios" in refused(["compare", str(locked)], capsys)
    assert "the same file as" in refused(["compare", str(locked), str(locked), "--out",
                                          str(tmp_path / "c")], capsys)


def test_compare_runs_the_posteriors_it_is_not_given(readings, tmp_path, monkeypatch, capsys):
    """The run path, at a CI-sized budget in place of the command's default."""
    monkeypatch.setattr(compare, "RUN_OPTIONS", dataclasses.replace(
        compare.RUN_OPTIONS, live_points=24, walks=10, max_runs=2, draws=100, target_ess=10))
    locked, rolling = readings
    out = tmp_path / "cmp"
    assert main(["compare", str(locked), str(rolling), "--workers", "1", "--seed", "2",
                 "--out", str(out)]) == 0
    record = json.loads((out / "compare.json").read_text())
    for k, model in enumerate(record["models"]):
        assert model["source"] == "run"
        written = json.loads((out / f"{k + 1}-{('locked', 'rolling')[k]}" / "posterior.json")
                             .read_text())
        assert written["diagnostics"]["log_evidence"] == model["log_evidence"]
        assert written["seed"] == 2
    assert sum(m["posterior_probability"] for m in record["models"]) == pytest.approx(1.0)
