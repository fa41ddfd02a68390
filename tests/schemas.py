"""Validation against docs/schema/ (JSON Schema, draft 2020-12), for the tests.

* ``assert_valid_output(path_or_record)``: a JSON output must name its schema
  (``"kind"`` and ``"schema": "crashrecon/<kind>/<version>"``) and validate against
  ``docs/schema/<kind>.schema.json``.
* ``assert_valid_scenario(document)``: a parsed scenario file against
  ``docs/schema/scenario.schema.json``.
* ``check_outputs_under(folder)``: every crashrecon JSON output in a folder tree;
  ``tests/conftest.py`` calls it on each test's ``tmp_path`` after the test and on the
  whole pytest temporary tree at the end of the session, so a new command's output is
  checked as soon as its schema file exists and its tests write it under ``tmp_path``.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator

SCHEMA_FOLDER = Path(__file__).resolve().parent.parent / "docs" / "schema"

# outputs by file name: a file of this name under a test's folder must name its schema
OUTPUT_NAMES = {"result.json": "result", "replay.json": "replay",
                "sensitivity.json": "sensitivity", "posterior.json": "posterior",
                "calibration.json": "calibration", "compare.json": "compare"}


@cache
def validator(kind: str) -> Draft202012Validator:
    path = SCHEMA_FOLDER / f"{kind}.schema.json"
    schema = json.loads(path.read_text(encoding="utf-8"))
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


def problems(kind: str, data: Any) -> list[str]:
    """Every way ``data`` breaks the schema of ``kind``, as 'path: message' lines."""
    errors = sorted(validator(kind).iter_errors(data), key=lambda e: list(map(str, e.path)))
    return [f"{'/'.join(map(str, e.absolute_path)) or '<root>'}: {e.message}" for e in errors]


def assert_valid_output(source: Path | dict, name: str = "") -> str:
    """Check one output (a path or a loaded record); its kind."""
    if isinstance(source, Path):
        name = name or str(source)
        data = json.loads(source.read_text(encoding="utf-8"))
    else:
        data = source
    assert isinstance(data, dict), f"{name}: not a JSON object"
    kind, tag = data.get("kind"), data.get("schema")
    named = isinstance(kind, str) and isinstance(tag, str) and tag.startswith(f"crashrecon/{kind}/")
    assert named, f"{name}: names no schema (kind = {kind!r}, schema = {tag!r})"
    found = problems(str(kind), data)
    assert not found, f"{name} breaks docs/schema/{kind}.schema.json:\n" + "\n".join(found[:20])
    return str(kind)


def assert_valid_scenario(document: Any, name: str = "scenario") -> None:
    found = problems("scenario", document)
    assert not found, f"{name} breaks docs/schema/scenario.schema.json:\n" + "\n".join(found[:20])


def is_output(path: Path) -> bool:
    """A crashrecon output: named like one, or a JSON object naming a crashrecon schema."""
    if path.name in OUTPUT_NAMES:
        return True
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and str(data.get("schema", "")).startswith("crashrecon/")


def check_outputs_under(folder: Path) -> list[str]:
    """Problems of every output under ``folder``.

    Skipped: checkpoint files, and test inputs named ``fuzz-*.json`` or ``input-*.json``
    (a test that hands a broken file to ``--from`` names it so).
    """
    found = []
    for path in sorted(folder.rglob("*.json")):
        if ("checkpoint" in path.parts or path.name.startswith(("fuzz-", "input-"))
                or not path.is_file()):
            continue
        if not is_output(path):
            continue
        try:
            assert_valid_output(path)
        except AssertionError as exc:
            found.append(str(exc))
        except ValueError as exc:  # not JSON at all: a half-written output
            found.append(f"{path}: not valid JSON: {exc}")
    return found
