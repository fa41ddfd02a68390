"""The public API (docs/api.md): the documented example, and records equal to the CLI's."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import crashrecon
import pytest
from crashrecon.tools.cli import main

ROOT = Path(__file__).resolve().parent.parent
TWIN = ROOT / "tests" / "data" / "twin.yaml"
API_DOC = ROOT / "docs" / "api.md"
# what differs between two runs of the same work: the clock
CLOCK_KEYS = {"wall_s", "posterior_wall_s", "identify_s", "timings", "phase_wall_s"}


def without_clock(value):
    if isinstance(value, dict):
        return {k: without_clock(v) for k, v in value.items() if k not in CLOCK_KEYS}
    if isinstance(value, list):
        return [without_clock(v) for v in value]
    return value


def test_the_documented_example_prints_what_the_document_says():
    """Run as the document says: a new Python with glibc's libm pinned (docs/api.md)."""
    text = API_DOC.read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    printed = re.search(r"```text\n(.*?)```", text, re.S).group(1)
    env = {**os.environ, "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4"}
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout == printed


def run_recorded_command(record: dict, out: Path) -> dict:
    """Run the record's own command_line into ``out`` and read what it wrote; the written
    record's command line, less the ``--out`` (and ``--quiet``) added here, is the same."""
    argv = record["command_line"]
    assert argv[0] == "crashrecon"
    added = ["--out", str(out), *(["--quiet"] if argv[1] != "replay" else [])]
    assert main([*argv[1:], *added]) == 0
    kind = {"replay": "replay.json", "identify": "result.json", "posterior": "posterior.json"}
    written = json.loads((out / kind[argv[1]]).read_text())
    assert written.pop("command_line") == [*argv, *added]
    return {**written, "command_line": argv}


def test_replay_record_is_what_its_command_writes(tmp_path, capsys):
    record = crashrecon.replay(str(TWIN), {"V_A": 12.5, "dir_B_deg": -88.0})
    assert record["kind"] == "replay" and record["parameters"]["V_A"] == 12.5
    written = run_recorded_command(record, tmp_path / "replay")
    assert without_clock(written) == without_clock(record)


def test_posterior_record_is_what_its_command_writes(tmp_path, capsys):
    record = crashrecon.posterior(TWIN, seed=3, live_points=24, walks=25, max_runs=2, target_ess=20,
                                  draws=300, exceed={"V_A": 12.0})
    assert record["kind"] == "posterior" and record["seed"] == 3
    assert "V_A>12" in record["exceedance"]
    written = run_recorded_command(record, tmp_path / "posterior")
    assert without_clock(written) == without_clock(record)


def test_an_importance_posterior_record_is_what_its_command_writes(tmp_path):
    record = crashrecon.posterior(TWIN, sampler="importance", seed=2, target_ess=300,
                                  draws=300, handover=False)
    assert record["options"]["sampler"] == "importance"
    assert "--no-handover" in record["command_line"]
    written = run_recorded_command(record, tmp_path / "importance")
    assert without_clock(written) == without_clock(record)


@pytest.mark.parametrize("call, message", [
    (lambda: crashrecon.posterior(TWIN, sampler="importance", handover="no"),
     "handover 'no'"),
    (lambda: crashrecon.replay(TWIN, {"V_C": 1.0}), "unknown parameter 'V_C'"),
    (lambda: crashrecon.point_search(TWIN, samples=1000), "power of two"),
    (lambda: crashrecon.posterior(TWIN, sampler="gibbs"), "sampler 'gibbs'"),
    (lambda: crashrecon.posterior(TWIN, walkers=24), "not a budget option of the nested"),
    (lambda: crashrecon.posterior(TWIN, seed=-1), "seed -1"),
])
def test_bad_arguments_raise_usage_errors(call, message):
    with pytest.raises(crashrecon.UsageError, match=re.escape(message)):
        call()


def test_a_malformed_scenario_raises_with_file_key_and_value(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TWIN.read_text().replace("mass_kg: ", "mass_kg: -", 1))
    with pytest.raises(crashrecon.ScenarioError) as caught:
        crashrecon.load_scenario(bad)
    shown = "\n".join(str(p) for p in caught.value.problems)
    assert str(bad) in shown and "mass_kg" in shown and "-" in shown
