"""crashrecon check and the loader's physical plausibility checks (issue 6, items 1-2).

Numbers are checked by hand on tests/data/twin.yaml: vehicle A is 4.2 x 1.7 m,
wheelbase 2.6 m, its reference point R 1.1 m behind the front axle, so its
outline reaches 1.1 + (4.2 - 2.6)/2 = 1.9 m ahead of R and 2.3 m behind,
0.85 m to either side.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from crashrecon.sim.case import simulate_case
from crashrecon.sim.massprops import crashed_mass_properties
from crashrecon.sim.scenario import EDGE_TOLERANCE, ScenarioError, load_scenario
from crashrecon.sim.vehicle import MassProperties
from crashrecon.tools.cli import main

ROOT = Path(__file__).resolve().parent.parent
JARI1 = ROOT / "tests" / "data" / "jari1_check_base.yaml"  # frozen copy of scenarios/jari1.yaml
SCENARIOS = sorted((ROOT / "scenarios").glob("jari*.yaml"))


def problems_of(path: Path) -> list[str]:
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    return [str(p) for p in caught.value.problems]


def warnings_of(path: Path) -> list[str]:
    return [str(w) for w in load_scenario(path).warnings]


# ---- crashrecon check ----------------------------------------------------------------------


@pytest.mark.parametrize("path", [*SCENARIOS, ROOT / "tests" / "data" / "twin.yaml"],
                         ids=lambda p: p.name)
def test_clean_scenario_gives_exit_0_and_a_summary_line(capsys, path):
    assert main(["check", str(path)]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert re.fullmatch(rf"{re.escape(str(path))}: ok \('.+': \d+ free and \d+ fixed parameters"
                        r".*; \d+ warnings?; sha256 [0-9a-f]{12}\)", lines[-1])
    assert all(line.startswith("warning: ") for line in lines[:-1])  # warnings only, if any
    assert err == ""


def test_twin_summary_counts_its_parameters(capsys, twin_path):
    assert main(["check", str(twin_path)]) == 0
    sha = load_scenario(twin_path).sha256[:12]
    assert capsys.readouterr().out == (f"{twin_path}: ok ('twin': 11 free and 2 fixed parameters;"
                                       f" 0 warnings; sha256 {sha})\n")


# (text in jari1.yaml, replacement, key path named, message regex)
BREAKAGES = [
    ("mass_kg: 981 ", "mass_kg: -981 ", "vehicles.A.mass_kg", "must be positive"),
    ("yaw_inertia_kgm2: 1485 ", "yaw_inertia_kgm2: 1485e3 ", "vehicles.A.yaw_inertia_kgm2",
     r"expected a number, got text \(YAML reads 1485e3 as text: write 1485\.0e\+3\)"),
    ("wheelbase_m: 2.5 ", "wheelbase_m: 2500 ", "vehicles.A.wheelbase_m",
     r"must lie in \[0\.5, 20\.0\]: no road vehicle"),
    ("track_m: 1.35 ", "track_m: 1.70 ", "vehicles.A.width_m", r"must be wider than the track"),
    ("    mass_kg: 974\n", "    mass_kg: 974\n    mass_kg: 975\n", "vehicles.B.mass_kg",
     r"duplicate key \(first given on line \d+\)"),
    ("    steer_deg: [0, 0]\n    blocked_wheels: [FL, FR]\nimpact:",
     "    steer_deg: [0, 95]\n    blocked_wheels: [FL, FR]\nimpact:", "vehicles.B.steer_deg",
     r"steer angles must lie within \(-90, 90\) degrees"),
    ("    blocked_wheels: [FL, FR]\nimpact:", "    blocked_wheels: [FL, FX]\n    colour: red\n"
     "impact:", "vehicles.B.blocked_wheels[1]", r"unknown wheel name"),
    ("    blocked_wheels: [FL, FR]\nimpact:", "    blocked_wheels: [FL, FX]\n    colour: red\n"
     "impact:", "vehicles.B.colour", r"unknown vehicle key"),
    ("    yaw_inertia_kgm2: 1475\n", "    yaw_inertia_kgm2: 1475\n    cg_offset_m: [0, 0.9]\n",
     "vehicles.B.cg_offset_m", r"moves the CG outside the track"),
    ("  A: {x_m: -1.53,", "  A: {x_m: .inf,", "rest.A.x_m", r"must be a finite number"),
    ("  B: {x_m: 0.7, y_m: 0.32,", "  B: {x_m: 0.7, y_m: .nan,", "rest.B.y_m",
     r"must be a finite number"),
    ("  e: [0.1, 0.2]", "  e: [0.1, 1.2]", "parameters.e[1]", r"must lie in \[0\.0, 1\.0\]"),
    ("  lambda: [0.35, 0.45]", "  lambda: [0.45, 0.35]", "parameters.lambda",
     r"inverted bounds: low is greater than high"),
    ("  f_A: [0.8, 0.9]", "  f_A: [0, 0.9]", "parameters.f_A[0]", r"must be positive"),
    ("  f_B: [0.8, 0.9]", "  f_B: 2.5", "parameters.f_B", r"must lie in \[0\.0, 2\.0\]"),
    ("  V_B: [5, 35]", "  V_B: [5, 3500]", "parameters.V_B[1]", r"must lie in \[0\.0, 150\.0\]"),
    ("admissible: {position_m: 1.0,", "admissible: {position_m: -1.0,", "admissible.position_m",
     r"must be positive"),
]


@pytest.fixture
def broken_jari1(tmp_path) -> Path:
    text = JARI1.read_text(encoding="utf-8")
    for old, new, *_ in BREAKAGES:
        if new not in text:
            assert text.count(old) >= 1, f"jari1.yaml changed: {old!r} not found"
            text = text.replace(old, new, 1)
    # a warning as well: B moved 4 m away from O (its outline no longer reaches it)
    text = text.replace("  B: {x_m: 1.28, y_m: 0.07,", "  B: {x_m: 5.28, y_m: 0.07,", 1)
    path = tmp_path / "jari1.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_check_lists_every_problem_of_a_broken_jari1(capsys, broken_jari1):
    assert main(["check", str(broken_jari1)]) == 2
    out, err = capsys.readouterr()
    lines = out.splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    for _, _, key, message in BREAKAGES:
        pattern = rf"error: {re.escape(str(broken_jari1))}: {re.escape(key)} = .+: {message}"
        assert any(re.fullmatch(pattern + ".*", line) for line in errors), (key, errors)
    assert len(errors) == len(BREAKAGES)  # each planted problem once, nothing else
    warning = next(line for line in lines if line.startswith("warning: "))
    assert re.search(r"impact\.point_m = \[0\.0, 0\.0\]: lies \d\.\d{3} m outside vehicle B's",
                     warning)
    assert lines[-1] == f"{broken_jari1}: {len(BREAKAGES)} errors, 1 warning"
    assert err == ""


def test_check_of_several_files_fails_if_any_fails(capsys, broken_jari1, twin_path):
    assert main(["check", str(twin_path), str(broken_jari1)]) == 2
    out = capsys.readouterr().out
    assert f"{twin_path}: ok" in out and f"{broken_jari1}: {len(BREAKAGES)} errors" in out


def test_check_of_a_missing_file(capsys, tmp_path):
    missing = tmp_path / "nothing.yaml"
    assert main(["check", str(missing)]) == 2
    assert capsys.readouterr().out.splitlines() == [
        f"error: {missing}: <file> = <unreadable>: No such file or directory",
        f"{missing}: 1 error, 0 warnings",
    ]


# ---- plausibility: errors --------------------------------------------------------------------


def test_radius_of_gyration_must_fit_in_the_outline(twin_document, write_variant):
    # farthest corner of A from its CG (at R): hypot(2.3, 0.85) m, so J <= 1200 (2.3^2 + 0.85^2)
    limit = 1200.0 * (2.3**2 + 0.85**2)  # 7215 kg m2
    twin_document["vehicles"]["A"]["yaw_inertia_kgm2"] = limit * (1 - 1e-9)
    assert load_scenario(write_variant(twin_document)).vehicles["A"].pre.yaw_inertia < limit
    twin_document["vehicles"]["A"]["yaw_inertia_kgm2"] = limit * 1.001
    (problem,) = problems_of(write_variant(twin_document))
    assert re.search(r"vehicles\.A\.yaw_inertia_kgm2 = 7222\.\d+: impossible for 1200\.0 kg in a "
                     r"4\.2 x 1\.7 m outline: radius of gyration 2\.45 m exceeds the distance "
                     r"from the CG to the farthest corner \(2\.45 m\)", problem)


def test_track_equal_to_width_is_refused(twin_document, write_variant):
    twin_document["vehicles"]["B"]["track_m"] = 1.65  # = width
    (problem,) = problems_of(write_variant(twin_document))
    assert problem.endswith("vehicles.B.width_m = 1.65: must be wider than the track (1.65 m): "
                            "the tyres stand inside the body")


@pytest.mark.parametrize(
    "name, value, shown, message",
    [
        ("f_A", 0, "0", "must be positive"),
        ("f_B", [0.5, 2.01], "2.01", r"must lie in \[0\.0, 2\.0\]"),
        ("e", [-0.1, 0.3], "-0.1", r"must lie in \[0\.0, 1\.0\]"),
        ("V_A", [-5, 10], "-5", r"must lie in \[0\.0, 150\.0\]"),
        ("omega_B", 25, "25", r"must lie in \[-20\.0, 20\.0\]"),
        ("dir_A_deg", [10, 5], "[10, 5]", "inverted bounds: low is greater than high"),
    ],
)
def test_parameter_physical_ranges(twin_document, write_variant, name, value, shown, message):
    twin_document["parameters"][name] = value
    problems = problems_of(write_variant(twin_document))
    assert len(problems) == 1 and re.search(rf" = {re.escape(shown)}: {message}$", problems[0])
    assert f"parameters.{name}" in problems[0]


@pytest.mark.parametrize(
    "edit, key, message",
    [
        (("impact", "A", "x_m"), "impact.A.x_m", r"farther than 10 km from O"),
        (("rest", "B", "y_m"), "rest.B.y_m", r"farther than 10 km from O"),
    ],
)
def test_positions_beyond_10_km_are_refused(twin_document, write_variant, edit, key, message):
    twin_document[edit[0]][edit[1]][edit[2]] = 12_000.0  # metres typed as millimetres
    problems = problems_of(write_variant(twin_document))
    assert any(re.search(rf"{re.escape(key)} = 12000\.0: .*{message}", p) for p in problems)


def test_settings_that_cannot_finish_are_refused(twin_document, write_variant):
    twin_document["settings"] = {"dt_s": 1e-6, "max_time_s": 20}
    (problem,) = problems_of(write_variant(twin_document))
    assert problem.endswith("settings.dt_s = 1e-06: 20000000 time steps for max_time_s = 20.0 s; "
                            "at most 10000000")
    twin_document["settings"] = {"max_time_s": 3600}
    (problem,) = problems_of(write_variant(twin_document))
    assert problem.endswith("settings.max_time_s = 3600: must be at most 600 s (a run-out lasts "
                            "seconds)")


def test_scenario_error_keeps_the_warnings_found_so_far(twin_document, write_variant):
    twin_document["vehicles"]["A"]["mass_kg"] = -1
    twin_document["impact"]["B"]["x_m"] = 5.0
    with pytest.raises(ScenarioError) as caught:
        load_scenario(write_variant(twin_document))
    assert [p.key for p in caught.value.problems] == ["vehicles.A.mass_kg"]
    assert [w.key for w in caught.value.warnings] == ["impact.point_m"]


# ---- plausibility: warnings ------------------------------------------------------------------


def test_impact_point_outside_an_outline_is_a_warning_with_the_distance(
    twin_document, write_variant
):
    # A's front reaches 1.9 m ahead of R: with R at x = -2.3 m it ends 0.4 m short of O
    twin_document["impact"]["A"]["x_m"] = -2.3
    path = write_variant(twin_document)
    assert warnings_of(path) == [
        f"{path}: impact.point_m = [0.0, 0.0]: lies 0.400 m outside vehicle A's 4.2 x 1.7 m "
        "outline at impact (impact.A); the impulse acts at a point the vehicle does not reach"
    ]


def test_impact_point_at_the_edge_is_no_warning(twin_document, write_variant):
    twin_document["impact"]["A"]["x_m"] = -1.9 - 0.9 * EDGE_TOLERANCE  # O just past the bumper
    assert warnings_of(write_variant(twin_document)) == []
    twin_document["impact"]["A"]["x_m"] = -1.9 - 2.0 * EDGE_TOLERANCE
    assert "lies 0.010 m outside vehicle A's" in warnings_of(write_variant(twin_document))[0]


def test_impact_point_check_follows_the_yaw(twin_document, write_variant):
    # B (4.0 x 1.65 m, R 1.0 m behind its front axle, front 1.75 m ahead of R) at yaw -90 deg
    # points along -y: with R at (0, 2.5) its front ends at y = 0.75, 0.75 m short of O
    twin_document["impact"]["B"] = {"x_m": 0.0, "y_m": 2.5, "yaw_deg": -90}
    (warning,) = warnings_of(write_variant(twin_document))
    assert "lies 0.750 m outside vehicle B's 4.0 x 1.65 m outline" in warning


def test_inertia_far_from_the_box_estimate_is_a_warning(twin_document, write_variant):
    box = 1200.0 * (4.2**2 + 1.7**2) / 12.0  # paper eq. (7): 2053 kg m2
    twin_document["vehicles"]["A"]["yaw_inertia_kgm2"] = 1.6 * box
    (warning,) = warnings_of(write_variant(twin_document))
    assert warning.endswith("1.60 times the box estimate m (L^2 + W^2) / 12 = 2053 kg m2 "
                            "(paper eq. 7); check the value and its units")


def test_reference_outside_the_bounds_is_a_warning(twin_document, write_variant):
    twin_document["reference"] = {"V_A": 20.0, "top_speed": 50}
    path = write_variant(twin_document)
    scenario = load_scenario(path)
    assert scenario.reference == {"V_A": 20.0, "top_speed": 50.0}
    assert [str(w) for w in scenario.warnings] == [
        f"{path}: reference.V_A = 20.0: outside the bounds parameters.V_A = [8.0, 16.0]: the "
        "identification cannot reach the measured value",
        f"{path}: reference.top_speed = 50: not a parameter name (a_deg, e, lambda, K_A, K_B, f_A,"
        " f_B, V_A, V_B, dir_A_deg, dir_B_deg, omega_A, omega_B): kept, but nothing compares it",
    ]


def test_heavier_crashed_vehicle_and_doubled_wheel_are_warnings(twin_document, write_variant):
    twin_document["vehicles"]["A"]["post_impact"] = {"mass_kg": 1300}
    twin_document["vehicles"]["B"]["blocked_wheels"] = ["RL", "RL"]
    warnings = warnings_of(write_variant(twin_document))
    assert [w.split(": ", 1)[1] for w in warnings] == [
        "vehicles.A.post_impact.mass_kg = 1300.0: the crashed vehicle is heavier than the intact "
        "one (1200.0 kg)",
        "vehicles.B.blocked_wheels[1] = 'RL': wheel listed twice",
    ]


def test_warnings_do_not_stop_a_run(capsys, tmp_path, twin_document, write_variant):
    twin_document["impact"]["A"]["x_m"] = -2.3
    path = write_variant(twin_document)
    assert main(["replay", str(path), "--engine", "batch", "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "warning: " in err and "lies 0.400 m outside vehicle A's" in err
    assert (tmp_path / "out" / "replay.json").exists()


# ---- post_impact.from_crush ------------------------------------------------------------------

FRONT_CRUSH = {"crush_m": 0.5, "crushed_end": "front", "deformed_mass_kg": 300.0,
               "deformed_shift_m": 0.3}


def test_from_crush_builds_the_crashed_vehicle_with_massprops(twin_document, write_variant):
    twin_document["vehicles"]["A"]["post_impact"] = {"from_crush": dict(FRONT_CRUSH)}
    vehicle = load_scenario(write_variant(twin_document)).vehicles["A"]
    assert vehicle.pre == MassProperties(1200.0, 1900.0, (0.0, 0.0))  # the impulse: intact
    assert vehicle.post == crashed_mass_properties(vehicle.pre, length=4.2, width=1.7, crush=0.5,
                                                   crushed_end="front", deformed_mass=300.0,
                                                   deformed_shift=0.3)
    # by hand: J 1900 (3.7^2 + 1.7^2) / (4.2^2 + 1.7^2), CG 300 * 0.3 / 1200 = 0.075 m back
    assert vehicle.post.yaw_inertia == pytest.approx(1900.0 * 16.58 / 20.53, rel=1e-12)
    assert vehicle.post.cg_offset == pytest.approx((-0.075, 0.0), abs=1e-15)
    assert vehicle.post.mass == 1200.0


def test_from_crush_side_crush_and_the_vehicles_crush_m(twin_document, write_variant):
    twin_document["vehicles"]["B"]["crush_m"] = 0.25
    twin_document["vehicles"]["B"]["post_impact"] = {
        "from_crush": {"crushed_end": "left", "deformed_mass_kg": 200}
    }
    vehicle = load_scenario(write_variant(twin_document)).vehicles["B"]
    # crush_m defaults to the vehicle's; deformed_shift_m to half the crush (0.125 m)
    assert vehicle.post.yaw_inertia == pytest.approx(1500.0 * (16.0 + 1.4**2) / (16.0 + 1.65**2))
    assert vehicle.post.cg_offset == pytest.approx((0.0, -200.0 * 0.125 / 1000.0))


def test_impulse_uses_the_intact_vehicle_and_the_run_out_the_crashed_one(
    twin_document, write_variant
):
    intact = load_scenario(write_variant(twin_document, name="intact.yaml"))
    twin_document["vehicles"]["A"]["post_impact"] = {"from_crush": dict(FRONT_CRUSH)}
    crashed = load_scenario(write_variant(twin_document, name="crashed.yaml"))
    before = simulate_case(intact, intact.middle(), engine="pymunk")
    after = simulate_case(crashed, crashed.middle(), engine="pymunk")
    assert after.impact["impulse_on_B"] == before.impact["impulse_on_B"]  # bit for bit
    moved = math.hypot(after.rest["A"]["x"] - before.rest["A"]["x"],
                       after.rest["A"]["y"] - before.rest["A"]["y"])
    assert moved > 0.01  # the run-out sees the crashed vehicle


@pytest.mark.parametrize(
    "post, key, message",
    [
        ({"from_crush": {"crush_m": 0.5, "crushed_end": "top"}}, "from_crush.crushed_end",
         r"= 'top': expected one of front, rear, left, right"),
        ({"from_crush": {"crush_m": 0.5}}, "from_crush.crushed_end",
         r"= <missing>: expected one of front, rear, left, right"),
        ({"from_crush": {"crushed_end": "rear"}}, "from_crush.crush_m",
         r"= <missing>: required: the crush depth at crushed_end \(or give the vehicle's "
         r"crush_m\)"),
        ({"from_crush": {"crush_m": -0.1, "crushed_end": "rear"}}, "from_crush.crush_m",
         r"= -0\.1: must not be negative"),
        ({"from_crush": {"crush_m": 4.2, "crushed_end": "front"}}, "from_crush.crush_m",
         r"= 4\.2: must be less than the vehicle's length \(4\.2 m\)"),
        ({"from_crush": {"crush_m": 1.7, "crushed_end": "right"}}, "from_crush.crush_m",
         r"= 1\.7: must be less than the vehicle's width \(1\.7 m\)"),
        ({"from_crush": {"crush_m": 0.2, "crushed_end": "front", "deformed_shift_m": 0.1}},
         "from_crush.deformed_shift_m", r"= 0\.1: given without deformed_mass_kg"),
        ({"from_crush": {"crush_m": 0.2, "crushed_end": "front", "deformed_mass_kg": 100,
                         "deformed_shift_m": 0.3}},
         "from_crush.deformed_shift_m", r"= 0\.3: must not exceed the crush \(0\.2 m\)"),
        ({"from_crush": {"crush_m": 0.2, "crushed_end": "front", "deformed_mass_kg": 1300}},
         "from_crush.deformed_mass_kg", r"= 1300\.0: must not exceed the vehicle's mass"),
        ({"from_crush": {"crush_m": 0.2, "crushed_end": "front", "depth": 1}},
         "from_crush.depth", r"= 1: unknown from_crush key"),
        ({"from_crush": [0.5, "front"]}, "from_crush", r"= \[0\.5, 'front'\]: expected a mapping"),
        ({"from_crush": {"crush_m": 0.2, "crushed_end": "front"}, "yaw_inertia_kgm2": 1800},
         "from_crush", r"= \{.*\}: give the crashed vehicle either through from_crush or "
         r"directly, not both \(also given: yaw_inertia_kgm2\)"),
    ],
)
def test_from_crush_problems(twin_document, write_variant, post, key, message):
    twin_document["vehicles"]["A"]["post_impact"] = post
    problems = problems_of(write_variant(twin_document))
    pattern = rf"vehicles\.A\.post_impact\.{re.escape(key)} {message}"
    assert any(re.search(pattern, p) for p in problems), problems
