"""Output folders (issue 15, item 1): checked before any work, locked while a command runs.

The two defects of the issue: ``--out`` naming an existing file ended in a
NotADirectoryError traceback; a second ``identify`` on the folder of a running one
was told the folder "holds the checkpoint of an interrupted run; add --resume".
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from crashrecon.tools import outdir
from crashrecon.tools.cli import main
from crashrecon.tools.outdir import LOCK_NAME, claim_output_folder
from crashrecon.tools.output import UsageError

ROOT = Path(__file__).resolve().parent.parent
TWIN = ROOT / "tests" / "data" / "twin.yaml"
QUICK = ["--samples", "16", "--starts", "1", "--max-evaluations", "5", "--workers", "1",
         "--quiet"]


def identify_argv(out: Path, *extra: str) -> list[str]:
    return ["identify", str(TWIN), *QUICK, "--out", str(out), *extra]


# ---- bad folders ----------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["identify", "replay", "sensitivity"])
def test_out_naming_a_file_is_a_usage_error(tmp_path, capsys, command):
    target = tmp_path / "SOMEFILE"
    target.write_text("keep me\n")
    argv = {"identify": identify_argv(target),
            "replay": ["replay", str(TWIN), "--out", str(target)],
            "sensitivity": ["sensitivity", str(TWIN), "--param", "cg_x", "--vehicle", "A",
                            "--values", "10", *QUICK, "--out", str(target)]}[command]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == (f"error: --out {target}: is a file, not a folder; give a folder (it is "
                   "created if missing)\n")
    assert target.read_text() == "keep me\n"  # untouched


def test_out_naming_a_file_exits_2_without_traceback_in_a_real_process(tmp_path):
    target = tmp_path / "SOMEFILE"
    target.write_text("")
    done = subprocess.run([sys.executable, "-m", "crashrecon.tools.cli",
                           *identify_argv(target)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and f"--out {target}: is a file" in done.stderr


def test_out_under_a_file_is_a_usage_error(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    target = tmp_path / "file" / "deeper" / "run"
    assert main(["replay", str(TWIN), "--out", str(target)]) == 2
    assert capsys.readouterr().err == (f"error: --out {target}: {tmp_path / 'file'} is a file, "
                                       "so no folder can be made under it\n")


def test_unwritable_folder_is_a_usage_error(tmp_path, monkeypatch):
    """os.access stands in for the permission (the suite may run as root, who writes anywhere)."""
    target = tmp_path / "ro"
    target.mkdir()
    monkeypatch.setattr(outdir.os, "access", lambda path, mode: False)
    with pytest.raises(UsageError, match=r"^--out .*ro: the folder is not writable$"):
        with claim_output_folder(target, "replay"):
            pass


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_read_only_parent_is_a_usage_error(tmp_path):
    parent = tmp_path / "ro"
    parent.mkdir()
    parent.chmod(0o500)
    try:
        with pytest.raises(UsageError, match="cannot create the folder: Permission denied"):
            with claim_output_folder(parent / "run", "replay"):
                pass
    finally:
        parent.chmod(0o700)


def test_missing_folders_are_created_and_removed_again_when_left_empty(tmp_path, capsys):
    target = tmp_path / "new" / "deeper" / "run"
    # refused after the claim: --resume without a checkpoint
    assert main(identify_argv(target, "--resume")) == 2
    assert "--resume found no checkpoint" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()  # nothing left behind, not even empty folders


# ---- the lock -------------------------------------------------------------------------------


def test_lock_is_held_while_the_block_runs_and_gone_after(tmp_path):
    with claim_output_folder(tmp_path / "run", "replay") as folder:
        record = json.loads((folder / LOCK_NAME).read_text())
        assert record["pid"] == os.getpid() and record["command"] == "replay"
        assert "T" in record["started"]
        with pytest.raises(UsageError, match=rf"in use by process {os.getpid()} \(crashrecon "
                           r"replay\) since "):
            with claim_output_folder(folder, "identify"):
                pass
    assert not (tmp_path / "run" / LOCK_NAME).exists()
    with claim_output_folder(tmp_path / "run", "identify"):  # free again
        pass


def test_lock_is_released_when_the_command_fails(tmp_path):
    with pytest.raises(RuntimeError):
        with claim_output_folder(tmp_path, "identify"):
            raise RuntimeError("boom")
    assert not (tmp_path / LOCK_NAME).exists()


HOLDER = textwrap.dedent("""
    import sys, time
    from crashrecon.tools.outdir import claim_output_folder
    with claim_output_folder(sys.argv[1], "identify"):
        print("held", flush=True)
        time.sleep(60)
""")


def test_second_command_on_a_folder_in_use_is_refused_with_its_holder(tmp_path, capsys):
    """The issue's second defect: not "an interrupted run; add --resume" but "in use"."""
    out = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], cwd=ROOT,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        # a checkpoint in the folder, as a running identify has one
        (out / "checkpoint").mkdir()
        (out / "checkpoint" / "manifest.json").write_text("{}")
        assert main(identify_argv(out)) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {out}: in use by process {holder.pid} (crashrecon "
                              "identify) since ")
        assert "interrupted" not in err and "--resume" not in err
        assert main(identify_argv(out, "--resume")) == 2  # --resume must not join it either
        assert f"in use by process {holder.pid}" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()
    # SIGKILL left its lock file behind: stale, reported and taken over
    assert (out / LOCK_NAME).exists()
    assert main(identify_argv(out, "--restart")) == 0
    err = capsys.readouterr().err
    assert f"warning: {out}: taking over a stale lock: process {holder.pid} (crashrecon " \
        "identify) since " in err
    assert "which is no longer running" in err
    assert not (out / LOCK_NAME).exists() and (out / "result.json").exists()


def test_a_running_identify_refuses_a_second_one(tmp_path, capsys):
    """A real identify process, and a second identify (here in-process) naming its id."""
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "crashrecon.tools.cli",
            "identify", str(TWIN), "--samples", "1024",
            "--starts", "2", "--max-evaluations", "200", "--workers", "1", "--quiet",
            "--out", str(out)]
    first = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "checkpoint" / "manifest.json").exists():
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.01)
        assert main(argv[3:]) == 2
        assert first.poll() is None, "the first run ended too early for the test"
        err = capsys.readouterr().err
        assert f"in use by process {first.pid} (crashrecon identify) since " in err
    finally:
        first.terminate()
        first.communicate(timeout=60)
    assert first.returncode == 130  # stopped cleanly by SIGTERM, with a partial result
    assert json.loads((out / "result.json").read_text())["partial"] is True
    assert not (out / LOCK_NAME).exists()


def test_garbled_lock_file_without_holder_is_taken_over_quietly(tmp_path, capsys):
    (tmp_path / LOCK_NAME).write_bytes(b"\x00not json")
    with claim_output_folder(tmp_path, "replay"):
        pass
    assert "stale" not in capsys.readouterr().err
