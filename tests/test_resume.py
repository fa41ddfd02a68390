"""No lost work (issue 6, item 4): interrupt an identification, resume it, get the same result.

Each run is a real ``crashrecon identify`` process on tests/data/twin.yaml,
1024 Sobol' samples (four checkpointed chunks of 256) and two Nelder-Mead
starts; the signal is sent once a chunk's checkpoint file has appeared, so
the run is stopped in the sampling stage or in the refinement, as chosen.
The resumed result must equal the uninterrupted one in every field except
the wall time, the command line and the worker count.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from crashrecon.tools import output
from crashrecon.tools.cli import main

ROOT = Path(__file__).resolve().parent.parent
TWIN = ROOT / "tests" / "data" / "twin.yaml"
OPTIONS = ["--samples", "1024", "--starts", "2", "--max-evaluations", "200", "--seed", "3",
           "--quiet"]
PROVENANCE = ("version", "versions", "command_line", "scenario", "scenario_sha256", "seed")


def command(out: Path, *extra: str, workers: int = 1) -> list[str]:
    return [sys.executable, "-m", "crashrecon.tools.cli",
            "identify", str(TWIN), *OPTIONS, "--workers",
            str(workers), "--out", str(out), *extra]


def comparable(record: dict) -> dict:
    """The record without what may differ between equal runs: timing, command line, workers."""
    record = copy.deepcopy(record)
    for key in ("command_line", "interrupted_by"):
        record.pop(key)
    record["stats"].pop("wall_s")
    record["options"].pop("workers")
    return record


def read(out: Path) -> dict:
    return json.loads((out / "result.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("uninterrupted")
    done = subprocess.run(command(out), cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert not (out / "checkpoint").exists()  # a finished run leaves no checkpoint behind
    record = read(out)
    assert record["partial"] is False and record["interrupted_by"] is None
    return record


def interrupt(out: Path, sig: signal.Signals, after: str, workers: int) -> tuple[int, str]:
    """Start a run, wait for the checkpoint file ``after``, send ``sig``: exit code, stderr."""
    process = subprocess.Popen(command(out, workers=workers), cwd=ROOT, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    marker = out / "checkpoint" / after
    deadline = time.monotonic() + 60
    while not marker.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, f"{marker} never appeared"
        time.sleep(0.01)
    process.send_signal(sig)
    try:
        _, stderr = process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()  # a hang is a failure, but leaves no process behind
        process.communicate()
        raise
    return process.returncode, stderr


def assert_valid_partial(record: dict, sig: signal.Signals) -> None:
    assert record["partial"] is True and record["interrupted_by"] == sig.name
    assert all(isinstance(record["parameters"][k], float) for k in record["parameters"])
    assert {"A", "B"} <= set(record["rest"]) and isinstance(record["cost"], float)
    assert all(key in record for key in PROVENANCE)


@pytest.mark.parametrize(
    "sig, after, workers",
    [
        (signal.SIGINT, "sampling-0000.npz", 1),  # stopped in the sampling stage
        (signal.SIGINT, "sampling-0003.npz", 1),  # sampled: stopped in the lockstep refinement
        (signal.SIGINT, "sampling-0001.npz", 2),  # the sampling pool, tasks in flight
        (signal.SIGTERM, "sampling-0003.npz", 2),  # sampled: the refinement on two kernel threads
    ],
    ids=["sigint-sampling", "sigint-refinement", "sigint-workers", "sigterm-workers"],
)
def test_interrupted_run_resumes_to_the_uninterrupted_result(tmp_path, uninterrupted, sig, after,
                                                             workers):
    out = tmp_path / "run"
    code, stderr = interrupt(out, sig, after, workers)
    assert code == 130, stderr
    assert "Traceback" not in stderr
    partial = read(out)  # valid JSON, written atomically
    assert_valid_partial(partial, sig)
    assert (out / "checkpoint" / "manifest.json").exists()

    done = subprocess.run(command(out, "--resume", workers=workers), cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    final = read(out)
    assert final["partial"] is False and final["interrupted_by"] is None
    assert comparable(final) == comparable(uninterrupted)
    assert not (out / "checkpoint").exists()


def test_resume_refuses_other_inputs_and_keeps_the_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    code, stderr = interrupt(out, signal.SIGINT, "sampling-0000.npz", 1)
    assert code == 130, stderr
    saved = sorted(p.name for p in (out / "checkpoint").iterdir())
    argv = ["identify", str(TWIN), *OPTIONS, "--out", str(out), "--resume"]
    other_seed = [a if a != "3" else "4" for a in argv]
    assert main(other_seed) == 2
    assert "the checkpoint here came from other inputs" in capsys.readouterr().err
    assert sorted(p.name for p in (out / "checkpoint").iterdir()) == saved  # nothing lost


def test_resume_without_a_checkpoint_is_a_usage_error(tmp_path, capsys):
    argv = ["identify", str(TWIN), *OPTIONS, "--out", str(tmp_path / "none"), "--resume"]
    assert main(argv) == 2
    assert capsys.readouterr().err == (f"error: {tmp_path / 'none'}: --resume found no "
                                       "checkpoint to resume from\n")


# ---- atomic writes -------------------------------------------------------------------------


def test_interrupted_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "record.json"  # not a command's output: no schema to meet
    output.write_json(path, {"cost": 1.0})

    def interrupted_rename(src, dst):
        raise KeyboardInterrupt  # Ctrl-C between writing and renaming

    monkeypatch.setattr(output.os, "replace", interrupted_rename)
    with pytest.raises(KeyboardInterrupt):
        output.write_json(path, {"cost": 2.0})
    assert json.loads(path.read_text()) == {"cost": 1.0}
    assert [p.name for p in tmp_path.iterdir()] == ["record.json"]


def test_written_files_get_the_usual_permissions(tmp_path):
    previous = os.umask(0o027)
    try:
        output.write_atomic(tmp_path / "a.json", b"{}\n")
    finally:
        os.umask(previous)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o640  # not mkstemp's 0o600


def test_json_output_has_no_nan_or_infinity(tmp_path):
    output.write_json(tmp_path / "r.json", {"a": float("nan"), "b": [float("inf"), 1.5]})
    assert json.loads((tmp_path / "r.json").read_text()) == {"a": None, "b": [None, 1.5]}
