"""Section 5.1 mass properties: the paper's numbers, identities, signs, errors, CLI."""

from __future__ import annotations

import doctest
import json
import math

import crashrecon.sim.massprops
import pytest
from crashrecon.sim.massprops import (
    box_yaw_inertia,
    crashed_mass_properties,
    crush_cg_shift,
    parallel_axis_inertia,
)
from crashrecon.sim.vehicle import MassProperties
from crashrecon.tools.cli import main

# the paper's Section 5.1 vehicle: a mid-size car in a 64 km/h frontal test
MASS = 1550.0  # [kg]
LENGTH = 4.489  # [m]
WIDTH = 1.763  # [m]
CRUSH = 0.5  # [m]


def intact(yaw_inertia: float | None = None, cg=(0.0, 0.0)) -> MassProperties:
    if yaw_inertia is None:
        yaw_inertia = box_yaw_inertia(MASS, LENGTH, WIDTH)
    return MassProperties(mass=MASS, yaw_inertia=yaw_inertia, cg_offset=cg)


# --- the paper's three numbers -------------------------------------------------


def test_box_inertia_matches_paper_intact_value():
    # 1550 (4.489^2 + 1.763^2) / 12 = 3004.32; the paper rounds to 3000 (within 0.2 %)
    j = box_yaw_inertia(MASS, LENGTH, WIDTH)
    assert j == pytest.approx(3004.325, abs=1e-3)
    assert j == pytest.approx(3000.0, rel=0.01)


def test_box_inertia_after_half_a_metre_of_crush_matches_paper():
    # 1550 (3.989^2 + 1.763^2) / 12 = 2456.79; the paper says 2460 (within 0.2 %)
    j = box_yaw_inertia(MASS, LENGTH - CRUSH, WIDTH)
    assert j == pytest.approx(2456.787, abs=1e-3)
    assert j == pytest.approx(2460.0, rel=0.01)
    # the paper's "variation of 20 %" is -18.2 % unrounded
    assert j / box_yaw_inertia(MASS, LENGTH, WIDTH) - 1.0 == pytest.approx(-0.1822, abs=1e-4)


def test_cg_shift_matches_paper():
    # 500 kg moved 0.3 m in a 1550 kg car: 0.0968 m, the paper's "around 100 mm"
    assert crush_cg_shift(MASS, 500.0, 0.3) == pytest.approx(0.096774, abs=1e-6)
    assert crush_cg_shift(MASS, 500.0, 0.3) == pytest.approx(0.1, abs=0.005)


def test_module_doctests():
    assert doctest.testmod(crashrecon.sim.massprops).failed == 0


# --- identities --------------------------------------------------------------


def test_box_inertia_of_two_halves_by_parallel_axis():
    # two half boxes L/2 x W, centres at +-L/4: each m/2 ((L/2)^2 + W^2)/12 + (m/2)(L/4)^2
    half = box_yaw_inertia(MASS / 2, LENGTH / 2, WIDTH)
    whole = 2 * parallel_axis_inertia(half, MASS / 2, LENGTH / 4)
    assert whole == pytest.approx(box_yaw_inertia(MASS, LENGTH, WIDTH), rel=1e-12)


def test_parallel_axis_closed_form():
    assert parallel_axis_inertia(100.0, 10.0, 3.0) == pytest.approx(190.0)
    assert parallel_axis_inertia(100.0, 10.0, -3.0) == pytest.approx(190.0)


def test_box_inertia_scales_with_mass_and_square_of_size():
    j = box_yaw_inertia(MASS, LENGTH, WIDTH)
    assert box_yaw_inertia(2 * MASS, LENGTH, WIDTH) == pytest.approx(2 * j, rel=1e-12)
    assert box_yaw_inertia(MASS, 2 * LENGTH, 2 * WIDTH) == pytest.approx(4 * j, rel=1e-12)
    assert box_yaw_inertia(MASS, WIDTH, LENGTH) == pytest.approx(j, rel=1e-12)


def test_cg_shift_is_the_composite_centroid_moving():
    # CG of two parts, one of which moves by s: the centroid moves by m_d s / m
    m_d, m_rest, x_d, x_rest, s = 500.0, 1050.0, 1.2, -0.6, 0.3
    before = (m_d * x_d + m_rest * x_rest) / (m_d + m_rest)
    after = (m_d * (x_d - s) + m_rest * x_rest) / (m_d + m_rest)
    assert before - after == pytest.approx(crush_cg_shift(m_d + m_rest, m_d, s), rel=1e-12)


def test_cg_shift_limits():
    assert crush_cg_shift(MASS, 0.0, 0.3) == 0.0
    assert crush_cg_shift(MASS, MASS, 0.3) == pytest.approx(0.3)  # everything moves


# --- the crashed-vehicle builder --------------------------------------------


def test_builder_with_box_intact_inertia_gives_the_crushed_box_value():
    crashed = crashed_mass_properties(intact(), length=LENGTH, width=WIDTH, crush=CRUSH)
    assert crashed.yaw_inertia == pytest.approx(box_yaw_inertia(MASS, LENGTH - CRUSH, WIDTH))
    assert crashed.mass == MASS
    assert crashed.cg_offset == (0.0, 0.0)  # no deformed part given: the CG does not move


def test_builder_scales_a_measured_inertia_by_the_box_ratio():
    crashed = crashed_mass_properties(intact(2800.0), length=LENGTH, width=WIDTH, crush=CRUSH)
    ratio = ((LENGTH - CRUSH) ** 2 + WIDTH**2) / (LENGTH**2 + WIDTH**2)
    assert crashed.yaw_inertia == pytest.approx(2800.0 * ratio, rel=1e-12)


def test_builder_no_crush_changes_nothing():
    before = intact(2800.0, cg=(0.05, -0.02))
    crashed = crashed_mass_properties(
        before, length=LENGTH, width=WIDTH, crush=0.0, deformed_mass=500.0
    )
    assert crashed == before


def test_builder_front_crush_moves_cg_backwards():
    crashed = crashed_mass_properties(
        intact(cg=(0.1, 0.02)), length=LENGTH, width=WIDTH, crush=CRUSH,
        deformed_mass=500.0, deformed_shift=0.3,
    )
    assert crashed.cg_offset[0] == pytest.approx(0.1 - 500.0 * 0.3 / MASS)
    assert crashed.cg_offset[1] == pytest.approx(0.02)


def test_builder_rear_crush_moves_cg_forwards():
    crashed = crashed_mass_properties(
        intact(), length=LENGTH, width=WIDTH, crush=CRUSH, crushed_end="rear",
        deformed_mass=500.0, deformed_shift=0.3,
    )
    assert crashed.cg_offset == pytest.approx((500.0 * 0.3 / MASS, 0.0))
    assert crashed.yaw_inertia == pytest.approx(box_yaw_inertia(MASS, LENGTH - CRUSH, WIDTH))


@pytest.mark.parametrize(("end", "sign"), [("left", -1.0), ("right", 1.0)])
def test_builder_side_crush_moves_cg_away_from_struck_side(end, sign):
    crashed = crashed_mass_properties(
        intact(), length=LENGTH, width=WIDTH, crush=0.3, crushed_end=end,
        deformed_mass=300.0, deformed_shift=0.2,
    )
    assert crashed.cg_offset == pytest.approx((0.0, sign * 300.0 * 0.2 / MASS))
    # side crush narrows the box
    assert crashed.yaw_inertia == pytest.approx(box_yaw_inertia(MASS, LENGTH, WIDTH - 0.3))


def test_builder_default_deformed_shift_is_half_the_crush():
    crashed = crashed_mass_properties(
        intact(), length=LENGTH, width=WIDTH, crush=CRUSH, deformed_mass=500.0
    )
    assert crashed.cg_offset[0] == pytest.approx(-500.0 * 0.25 / MASS)  # -0.0806 m


def test_builder_adds_no_parallel_axis_term():
    # documented choice: the CG shift does not change the yaw inertia
    plain = crashed_mass_properties(intact(), length=LENGTH, width=WIDTH, crush=CRUSH)
    shifted = crashed_mass_properties(
        intact(), length=LENGTH, width=WIDTH, crush=CRUSH, deformed_mass=500.0,
        deformed_shift=0.3,
    )
    assert shifted.yaw_inertia == plain.yaw_inertia


# --- validation messages -----------------------------------------------------


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((-1.0, LENGTH, WIDTH), r"mass = -1\.0 \[kg\]: must be a positive"),
        ((0.0, LENGTH, WIDTH), r"mass = 0\.0 \[kg\]: must be a positive"),
        ((math.nan, LENGTH, WIDTH), r"mass = nan \[kg\]: must be a positive finite"),
        ((MASS, 0.0, WIDTH), r"length = 0\.0 \[m\]: must be a positive"),
        ((MASS, LENGTH, -2.0), r"width = -2\.0 \[m\]: must be a positive"),
        ((MASS, math.inf, WIDTH), r"length = inf \[m\]: must be a positive finite"),
    ],
)
def test_box_inertia_rejects(args, match):
    with pytest.raises(ValueError, match=match):
        box_yaw_inertia(*args)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((-5.0, 1.0, 0.1), r"mass = -5\.0 \[kg\]: must be a positive"),
        ((MASS, -1.0, 0.1), r"deformed_mass = -1\.0 \[kg\]: must be a non-negative"),
        ((MASS, 500.0, -0.1), r"deformed_shift = -0\.1 \[m\]: must be a non-negative"),
        ((MASS, 2000.0, 0.1), r"deformed_mass = 2000\.0 \[kg\]: must not exceed mass = 1550"),
    ],
)
def test_cg_shift_rejects(args, match):
    with pytest.raises(ValueError, match=match):
        crush_cg_shift(*args)


def test_parallel_axis_rejects():
    with pytest.raises(ValueError, match=r"yaw_inertia = -1\.0 \[kg m2\]"):
        parallel_axis_inertia(-1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"distance = nan \[m\]: must be a finite"):
        parallel_axis_inertia(1.0, 1.0, math.nan)


@pytest.mark.parametrize(
    ("props", "kwargs", "match"),
    [
        (MassProperties(-1.0, 3000.0), {}, r"intact\.mass = -1\.0 \[kg\]"),
        (MassProperties(MASS, 0.0), {}, r"intact\.yaw_inertia = 0\.0 \[kg m2\]"),
        (None, {"length": -4.0}, r"length = -4\.0 \[m\]: must be a positive"),
        (None, {"width": 0.0}, r"width = 0\.0 \[m\]: must be a positive"),
        (None, {"crush": -0.1}, r"crush = -0\.1 \[m\]: must be a non-negative"),
        (None, {"crush": LENGTH}, r"crush = 4\.489 \[m\]: must be less than length = 4\.489"),
        (None, {"crush": 2.0, "crushed_end": "left"},
         r"crush = 2\.0 \[m\]: must be less than width = 1\.763"),
        (None, {"crushed_end": "top"}, r"crushed_end = 'top': expected one of front, rear"),
        (None, {"deformed_shift": 0.3}, r"deformed_shift = 0\.3 \[m\] given without deformed_mass"),
        (None, {"deformed_mass": 500.0, "deformed_shift": 0.6},
         r"deformed_shift = 0\.6 \[m\]: must not exceed crush = 0\.5"),
        (None, {"deformed_mass": 500.0, "deformed_shift": -0.1},
         r"deformed_shift = -0\.1 \[m\]: must be a non-negative"),
        (None, {"deformed_mass": 1600.0}, r"deformed_mass = 1600\.0 \[kg\]: must not exceed"),
    ],
)
def test_builder_rejects(props, kwargs, match):
    options = {"length": LENGTH, "width": WIDTH, "crush": CRUSH, **kwargs}
    with pytest.raises(ValueError, match=match):
        crashed_mass_properties(props or intact(), **options)


# --- the command line --------------------------------------------------------

PAPER = ["massprops", "--mass", "1550", "--length", "4.489", "--width", "1.763"]


def test_cli_json_with_crush_and_deformed_part(capsys):
    code = main([*PAPER, "--crush", "0.5", "--deformed-mass", "500", "--deformed-shift", "0.3",
                 "--json"])
    out = capsys.readouterr().out
    assert code == 0
    record = json.loads(out)
    assert record["yaw_inertia"] == pytest.approx(3004.325, abs=1e-3)
    assert record["yaw_inertia_crashed"] == pytest.approx(2456.787, abs=1e-3)
    assert record["cg_shift"] == pytest.approx(0.096774, abs=1e-6)
    assert record["cg_offset_change"] == pytest.approx([-0.096774, 0.0], abs=1e-6)
    assert (record["mass"], record["length"], record["width"]) == (1550.0, 4.489, 1.763)
    assert (record["crush"], record["deformed_mass"], record["deformed_shift"]) == (0.5, 500, 0.3)
    assert record["units"]["yaw_inertia"] == "kg m2"


def test_cli_json_without_crush_has_nulls(capsys):
    assert main([*PAPER, "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["yaw_inertia"] == pytest.approx(3004.325, abs=1e-3)
    assert record["yaw_inertia_crashed"] is None
    assert record["cg_shift"] is None


def test_cli_json_crush_without_deformed_part_has_null_cg_shift(capsys):
    assert main([*PAPER, "--crush", "0.5", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["yaw_inertia_crashed"] == pytest.approx(2456.787, abs=1e-3)
    assert record["cg_shift"] is None


def test_cli_measured_inertia_is_scaled(capsys):
    assert main([*PAPER, "--yaw-inertia", "2800", "--crush", "0.5", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["yaw_inertia"] == 2800.0
    assert record["yaw_inertia_crashed"] == pytest.approx(2800.0 * 2456.787 / 3004.325, rel=1e-6)


def test_cli_table(capsys):
    code = main([*PAPER, "--crush", "0.5", "--deformed-mass", "500", "--deformed-shift", "0.3"])
    out = capsys.readouterr().out
    assert code == 0
    assert "3004.3 kg m2" in out
    assert "2456.8 kg m2 (-18.2 %)" in out
    assert "0.0968 m" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["massprops", "--mass", "-1500", "--length", "4.489", "--width", "1.763"],
         "error: mass = -1500.0 [kg]: must be a positive finite number"),
        ([*PAPER, "--crush", "5"], "error: crush = 5.0 [m]: must be less than length = 4.489 [m]"),
        ([*PAPER, "--deformed-shift", "0.3"], "error: --deformed-shift needs --deformed-mass"),
        ([*PAPER, "--deformed-mass", "500"], "error: --deformed-mass needs --crush"),
        ([*PAPER, "--yaw-inertia", "-3"], "error: --yaw-inertia -3.0: must be a positive"),
    ],
)
def test_cli_bad_values_exit_2_without_traceback(capsys, argv, message):
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ""
    assert captured.err.startswith(message)
    assert len(captured.err.strip().splitlines()) == 1
    assert "Traceback" not in captured.err
