"""delta-V, PDOF, EES and the common-velocity check (sim.impact_quantities).

Hand cases: a central head-on impact (PDOF 12 o'clock for both, delta-V from
momentum alone: the common velocity of a perfectly plastic impact) and a
central side impact at 90 deg (3 or 9 o'clock for the struck car); on random
cases the impulse-momentum identity m dV = P, the PDOF read back as a
direction, and the energy split.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from crashrecon.sim.case import (
    apply_impact,
    named_to_row,
    pre_impact,
    quantities_of_rows,
    simulate_case,
)
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.impact_quantities import (
    clock_direction,
    impact_quantities,
    quantities_record,
    scalar_columns,
    wrap_pdof,
)
from crashrecon.sim.scenario import Pose, Scenario

SEED = 20261216


def parameters(**values: float) -> dict[str, float]:
    """A full parameter set: straight central impact defaults, overridden by ``values``."""
    base = {"a_deg": 0.0, "e": 0.0, "lambda": 0.0, "K_A": 0.0, "K_B": 0.0, "f_A": 0.8,
            "f_B": 0.8, "V_A": 10.0, "V_B": 8.0, "dir_A_deg": 0.0, "dir_B_deg": 180.0,
            "omega_A": 0.0, "omega_B": 0.0}
    base.update(values)
    return base


def posed(scenario: Scenario, a: tuple[float, float, float], b: tuple[float, float, float],
          ) -> Scenario:
    """The scenario with O at the origin and these (x [m], y [m], yaw [deg]) poses at impact."""
    return replace(scenario, impact_point=(0.0, 0.0), at_impact={
        "A": Pose(a[0], a[1], math.radians(a[2])), "B": Pose(b[0], b[1], math.radians(b[2]))})


def quantities_of(scenario: Scenario, rows: np.ndarray):
    rows = np.atleast_2d(rows)
    pre = pre_impact(scenario, rows)
    impact = apply_impact(scenario, rows, pre)
    return impact_quantities(scenario, rows, pre, impact), impact, pre


# ---- hand cases -------------------------------------------------------------------------------


@pytest.mark.parametrize("e", [0.0, 0.3])
def test_central_head_on_is_twelve_o_clock_with_delta_v_from_momentum(twin, e):
    # A drives +x, B drives -x, both CGs on the x axis through O: no rotation, no tangent
    scenario = posed(twin, (-1.8, 0.0, 0.0), (1.7, 0.0, 180.0))
    m_a, m_b = twin.vehicles["A"].pre.mass, twin.vehicles["B"].pre.mass
    q, _, _ = quantities_of(scenario, named_to_row(parameters(e=e, V_A=10.0, V_B=8.0)))
    common = (m_a * 10.0 - m_b * 8.0) / (m_a + m_b)  # [m/s] momentum alone, plastic impact
    # restitution scales the plastic impulse by (1 + e), paper (A11)
    assert q.delta_v["A"][0] == pytest.approx([(1 + e) * (common - 10.0), 0.0], abs=1e-12)
    assert q.delta_v["B"][0] == pytest.approx([(1 + e) * (common + 8.0), 0.0], abs=1e-12)
    for side in ("A", "B"):
        assert wrap_pdof(q.pdof_deg[side])[0] == pytest.approx(0.0, abs=1e-9)
        assert q.pdof_clock[side][0] == 12
    # B's delta-V points backwards in its own frame (it is pushed back)
    assert q.delta_v_body["B"][0][0] < 0.0
    # plastic: common velocity at O; elastic part: the normal gap is -e g_n
    assert q.common_velocity_gap[0] == pytest.approx(e * 18.0, abs=1e-12)
    assert q.gap_normal[0] == pytest.approx(-e * 18.0, abs=1e-12)
    # energy lost, closed form: 1/2 mu_r (1 - e^2) v_rel^2 with the reduced mass mu_r
    reduced = m_a * m_b / (m_a + m_b)
    assert q.energy_lost[0] == pytest.approx(0.5 * reduced * (1 - e * e) * 18.0**2, rel=1e-12)
    assert q.ees_total[0] == pytest.approx(math.sqrt(2 * q.energy_lost[0] / (m_a + m_b)))


@pytest.mark.parametrize(("b_yaw", "pdof", "clock"), [(90.0, 270.0, 9), (-90.0, 90.0, 3)])
def test_side_impact_at_90_deg_is_three_or_nine_o_clock(twin, b_yaw, pdof, clock):
    # A's front strikes B's side square on at O, B's CG 0.825 m (half its width) beyond O
    scenario = posed(twin, (-1.8, 0.0, 0.0), (0.825, 0.0, b_yaw))
    row = named_to_row(parameters(e=0.2, V_A=12.0, V_B=5.0, dir_B_deg=b_yaw))
    q, impact, _ = quantities_of(scenario, row)
    assert impact.impulse_on_b[0][1] == pytest.approx(0.0, abs=1e-9)  # lambda 0: along x only
    assert q.pdof_deg["B"][0] == pytest.approx(pdof, abs=1e-9)
    assert q.pdof_clock["B"][0] == clock
    assert wrap_pdof(q.pdof_deg["A"])[0] == pytest.approx(0.0, abs=1e-9)  # A: head-on
    assert q.pdof_clock["A"][0] == 12
    # B keeps its speed along its axis: delta-V is purely lateral in its frame
    assert q.delta_v_body["B"][0][0] == pytest.approx(0.0, abs=1e-12)
    # B's sliding past A's front stays (no tangential impulse): the gap keeps it
    assert q.gap_tangential[0] == pytest.approx(np.sign(b_yaw) * -5.0, abs=1e-12)


def test_clock_directions_cover_fifteen_degrees_either_side_of_each_hour():
    pdof = np.array([0.0, 14.9, 15.0, 44.9, 90.0, 180.0, 270.0, 344.9, 345.0, 359.9, np.nan])
    hours = clock_direction(pdof)
    assert hours[:-1].tolist() == [12, 12, 1, 1, 3, 6, 9, 11, 12, 12]
    assert math.isnan(hours[-1])


def test_no_impulse_has_no_pdof(twin):
    scenario = posed(twin, (-1.8, 0.0, 0.0), (1.7, 0.0, 180.0))
    # the bodies separate at O: an inconsistent row, no impulse direction worth the name
    q, impact, _ = quantities_of(scenario, named_to_row(parameters(V_A=0.0, V_B=0.0)))
    assert impact.impulse_normal[0] == 0.0
    assert math.isnan(q.pdof_deg["A"][0]) and math.isnan(q.pdof_clock["A"][0])
    record = quantities_record(q)
    assert record["A"]["pdof_deg"] is None and record["A"]["pdof_clock"] is None


# ---- random cases -----------------------------------------------------------------------------


def random_rows(scenario: Scenario, rng: np.random.Generator, n: int) -> np.ndarray:
    """n rows across wide car-like ranges (any surface angle, lambda up to 1)."""
    ranges = {"a_deg": (-180, 180), "e": (0, 1), "lambda": (0, 1), "K_A": (1e5, 2e6),
              "K_B": (1e5, 2e6), "f_A": (0.7, 0.9), "f_B": (0.7, 0.9), "V_A": (0, 30),
              "V_B": (0, 30), "dir_A_deg": (-180, 180), "dir_B_deg": (-180, 180),
              "omega_A": (-2, 2), "omega_B": (-2, 2)}
    return np.stack([rng.uniform(*ranges[name], n) for name in PARAMETER_NAMES], axis=-1)


def test_mass_times_delta_v_is_the_impulse_on_random_cases(twin):
    rng = np.random.default_rng(SEED)
    rows = random_rows(twin, rng, 2000)
    q, impact, pre = quantities_of(twin, rows)
    m_a, m_b = twin.vehicles["A"].pre.mass, twin.vehicles["B"].pre.mass
    p = impact.impulse_on_b
    scale = np.max(np.abs(p))
    assert np.max(np.abs(m_b * q.delta_v["B"] - p)) <= 1e-12 * scale  # (A13)
    assert np.max(np.abs(m_a * q.delta_v["A"] + p)) <= 1e-12 * scale  # (A12)
    assert np.allclose(q.impulse, m_b * q.delta_v_speed["B"], rtol=1e-12, atol=0.0)
    assert np.allclose(q.impulse, m_a * q.delta_v_speed["A"], rtol=1e-12, atol=0.0)
    for side in ("A", "B"):
        # read back: the force comes from the heading turned clockwise by PDOF, so delta-V
        # points the opposite way
        heading = pre.yaw[side] - np.radians(q.pdof_deg[side])
        came_from = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
        expected = -q.delta_v_speed[side][:, None] * came_from
        assert np.max(np.abs(q.delta_v[side] - expected)) <= 1e-9
        assert np.all((q.pdof_deg[side] >= 0.0) & (q.pdof_deg[side] < 360.0))
        # the body frame is a rotation: magnitudes agree
        assert np.allclose(np.hypot(*q.delta_v_body[side].T), q.delta_v_speed[side], rtol=1e-12)
    # restitution, paper (A5): the normal gap after the impact is -e g_n
    e = rows[:, PARAMETER_NAMES.index("e")]
    assert np.allclose(q.gap_normal, -e * impact.approach_speed, rtol=0, atol=1e-9)


def test_ees_splits_the_energy_lost_by_the_crush_energies(twin):
    scenario = replace(twin, crush={"A": 0.3, "B": 0.2})  # [m]
    rng = np.random.default_rng(SEED + 1)
    rows = random_rows(scenario, rng, 500)
    q, impact, _ = quantities_of(scenario, rows)
    k_a, k_b = rows[:, PARAMETER_NAMES.index("K_A")], rows[:, PARAMETER_NAMES.index("K_B")]
    crush_a, crush_b = 0.5 * k_a * 0.3**2, 0.5 * k_b * 0.2**2  # eq. (1)
    assert np.allclose(q.crush_energy["A"], crush_a) and np.allclose(q.crush_energy["B"], crush_b)
    lost = np.maximum(impact.energy_lost, 0.0)
    assert np.allclose(q.energy_share["A"] + q.energy_share["B"], lost, rtol=1e-12, atol=1e-9)
    assert np.allclose(q.energy_share["A"] * crush_b, q.energy_share["B"] * crush_a, rtol=1e-9)
    for side in ("A", "B"):
        mass = scenario.vehicles[side].pre.mass
        assert np.allclose(0.5 * mass * q.ees[side] ** 2, q.energy_share[side], rtol=1e-12)
        assert np.all(q.ees[side] <= q.ees_upper_bound[side] + 1e-12)
    assert quantities_record(q, 3)["ees_split"].startswith("energy lost split")


def test_without_crush_data_the_split_is_not_determined(twin):
    rows = random_rows(twin, np.random.default_rng(SEED + 2), 50)
    q, impact, _ = quantities_of(twin, rows)
    assert not q.split_by_crush
    assert np.all(np.isnan(q.ees["A"])) and np.all(np.isnan(q.ees["B"]))
    total_mass = twin.vehicles["A"].pre.mass + twin.vehicles["B"].pre.mass
    lost = np.maximum(impact.energy_lost, 0.0)
    assert np.allclose(0.5 * total_mass * q.ees_total**2, lost, rtol=1e-12)
    record = quantities_record(q, 0)
    assert record["A"]["ees_kmh"] is None
    assert record["ees_split"].startswith("not determined")
    json.dumps(record, allow_nan=False)  # JSON-ready: no NaN left


def test_rows_of_a_batch_match_the_single_case_record(twin):
    rows = random_rows(twin, np.random.default_rng(SEED + 3), 20)
    q, _, _ = quantities_of(twin, rows)
    assert quantities_record(quantities_of_rows(twin, rows), 5) == quantities_record(q, 5)
    columns = scalar_columns(q)
    assert all(c.shape == (20,) for c in columns.values())
    picked = q.take(np.array([7]))
    single = quantities_of(twin, rows[7])[0]
    assert quantities_record(picked) == quantities_record(single)
    named = dict(zip(PARAMETER_NAMES, rows[7], strict=True))
    case = simulate_case(twin, named, engine="batch")
    assert case.impact["quantities"] == quantities_record(single)


def test_terminal_table_shows_ees_with_crush_data_and_says_so_without(twin):
    from crashrecon.tools.terminal import impact_table

    row = named_to_row(parameters(K_A=8e5, K_B=5e5, V_A=12.0, V_B=6.0))
    scenario = posed(replace(twin, crush={"A": 0.25, "B": 0.15}), (-1.8, 0.0, 0.0),
                     (1.7, 0.0, 180.0))
    with_crush = quantities_record(quantities_of(scenario, row)[0])
    lines = impact_table(with_crush).splitlines()
    assert lines[1].split()[-1] == f"{with_crush['A']['ees_kmh']:.1f}"  # A's EES column
    assert "split by the crush energies" in lines[3]
    without = impact_table(quantities_record(quantities_of(posed(twin, (-1.8, 0.0, 0.0),
                                                                 (1.7, 0.0, 180.0)), row)[0]))
    assert without.splitlines()[1].split()[-1] == "-"
    assert "not determined" in without
