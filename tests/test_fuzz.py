"""Fuzzing the scenario loader and the CLI: accept the file or refuse it with ScenarioError.

The seeds are the JARI scenarios (and tests/data/twin.yaml); each example
mutates one of them - keys dropped, renamed or added, values replaced by
other types, NaN, infinities, huge, tiny and negative numbers, unicode text,
subtrees shared through anchors and aliases (also loops), merge keys, the
text truncated, spliced or replaced by hostile YAML, the bytes by something
that is not UTF-8.  Whatever comes in, ``load_scenario`` returns a
``Scenario`` whose numbers are finite or raises ``ScenarioError`` with a
message for each problem: no other exception, ever.  What it accepts, the
forward model runs to finite rest positions.  The CLI answers a refused file
with exit code 2 and no traceback.

Every document the loader accepts also validates against docs/schema/scenario.schema.json
(the schema is never stricter than the loader).

The run is bounded and reproducible: derandomized hypothesis, no example database, a
fixed number of examples per test (the profiles of tests/fuzzing.py: about 1,400 in all,
under 30 s, in .ci/run; about 8,000 with CRASHRECON_FUZZ=long).
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from crashrecon.sim.case import simulate_case
from crashrecon.sim.scenario import Scenario, ScenarioError, load_scenario, parse_scenario
from crashrecon.tools.cli import main
from fuzzing import fuzz_settings, tally
from hypothesis import event, given
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context
from schemas import assert_valid_scenario

ROOT = Path(__file__).resolve().parent.parent
SEED_FILES = [p for p in sorted((ROOT / "scenarios").glob("jari*.yaml"))] + [
    ROOT / "tests" / "data" / "twin.yaml", ROOT / "scenarios" / "worked" / "jari1_braking.yaml"
]  # the last one holds a pre_impact section
SEED_TEXTS = {p.name: p.read_text(encoding="utf-8") for p in SEED_FILES}
SEED_DOCUMENTS = {name: yaml.safe_load(text) for name, text in SEED_TEXTS.items()}

pytestmark = pytest.mark.fuzz

FUZZ = fuzz_settings(ci=250, long=1500)


# ---- the property ------------------------------------------------------------------------------


def _note(what: str) -> None:
    """Count outcomes in hypothesis' statistics (pytest --hypothesis-show-statistics)."""
    if currently_in_test_context():
        event(what)


def _finite(value: float) -> bool:
    return isinstance(value, float) and math.isfinite(value)


def assert_accepts_or_refuses(load) -> Scenario | None:
    """``load()`` returns a usable Scenario or raises ScenarioError with messages; nothing else."""
    try:
        scenario = load()
    except ScenarioError as exc:
        _note("refused")
        assert exc.problems, "a ScenarioError must list at least one problem"
        text = str(exc)
        assert text and text.splitlines() == [str(p) for p in exc.problems]
        for problem in exc.problems + exc.warnings:
            assert isinstance(problem.key, str) and problem.key
            assert isinstance(problem.message, str) and problem.message
            assert len(str(problem)) < 2000  # bounded, whatever the value (aliases, long text)
        return None
    assert isinstance(scenario, Scenario)
    _note("accepted" + (" with warnings" if scenario.warnings else ""))
    assert_valid_scenario(scenario.document)  # the schema is never stricter than the loader
    for vehicle in scenario.vehicles.values():
        for props in (vehicle.pre, vehicle.post):
            assert _finite(props.mass) and props.mass > 0
            assert _finite(props.yaw_inertia) and props.yaw_inertia > 0
            assert all(_finite(c) for c in props.cg_offset)
        for size in (vehicle.wheelbase, vehicle.track, vehicle.length, vehicle.width):
            assert _finite(size) and size > 0
        assert 0 < vehicle.cg_to_front_axle < vehicle.wheelbase and vehicle.track < vehicle.width
    for lo, hi in scenario.bounds.values():
        assert _finite(lo) and _finite(hi) and lo <= hi
    for pose in (*scenario.at_impact.values(), *scenario.measured_rest.values()):
        assert _finite(pose.x) and _finite(pose.y) and _finite(pose.yaw)
    for warning in scenario.warnings:
        assert str(warning)
    return scenario


# ---- mutations of the parsed document ----------------------------------------------------------

NASTY_NUMBERS = [float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 5e-324, -5e-324, 0.0,
                 -0.0, -1, -1000.0, 1e12, 10**400, -(10**30), 2**63, 1e-9]
NASTY_TEXT = ["", " ", "nan", "1e3", "1.2e3", "-", "~", "yes", "NaN", "∞", "ｍａｓｓ", "é",
              "\u202e1200", "😀", "A\u0301", "0x10", "12 kg", "null", "<missing>"]

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.sampled_from(NASTY_NUMBERS),
    st.integers(min_value=-(10**6), max_value=10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(NASTY_TEXT),
    st.text(max_size=12),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)
keys = st.one_of(st.sampled_from(["mass_kg", "A", "B", "x_m", "notes", "V_A", "crush_m",
                                  "post_impact", "from_crush", "Mass_kg", "mass_kg ", "<<"]),
                 st.text(min_size=1, max_size=8))


def node_paths(document) -> list[tuple]:
    """Every place in the tree: dict keys and list indices from the root."""
    found: list[tuple] = []
    stack: list[tuple[tuple, object]] = [((), document)]
    while stack:
        path, node = stack.pop()
        items = node.items() if isinstance(node, dict) else enumerate(node) \
            if isinstance(node, list) else ()
        for k, child in items:
            found.append((*path, k))
            stack.append(((*path, k), child))
    return sorted(found, key=repr)


def parent_of(document, path: tuple):
    node = document
    for part in path[:-1]:
        node = node[part]
    return node


@st.composite
def mutated_documents(draw) -> tuple[str, object]:
    name = draw(st.sampled_from(sorted(SEED_DOCUMENTS)))
    document = copy.deepcopy(SEED_DOCUMENTS[name])
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        paths = node_paths(document)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, last = parent_of(document, path), path[-1]
        kind = draw(st.sampled_from(["drop", "replace", "rename", "add", "scale", "negate"]))
        _note(kind)
        if kind == "drop":
            del parent[last]
        elif kind == "replace":
            parent[last] = draw(values)
        elif kind == "rename" and isinstance(parent, dict):
            parent[draw(keys)] = parent.pop(last)
        elif kind == "add" and isinstance(parent, dict):
            parent[draw(keys)] = draw(values)
        elif kind in ("scale", "negate") and isinstance(parent[last], int | float) \
                and not isinstance(parent[last], bool):
            factor = -1 if kind == "negate" else draw(st.sampled_from([0, 1e-3, 1e3, 1e300]))
            parent[last] = parent[last] * factor
    return name, document


@FUZZ
@given(mutated_documents(), st.booleans())
def test_loader_on_mutated_documents(case, unicode):
    tally("scenario document (mutated tree)")
    name, document = case
    text = yaml.safe_dump(document, sort_keys=False, allow_unicode=unicode)
    assert_accepts_or_refuses(lambda: parse_scenario(text, source=f"mutated-{name}"))


def numeric_paths(document) -> list[tuple]:
    return [
        path
        for path in node_paths(document)
        if isinstance(v := parent_of(document, path)[path[-1]], int | float)
        and not isinstance(v, bool)
    ]


@fuzz_settings(ci=150, long=800)
@given(st.sampled_from(sorted(SEED_DOCUMENTS)), st.data())
def test_accepted_odd_scenarios_simulate_to_finite_rest(name, data):
    """What the loader accepts, the forward model runs: numbers scaled, negated, zeroed."""
    tally("scenario document (numbers scaled, simulated)")
    document = copy.deepcopy(SEED_DOCUMENTS[name])
    paths = numeric_paths(document)
    for _ in range(data.draw(st.integers(min_value=1, max_value=4))):
        path = data.draw(st.sampled_from(paths))
        parent = parent_of(document, path)
        factor = data.draw(st.sampled_from([0, -1, 0.01, 0.3, 3, 30, 1e3]))
        parent[path[-1]] = parent[path[-1]] * factor
    scenario = assert_accepts_or_refuses(lambda: parse_scenario(yaml.safe_dump(document)))
    if scenario is None:
        return
    fractions = data.draw(st.lists(st.floats(0, 1), min_size=13, max_size=13))
    parameters = {
        k: lo + f * (hi - lo)
        for (k, (lo, hi)), f in zip(scenario.bounds.items(), fractions, strict=True)
    }
    case = simulate_case(scenario, parameters, engine="batch")
    for side in ("A", "B"):
        assert all(_finite(float(case.rest[side][k])) for k in ("x", "y", "yaw_deg"))
    assert math.isfinite(case.cost) or not case.consistent


# ---- anchors and aliases on the node graph -----------------------------------------------------


def _nodes(root: yaml.Node) -> list[yaml.Node]:
    seen, order, stack = set(), [], [root]
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        order.append(node)
        if isinstance(node, yaml.MappingNode):
            stack.extend(v for _, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
    return order


@FUZZ
@given(st.sampled_from(sorted(SEED_TEXTS)), st.data())
def test_loader_on_aliased_documents(name, data):
    """Shared subtrees: yaml.serialize writes anchors and aliases, loops included."""
    tally("scenario text (anchors and aliases)")
    root = yaml.compose(SEED_TEXTS[name])
    nodes = _nodes(root)
    containers = [n for n in nodes if isinstance(n, yaml.MappingNode | yaml.SequenceNode)]
    for _ in range(data.draw(st.integers(min_value=1, max_value=3))):
        target = data.draw(st.sampled_from(containers))
        if not target.value:
            continue
        i = data.draw(st.integers(min_value=0, max_value=len(target.value) - 1))
        shared = data.draw(st.sampled_from(nodes))  # may be an ancestor: a loop
        if isinstance(target, yaml.MappingNode):
            target.value[i] = (target.value[i][0], shared)
        else:
            target.value[i] = shared
    text = yaml.serialize(root)
    assert_accepts_or_refuses(lambda: parse_scenario(text, source=f"aliased-{name}"))


def test_merge_keys_build_vehicle_b_from_a():
    """The ordinary use of anchors: B is A with two changes; the loader reads the merge."""
    text = SEED_TEXTS["twin.yaml"]
    start, end = text.index("  B:\n    mass_kg: 1000"), text.index("impact:")
    text = text[:start] + "  B:\n    <<: *car\n    mass_kg: 1000\n    blocked_wheels: [RL]\n" \
        + text[end:]
    text = text.replace("  A:\n    mass_kg: 1200", "  A: &car\n    mass_kg: 1200")
    scenario = assert_accepts_or_refuses(lambda: parse_scenario(text))
    assert scenario is not None
    a, b = scenario.vehicles["A"], scenario.vehicles["B"]
    assert (b.pre.mass, b.blocked) == (1000.0, frozenset({"RL"}))  # the explicit keys win
    assert (b.wheelbase, b.pre.yaw_inertia) == (a.wheelbase, a.pre.yaw_inertia)  # merged from A


# ---- the text itself ---------------------------------------------------------------------------

HOSTILE_TEXTS = [
    "", "\n", "   \n\t\n", "# only a comment\n", "null\n", "~\n", "[]\n", "{}\n", "42\n",
    "- a\n- b\n", "'just text'\n", "---\n---\n", "a: 1\n---\nb: 2\n", "...\n", "\ufeffname: x\n",
    "\x00\n",
    "name: \x07\n", "a: [1, 2\n", "a: {b: 1\n", "\tname: x\n", "a:\n\t- 1\n", "a: b: c\n",
    "? [1, 2]\n: 3\n", "? {a: 1}\n: 3\n", "a: &x [*x]\n", "a: &x {b: *x}\n", "a: *nothing\n",
    "a: !!python/object:os.system {}\n", "a: !!python/name:os.system\n", "a: !!binary ===\n",
    "a: !!float abc\n", "a: !!int 0x\n", "a: !!timestamp yesterday\n", "a: 2021-13-45\n",
    "a: 2021-02-30 25:61:61\n", "a: !!set {1, 2}\n", "a: !!omap [1, 2]\n", "a: !!str\n",
    "a: !custom 1\n", "a: %\n", "%YAML 9.9\n---\na: 1\n", "%TAG ! tag:x,2000:\n---\na: !b 1\n",
    "[" * 1500 + "]" * 1500 + "\n", "a:" + " [" * 1500 + "\n", "a: " + "1" * 5000 + "\n",
    "a: 1" + "0" * 400 + "\n", "a: " + "x" * 200_000 + "\n", "\r\n".join(["a: 1", "b: 2"]),
    ("l0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n"
     + "".join(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]\n" for i in range(1, 10))
     + "vehicles: *l9\nimpact: *l9\nname: *l9\n"),  # "billion laughs"
]


@FUZZ
@given(st.sampled_from(sorted(SEED_TEXTS)), st.data())
def test_loader_on_mutated_text(name, data):
    tally("scenario text (mutated)")
    text = SEED_TEXTS[name]
    kind = data.draw(st.sampled_from(["truncate", "splice", "delete", "hostile", "prefix",
                                      "lines"]))
    _note(kind)
    at = data.draw(st.integers(min_value=0, max_value=len(text)))
    if kind == "truncate":
        text = text[:at]
    elif kind == "splice":
        text = text[:at] + data.draw(st.text(max_size=10)) + text[at:]
    elif kind == "delete":
        text = text[:at] + text[at + data.draw(st.integers(min_value=1, max_value=40)) :]
    elif kind == "hostile":
        text = data.draw(st.sampled_from(HOSTILE_TEXTS))
    elif kind == "prefix":
        text = data.draw(st.sampled_from(HOSTILE_TEXTS)) + text
    else:  # shuffle the order of two lines (indentation mixes)
        lines = text.splitlines(keepends=True)
        i = data.draw(st.integers(min_value=0, max_value=len(lines) - 1))
        j = data.draw(st.integers(min_value=0, max_value=len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
        text = "".join(lines)
    assert_accepts_or_refuses(lambda: parse_scenario(text, source=f"text-{name}"))


@pytest.mark.parametrize("index", range(len(HOSTILE_TEXTS)))
def test_loader_on_each_hostile_text(index):
    assert_accepts_or_refuses(lambda: parse_scenario(HOSTILE_TEXTS[index]))


@FUZZ
@given(st.sampled_from(sorted(SEED_TEXTS)), st.binary(max_size=8), st.data(),
       st.sampled_from(["utf-8", "utf-16", "latin-1", "utf-8-sig"]))
def test_loader_on_bytes(tmp_path_factory, name, junk, data, encoding):
    """Files as bytes: other encodings, junk bytes spliced in."""
    tally("scenario file (bytes, encodings)")
    raw = SEED_TEXTS[name].replace("name: ", "name: Café ", 1).encode(encoding)
    at = data.draw(st.integers(min_value=0, max_value=len(raw)))
    path = tmp_path_factory.mktemp("bytes") / "scenario.yaml"
    path.write_bytes(raw[:at] + junk + raw[at:])
    assert_accepts_or_refuses(lambda: load_scenario(path))


# ---- the CLI -----------------------------------------------------------------------------------


def run_cli(argv: list[str]) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue() + err.getvalue()


@fuzz_settings(ci=120, long=500)
@given(mutated_documents())
def test_cli_check_and_replay_on_mutated_files(tmp_path_factory, case):
    tally("scenario file (check and replay)")
    name, document = case
    folder = tmp_path_factory.mktemp("cli")
    path = folder / "mutated.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False), encoding="utf-8")
    refused = assert_accepts_or_refuses(lambda: load_scenario(path)) is None
    code, output = run_cli(["check", str(path)])
    assert code == (2 if refused else 0)
    assert "Traceback" not in output
    if refused:
        assert "error: " in output
        # the commands that read scenarios refuse it the same way, before any work
        code, output = run_cli(["replay", str(path), "--out", str(folder / "out")])
        assert code == 2 and "Traceback" not in output and output.startswith("error: ")
        assert not (folder / "out").exists()
    else:
        assert output.splitlines()[-1].startswith(f"{path}: ok")


SUBPROCESS_CASES = {
    "empty.yaml": "",
    "laughs.yaml": HOSTILE_TEXTS[-1],
    "timestamp.yaml": "name: x\nvehicles: 2021-13-45\n",
    "deep.yaml": "[" * 1500 + "]" * 1500 + "\n",
    "negative.yaml": SEED_TEXTS["twin.yaml"].replace("mass_kg: 1200", "mass_kg: -1200"),
}


@pytest.mark.parametrize("command", ["check", "replay", "identify", "momentum"])
def test_cli_subprocess_exit_code_2_without_traceback(tmp_path, command):
    paths = []
    for name, text in SUBPROCESS_CASES.items():
        paths.append(tmp_path / name)
        paths[-1].write_text(text, encoding="utf-8")
    argv = [sys.executable, "-m", "crashrecon.tools.cli", command]
    if command == "check":
        runs = [argv + [str(p) for p in paths]]  # every file in one run
    else:
        runs = [argv + [str(p), "--out", str(tmp_path / "out")] for p in paths[:2]]
    for run in runs:
        done = subprocess.run(run, cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, done.stderr
        assert "Traceback" not in done.stdout + done.stderr
        assert "error: " in done.stdout + done.stderr
    if command == "check":
        for p in paths:
            assert f"{p}: " in done.stdout  # every file has its problems and its summary
    assert not (tmp_path / "out").exists()


# ---- priors: and uncertainty: (the posterior's inputs) -----------------------------------------

PARAMETER_KEYS = ["a_deg", "e", "lambda", "K_A", "K_B", "f_A", "f_B", "V_A", "V_B", "dir_A_deg",
                  "dir_B_deg", "omega_A", "omega_B"]
GOOD_SD = [0.1, 1, 2.5, 1e-6, 300]
BAD_SD = [0, -1, "1", None, True]
# YAML's .nan and .inf are numbers to a JSON Schema, which has no way to refuse them (JSON
# has neither); the loader refuses them, the schema takes them
NONFINITE_SD = [float("nan"), float("inf")]


@st.composite
def prior_sections(draw) -> tuple[dict, bool, dict, bool]:
    """``priors:`` and ``uncertainty:`` of the posterior, each with whether it is well-formed."""
    good = True
    priors: dict = {}
    for name in draw(st.lists(st.sampled_from([*PARAMETER_KEYS, "notes", "speed", "V_a"]),
                              max_size=5, unique=True)):
        if name == "notes":
            priors[name] = draw(st.sampled_from(["staged test: driven straight", ""]))
            continue
        good &= name in PARAMETER_KEYS
        form = draw(st.sampled_from(["uniform", "normal", "normal", "bad sd", "malformed"]))
        if form == "uniform":
            priors[name] = "uniform"
        elif form == "normal":
            priors[name] = {"normal": [draw(st.sampled_from([0, -1.5, 13.9, 0.8])),
                                       draw(st.sampled_from(GOOD_SD))]}
            if draw(st.booleans()):
                priors[name]["notes"] = "why this prior"
        elif form == "bad sd":
            sd = draw(st.sampled_from(BAD_SD + NONFINITE_SD))
            priors[name] = {"normal": [0.0, sd]}
            good &= sd in NONFINITE_SD
        else:
            priors[name] = draw(st.sampled_from(["normal", "Uniform", {"normal": 3},
                                                 {"normal": [1]}, {"normal": [1, 2, 3]},
                                                 {"beta": [1, 2]}, None, 5, []]))
            good = False
    priors_good, good = good, True
    uncertainty: dict = {}
    for key in draw(st.lists(st.sampled_from(["position_sd_m", "yaw_sd_deg", "notes", "sd"]),
                             max_size=3, unique=True)):
        if key == "notes":
            uncertainty[key] = "half the admissible errors"
        elif key == "sd":
            uncertainty[key] = 1.0
            good = False
        elif draw(st.integers(0, 3)):
            uncertainty[key] = draw(st.sampled_from(GOOD_SD))
        else:
            uncertainty[key] = draw(st.sampled_from(BAD_SD + NONFINITE_SD))
            good &= uncertainty[key] in NONFINITE_SD
    return priors, priors_good, uncertainty, good


@FUZZ
@given(st.sampled_from(sorted(SEED_DOCUMENTS)), prior_sections(), st.booleans(), st.booleans())
def test_documents_with_priors_and_uncertainty(name, sections, with_priors, with_uncertainty):
    """The loader accepts or refuses them; the schema takes exactly the well-formed ones.

    The loader of this branch does not know the keys yet (refuses them as unknown); once
    it does, what it accepts must also pass the schema (assert_accepts_or_refuses).
    """
    tally("scenario document (priors and uncertainty)")
    priors, priors_good, uncertainty, uncertainty_good = sections
    document = copy.deepcopy(SEED_DOCUMENTS[name])
    if with_priors:
        document["priors"] = priors
    if with_uncertainty:
        document["uncertainty"] = uncertainty
    good = (priors_good or not with_priors) and (uncertainty_good or not with_uncertainty)
    text = yaml.safe_dump(document, sort_keys=False)
    assert_accepts_or_refuses(lambda: parse_scenario(text, source=f"priors-{name}"))
    from schemas import problems

    assert (problems("scenario", yaml.safe_load(text)) == []) == good
