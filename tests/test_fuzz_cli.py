"""Fuzzing every sub-command's command line, and the result files given to ``--from``.

Issue 15, item 3.  The sub-commands and their options are discovered from the
argument parser (``tools.cli.COMMANDS``), so a command added later is fuzzed without
a change here: each option gets values of its kind (its choices, its type, and by its
name: ``--out`` folders, ``--from`` result files, scenario files for a ``scenario``
positional, result files for a positional named like one), some valid and many not,
plus unknown options and stray words.

Every argument vector must end with exit code 0 or 1 (accepted: 1 is identify's "no
physically consistent sample") or 2 with an ``error:`` message; never an exception out
of ``main``, never a traceback.  Whatever the ending: no temporary file, no lock file
left in the output folder, every JSON output whole and valid against its schema; a
refused command leaves no output behind.

Pictures are not rendered here (``Figure.savefig`` writes a stub PNG through the same
atomic path): drawing costs most of a run and is tested by test_plot_snapshot.  Work
sizes stay small (at most 32 samples, 2 starts, 5 evaluations per start), as the fuzz
looks for wrong endings, not slow ones.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import math
import os
from pathlib import Path

import pytest
import yaml
from crashrecon.tools.cli import COMMANDS, build_parser, main
from crashrecon.tools.outdir import LOCK_NAME, claim_output_folder
from fuzzing import form, fuzz_settings, outcome, tally
from hypothesis import given
from hypothesis import strategies as st
from schemas import OUTPUT_NAMES, assert_valid_output
from test_fuzz import mutated_documents, node_paths, parent_of, values

pytestmark = pytest.mark.fuzz

ROOT = Path(__file__).resolve().parent.parent
TWIN = ROOT / "tests" / "data" / "twin.yaml"


# ---- the commands, from the parser ------------------------------------------------------------


# Commands whose fuzzed argument vectors would run for minutes at their default work sizes
# (a whole posterior, a calibration, a re-simulated report): not fuzzed here until their
# work-size options get small examples (ARGV_EXAMPLES); their bad-option and bad-file
# messages are tested in their own test files.
NOT_FUZZED = {"posterior", "calibrate", "report", "animate", "compare"}


def sub_parsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {name: p for name, p in sub.choices.items() if name in COMMANDS
            and name not in NOT_FUZZED}


PARSERS = sub_parsers()


def actions(name: str) -> list[argparse.Action]:
    return [a for a in PARSERS[name]._actions if not isinstance(a, argparse._HelpAction)]


def takes_result_file(action: argparse.Action) -> bool:
    words = f"{action.dest} {action.metavar or ''}".lower()
    return "--from" in action.option_strings or (not action.option_strings
                                                 and ("result" in words or "json" in words))


RESULT_COMMANDS = sorted(n for n in PARSERS if any(takes_result_file(a) for a in actions(n)))


def test_discovery_finds_every_command_and_the_result_readers():
    assert set(PARSERS) == {n for n in COMMANDS if (ROOT / "tools" / "commands" /
                                                    f"{n}.py").exists()} - NOT_FUZZED
    assert {"replay", "sensitivity"} <= set(RESULT_COMMANDS)


# ---- the inputs -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    """Input files shared by every example: scenarios and result files (none is an output)."""
    folder = tmp_path_factory.mktemp("fuzz-inputs")
    cheap = yaml.safe_load(TWIN.read_text(encoding="utf-8"))
    cheap["settings"] = {"dt_s": 0.005, "max_time_s": 5.0}  # [s] short run-outs: a fast fuzz
    paths = {"scenario": folder / "fuzz-cheap.yaml", "empty": folder / "fuzz-empty.yaml",
             "binary": folder / "fuzz-binary.yaml", "folder": folder,
             "missing": folder / "fuzz-missing.yaml"}
    paths["scenario"].write_text(yaml.safe_dump(cheap), encoding="utf-8")
    paths["empty"].write_text("")
    paths["binary"].write_bytes(b"\xff\xfe\x00junk")
    out = folder / "base"
    with silenced():
        assert main(["identify", str(paths["scenario"]), "--samples", "16", "--starts", "1",
                     "--max-evaluations", "5", "--workers", "1", "--quiet", "--out",
                     str(out / "identify")]) == 0
        assert main(["replay", str(paths["scenario"]), "--engine", "batch", "--out",
                     str(out / "replay")]) == 0
    paths["result"] = out / "identify" / "result.json"
    paths["replay"] = out / "replay" / "replay.json"
    return paths


@contextlib.contextmanager
def silenced():
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        yield


@pytest.fixture(scope="module", autouse=True)
def no_rendering():
    """Pictures as a stub PNG (see the module docstring)."""
    from matplotlib.figure import Figure

    def stub(self, target, **kwargs):
        target.write(b"\x89PNG\r\n\x1a\n(stub)")

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Figure, "savefig", stub)
        yield


JSON_TEXTS = ["", "null", "[]", "{}", "42", '"text"', "{", '{"parameters": ', "[" * 50_000,
              '{"parameters": {"V_A": ' + "1" * 5000 + "}}", '{"a": NaN}', "\ufeff{}",
              '{"parameters": {"V_A": Infinity}}', '{"schema": 7}', '{"schema": "crashrecon"}',
              '{"kind": "posterior", "schema": "crashrecon/posterior/1",'
              ' "parameters": {}}']
SCHEMA_TAGS = ["crashrecon/result/1", "crashrecon/result/2", "crashrecon/replay/1",
               "crashrecon/posterior/1", "crashrecon/calibration/1", "crashrecon/x/y", "", None,
               7, ["crashrecon/result/1"]]


@st.composite
def result_texts(draw, base: dict) -> bytes:
    """A result file: a real one mutated as data or as text, or a hostile text."""
    how = draw(st.sampled_from(["tree", "tree", "tree", "schema", "text", "hostile", "bytes"]))
    form(f"result file ({how})")
    if how == "hostile":
        return draw(st.sampled_from(JSON_TEXTS)).encode()
    record = copy.deepcopy(base)
    if how == "schema":
        record["schema"] = draw(st.sampled_from(SCHEMA_TAGS))
    elif how == "tree":
        for _ in range(draw(st.integers(min_value=1, max_value=3))):
            paths = [p for p in node_paths(record) if p[0] != "scenario_document"]
            path = draw(st.sampled_from(paths))
            parent, last = parent_of(record, path), path[-1]
            change = draw(st.sampled_from(["drop", "replace", "nan"]))
            if change == "drop":
                del parent[last]
            elif change == "replace":
                parent[last] = draw(values)
            else:
                parent[last] = draw(st.sampled_from([math.nan, math.inf, -math.inf, 1e308,
                                                     -0.0, 10**400]))
    text = json.dumps(record, allow_nan=True, default=str)
    if how == "text":
        at = draw(st.integers(min_value=0, max_value=len(text)))
        text = text[:at] + draw(st.text(max_size=5)) + text[at + draw(st.integers(0, 20)):]
    raw = text.encode()
    if how == "bytes":
        at = draw(st.integers(min_value=0, max_value=len(raw)))
        raw = raw[:at] + draw(st.binary(min_size=1, max_size=4)) + raw[at:]
    return raw


INVALID_INTS = ["0", "-1", "-16", "3", "x", "1.5", "", "1e3", "9" * 25, "nan", "0x10", " 2"]
SMALL_INTS = {"samples": ["16", "32", "2"], "starts": ["1", "0", "2"], "seed": ["0", "7", "12345"],
              "max_evaluations": ["5", "1"], "workers": ["1", "1", "1", "2"]}
FLOATS = ["1000", "1.5", "0", "-5", "nan", "inf", "-inf", "1e308", "x", "", " 12 ", "1e-300"]
WORDS = ["--", "-", "--bogus", "-x", "extra", "--out", "--help", "--version", "é", "--=", "-1"]
SET_VALUES = ["V_A=12", "V_A=1e3", "V_A=nan", "V_A=", "V_A", "=3", "speed=3", "e=0.2", "a_deg=-5",
              "omega_B=1e308", "lambda=-1", "f_A=inf", " V_B = 7 "]
VALUE_LISTS = ["10", "-50,-30,10", "10,,20", "x", "", "1e9", "nan", "-500", "0", "5" * 40,
               "10,10", "+10, -10"]


def option_values(draw, action: argparse.Action, files: dict[str, str]) -> list[str]:
    """Tokens for one option (without its flag), of the option's kind."""
    dest = action.dest
    if action.choices:
        pool = [str(c) for c in action.choices]
        return [draw(st.sampled_from(pool) if draw(st.integers(0, 4)) else st.sampled_from(
            ["", "bogus", pool[0].upper(), pool[0] + " "]))]
    if takes_result_file(action):
        return [files["result"]]
    if dest == "out":
        return [files["out"]]
    if action.type is int:
        good = SMALL_INTS.get(dest, ["1", "2", "4", "8", "16"])
        return [draw(st.sampled_from(good) if draw(st.booleans()) else st.sampled_from(
            INVALID_INTS))]
    if action.type is float:
        return [draw(st.sampled_from(FLOATS))]
    if dest == "assignments":
        return [draw(st.sampled_from(SET_VALUES))]
    if dest == "values":
        return [draw(st.sampled_from(VALUE_LISTS))]
    if action.metavar and "|" in str(action.metavar):
        pool = str(action.metavar).split("|")
        return [draw(st.sampled_from([*pool, *pool, "", "bogus", pool[0].upper()]))]
    return [draw(st.sampled_from(["1", "x", "", "scenario", files["scenario"]]))]


def positional_values(draw, action: argparse.Action, files: dict[str, str]) -> list[str]:
    if takes_result_file(action):
        return [files["result"]]
    count = 1
    if action.nargs in ("+", "*"):
        count = draw(st.integers(min_value=0 if action.nargs == "*" else 1, max_value=3))
    return [files[draw(st.sampled_from(["scenario", "scenario", "scenario", "empty", "binary",
                                        "missing", "folder", "mutated"]))]
            for _ in range(count)]


@st.composite
def argument_vectors(draw, name: str, files: dict[str, str]) -> list[str]:
    """One command line of ``name``: its positionals and a random subset of its options.

    Work sizes first: every integer option of a large or open default gets a small value
    (a fuzzed value drawn later overrides it), so no example runs a full-size search.
    """
    argv = [name]
    for action in actions(name):
        if (action.option_strings and action.type is int
                and (action.default is None or action.default > 16 or action.dest == "workers")):
            argv += [action.option_strings[0], SMALL_INTS.get(action.dest, ["4"])[0]]
    optional = [a for a in actions(name) if a.option_strings]
    for action in actions(name):
        if action.option_strings:
            continue
        if draw(st.integers(0, 9)):  # a missing positional now and then
            argv += positional_values(draw, action, files)
    chosen = draw(st.lists(st.sampled_from(optional), max_size=6)) if optional else []
    for action in [a for a in optional if a.required] + chosen:
        if action.required and draw(st.integers(0, 12)) == 0:
            continue  # a required option left out
        flag = draw(st.sampled_from(action.option_strings))
        if action.nargs == 0:
            argv.append(flag)
        else:
            argv += [flag, *option_values(draw, action, files)]
    if draw(st.integers(0, 5)) == 0:
        at = draw(st.integers(min_value=1, max_value=len(argv)))
        argv.insert(at, draw(st.sampled_from(WORDS)))
    return argv


# ---- the output folders -----------------------------------------------------------------------

OUT_KINDS = ["fresh", "fresh", "fresh", "nested", "existing", "file", "under file", "stale lock",
             "held"]


def prepare_out(kind: str, folder: Path) -> Path:
    """An --out of the given kind inside ``folder``."""
    out = folder / "out"
    if kind == "nested":
        out = folder / "a" / "b" / "out"
    elif kind == "existing":
        out.mkdir()
    elif kind == "file":
        out.write_text("a file\n")
    elif kind == "under file":
        (folder / "f").write_text("")
        out = folder / "f" / "out"
    elif kind == "stale lock":
        out.mkdir()
        (out / LOCK_NAME).write_text('{"pid": 999999999, "command": "identify", '
                                     '"started": "2020-01-01T00:00:00+0000"}\n')
    return out


def files_of(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """Exit code, stdout, stderr of ``main``; an exception escaping it fails the test."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: exit 2 with usage and "error:", 0 for --help
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


def assert_clean_ending(argv: list[str], code: int, stdout: str, stderr: str, folder: Path,
                        before: dict[str, bytes]) -> None:
    shown = f"crashrecon {' '.join(argv)}\n{stderr[-2000:]}"
    assert "Traceback" not in stdout + stderr, shown
    assert code in (0, 1, 2), shown
    if code == 2:
        assert "error" in stdout + stderr, shown  # check lists its problems on stdout
    after = files_of(folder)
    for name in after:
        leaf = Path(name).name
        if leaf.startswith("fuzz-"):
            continue  # an input of this example
        assert not (leaf.startswith(".") and leaf.endswith(".tmp")), f"{name} left: {shown}"
        assert leaf != LOCK_NAME or before.get(name) == after[name], f"lock left: {shown}"
        if name.endswith(".json") and "checkpoint" not in name:
            json.loads(after[name])  # whole
        if leaf in OUTPUT_NAMES:
            assert_valid_output(folder / name)
    if code == 2:
        new = {n for n in after if before.get(n) != after[n] and Path(n).name != LOCK_NAME}
        assert not new, f"a refused command wrote {sorted(new)}: {shown}"
    if code == 0 and "--json" in argv and "--help" not in argv and "--version" not in argv:
        json.loads(stdout)


# (ci, long) examples per command; a command not listed (a new one) gets (15, 200)
ARGV_EXAMPLES = {"check": (25, 300), "massprops": (25, 300), "momentum": (25, 300),
                 "replay": (20, 250), "identify": (10, 120), "sensitivity": (10, 120)}
RESULT_EXAMPLES = {"replay": (25, 250), "sensitivity": (15, 150)}


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_every_command_line_is_accepted_or_refused_cleanly(name, inputs, tmp_path_factory):
    base = json.loads(inputs["result"].read_text(encoding="utf-8"))

    @fuzz_settings(*ARGV_EXAMPLES.get(name, (15, 200)))
    @given(st.data(), st.sampled_from(OUT_KINDS))
    def check(data, out_kind):
        folder = tmp_path_factory.mktemp(f"argv-{name}")
        result = folder / "fuzz-result.json"
        result.write_bytes(data.draw(result_texts(base)))
        mutated = folder / "fuzz-mutated.yaml"
        mutated.write_text(yaml.safe_dump(data.draw(mutated_documents())[1]), encoding="utf-8")
        out = prepare_out(out_kind, folder)
        files = {k: str(v) for k, v in inputs.items()}
        files.update({"result": str(result), "mutated": str(mutated), "out": str(out)})
        argv = data.draw(argument_vectors(name, files))
        tally(f"argv {name}")
        before = files_of(folder)
        held = out_kind == "held"
        with claim_output_folder(out, "fuzz") if held else contextlib.nullcontext():
            with contextlib.chdir(folder):  # default output folders (out/...) land here
                code, stdout, stderr = run_cli(argv)
        outcome(f"argv {name}", code)
        assert_clean_ending(argv, code, stdout, stderr, folder, before)

    check()


@pytest.mark.parametrize("name", RESULT_COMMANDS)
def test_every_result_file_is_read_or_refused_cleanly(name, inputs, tmp_path_factory):
    """Result files alone: the rest of the command line is a good one."""
    base = json.loads(inputs["result"].read_text(encoding="utf-8"))
    replay = json.loads(inputs["replay"].read_text(encoding="utf-8"))
    scenario = str(inputs["scenario"])
    good = {"replay": [scenario, "--engine", "batch"],
            "sensitivity": [scenario, "--param", "cg_x", "--vehicle", "A", "--values", "10",
                            "--engine", "batch", "--quiet"]}

    @fuzz_settings(*RESULT_EXAMPLES.get(name, (15, 150)))
    @given(st.data())
    def check(data):
        folder = tmp_path_factory.mktemp(f"from-{name}")
        result = folder / "fuzz-result.json"
        result.write_bytes(data.draw(result_texts(data.draw(st.sampled_from([base, replay])))))
        tally(f"result file to {name}")
        positional = [a for a in actions(name) if not a.option_strings and takes_result_file(a)]
        argv = [name, *good.get(name, [scenario])]
        argv += [str(result)] if positional else ["--from", str(result)]
        argv += ["--out", str(folder / "out")]
        before = files_of(folder)
        code, stdout, stderr = run_cli(argv)
        outcome(f"result file to {name}", code)
        assert_clean_ending(argv, code, stdout, stderr, folder, before)

    check()


def test_results_of_the_fuzz_inputs_validate(inputs):
    for key in ("result", "replay"):
        assert_valid_output(inputs[key])
    assert os.path.exists(inputs["scenario"])


# ---- what the fuzz found, kept as plain regression tests ---------------------------------------

FOUND = [
    (["massprops", "--mass", "1000", "--length", "1e300", "--width", "2"], "too large"),
    (["massprops", "--mass", "1e300", "--length", "1e10", "--width", "2", "--json"], "too large"),
]


@pytest.mark.parametrize("argv, message", FOUND, ids=lambda v: " ".join(v) if isinstance(v, list)
                         else None)
def test_found_by_the_fuzz(argv, message):
    code, stdout, stderr = run_cli(argv)
    assert code == 2 and message in stderr and "Traceback" not in stderr


@pytest.mark.parametrize("text", ["[" * 50_000, '{"parameters": {"V_A": ' + "1" * 5000 + "}}"],
                         ids=["deep", "huge-int"])
def test_found_by_the_fuzz_result_files(tmp_path, text):
    """Deep nesting (RecursionError) and a 5000-digit integer (ValueError) once escaped."""
    given = tmp_path / "input-result.json"
    given.write_text(text)
    code, stdout, stderr = run_cli(["replay", str(TWIN), "--from", str(given), "--out",
                                    str(tmp_path / "out")])
    assert code == 2 and stderr.startswith(f"error: {given}: not a usable JSON result file")
    assert not (tmp_path / "out").exists()
