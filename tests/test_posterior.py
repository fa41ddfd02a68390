"""The posterior: priors and error model in scenarios, the model's pieces, a twin whose 90 %
intervals hold the truth, the same draws whatever the workers, and the command's files."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import emcee
import numpy as np
import pytest
import yaml
from crashrecon.identify.posterior.emcee_sampler import (
    STRANDED_WINDOW,
    Chain,
    move_stranded_walkers,
    stranded_walkers,
)
from crashrecon.identify.posterior.likelihood import BoxTransform, RestLikelihood
from crashrecon.identify.posterior.options import EmceeOptions
from crashrecon.identify.posterior.priors import JointPrior, TruncatedNormal, Uniform
from crashrecon.identify.posterior.run import sample_posterior
from crashrecon.identify.posterior.summary import _two_normal_mixture, error_model_check, summarise
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import named_to_row, simulate_case
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import Pose, ScenarioError, load_scenario
from crashrecon.tools.cli import main

ROOT = Path(__file__).resolve().parent.parent
TWIN = ROOT / "tests" / "data" / "twin.yaml"

# a T-bone-like case of twin.yaml driven straight (directions on the headings, no yaw rate)
TRUTH = {
    "a_deg": 4.0, "e": 0.2, "lambda": 0.4, "K_A": 0.0, "K_B": 0.0, "f_A": 0.8, "f_B": 0.8,
    "V_A": 12.0, "V_B": 7.0, "dir_A_deg": 0.0, "dir_B_deg": -90.0, "omega_A": 0.0,
    "omega_B": 0.0,
}
NOISE = {"A": (0.3, -0.2, 5.0), "B": (-0.25, 0.3, -4.0)}  # [m, m, deg] "measurement" errors


def noisy_twin():
    """twin.yaml with rest poses made by the forward model from TRUTH, then shifted by NOISE."""
    base = load_scenario(TWIN)
    case = simulate_case(base, TRUTH, engine="pymunk")
    rest = {s: Pose(case.rest[s]["x"] + NOISE[s][0], case.rest[s]["y"] + NOISE[s][1],
                    math.radians(case.rest[s]["yaw_deg"] + NOISE[s][2])) for s in "AB"}
    return dataclasses.replace(base, measured_rest=rest)


# ---- the scenario keys ------------------------------------------------------------------------


def test_priors_and_uncertainty_are_read(twin_document, write_variant):
    twin_document["priors"] = {"omega_A": {"normal": [0, 0.1]}, "V_A": "uniform",
                               "notes": "why"}
    twin_document["uncertainty"] = {"position_sd_m": 0.3, "yaw_sd_deg": 4}
    scenario = load_scenario(write_variant(twin_document))
    assert scenario.priors["omega_A"].kind == "normal"
    assert (scenario.priors["omega_A"].mean, scenario.priors["omega_A"].sd) == (0.0, 0.1)
    assert scenario.priors["V_A"].kind == "uniform" and scenario.priors["e"].kind == "uniform"
    assert scenario.uncertainty.position_sd == 0.3
    assert scenario.uncertainty.yaw_sd == pytest.approx(math.radians(4))


def test_uncertainty_defaults_to_half_the_admissible_errors(twin):
    assert twin.uncertainty.position_sd == pytest.approx(0.5 * twin.admissible_position)
    assert twin.uncertainty.yaw_sd == pytest.approx(0.5 * twin.admissible_yaw)
    assert twin.uncertainty.source.startswith("default")


@pytest.mark.parametrize("priors, uncertainty, key, message", [
    ({"speed": "uniform"}, None, "priors.speed", "unknown parameter"),
    ({"V_A": {"normal": [10, 0]}}, None, "priors.V_A.normal[1]", "must be positive"),
    ({"V_A": {"normal": [10, float("nan")]}}, None, "priors.V_A.normal[1]", "finite"),
    ({"V_A": {"normal": [10]}}, None, "priors.V_A.normal", "expected [mean, sd]"),
    ({"V_A": {"normal": [100, 1]}}, None, "priors.V_A", "almost none of its mass"),
    ({"V_A": "gaussian"}, None, "priors.V_A", "expected uniform or"),
    ({"V_A": {"cauchy": [1, 2]}}, None, "priors.V_A.cauchy", "unknown prior kind"),
    (None, {"position_sd_m": -1}, "uncertainty.position_sd_m", "must be positive"),
    (None, {"yaw_sd_deg": "x"}, "uncertainty.yaw_sd_deg", "expected a number"),
    (None, {"position": 1}, "uncertainty.position", "unknown key"),
])
def test_bad_priors_and_uncertainty_name_key_and_value(twin_document, write_variant, priors,
                                                        uncertainty, key, message):
    if priors is not None:
        twin_document["priors"] = priors
    if uncertainty is not None:
        twin_document["uncertainty"] = uncertainty
    path = write_variant(twin_document)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    assert any(p.key == key and message in p.message for p in caught.value.problems), [
        str(p) for p in caught.value.problems]
    done = subprocess.run([sys.executable, "-m", "crashrecon.tools.cli",
                           "check", str(path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and key in done.stdout and str(path) in done.stdout
    assert "Traceback" not in done.stdout + done.stderr


def test_a_prior_on_a_fixed_parameter_is_a_warning(twin_document, write_variant):
    twin_document["priors"] = {"K_A": {"normal": [0, 1]}}
    scenario = load_scenario(write_variant(twin_document))
    assert any(w.key == "priors.K_A" and "ignored" in w.message for w in scenario.warnings)


def test_the_jari_priors_are_read():
    for case in ("jari1", "jari4", "jari5"):
        scenario = load_scenario(ROOT / "scenarios" / f"{case}.yaml")
        assert scenario.priors["omega_A"].kind == scenario.priors["omega_B"].kind == "normal"
        assert scenario.priors["V_A"].kind == scenario.priors["V_B"].kind == "uniform"
        heading = math.degrees(scenario.at_impact["A"].yaw)
        assert scenario.priors["dir_A_deg"].mean == pytest.approx(heading)


# ---- the model's pieces -----------------------------------------------------------------------


def test_prior_quantiles_are_each_priors_own_bit_for_bit():
    # rows_from_quantiles makes one scipy call for all truncated normals: it must give each
    # column exactly what that prior's ppf gives (the Sobol' pass and the twins' truths use it)
    for case in ("jari1", "jari5"):
        scenario = load_scenario(ROOT / "scenarios" / f"{case}.yaml")
        space = ParameterSpace.from_bounds(scenario.bounds)
        prior = JointPrior.from_specs(space, scenario.priors)
        q = np.random.default_rng(3).random((257, space.dimension))
        q[0], q[1] = 1e-9, 1.0 - 1e-9
        rows = prior.rows_from_quantiles(q)
        for k, i in enumerate(space.free):
            column = prior.priors[PARAMETER_NAMES[i]].ppf(q[:, k])
            assert np.array_equal(rows[:, i], column), PARAMETER_NAMES[i]


def test_truncated_normal_and_uniform_densities_integrate_to_one():
    for prior in (TruncatedNormal(0.0, 0.1, -1.5, 1.5), TruncatedNormal(47.0, 3.0, 45.0, 77.0),
                  Uniform(5.0, 35.0)):
        x = np.linspace(prior.low, prior.high, 200001)
        assert np.trapezoid(np.exp(prior.log_pdf(x)), x) == pytest.approx(1.0, abs=1e-6)
        assert prior.ppf(np.array([0.0, 1.0])) == pytest.approx([prior.low, prior.high])


def test_box_transform_round_trip_and_jacobian(twin):
    space = ParameterSpace.from_bounds(twin.bounds)
    transform = BoxTransform(space)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(50, space.dimension)) * 3
    rows = transform.rows(u)
    assert np.all(rows >= space.low) and np.all(rows <= space.high)
    assert transform.unbounded(rows) == pytest.approx(u, rel=1e-9, abs=1e-9)
    # the Jacobian against finite differences, one coordinate at a time
    h = 1e-6
    log_j = transform.log_jacobian(u[:1])[0]
    slopes = [(transform.rows(u[:1] + np.eye(space.dimension)[k] * h)
               - transform.rows(u[:1] - np.eye(space.dimension)[k] * h))[0, space.free[k]] / (2 * h)
              for k in range(space.dimension)]
    assert log_j == pytest.approx(np.sum(np.log(slopes)), rel=1e-6)


def test_likelihood_is_zero_for_an_impossible_case_and_peaks_at_the_truth():
    scenario = noisy_twin()
    noiseless = dataclasses.replace(scenario, measured_rest={
        s: Pose(p.x - NOISE[s][0], p.y - NOISE[s][1], p.yaw - math.radians(NOISE[s][2]))
        for s, p in scenario.measured_rest.items()})
    like = RestLikelihood(noiseless, noiseless.uncertainty)
    truth = named_to_row(TRUTH)
    separating = named_to_row({**TRUTH, "V_A": 0.0, "dir_B_deg": 90.0})  # B drives away from A
    fit = like.evaluate(np.stack([truth, separating]))
    assert fit.log_likelihood[0] == pytest.approx(0.0, abs=1e-12)  # the truth hits the rest poses
    assert fit.log_likelihood[1] == -np.inf and np.isnan(fit.errors[1]).all()
    # with the noise: exactly the chi-square of NOISE under the error model
    like = RestLikelihood(scenario, scenario.uncertainty)
    s_p, s_yaw = scenario.uncertainty.position_sd, math.degrees(scenario.uncertainty.yaw_sd)
    expected = -0.5 * sum(n[0] ** 2 / s_p**2 + n[1] ** 2 / s_p**2 + n[2] ** 2 / s_yaw**2
                          for n in NOISE.values())
    assert like.evaluate(truth[None, :]).log_likelihood[0] == pytest.approx(expected, rel=1e-6)


def test_two_normal_mixture_tells_one_cloud_from_two():
    rng = np.random.default_rng(0)
    two = np.r_[rng.normal(-2, 1, 2000), rng.normal(2, 1, 2000)]
    for x, separate in ((rng.normal(size=4000), False), (rng.gamma(2.0, size=4000), False),
                        (two, True)):
        _, m, s, _ = _two_normal_mixture(x, x > np.median(x))
        d = abs(m[1] - m[0]) / math.sqrt((s[0] ** 2 + s[1] ** 2) / 2)
        assert (d > 2.0) == separate


def _gaussian_log_prob(rng, steps: int, walkers: int, d: int) -> np.ndarray:
    """(steps, walkers) log-densities of independent draws of a d-dimensional standard normal."""
    return -0.5 * np.sum(rng.normal(size=(steps, walkers, d)) ** 2, axis=2)


def test_only_a_walker_far_below_the_typical_set_is_stranded():
    """Draws of an 11-d normal: no walker is stranded in 200 windows; one held at a point
    8 below the typical log-density is, and one that visits the typical set now and then is
    not (its best value reaches the median walker's)."""
    rng, d = np.random.default_rng(1), 11
    for _ in range(200):
        assert stranded_walkers(_gaussian_log_prob(rng, STRANDED_WINDOW, 24, d), d).size == 0
    window = _gaussian_log_prob(rng, STRANDED_WINDOW, 24, d)
    typical = np.median(window)
    window[:, 5] = typical - 8.0 + rng.normal(0.0, 0.5, STRANDED_WINDOW)
    window[:, 9] = typical - 8.0
    window[::50, 9] = typical + 1.0  # an excursion into the bulk every 50 steps
    assert stranded_walkers(window, d).tolist() == [5]


def _chain_with_walker_3_stranded(seed: int = 0) -> tuple[Chain, emcee.State]:
    rng = np.random.default_rng(seed)
    steps, walkers, d = 1000, 24, 11
    log_prob = _gaussian_log_prob(rng, steps, walkers, d)
    log_prob[:, 3] -= 20.0
    blobs = rng.normal(size=(steps, walkers, 8))
    chain = Chain(u=rng.normal(size=(steps, walkers, d)), log_prob=log_prob, blobs=blobs,
                  accepted=np.zeros(walkers))
    state = emcee.State(chain.u[-1].copy(), log_prob=log_prob[-1].copy(), blobs=blobs[-1].copy(),
                        random_state=np.random.RandomState(seed).get_state())
    return chain, state


def _standard_normal(u: np.ndarray) -> list[tuple[float, np.ndarray]]:
    return [(float(-0.5 * np.sum(x * x)), np.full(8, 1.0)) for x in u]


def test_a_stranded_walker_is_moved_next_to_the_bulk_and_the_warm_up_covers_it():
    chain, state = _chain_with_walker_3_stranded()
    assert chain.warm_up == 250  # a quarter
    moved = move_stranded_walkers(chain, state, 7, _standard_normal)
    assert chain.moved.tolist() == [[1000, 3]]
    assert chain.warm_up == 1000  # no kept draw from before the move
    others = np.arange(24) != 3
    assert np.array_equal(moved.coords[others], state.coords[others])
    # next to one walker of the bulk (1e-3 of the spread away, never on it), evaluated there
    gaps = np.linalg.norm(moved.coords[others] - moved.coords[3], axis=1)
    spread = np.linalg.norm(np.std(state.coords[others], axis=0))
    assert 0.0 < gaps.min() < 1e-2 * spread < np.sort(gaps)[1]
    assert moved.log_prob[3] == _standard_normal(moved.coords[3:4])[0][0]
    assert np.array_equal(moved.blobs[3], np.full(8, 1.0))
    # the same seed and step move it to the same point (a resumed run moves the same way)
    again, state_again = _chain_with_walker_3_stranded()
    assert np.array_equal(move_stranded_walkers(again, state_again, 7, _standard_normal).coords,
                          moved.coords)
    # and the record survives the checkpoint
    restored, _ = Chain.from_saved(chain.to_saved(moved))
    assert restored.moved.tolist() == [[1000, 3]] and restored.warm_up == 1000


# ---- sampling ---------------------------------------------------------------------------------

SMALL = EmceeOptions(draws=1000, walkers=32, seed=0, max_steps=400, sobol_points=1024,
                         target_ess=1e9)


@pytest.fixture(scope="module")
def twin_posterior():
    scenario = noisy_twin()
    return scenario, sample_posterior(scenario, SMALL)


def test_the_twins_90_percent_intervals_hold_the_true_speeds(twin_posterior):
    """Uniform priors on twin.yaml's bounds, rest poses 0.3-0.4 m and 4-5 deg off: a CI-sized
    budget (400 steps of 32 walkers) already brackets the true speeds."""
    scenario, posterior = twin_posterior
    summary = summarise(posterior, {"V_A": 13.89})
    for name in ("V_A", "V_B"):
        low, high = summary["parameters"][name]["interval_90"]
        assert low < TRUTH[name] < high, (name, low, high)
    assert not summary["fit"]["misfit"] and summary["fit"]["best_cost"] < 1.0
    assert 0.0 <= summary["exceedance"]["V_A>13.89"] <= 1.0
    draws = posterior.draws
    assert np.all(draws >= ParameterSpace.from_bounds(scenario.bounds).low)
    assert draws.shape == (SMALL.draws, len(PARAMETER_NAMES))


def test_same_seed_same_draws_whatever_the_workers():
    scenario = noisy_twin()
    tiny = dataclasses.replace(SMALL, max_steps=20, sobol_points=256, draws=200)
    one = sample_posterior(scenario, dataclasses.replace(tiny, workers=1))
    two = sample_posterior(scenario, dataclasses.replace(tiny, workers=2))
    assert np.array_equal(one.draws, two.draws)
    other = sample_posterior(scenario, dataclasses.replace(tiny, seed=1))
    assert not np.array_equal(one.draws, other.draws)


# ---- the command ------------------------------------------------------------------------------


def cli(*argv: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "crashrecon.tools.cli", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def write_twin(path: Path) -> Path:
    scenario = noisy_twin()
    document = yaml.safe_load(TWIN.read_text())
    document["rest"] = {s: {"x_m": p.x, "y_m": p.y, "yaw_deg": math.degrees(p.yaw)}
                        for s, p in scenario.measured_rest.items()}
    path.write_text(yaml.safe_dump(document))
    return path


def test_posterior_command_writes_every_file_and_key(tmp_path):
    scenario_path = write_twin(tmp_path / "twin.yaml")
    out = tmp_path / "out"
    done = cli("posterior", str(scenario_path), "--out", str(out), "--sampler", "emcee",
               "--walkers", "24", "--max-steps", "24", "--draws", "300", "--start-points", "256",
               "--exceed", "V_A=10", "--quiet")
    assert done.returncode == 0, done.stderr
    assert "NOT CONVERGED" in done.stdout  # 24 steps cannot converge, and it says so
    record = json.loads((out / "posterior.json").read_text())
    for key in ("parameters", "exceedance", "fit", "diagnostics", "priors", "uncertainty",
                "wall_s", "version", "versions", "seed", "command_line", "scenario_sha256",
                "scenario_document", "clusters"):
        assert key in record, key
    v_a = record["parameters"]["V_A"]
    for key in ("median", "mean", "sd", "interval_50", "interval_90", "interval_95", "ess",
                "r_hat", "mc_se_median"):
        assert key in v_a, key
    assert v_a["interval_95"][0] <= v_a["interval_90"][0] <= v_a["interval_50"][0] <= v_a["median"]
    assert record["parameters"]["K_A"] == {"value": 0.0, "unit": "N/m"}
    assert set(record["exceedance"]) == {"V_A>10"}
    for key in ("best_cost", "median_cost", "fraction_admissible", "misfit", "message"):
        assert key in record["fit"], key
    for key in ("sampler", "walkers", "steps", "burn_in", "thin", "evaluations", "acceptance",
                "autocorr_time", "ess_min", "r_hat_max", "converged"):
        assert key in record["diagnostics"], key
    assert record["diagnostics"]["converged"] is False
    with (out / "draws.csv").open() as handle:
        rows = list(csv.reader(handle))
    assert len(rows[0]) == 13 + 6 + 2 and rows[0][-2:] == ["log_likelihood", "cost"]
    assert len(rows) - 1 == record["diagnostics"]["kept_draws"] <= 300
    assert (out / "posterior.png").stat().st_size > 10_000
    assert (out / "rest_cloud.png").stat().st_size > 10_000


def test_resume_extends_an_unconverged_chain_to_the_uninterrupted_draws(tmp_path):
    # in-process (tools.cli.main, as the console script calls it): three runs without
    # paying three interpreter starts; the command line itself is tested above
    scenario_path = write_twin(tmp_path / "twin.yaml")
    common = ["--sampler", "emcee", "--walkers", "24", "--draws", "200", "--start-points", "256",
              "--quiet"]
    straight, pieces = tmp_path / "straight", tmp_path / "pieces"
    assert main(["posterior", str(scenario_path), "--out", str(straight), "--max-steps", "32",
                 *common]) == 0
    assert main(["posterior", str(scenario_path), "--out", str(pieces), "--max-steps", "16",
                 *common]) == 0
    assert main(["posterior", str(scenario_path), "--out", str(pieces), "--max-steps", "32",
                 "--resume", *common]) == 0
    assert (straight / "draws.csv").read_bytes() == (pieces / "draws.csv").read_bytes()


@pytest.mark.parametrize("argv, message", [
    (("--exceed", "V_A"), "expected NAME=VALUE"),
    (("--exceed", "speed=3"), "unknown parameter"),
    (("--exceed", "V_A=nan"), "not a finite number"),
    (("--sampler", "emcee", "--walkers", "7"), "even number"),
    (("--sampler", "emcee", "--start-points", "100"), "power of two"),
    (("--target-ess", "-1"), "positive"),
])
def test_bad_options_exit_2_with_a_message(tmp_path, capsys, argv, message):
    # in-process (tools.cli.main, as the console script calls it): refused before any work
    code = main(["posterior", str(TWIN), "--out", str(tmp_path / "out"), *argv])
    stderr = capsys.readouterr().err
    assert code == 2 and message in stderr, stderr
    assert "Traceback" not in stderr and not (tmp_path / "out" / "posterior.json").exists()


def test_truncated_normal_log_pdf_equals_scipys():
    from scipy.stats import truncnorm

    prior = TruncatedNormal(47.0, 3.0, 17.0, 77.0)
    x = np.linspace(17.0, 77.0, 501)
    reference = truncnorm((17 - 47) / 3, (77 - 47) / 3, loc=47, scale=3).logpdf(x)
    assert prior.log_pdf(x) == pytest.approx(reference, abs=1e-12)
    assert prior.log_pdf(np.array([16.9, 77.1])).tolist() == [-np.inf, -np.inf]


def test_error_model_check_flags_a_correct_model_about_one_time_in_a_hundred():
    # -2 log L at the truth is a chi-square on the 6 normalised rest errors: with the true
    # conditions as the best draw, the check must fire in about 1 % of noisy data sets
    rng = np.random.default_rng(5)
    z = rng.standard_normal((4000, 6))
    fired = np.mean([not error_model_check(np.array([-0.5 * np.sum(r * r)]))["consistent"]
                     for r in z])
    assert 0.005 < fired < 0.016  # 1 % +- 3 binomial sd of 4000 data sets
    # errors of 3 sd on every one of the six numbers are no noise
    assert error_model_check(np.array([-0.5 * 6 * 9.0, -np.inf]))["consistent"] is False
    assert error_model_check(np.array([-np.inf]))["p_value"] is None


class MemoryCheckpoint:
    """identify.search.driver.Checkpoint in a dict: what FileCheckpoint keeps, without files."""

    def __init__(self) -> None:
        self.saved: dict[str, dict] = {}

    def load(self, key: str):
        return self.saved.get(key)

    def save(self, key: str, value) -> None:
        self.saved[key] = {k: np.array(v, copy=True) for k, v in value.items()}


def test_a_stopped_chain_is_saved_and_resumes_to_the_uninterrupted_one():
    scenario = load_scenario(TWIN)
    options = EmceeOptions(walkers=24, max_steps=48, block=8, sobol_points=256,
                               target_ess=1e9, seed=3)
    straight = sample_posterior(scenario, options)
    asked = [0]

    def stop_at_the_third_block() -> bool:
        asked[0] += 1
        return asked[0] > 2

    store = MemoryCheckpoint()
    stopped = sample_posterior(scenario, options, should_stop=stop_at_the_third_block,
                               checkpoint=store)
    assert stopped.partial and stopped.chain.steps == 16
    assert store.saved["posterior-chain"]["u"].shape[0] == 16  # saved as it stopped
    resumed = sample_posterior(scenario, options, checkpoint=store)
    assert np.array_equal(resumed.chain.u, straight.chain.u)
    assert np.array_equal(resumed.draws, straight.draws)
