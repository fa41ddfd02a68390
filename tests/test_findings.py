"""The warnings (identify.checks.findings): each fires when it should, quiet on a clean case.

The clean case is the synthetic twin scenario at the middle of its bounds: driven
straight (velocity along the heading, no yaw rate), lambda 0.4, both vehicles at
rest, cost 0.5.  Each test changes one thing and expects exactly one finding.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from crashrecon.identify.checks.findings import (
    CODES,
    THRESHOLDS,
    Finding,
    findings_for,
    outside_bounds,
    scenario_findings,
    unique_findings,
)
from crashrecon.sim.case import CaseRecord
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.cli import main


def case_of(*, cost: float = 0.5, consistent: bool = True,
            at_rest: tuple[bool, bool] = (True, True),
            speed_at_cap: float | None = None) -> CaseRecord:
    """A hand-made case record (no simulation): only what the findings read is filled in."""
    rest = {side: {"x": 0.0, "y": 0.0, "yaw_deg": 0.0, "at_rest": stopped, "time": 4.0 if
                   stopped else 30.0, "speed_at_cap": None if stopped else speed_at_cap}
            for side, stopped in zip("AB", at_rest, strict=True)}
    return CaseRecord(parameters={}, consistent=consistent, impact={}, rest=rest, errors=None,
                      cost=cost, traces={})


@pytest.fixture
def clean(twin):
    return twin.middle()


def codes(found: list[Finding]) -> list[str]:
    return [f.code for f in found]


def test_clean_case_raises_nothing(twin, clean):
    assert clean["dir_A_deg"] == 0.0 and clean["dir_B_deg"] == -90.0  # along the headings
    assert findings_for(twin, clean, twin.bounds, case_of()) == []


def test_vehicle_still_moving_at_the_time_cap(twin, clean):
    (found,) = findings_for(twin, clean, twin.bounds, case_of(at_rest=(True, False),
                                                              speed_at_cap=1.23))
    assert found.code == "not_at_rest" and found.value == 1.23
    assert "vehicle B is still moving at about 1.23 m/s at the time cap of 30 s" in found.message
    assert "settings.max_time" in found.message


def test_free_rolling_vehicle_is_told_about_its_rolling_resistance(twin, clean):
    free = replace(twin.vehicles["B"], blocked=frozenset(), rolling_resistance=0.012)
    scenario = replace(twin, vehicles={**twin.vehicles, "B": free})
    (found,) = findings_for(scenario, clean, None, case_of(at_rest=(True, False)))
    assert found.value is None  # the batch engine keeps no speed at the cap
    assert "only its rolling resistance 0.012 slows it, by about 0.12 m/s^2" in found.message


def test_cost_above_one(twin, clean):
    assert findings_for(twin, clean, None, case_of(cost=THRESHOLDS.cost)) == []  # exactly 1: ok
    (found,) = findings_for(twin, clean, None, case_of(cost=1.5))
    assert found.code == "cost_above_admissible" and found.value == 1.5
    assert "(1 m, 17 deg)" in found.message


def test_parameter_near_a_bound_of_its_search_range(twin, clean):
    # omega_B searched in [-0.5, 0.5]: 2 % of the range is 0.02 rad/s
    assert findings_for(twin, {**clean, "omega_B": -0.479}, twin.bounds) == []
    (found,) = findings_for(twin, {**clean, "omega_B": -0.481}, twin.bounds)
    assert found.code == "near_bound" and found.value == -0.481
    assert "low bound -0.5" in found.message and "parameters.omega_B" in found.message
    (found,) = findings_for(twin, {**clean, "V_A": 15.9}, twin.bounds)  # [8, 16]
    assert "high bound 16" in found.message
    # a fixed parameter was not searched: K_A = 0 sits on both its bounds, silently
    assert twin.bounds["K_A"] == (0.0, 0.0)
    assert findings_for(twin, clean, twin.bounds) == []
    # no bounds (a replay of the user's own values): no bound check
    assert findings_for(twin, {**clean, "omega_B": -0.5}, None) == []


def test_pre_impact_yaw_rate_above_half_a_radian_per_second(twin, clean):
    assert findings_for(twin, {**clean, "omega_A": -THRESHOLDS.yaw_rate}, None) == []
    (found,) = findings_for(twin, {**clean, "omega_B": -1.468, "V_B": 13.4}, None)
    assert found.code == "yaw_rate" and found.value == -1.468
    # steady cornering at 13.4 m/s and 1.468 rad/s: 19.7 m/s^2 = 2.01 g
    assert "-84 deg/s" in found.message and "2.01 g" in found.message


def test_sideslip_above_ten_degrees(twin, clean):
    assert findings_for(twin, {**clean, "dir_A_deg": 9.9}, None) == []
    # B heads -90 deg: 265 deg is 5 deg off once wrapped, not 355
    assert findings_for(twin, {**clean, "dir_B_deg": 265.0}, None) == []
    (found,) = findings_for(twin, {**clean, "dir_A_deg": -12.0}, None)
    assert found.code == "sideslip" and found.value == pytest.approx(-12.0)
    assert "sideslip of -12.0 deg" in found.message


def test_impulse_ratio_above_one(twin, clean):
    assert findings_for(twin, {**clean, "lambda": 1.0}, None) == []
    (found,) = findings_for(twin, {**clean, "lambda": 1.2}, None)
    assert found.code == "impulse_ratio" and found.value == 1.2


def test_inconsistent_case(twin, clean):
    (found,) = findings_for(twin, clean, None, case_of(consistent=False))
    assert found.code == "inconsistent" and found.value is None


def test_given_values_outside_the_bounds(twin, clean):
    assert outside_bounds(clean, twin.bounds) == []
    (found,) = outside_bounds({**clean, "V_A": 20.0}, twin.bounds)
    assert found.code == "outside_bounds" and "[8, 16]" in found.message


def test_scenario_warnings_become_findings(twin, twin_document, write_variant):
    assert scenario_findings(twin) == []
    twin_document["impact"]["A"]["x_m"] = -2.3  # O 0.4 m outside A's front (tests/test_check.py)
    scenario = load_scenario(write_variant(twin_document))
    (found,) = scenario_findings(scenario)
    assert found.code == "scenario" and found.message == str(scenario.warnings[0])


def test_every_code_is_listed_and_each_finding_is_kept_once():
    one, other = Finding("yaw_rate", "a", 1.0), Finding("sideslip", "b", 2.0)
    assert unique_findings([one, other, one]) == [one, other]
    assert one.to_dict() == {"code": "yaw_rate", "message": "a", "value": 1.0}
    assert {"not_at_rest", "cost_above_admissible", "near_bound", "yaw_rate", "sideslip",
            "impulse_ratio", "inconsistent"} <= set(CODES)


def test_replay_prints_the_impact_table_and_records_the_warnings(capsys, tmp_path: Path,
                                                                 twin_path):
    out = tmp_path / "out"
    argv = ["replay", str(twin_path), "--engine", "batch", "--set", "omega_A=0.6", "--out",
            str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr()
    assert "PDOF [deg]" in printed.out and "delta-V [m/s]" in printed.out
    record = json.loads((out / "replay.json").read_text(encoding="utf-8"))
    by_code = {w["code"]: w for w in record["warnings"]}
    assert set(by_code) >= {"outside_bounds", "yaw_rate"}
    assert by_code["yaw_rate"]["value"] == 0.6
    assert printed.err.count(by_code["yaw_rate"]["message"]) == 1  # printed once
    quantities = record["impact"]["quantities"]
    assert quantities["A"]["pdof_clock"] in range(1, 13)
    assert math.isclose(quantities["A"]["delta_v_magnitude_kmh"],
                        3.6 * quantities["A"]["delta_v_magnitude_m_s"])


def test_replay_of_a_vehicle_that_never_stops(capsys, tmp_path: Path, twin_document,
                                              write_variant):
    twin_document["vehicles"]["B"]["blocked_wheels"] = []
    twin_document["settings"] = {"max_time_s": 0.5}
    path = write_variant(twin_document)
    assert main(["replay", str(path), "--out", str(tmp_path / "out")]) == 0  # pymunk: a trace
    record = json.loads((tmp_path / "out" / "replay.json").read_text(encoding="utf-8"))
    (found,) = [w for w in record["warnings"]
                if w["code"] == "not_at_rest" and "vehicle B" in w["message"]]
    assert record["rest"]["B"]["at_rest"] is False
    assert found["value"] == record["rest"]["B"]["speed_at_cap"] > 1.0  # still rolling fast
    assert "vehicle B is still moving" in capsys.readouterr().err
