"""Simulation-based calibration and its fan-out (crashrecon calibrate, tools.fanout).

A tiny calibration (3 twins of JARI 1, a posterior of a few dozen steps) must
give the same calibration.json (timings and command line aside) in this
process, on a 2-worker LocalCluster and on a real ``dask scheduler`` /
``dask worker`` pair; an interrupted run resumed from its twin files must give
it too.  The budget is far too small for calibrated intervals: these tests
check the machinery, docs/calibration.md the calibration.
"""

from __future__ import annotations

import json
import math
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from crashrecon.identify.checks.calibration import (
    chance_outside_band,
    coverage_band,
    make_twin,
    normal_model_coverage,
    poisson_binomial_band,
    prior_coverage,
    rank_counts,
    ranks_of,
    summarise_calibration,
    thinned,
    width_scaled_error_spread,
)
from crashrecon.identify.posterior.priors import TruncatedNormal, Uniform
from crashrecon.sim.case import simulate_cases
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.cli import main

ROOT = Path(__file__).resolve().parents[1]
JARI1 = ROOT / "scenarios" / "jari1.yaml"
TINY = ["--twins", "3", "--sampler", "emcee", "--walkers", "24", "--max-steps", "16",
        "--sobol-points", "256", "--draws", "200", "--identify-samples", "256",
        "--identify-evaluations", "20", "--seed", "3", "--quiet"]
DASK = Path(sys.executable).parent / "dask"


def comparable(path: Path) -> dict:
    """calibration.json without what may differ between runs: timings, command line."""
    record = json.loads(path.read_text())
    for key in ("timings", "command_line"):
        record.pop(key)
    for twin in record["twins"]:
        twin.pop("timings")
    return record


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(autouse=True)
def restore_signals():
    """The command installs SIGINT/SIGTERM handlers; give pytest its own back."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The tiny calibration, in this process (--workers 1)."""
    out = tmp_path_factory.mktemp("calibration") / "serial"
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert main(["calibrate", str(JARI1), *TINY, "--workers", "1", "--out", str(out)]) == 0
    finally:
        for s, handler in saved.items():
            signal.signal(s, handler)
    return out / "calibration.json"


# ---- the pieces -------------------------------------------------------------------------------


def test_twin_depends_on_seed_and_index_alone_and_its_truth_reproduces_its_rest():
    scenario = load_scenario(JARI1)
    twin = make_twin(scenario, 5, 11)
    again = make_twin(scenario, 5, 11)
    np.testing.assert_array_equal(twin.truth, again.truth)
    assert twin.scenario.measured_rest == again.scenario.measured_rest
    assert not np.array_equal(make_twin(scenario, 6, 11).truth, twin.truth)
    low = np.array([scenario.bounds[n][0] for n in PARAMETER_NAMES])
    high = np.array([scenario.bounds[n][1] for n in PARAMETER_NAMES])
    assert np.all((twin.truth >= low) & (twin.truth <= high))
    # the truth replayed reaches the exact (noise-free) rest poses, and it is consistent
    batch = simulate_cases(scenario, twin.truth[None, :])
    assert batch.consistent[0] and batch.rest is not None
    for side in ("A", "B"):
        assert batch.rest.x[side][0] == pytest.approx(twin.exact_rest[side].x, abs=1e-12)
        assert batch.rest.yaw[side][0] == pytest.approx(twin.exact_rest[side].yaw, abs=1e-12)


def test_twin_noise_follows_the_error_model():
    """Over many twins the rest-pose noise has the scenario's sd (chi-square bounds, 99.9 %)."""
    scenario = load_scenario(JARI1)
    u = scenario.uncertainty
    dx, dyaw = [], []
    for i in range(60):
        twin = make_twin(scenario, i, 0)
        for side in ("A", "B"):
            dx += [twin.scenario.measured_rest[side].x - twin.exact_rest[side].x,
                   twin.scenario.measured_rest[side].y - twin.exact_rest[side].y]
            dyaw.append(twin.scenario.measured_rest[side].yaw - twin.exact_rest[side].yaw)
    from scipy.stats import chi2

    for values, sd in ((np.array(dx), u.position_sd), (np.array(dyaw), u.yaw_sd)):
        n = values.size
        statistic = float(np.sum(values**2) / sd**2)
        assert chi2.ppf(0.0005, n) < statistic < chi2.ppf(0.9995, n)


def test_ranks_bins_and_band_by_hand():
    draws = np.arange(10.0)[:, None] * np.ones((1, 13))
    truth = np.full(13, 3.5)
    assert ranks_of(truth, draws, [0, 7]) == {"a_deg": 4, "V_A": 4}
    # 99 ranks spread over 0..99 (100 values) fill 10 bins of 10 values each
    assert rank_counts(list(range(100)), 99) == [10] * 10
    assert thinned(np.arange(1000.0)[:, None], 4)[:, 0].tolist() == [0.0, 250.0, 500.0, 750.0]
    # docs/posterior.md: for N = 100 the 95 % band of a 90 % interval's count is "about 84-96";
    # the exact central band: P(X <= 83) = 0.021 < 0.025 and P(X >= 96) = 0.024 < 0.025
    assert coverage_band(100, 0.90) == [84, 95]
    assert coverage_band(200, 0.90) == [171, 188]


def test_summary_counts_coverage_and_errors():
    def twin(i: int, v: float, covered: bool) -> dict:
        return {"index": i, "redraws": 1, "rank_draws": 99, "ranks": {"V_A": 10 * i},
                "covered": {"V_A": {"50": covered, "90": True, "95": True}},
                "truth": {"V_A": 10.0}, "posterior": {"V_A": {"median": v}},
                "identification": {"parameters": {"V_A": 10.0 + i}},
                "convergence": {"converged": i % 2 == 0}, "fit": {"misfit": False}}

    summary = summarise_calibration([twin(i, 10.0 - i, i < 2) for i in range(4)])
    v = summary["parameters"]["V_A"]
    assert v["coverage"]["50"]["covered"] == 2 and v["coverage"]["90"]["covered"] == 4
    assert v["coverage"]["90"]["band"] == coverage_band(4, 0.9)
    assert v["rank_counts"][:4] == [1, 1, 1, 1]
    assert v["point_error"]["median"] == pytest.approx(1.5)
    assert v["posterior_median_error"]["median_abs"] == pytest.approx(1.5)
    assert summary["converged"] == 2 and summary["redraws"] == 4


def test_the_prior_alone_covers_truths_by_their_prior_quantiles():
    # truths placed at known quantiles of each prior: 0.01 and 0.985 lie outside the central
    # 95 % (0.025-0.975), 0.03 inside it but outside the 90 % (0.05-0.95), 0.2 and 0.8 inside
    # the 90 % but outside the 50 % (0.25-0.75), 0.5 and 0.7 inside all three
    quantiles = [0.01, 0.03, 0.2, 0.5, 0.7, 0.8, 0.985]
    normal = TruncatedNormal(90.0, 4.0, 70.0, 110.0)
    uniform = Uniform(3.0, 20.0)
    twins = [{"truth": {"dir_B_deg": float(normal.ppf(q)), "V_B": float(uniform.ppf(q))}}
             for q in quantiles]
    counts = prior_coverage({"dir_B_deg": normal, "V_B": uniform}, twins)
    assert counts == {name: {"50": 2, "90": 4, "95": 5} for name in ("dir_B_deg", "V_B")}


def test_normal_model_coverage_matches_the_simulated_conjugate_model():
    # prior N(90, 4), data N(x, t^2) with x ~ N(truth, t^2), posterior width r = 0.7 of the
    # prior's: the closed form against 40 000 simulated data sets per truth, truths placed
    # in the middle and in both tails (where a calibrated posterior covers less often)
    from scipy.stats import norm

    prior = TruncatedNormal(90.0, 4.0, 70.0, 110.0)
    r = 0.7
    t = r * prior.sd / math.sqrt(1.0 - r * r)
    half_90 = norm.ppf(0.95) * r * prior.sd
    rng = np.random.default_rng(3)
    for truth in (90.0, 96.0, 79.0):
        x = rng.normal(truth, t, 40_000)
        centre = prior.mean + (1.0 - r * r) * (x - prior.mean)
        twin = {"truth": {"dir_B_deg": truth}, "posterior": {"dir_B_deg": {
            "interval_90": [90.0 - half_90, 90.0 + half_90]}}}
        model = normal_model_coverage({"dir_B_deg": prior, "V_B": Uniform(3.0, 20.0)}, [twin])
        assert set(model) == {"dir_B_deg"}  # uniform priors have no closed form here
        for label, level in (("50", 0.5), ("90", 0.9), ("95", 0.95)):
            held = np.abs(truth - centre) <= norm.ppf((1 + level) / 2) * r * prior.sd
            assert model["dir_B_deg"][label]["expected"] == pytest.approx(held.mean(), abs=0.008)


def test_normal_model_coverage_is_nominal_over_truths_from_the_prior():
    prior = TruncatedNormal(0.0, 0.15, -1.0, 1.0)
    truths = np.random.default_rng(4).normal(0.0, 0.15, 20_000)
    twins = [{"truth": {"omega_B": float(v)}, "posterior": {"omega_B": {
        "interval_90": [-0.1, 0.1]}}} for v in truths]  # r = 0.41
    model = normal_model_coverage({"omega_B": prior}, twins)["omega_B"]
    for label, level in (("50", 0.5), ("90", 0.9), ("95", 0.95)):
        assert model[label]["expected"] / truths.size == pytest.approx(level, abs=0.006)


def test_poisson_binomial_band_of_equal_chances_is_the_binomial_band():
    for n, level in ((100, 0.9), (100, 0.95), (36, 0.5), (7, 0.9)):
        assert poisson_binomial_band(np.full(n, level)) == coverage_band(n, level)
    assert poisson_binomial_band(np.array([1.0, 1.0, 0.0])) == [2, 2]


def test_chance_outside_band_is_the_frequency_of_calibrated_counts_outside_it():
    rng = np.random.default_rng(11)
    for n, level in ((100, 0.9), (84, 0.95), (150, 0.5)):
        low, high = coverage_band(n, level)
        counts = rng.binomial(n, level, size=200_000)
        frequency = np.mean((counts < low) | (counts > high))
        chance = chance_outside_band(n, level)
        assert chance <= 0.05  # the band holds at least 95 % of calibrated counts
        assert chance == pytest.approx(frequency, abs=0.002)  # 4.5 Monte Carlo sd at 5 %


def test_width_scaled_errors_have_unit_spread_when_the_widths_are_right():
    # normal posteriors N(m_i, s_i^2) whose truths are drawn from them: calibrated
    rng = np.random.default_rng(5)
    m, s = rng.normal(0.0, 3.0, 4000), rng.uniform(0.5, 2.0, 4000)
    truth = rng.normal(m, s)
    k = 1.6448536269514722  # the 95 % point of N(0, 1)

    def twins(width_factor):
        return [{"truth": {"V_A": t}, "posterior": {"V_A": {
            "median": mi, "interval_90": [mi - k * si * width_factor, mi + k * si * width_factor]}}}
            for t, mi, si in zip(truth, m, s, strict=True)]

    sd, (low, high) = width_scaled_error_spread(twins(1.0), "V_A", resamples=200)
    assert sd == pytest.approx(1.0, abs=0.04) and low < 1.0 < high
    sd, (low, _) = width_scaled_error_spread(twins(0.8), "V_A", resamples=200)
    assert sd == pytest.approx(1.25, abs=0.05) and low > 1.0  # intervals 20 % narrow


# ---- the command and its fan-out --------------------------------------------------------------


def test_reference_run_is_complete(reference):
    record = json.loads(reference.read_text())
    assert record["kind"] == "calibration" and record["partial"] is False
    assert [t["index"] for t in record["twins"]] == [0, 1, 2]
    assert record["scenario_sha256"] and record["scenario_document"]["name"] == "JARI 1"
    v_a = record["calibration"]["parameters"]["V_A"]
    assert sum(v_a["rank_counts"]) == 3 and v_a["coverage"]["90"]["band"] == [1, 3]
    for twin in record["twins"]:
        assert 0 <= twin["ranks"]["V_A"] <= twin["rank_draws"]
        low, high = twin["posterior"]["V_A"]["interval_90"]
        assert twin["covered"]["V_A"]["90"] == (low <= twin["truth"]["V_A"] <= high)
        assert math.isfinite(twin["identification"]["cost"])
    assert (reference.parent / "calibration.png").stat().st_size > 10_000


def test_local_cluster_gives_the_same_calibration(reference, tmp_path):
    out = tmp_path / "cluster"
    assert main(["calibrate", str(JARI1), *TINY, "--workers", "2", "--out", str(out)]) == 0
    record = json.loads((out / "calibration.json").read_text())
    assert record["timings"]["fan_out"] == "local-cluster" and record["timings"]["workers"] == 2
    assert comparable(out / "calibration.json") == comparable(reference)


def test_dask_scheduler_and_worker_give_the_same_calibration(reference, tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = (tmp_path / "dask.log").open("w")
    scheduler = subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port",
                                  str(port), "--no-dashboard"], stdout=log, stderr=log)
    worker = subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--nworkers",
                               "2", "--no-dashboard"], stdout=log, stderr=log)
    try:
        from distributed import Client

        deadline = time.monotonic() + 60
        client = None
        while time.monotonic() < deadline:
            try:
                client = client or Client(address, timeout=2)
                if len(client.scheduler_info()["workers"]) >= 2:
                    break
            except OSError:
                pass
            time.sleep(0.5)
        assert client is not None, "the dask scheduler did not start"
        client.close()
        out = tmp_path / "external"
        assert main(["calibrate", str(JARI1), *TINY, "--scheduler", address, "--out",
                     str(out)]) == 0
        assert json.loads((out / "calibration.json").read_text())["timings"]["fan_out"] == \
            "scheduler"
        assert comparable(out / "calibration.json") == comparable(reference)
    finally:
        for process in (worker, scheduler):
            process.terminate()
        for process in (worker, scheduler):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        log.close()


def test_sigterm_stops_cleanly_and_resume_completes_the_same_calibration(reference, tmp_path):
    out = tmp_path / "stopped"
    command = [sys.executable, "-m", "crashrecon.tools.cli",
               "calibrate", str(JARI1), *TINY, "--workers",
               "1", "--out", str(out)]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not (out / "twins" / "twin-00000.json").exists() and time.monotonic() < deadline:
        if process.poll() is not None:
            break
        time.sleep(0.1)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    if process.returncode == 0:
        pytest.skip("the run finished before the signal arrived")
    assert process.returncode == 130, stderr.decode()
    assert b"Traceback" not in stderr
    partial = json.loads((out / "calibration.json").read_text())
    assert partial["partial"] is True and partial["interrupted_by"] == "SIGTERM"
    assert 1 <= partial["twins_done"] < 3
    # a new run refuses to mix with the old twins unless told
    assert main(["calibrate", str(JARI1), *TINY, "--workers", "1", "--out", str(out)]) == 2
    assert main(["calibrate", str(JARI1), *TINY, "--workers", "1", "--out", str(out),
                 "--resume"]) == 0
    resumed = json.loads((out / "calibration.json").read_text())
    assert resumed["timings"]["resumed_twins"] == partial["twins_done"]
    assert comparable(out / "calibration.json") == comparable(reference)
    # other inputs: the checkpoint is refused, not mixed
    other = [*TINY[:-3], "--seed", "4", "--quiet"]
    assert main(["calibrate", str(JARI1), *other, "--workers", "1", "--out", str(out),
                 "--resume"]) == 2


def test_a_pack_unpacks_to_the_same_files_and_the_command_resumes_from_them(reference, tmp_path):
    # data/'s calibrations are packs of such folders (tools.calibration_pack); the studies
    # unpack one and resume the command in it
    from crashrecon.tools.calibration_pack import pack_folder, read_pack, unpack_folder

    folder = reference.parent
    pack = tmp_path / "tiny.jsonl.gz"
    pack_folder(folder, pack)
    manifest = json.loads((folder / "twins" / "manifest.json").read_text())
    assert read_pack(pack) == (json.loads(reference.read_text()), manifest)
    pack_folder(folder, tmp_path / "again.jsonl.gz")
    assert (tmp_path / "again.jsonl.gz").read_bytes() == pack.read_bytes()  # no time stamp
    out = tmp_path / "unpacked"
    unpack_folder(pack, out)
    files = sorted(p.relative_to(folder) for p in folder.rglob("*.json"))
    assert len(files) == 5 and sorted(p.relative_to(out) for p in out.rglob("*.json")) == files
    for name in files:
        assert (out / name).read_bytes() == (folder / name).read_bytes(), name
    assert main(["calibrate", str(JARI1), *TINY, "--workers", "1", "--out", str(out),
                 "--resume"]) == 0
    assert json.loads((out / "calibration.json").read_text())["timings"]["resumed_twins"] == 3
    assert comparable(out / "calibration.json") == comparable(reference)


def test_pack_refuses_a_folder_whose_twin_files_are_not_its_calibration(reference, tmp_path):
    from crashrecon.tools.calibration_pack import pack_folder, unpack_folder
    from crashrecon.tools.output import UsageError

    pack = tmp_path / "tiny.jsonl.gz"
    pack_folder(reference.parent, pack)
    out = tmp_path / "unpacked"
    unpack_folder(pack, out)
    with pytest.raises(UsageError, match="holds a calibration already"):
        unpack_folder(pack, out)
    (out / "twins" / "twin-00002.json").unlink()
    with pytest.raises(UsageError, match="2 twin files are not the 3 twins"):
        pack_folder(out, tmp_path / "broken.jsonl.gz")
    assert not (tmp_path / "broken.jsonl.gz").exists()


@pytest.mark.parametrize("address, message", [
    ("tcp://127.0.0.1:{port}", "no dask scheduler answered"),
    ("not-an-address", "expected an address like tcp://HOST:PORT"),
])
def test_bad_scheduler_address_is_a_clear_error(tmp_path, capsys, address, message):
    """Exit 2 with one message naming the address, nothing written, within the connect
    timeout (timed in this process: the start-up of a fresh interpreter on a loaded machine
    is not the command's doing)."""
    import distributed  # noqa: F401  (imported before the clock starts: 9 s on a loaded machine)

    address = address.format(port=free_port())
    started = time.monotonic()
    code = main(["calibrate", str(JARI1), *TINY, "--scheduler", address, "--out",
                 str(tmp_path / "x")])
    elapsed = time.monotonic() - started
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and address in err and "Traceback" not in err
    assert elapsed < 30  # CONNECT_TIMEOUT = 5 s, plus slack for a machine shared six ways
    assert not (tmp_path / "x").exists()


def test_bad_scheduler_through_the_real_command_has_no_traceback(tmp_path):
    done = subprocess.run([sys.executable, "-m", "crashrecon.tools.cli",
                           "calibrate", str(JARI1), *TINY,
                           "--scheduler", "tcp://", "--out", str(tmp_path / "x")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.startswith("error: --scheduler 'tcp://'")


def test_conditional_evidence_quantile_of_a_normal_marginal():
    # the study joins log densities piecewise-linearly: points one sd apart of a normal's log
    # density give its CDF within the interpolation error (a few thousandths at 1 sd spacing)
    from crashrecon.identify.checks.evidence import truth_quantile
    from scipy.stats import norm

    values = 90.0 + 3.0 * np.arange(-5, 6)
    log_density = norm.logpdf(values, 90.0, 3.0) + 7.0  # any constant: densities are relative
    for truth, expected in ((90.0, 0.5), (84.0, norm.cdf(-2.0)), (96.6, norm.cdf(2.2))):
        assert truth_quantile(values, log_density, truth, 70.0, 110.0) == pytest.approx(
            expected, abs=0.01)


def test_verify_re_runs_a_calibration_twin_and_names_a_tampered_one(reference, tmp_path,
                                                                       capsys):
    twin = reference.parent / "twins" / "twin-00001.json"
    assert main(["verify", str(twin)]) == 0
    assert capsys.readouterr().out.strip() == "identical"
    # a copy with its calibration, one rank changed: verify says where
    copy = tmp_path / "copy"
    (copy / "twins").mkdir(parents=True)
    shutil.copy(reference, copy / "calibration.json")
    record = json.loads(twin.read_text(encoding="utf-8"))
    record["ranks"]["V_A"] += 1
    (copy / "twins" / twin.name).write_text(json.dumps(record), encoding="utf-8")
    assert main(["verify", str(copy / "twins" / twin.name)]) == 1
    assert capsys.readouterr().out.startswith("differs: ranks.V_A: ")
    # a twin whose calibration record is missing: exit 2, saying which file
    (copy / "calibration.json").unlink()
    assert main(["verify", str(copy / "twins" / twin.name)]) == 2
    assert "calibration.json: cannot read" in capsys.readouterr().err
