"""Scenario loader (sim.scenario): the valid file, and every user-facing error message.

Each broken variant is tests/data/twin.yaml with one change, written to
tmp_path.  A message line reads ``<file>: <key path> = <value>: <what is
wrong>``, and each test matches the whole line, so it checks that the file, the
key path and the offending value are all named.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from crashrecon.sim.scenario import ScenarioError, load_scenario, parse_scenario
from crashrecon.sim.settings import RunoutSettings

DELETE = object()


def edit(document: dict, key: str, value) -> dict:
    """Set (or, with DELETE, remove) the dotted ``key`` of ``document``; returns it."""
    *parents, last = key.split(".")
    node = document
    for part in parents:
        node = node[part]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value
    return document


def line(path: Path, key: str, shown: str, message: str) -> str:
    """Regex of one message line: file, key path and value literal, message a regex."""
    return f"{re.escape(str(path))}: {re.escape(key)} = {re.escape(shown)}: {message}"


# --------------------------------------------------------------------------- the valid file


def test_twin_loads_with_si_units(twin, twin_path):
    a, b = twin.vehicles["A"], twin.vehicles["B"]
    assert twin.name == "twin" and twin.path == str(twin_path)
    assert (a.pre.mass, a.pre.yaw_inertia, a.wheelbase, a.cg_to_front_axle) == (
        1200.0, 1900.0, 2.6, 1.1)
    assert a.post == a.pre  # no post_impact section: the run-out uses the intact car
    assert a.blocked == frozenset({"FL", "FR"}) and b.blocked == frozenset({"RL", "RR"})
    assert a.max_slip_angle == pytest.approx(math.radians(10.0))
    assert twin.at_impact["B"].yaw == pytest.approx(-math.pi / 2)  # degrees in, radians inside
    assert twin.admissible_yaw == pytest.approx(math.radians(17.0))
    assert twin.bounds["V_A"] == (8.0, 16.0) and twin.bounds["K_A"] == (0.0, 0.0)
    assert twin.settings == RunoutSettings()
    assert twin.warnings == ()
    assert len(twin.sha256) == 64


def test_post_impact_and_settings_sections_are_read(twin_document, write_variant):
    edit(twin_document, "vehicles.A.post_impact",
         {"mass_kg": 1150, "yaw_inertia_kgm2": 1700, "cg_offset_m": [-0.1, 0.05]})
    twin_document["settings"] = {"dt_s": 0.0005, "max_time_s": 12}
    scenario = load_scenario(write_variant(twin_document))
    post = scenario.vehicles["A"].post
    assert (post.mass, post.yaw_inertia, post.cg_offset) == (1150.0, 1700.0, (-0.1, 0.05))
    assert scenario.vehicles["A"].pre.mass == 1200.0
    assert scenario.settings.dt == 0.0005 and scenario.settings.max_time == 12.0


def test_crush_modulus_bounds_without_crush_data_are_a_warning(twin_document, write_variant):
    edit(twin_document, "parameters.K_A", [1e5, 1e6])
    path = write_variant(twin_document)
    scenario = load_scenario(path)
    assert scenario.bounds["K_A"] == (0.0, 0.0)
    assert [str(w) for w in scenario.warnings] == [
        f"{path}: parameters.K_A = [100000.0, 1000000.0]: ignored: the scenario gives no "
        "residual crush (crush_m)"
    ]


# --------------------------------------------------------------------------- one bad value

BAD_VALUES = [
    # (id, key to change, new value, key named in the message, value shown, message regex)
    ("missing-key", "vehicles.A.mass_kg", DELETE, "vehicles.A.mass_kg", "<missing>",
     r"required key is missing"),
    ("missing-section", "admissible", DELETE, "admissible", "<missing>",
     r"required key is missing"),
    ("missing-parameter", "parameters.V_B", DELETE, "parameters.V_B", "<missing>",
     r"required parameter bounds are missing"),
    ("type-text", "vehicles.A.mass_kg", "heavy", "vehicles.A.mass_kg", "'heavy'",
     r"expected a number, got text$"),
    ("type-quoted-number", "vehicles.A.wheelbase_m", "2.6", "vehicles.A.wheelbase_m", "'2.6'",
     r"expected a number, got text"),
    ("type-bool", "vehicles.B.track_m", True, "vehicles.B.track_m", "True",
     r"expected a number, got bool"),
    ("type-list", "impact.A.x_m", [1, 2], "impact.A.x_m", "[1, 2]",
     r"expected a number, got a list"),
    ("type-nothing", "vehicles.A.mass_kg", None, "vehicles.A.mass_kg", "None",
     r"expected a number, got nothing"),
    ("type-mapping", "vehicles.A", 5, "vehicles.A", "5", r"expected a mapping"),
    ("type-pair", "vehicles.A.cg_offset_m", [0.1], "vehicles.A.cg_offset_m", "[0.1]",
     r"expected a list of two numbers"),
    ("nan", "vehicles.B.yaw_inertia_kgm2", float("nan"), "vehicles.B.yaw_inertia_kgm2", "nan",
     r"must be a finite number"),
    ("inf", "rest.A.x_m", float("inf"), "rest.A.x_m", "inf", r"must be a finite number"),
    ("minus-inf-bound", "parameters.V_A", [float("-inf"), 10], "parameters.V_A[0]", "-inf",
     r"must be a finite number"),
    ("nan-reference", "reference", {"V_A": float("nan")}, "reference.V_A", "nan",
     r"must be a finite number"),
    ("negative-mass", "vehicles.A.mass_kg", -1200, "vehicles.A.mass_kg", "-1200",
     r"must be positive"),
    ("negative-length", "vehicles.A.length_m", -4.2, "vehicles.A.length_m", "-4.2",
     r"must be positive"),
    ("mass-in-grams", "vehicles.A.mass_kg", 1.2e6, "vehicles.A.mass_kg", "1200000.0",
     r"must lie in \[100\.0, 100000\.0\]: no road vehicle has such a value \(a unit slip\?\)"),
    ("impossible-inertia", "vehicles.A.yaw_inertia_kgm2", 1e6, "vehicles.A.yaw_inertia_kgm2",
     "1000000.0", r"impossible for 1200\.0 kg in a 4\.2 x 1\.7 m outline: radius of gyration "
     r"28\.9 m exceeds the distance from the CG to the farthest corner \(2\.45 m\)"),
    ("zero-wheelbase", "vehicles.B.wheelbase_m", 0, "vehicles.B.wheelbase_m", "0",
     r"must be positive"),
    ("negative-inertia-post", "vehicles.B.post_impact", {"yaw_inertia_kgm2": -10},
     "vehicles.B.post_impact.yaw_inertia_kgm2", "-10", r"must be positive"),
    ("negative-rolling", "vehicles.A.rolling_resistance", -0.01, "vehicles.A.rolling_resistance",
     "-0.01", r"must not be negative"),
    ("zero-tolerance", "admissible.position_m", 0, "admissible.position_m", "0",
     r"must be positive"),
    ("cg-behind-rear-axle", "vehicles.A.cg_to_front_axle_m", 3.0, "vehicles.A.cg_to_front_axle_m",
     "3.0", r"CG must lie between the axles \(wheelbase 2\.6 m\)"),
    ("cg-offset-outside-wheelbase", "vehicles.A.cg_offset_m", [-2.0, 0], "vehicles.A.cg_offset_m",
     "[-2.0, 0.0]", r"moves the CG outside the wheelbase"),
    ("cg-offset-outside-track", "vehicles.B.cg_offset_m", [0, 0.8], "vehicles.B.cg_offset_m",
     "[0.0, 0.8]", r"moves the CG outside the track"),
    ("shorter-than-wheelbase", "vehicles.A.length_m", 2.0, "vehicles.A.length_m", "2.0",
     r"shorter than the wheelbase \(2\.6 m\)"),
    ("post-cg-outside-wheelbase", "vehicles.A.post_impact", {"cg_offset_m": [-2.0, 0]},
     "vehicles.A.post_impact.cg_offset_m", "[-2.0, 0.0]", r"moves the CG outside the wheelbase"),
    ("narrower-than-track", "vehicles.B.width_m", 1.2, "vehicles.B.width_m", "1.2",
     r"must be wider than the track \(1\.4 m\)"),
    ("steer", "vehicles.A.steer_deg", [95, 0], "vehicles.A.steer_deg", "[95.0, 0.0]",
     r"steer angles must lie within \(-90, 90\) degrees"),
    ("inverted-bounds", "parameters.V_A", [16, 8], "parameters.V_A", "[16, 8]",
     r"inverted bounds: low is greater than high"),
    ("e-above-1", "parameters.e", [0.1, 1.3], "parameters.e[1]", "1.3",
     r"must lie in \[0\.0, 1\.0\]"),
    ("e-below-0", "parameters.e", -0.2, "parameters.e", "-0.2", r"must lie in \[0\.0, 1\.0\]"),
    ("lambda-negative", "parameters.lambda", [-0.1, 0.5], "parameters.lambda[0]", "-0.1",
     r"must be at least 0\.0$"),
    ("slip-angle-above-90", "vehicles.A.max_slip_angle_deg", 120, "vehicles.A.max_slip_angle_deg",
     "120", r"must be at most 90\.0$"),
    ("bounds-three", "parameters.f_A", [0.7, 0.8, 0.9], "parameters.f_A", "[0.7, 0.8, 0.9]",
     r"expected \[low, high\] or a single fixed number"),
    ("unknown-wheel", "vehicles.B.blocked_wheels", ["RL", "XX"], "vehicles.B.blocked_wheels[1]",
     "'XX'", r"unknown wheel name \(expected one of FL, FR, RL, RR\)"),
    ("wheels-not-a-list", "vehicles.A.blocked_wheels", "FL", "vehicles.A.blocked_wheels", "'FL'",
     r"expected a list of wheel names from FL, FR, RL, RR"),
    ("unknown-top-key", "colour", "red", "colour", "'red'",
     r"unknown key \(expected one of admissible, description, (evidence, )?identification, "
     r".*vehicles\)"),
    ("unknown-vehicle-key", "vehicles.A.massa_kg", 1200, "vehicles.A.massa_kg", "1200",
     r"unknown vehicle key"),
    ("unknown-impact-key", "impact.point", [1.0, 2.0], "impact.point", "[1.0, 2.0]",
     r"unknown key \(expected one of A, B, notes, point_m\)"),
    ("unknown-pose-key", "rest.A.z_m", 0.5, "rest.A.z_m", "0.5",
     r"unknown key \(expected one of notes, x_m, y_m, yaw_deg\)"),
    ("unknown-admissible-key", "admissible.yaw", 17, "admissible.yaw", "17",
     r"unknown key \(expected one of notes, position_m, yaw_deg\)"),
    ("unknown-vehicle", "vehicles.C", {"mass_kg": 1000}, "vehicles.C", "{'mass_kg': 1000}",
     r"unknown vehicle \(expected A and B\)"),
    ("unknown-post-key", "vehicles.A.post_impact", {"mass": 1100}, "vehicles.A.post_impact.mass",
     "1100", r"unknown post_impact key"),
    ("unknown-parameter", "parameters.speed_A", [1, 2], "parameters.speed_A", "[1, 2]",
     r"unknown parameter \(expected one of K_A, K_B, V_A, .*omega_B\)"),
    ("unknown-setting", "settings", {"dt": 0.001}, "settings.dt", "0.001",
     r"unknown setting \(expected one of dt_s, max_time_s, .*\)"),
    ("negative-setting", "settings", {"dt_s": -0.001}, "settings.dt_s", "-0.001",
     r"must be positive"),
    ("coarse-time-step", "settings", {"dt_s": 0.1}, "settings.dt_s", "0.1",
     r"time step above 50 ms cannot resolve a run-out"),
    ("cap-below-step", "settings", {"dt_s": 0.01, "max_time_s": 0.001}, "settings.max_time_s",
     "0.001", r"shorter than one time step"),
]


@pytest.mark.parametrize(
    "key, value, named, shown, message",
    [pytest.param(*case[1:], id=case[0]) for case in BAD_VALUES],
)
def test_bad_value_is_reported_with_file_key_and_value(
    twin_document, write_variant, key, value, named, shown, message
):
    path = write_variant(edit(twin_document, key, value))
    with pytest.raises(ScenarioError, match=line(path, named, shown, message)) as caught:
        load_scenario(path)
    problem = caught.value.problems[0]
    assert (problem.path, problem.key) == (str(path), named)


def test_several_problems_are_reported_together(twin_document, write_variant):
    edit(twin_document, "vehicles.A.mass_kg", -1)
    edit(twin_document, "vehicles.B.yaw_inertia_kgm2", float("nan"))
    edit(twin_document, "parameters.e", [0.5, 0.2])
    edit(twin_document, "rest.B.yaw_deg", "north")
    path = write_variant(twin_document)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    keys = [p.key for p in caught.value.problems]
    assert keys == ["vehicles.A.mass_kg", "vehicles.B.yaw_inertia_kgm2", "rest.B.yaw_deg",
                    "parameters.e"]
    message = str(caught.value)
    assert message.splitlines() == [str(p) for p in caught.value.problems]
    assert all(text.startswith(f"{path}: ") for text in message.splitlines())
    for pattern in (line(path, "vehicles.A.mass_kg", "-1", "must be positive"),
                    line(path, "parameters.e", "[0.5, 0.2]", "inverted bounds"),
                    line(path, "rest.B.yaw_deg", "'north'", "expected a number, got text")):
        assert re.search(pattern, message)


def test_problem_carries_file_key_and_value(twin_document, write_variant):
    path = write_variant(edit(twin_document, "vehicles.B.length_m", -3.5), name="lengthy.yaml")
    with pytest.raises(ScenarioError, match=r"lengthy\.yaml: vehicles\.B\.length_m = -3\.5: "):
        load_scenario(path)
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    (problem,) = caught.value.problems
    assert (problem.path, problem.key, problem.value) == (str(path), "vehicles.B.length_m", -3.5)
    assert isinstance(caught.value, ValueError)  # callers may catch it as a ValueError


# --------------------------------------------------------------------------- whole files


@pytest.mark.parametrize(
    "text, shown, message",
    [
        ("- a\n- b\n", "['a', 'b']", r"expected a mapping"),
        ("just a sentence\n", "'just a sentence'", r"expected a mapping"),
        ("42\n", "42", r"expected a mapping"),
    ],
    ids=["list", "text", "number"],
)
def test_yaml_that_is_not_a_mapping(write_variant, text, shown, message):
    path = write_variant(text)
    with pytest.raises(ScenarioError, match=line(path, "<document>", shown, message)):
        load_scenario(path)


@pytest.mark.parametrize("text", ["", "\n\n  \n"], ids=["empty", "blank"])
def test_empty_file(write_variant, text):
    path = write_variant(text)
    with pytest.raises(ScenarioError, match=line(path, "<document>", "<empty>",
                                                 "the file is empty$")):
        load_scenario(path)


def test_file_of_comments_only_is_not_a_mapping(write_variant):
    path = write_variant("# a scenario, some day\n")
    with pytest.raises(ScenarioError, match=line(path, "<document>", "<missing>",
                                                 "expected a mapping")):
        load_scenario(path)


def test_invalid_yaml_names_line_and_column(write_variant):
    path = write_variant("name: twin\nvehicles: [1, 2\nimpact: {}\n")
    with pytest.raises(ScenarioError, match=line(path, "<yaml>", "<line 3, column 7>",
                                                 r"not valid YAML: expected ',' or ']'")):
        load_scenario(path)


def test_invalid_yaml_tab_indentation(write_variant):
    path = write_variant("name: twin\nvehicles:\n\tA: 1\n")
    with pytest.raises(ScenarioError, match=re.escape(str(path)) + r": <yaml> = <line 3, column "
                                            r"1>: not valid YAML: found character '\\t'"):
        load_scenario(path)


def test_file_not_found(tmp_path):
    path = tmp_path / "no_such_scenario.yaml"
    with pytest.raises(ScenarioError, match=line(path, "<file>", "<unreadable>",
                                                 "No such file or directory")):
        load_scenario(path)


def test_a_directory_is_not_a_scenario(tmp_path):
    with pytest.raises(ScenarioError, match=line(tmp_path, "<file>", "<unreadable>",
                                                 "Is a directory")):
        load_scenario(tmp_path)


def test_file_that_is_not_utf8(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\u00e9\n".encode("latin-1"))
    with pytest.raises(ScenarioError, match=line(path, "<file>", "<bytes>",
                                                 r"not UTF-8 text \(invalid")):
        load_scenario(path)


def test_parse_scenario_names_its_source():
    with pytest.raises(ScenarioError, match=r"^inline: <document> = \[1\]: expected a mapping$"):
        parse_scenario("[1]\n", source="inline")


def test_integer_beyond_the_float_range_is_reported(twin_document, write_variant):
    path = write_variant(edit(twin_document, "vehicles.A.mass_kg", 10**400))
    with pytest.raises(ScenarioError, match=re.escape(str(path)) + r": vehicles\.A\.mass_kg = "
                                            r"1000+\.*0*: must be a finite number \(too large\)"):
        load_scenario(path)


def test_duplicate_key_is_reported_with_both_lines(twin_path, write_variant):
    text = twin_path.read_text(encoding="utf-8")
    doubled = text.replace("  A:\n    mass_kg: 1200\n",
                           "  A:\n    mass_kg: 1200\n    mass_kg: 12000\n")
    assert doubled != text
    first = text.splitlines().index("    mass_kg: 1200") + 1
    path = write_variant(doubled)
    expected = line(path, "vehicles.A.mass_kg", f"<line {first + 1}>",
                    rf"duplicate key \(first given on line {first}\)")
    with pytest.raises(ScenarioError, match=expected):
        load_scenario(path)


def test_exponent_without_sign_is_explained(twin_path, write_variant):
    """PyYAML (YAML 1.1) reads 1e3 as text; the message says how to write it."""
    text = twin_path.read_text(encoding="utf-8").replace("mass_kg: 1200\n", "mass_kg: 1e3\n", 1)
    path = write_variant(text)
    with pytest.raises(ScenarioError, match=line(path, "vehicles.A.mass_kg", "'1e3'",
                                                 r"expected a number, got text \(.*1\.0e\+3\)")):
        load_scenario(path)


def test_missing_section_is_reported_once(twin_document, write_variant):
    path = write_variant(edit(twin_document, "rest", DELETE))
    with pytest.raises(ScenarioError, match=line(path, "rest", "<missing>",
                                                 "required key is missing$")) as caught:
        load_scenario(path)
    assert [p.key for p in caught.value.problems] == ["rest"]


@pytest.mark.parametrize(
    "text, message",
    [
        ("'2.6'", r"expected a number, got text$"),  # quoted: no hint about exponents
        ("1.2e3", r"expected a number, got text \(YAML reads 1\.2e3 as text: write 1\.2e\+3\)$"),
    ],
)
def test_number_as_text_hint_fits_the_value(twin_path, write_variant, text, message):
    source = twin_path.read_text(encoding="utf-8")
    path = write_variant(source.replace("wheelbase_m: 2.6\n", f"wheelbase_m: {text}\n", 1))
    shown = repr(text.strip("'"))
    with pytest.raises(ScenarioError, match=line(path, "vehicles.A.wheelbase_m", shown,
                                                 message)) as caught:
        load_scenario(path)
    assert len(caught.value.problems) == 1


def test_identification_bounds_mode_is_read_and_checked(twin_path, tmp_path):
    twin_text = twin_path.read_text(encoding="utf-8")
    path = tmp_path / "auto.yaml"
    path.write_text(twin_text + "identification: {bounds: auto}\n", encoding="utf-8")
    assert load_scenario(path).bounds_mode == "auto"
    assert load_scenario(twin_path).bounds_mode == "scenario"
    path.write_text(twin_text + "identification: {bounds: wide}\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"identification\.bounds = 'wide': expected one of "
                       r"scenario, auto"):
        load_scenario(path)
