"""crashrecon verify: re-run a record from its own scenario document, options and seed.

A calibration twin (DIR/twins/twin-NNNNN.json of ``crashrecon calibrate --out DIR``) is
re-made and re-run in this process from DIR/calibration.json's scenario document, options
and seed, and compared less its timings.

The record (result.json, posterior.json, replay.json) carries the scenario as it was
read (``scenario_document``) and the command that made it (``command_line``); the
command is run again in a new process on a copy of that document, in a temporary
folder, and the new record is compared with the old one, less what describes the run
rather than its answer (wall times, the worker count, the command line, the scenario's
path and hash, the ``reproducibility`` entry).  A posterior's draws.csv, when it lies
beside the record, must match byte for byte.  Prints ``identical`` (exit 0) or the first
difference (exit 1); for a posterior also whether the medians agree within their Monte
Carlo error.  Exit 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from crashrecon.tools.output import UsageError

NAME = "verify"
HELP = ("Re-run a record (result.json, posterior.json, replay.json, a calibration twin) from "
        "its own scenario document, options and seed; print 'identical' or the first "
        "difference.")

COMMAND_OF = {"result": "identify", "posterior": "posterior", "replay": "replay"}
# what describes the run, not its answer
RUN_KEYS = {"reproducibility", "command_line", "scenario", "scenario_sha256", "workers",
            "interrupted_by"}
# options that name files or folders of the first run, or only change how it shows
DROPPED = {"--out": 1, "--resume": 0, "--restart": 0, "--quiet": 0, "--workers": 1}
SE_FACTOR = 3.0  # medians "agree" within this many combined Monte Carlo standard errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("record", help="result.json, posterior.json, replay.json or a "
                        "calibration twin (DIR/twins/twin-NNNNN.json)")
    parser.add_argument("--workers", type=int, default=None, metavar="K",
                        help="workers of the re-run (default: the command's own default); "
                        "the answer does not depend on it")  # fmt: skip
    parser.add_argument("--keep", metavar="DIR", default=None,
                        help="write the re-run into DIR (default: a temporary folder)")


def read_record(path: Path) -> dict:
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsageError(f"{path}: cannot read ({exc.strerror})") from None
    except ValueError as exc:
        raise UsageError(f"{path}: not JSON ({exc})") from None
    if not isinstance(record, dict):
        raise UsageError(f"{path}: not a crashrecon record")
    kind = record.get("kind")
    if kind not in COMMAND_OF:
        raise UsageError(f"{path}: a record of kind {kind!r}; verify re-runs "
                         f"{', '.join(sorted(COMMAND_OF))} records")  # fmt: skip
    for key in ("command_line", "scenario_document"):
        if not record.get(key):
            raise UsageError(f"{path}: no {key} (a record of an older crashrecon?)")
    argv = record["command_line"]
    if (not isinstance(argv, list) or len(argv) < 2 or argv[0] != "crashrecon"
            or argv[1] != COMMAND_OF[kind]):  # fmt: skip
        raise UsageError(f"{path}: its command_line is not a crashrecon {COMMAND_OF[kind]} "
                         "command")
    if record.get("partial"):
        raise UsageError(f"{path}: a partial record (an interrupted run): nothing to compare")
    return record


def rerun_arguments(record: dict, scenario: Path, out: Path, workers: int | None) -> list[str]:
    """The record's command with the copied scenario, a new folder and no file inputs."""
    argv = list(record["command_line"][1:])
    kept: list[str] = []
    i = 0
    while i < len(argv):
        token = argv[i]
        name = token.split("=", 1)[0]
        if name in DROPPED or (record["kind"] == "replay" and name in ("--from", "--set")):
            takes = 1 if name in ("--from", "--set") else DROPPED.get(name, 0)
            i += 1 + (takes if "=" not in token else 0)
            continue
        if name == "--from":
            raise UsageError("the record was made --from another record: verify that one, "
                             "or re-run the command with it")
        kept.append(token)
        i += 1
    if record.get("scenario") in kept:
        kept[kept.index(record["scenario"])] = str(scenario)
    else:
        positional = next((j for j, t in enumerate(kept[1:], 1) if not t.startswith("-")), None)
        if positional is None:
            raise UsageError("cannot find the scenario in the record's command_line")
        kept[positional] = str(scenario)
    if record["kind"] == "replay":  # the parameters of the record itself, losslessly
        for name, value in record["parameters"].items():
            kept += ["--set", f"{name}={value!r}"]
    if workers is not None:
        kept += ["--workers", str(workers)]
    quiet = ["--quiet"] if record["kind"] != "replay" else []  # replay has no progress bar
    return [*kept, "--out", str(out), *quiet]


def answer(value: Any, also: set[str] = frozenset()) -> Any:
    """The record less what describes the run (wall times, workers, paths, environment),
    and less the keys ``also`` names."""
    if isinstance(value, dict):
        return {key: answer(item, also) for key, item in value.items()
                if key not in RUN_KEYS and key not in also and not key.startswith("wall")}
    if isinstance(value, list):
        return [answer(item, also) for item in value]
    return value


def first_difference(old: Any, new: Any, path: str = "") -> str | None:
    """Where two JSON values first differ ("parameters.V_A.median: 13.26 -> 13.27")."""
    if isinstance(old, dict) and isinstance(new, dict):
        for key in [*old, *(k for k in new if k not in old)]:
            where = f"{path}.{key}" if path else str(key)
            if key not in new:
                return f"{where}: only in the record"
            if key not in old:
                return f"{where}: only in the re-run"
            found = first_difference(old[key], new[key], where)
            if found:
                return found
        return None
    if isinstance(old, list) and isinstance(new, list):
        for i, (a, b) in enumerate(zip(old, new, strict=False)):
            found = first_difference(a, b, f"{path}[{i}]")
            if found:
                return found
        if len(old) != len(new):
            return f"{path}: {len(old)} items in the record, {len(new)} in the re-run"
        return None
    if old != new or type(old) is not type(new) and not (
            isinstance(old, int | float) and isinstance(new, int | float)):  # fmt: skip
        return f"{path}: {old!r} in the record, {new!r} in the re-run"
    return None


def draws_difference(old: Path, new: Path) -> str | None:
    if not old.is_file():
        return None
    if not new.is_file():
        return "draws.csv: not written by the re-run"
    a, b = old.read_bytes(), new.read_bytes()
    if a == b:
        return None
    for number, (x, y) in enumerate(zip(a.splitlines(), b.splitlines(), strict=False), 1):
        if x != y:
            return f"draws.csv line {number}: {x.decode()[:80]!r} -> {y.decode()[:80]!r}"
    lines_a, lines_b = a.count(b"\n"), b.count(b"\n")
    return f"draws.csv: {lines_a} lines in the record's, {lines_b} in the re-run's"


def medians_within_error(old: dict, new: dict) -> tuple[bool, list[str]]:
    """Whether each free parameter's medians agree within SE_FACTOR combined se."""
    outside = []
    for name, p in old.get("parameters", {}).items():
        q = new.get("parameters", {}).get(name, {})
        se_a, se_b = p.get("mc_se_median"), q.get("mc_se_median")
        if se_a is None or se_b is None or p.get("median") is None or q.get("median") is None:
            continue
        gap, se = abs(p["median"] - q["median"]), math.hypot(se_a, se_b)
        if gap > SE_FACTOR * se:
            outside.append(f"{name} {p['median']:.6g} -> {q['median']:.6g} "
                           f"({gap / se:.1f} combined se)")  # fmt: skip
    return not outside, outside


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsageError(f"{path}: cannot read ({exc.strerror})") from None
    except ValueError as exc:
        raise UsageError(f"{path}: not JSON ({exc})") from None


def is_twin(path: Path) -> bool:
    return path.parent.name == "twins" and path.name.startswith("twin-")


def verify_twin(path: Path) -> int:
    """Re-make twin ``i`` from its calibration's scenario, options and seed; compare."""
    import dataclasses

    import yaml
    from crashrecon.identify.checks.calibration import run_twin
    from crashrecon.identify.posterior.options import (
        EmceeOptions,
        ImportanceOptions,
        NestedOptions,
    )
    from crashrecon.identify.search.driver import IdentifyOptions
    from crashrecon.sim.scenario import ScenarioError, parse_scenario

    twin = read_json(path)
    if not isinstance(twin, dict) or not isinstance(twin.get("index"), int):
        raise UsageError(f"{path}: not a calibration twin (no index)")
    folder = path.parent.parent
    calibration = read_json(folder / "calibration.json")
    if not isinstance(calibration, dict) or calibration.get("kind") != "calibration" or not (
            calibration.get("scenario_document") and calibration.get("options")):  # fmt: skip
        raise UsageError(f"{folder / 'calibration.json'}: not a calibration record with its "
                         "scenario_document and options")
    options = calibration["options"]
    posterior = dict(options["posterior"])
    kind = {"dynesty": NestedOptions, "importance": ImportanceOptions}.get(
        posterior.get("sampler"), EmceeOptions)
    fields = {f.name for f in dataclasses.fields(kind)}
    try:
        sampler = kind(**{k: v for k, v in posterior.items() if k in fields})
        identify = IdentifyOptions(**options["identify"])
        text = yaml.safe_dump(calibration["scenario_document"], sort_keys=False,
                              allow_unicode=True)  # fmt: skip
        scenario = parse_scenario(text, source=str(folder / "calibration.json"))
    except (TypeError, KeyError) as exc:
        raise UsageError(f"{folder / 'calibration.json'}: its options cannot be read "
                         f"({exc})") from None
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None
    print(f"re-running twin {twin['index']} of {folder} in this process", file=sys.stderr)
    new = run_twin(scenario, twin["index"], int(options["seed"]), sampler, identify)
    difference = first_difference(answer(twin, {"timings"}), answer(new, {"timings"}))
    print("identical" if difference is None else f"differs: {difference}")
    return 0 if difference is None else 1


def run(args: argparse.Namespace) -> int:
    path = Path(args.record)
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: at least 1")
    if is_twin(path):
        return verify_twin(path)  # one process: a twin runs on one worker, as calibrate's do
    record = read_record(path)
    import yaml

    with tempfile.TemporaryDirectory(prefix="crashrecon-verify-") as scratch:
        folder = Path(args.keep) if args.keep else Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        scenario = folder / "scenario.yaml"
        scenario.write_text(yaml.safe_dump(record["scenario_document"], sort_keys=False,
                                           allow_unicode=True), encoding="utf-8")  # fmt: skip
        out = folder / "rerun"
        argv = rerun_arguments(record, scenario, out, args.workers)
        print("re-running: crashrecon " + " ".join(argv), file=sys.stderr)
        done = subprocess.run([sys.executable, "-m", "crashrecon.tools.cli", *argv],
                              env=os.environ.copy(), capture_output=True, text=True)  # fmt: skip
        name = {"result": "result.json", "posterior": "posterior.json",
                "replay": "replay.json"}[record["kind"]]  # fmt: skip
        if not (out / name).is_file():
            sys.stderr.write(done.stderr)
            raise UsageError(f"the re-run wrote no {name} (exit {done.returncode})")
        new = json.loads((out / name).read_text(encoding="utf-8"))
        difference = first_difference(answer(record), answer(new))
        if difference is None and record["kind"] == "posterior":
            difference = draws_difference(path.parent / "draws.csv", out / "draws.csv")
    if difference is None:
        print("identical")
        return 0
    print(f"differs: {difference}")
    if record["kind"] == "posterior":
        agree, outside = medians_within_error(record, new)
        print("the medians agree within their Monte Carlo error "
              f"({SE_FACTOR:g} combined se)" if agree else
              "the medians differ by more than their Monte Carlo error: " + "; ".join(outside))
    return 1
