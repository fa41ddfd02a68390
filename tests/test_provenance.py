"""Reproducibility record (issue 6, item 5): every JSON output says how to re-run it.

identify's result.json and replay's replay.json carry the crashrecon version,
the versions of pymunk, numpy and scipy, the seed, the command line and the
scenario's SHA-256; ``crashrecon replay --from result.json`` reproduces the
result's rest positions to within 1e-9 m on the same machine.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest
from crashrecon.tools.output import crashrecon_version

ROOT = Path(__file__).resolve().parent.parent
TWIN = ROOT / "tests" / "data" / "twin.yaml"
IDENTIFY = ["identify", str(TWIN), "--samples", "256", "--starts", "1", "--max-evaluations", "40",
            "--seed", "11", "--workers", "1", "--quiet"]


def crashrecon(*argv: str) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "crashrecon.tools.cli", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    return done


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple[list[str], dict]]:
    """One identification and the replay of its result: argv and record of each."""
    folder = tmp_path_factory.mktemp("provenance")
    identify_argv = [*IDENTIFY, "--out", str(folder / "identify")]
    crashrecon(*identify_argv)
    result_path = folder / "identify" / "result.json"
    replay_argv = ["replay", str(TWIN), "--from", str(result_path), "--out", str(folder / "replay")]
    crashrecon(*replay_argv)
    return {
        "identify": (identify_argv, json.loads(result_path.read_text(encoding="utf-8"))),
        "replay": (replay_argv, json.loads((folder / "replay" / "replay.json").read_text())),
    }


@pytest.mark.parametrize("command", ["identify", "replay"])
def test_every_json_output_carries_its_provenance(runs, command):
    argv, record = runs[command]
    assert record["version"] == crashrecon_version()
    for package in ("pymunk", "numpy", "scipy", "emcee", "dynesty"):  # the samplers too
        assert record["versions"][package] == metadata.version(package)
    assert record["versions"]["python"] == sys.version.split()[0]
    assert record["command_line"] == ["crashrecon", *argv]
    assert record["scenario"] == str(TWIN)
    assert record["scenario_sha256"] == hashlib.sha256(TWIN.read_bytes()).hexdigest()
    assert record["seed"] == (11 if command == "identify" else None)  # replay draws nothing


def test_replay_from_a_result_reproduces_its_rest_positions(runs):
    _, result = runs["identify"]
    _, replay = runs["replay"]
    assert replay["parameters"] == result["parameters"]  # read back losslessly from the JSON
    for side in ("A", "B"):
        for axis in ("x", "y"):
            assert abs(replay["rest"][side][axis] - result["rest"][side][axis]) <= 1e-9
        assert replay["rest"][side]["yaw_deg"] == pytest.approx(result["rest"][side]["yaw_deg"],
                                                                abs=1e-9)
    assert replay["cost"] == pytest.approx(result["cost"], abs=1e-12)
