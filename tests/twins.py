"""Twins made by replay, shared by the momentum and inverse run-out tests.

A twin is tests/data/twin.yaml (A along +x, B along -y into A's front-right) with a straight
approach (velocities along the headings, no yaw rate) at a known friction, replayed with pymunk
exactly as ``crashrecon replay`` does; its rest poses are the replay's, and the friction bounds
are fixed at the known values.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from crashrecon.sim.case import CaseRecord, simulate_case
from crashrecon.sim.scenario import SIDES, Scenario, load_scenario

TWIN = Path(__file__).parent / "data" / "twin.yaml"

# (V_A [m/s], V_B [m/s], a_deg, e, lambda, f_A, f_B)
TWIN_CASES = {
    "T-bone, both spin past 180 deg": (15.5, 8.5, 0.0, 0.2, 0.4, 0.8, 0.8),
    "slow, oblique surface": (12.0, 7.0, 10.0, 0.15, 0.3, 0.75, 0.85),
    "B faster, low friction": (10.0, 9.0, -10.0, 0.25, 0.5, 0.7, 0.7),
}


def replay_twin(folder: Path, case: tuple, name: str = "twin_case.yaml", *,
                omega_b: float = 0.0) -> tuple[Scenario, CaseRecord]:
    """The twin scenario written to ``folder / name`` and the replay that made it."""
    speed_a, speed_b, angle, restitution, ratio, f_a, f_b = case
    scenario = load_scenario(TWIN)
    parameters = scenario.middle()  # directions: the middle of the bounds, the yaw at impact
    parameters.update(V_A=speed_a, V_B=speed_b, a_deg=angle, e=restitution, f_A=f_a, f_B=f_b,
                      omega_A=0.0, omega_B=omega_b, **{"lambda": ratio})
    record = simulate_case(scenario, parameters, engine="pymunk")
    assert record.consistent
    doc = yaml.safe_load(TWIN.read_text())
    for s in SIDES:
        rest = record.rest[s]
        doc["rest"][s] = {"x_m": rest["x"], "y_m": rest["y"], "yaw_deg": rest["yaw_deg"]}
    doc["parameters"]["f_A"], doc["parameters"]["f_B"] = f_a, f_b  # known friction
    path = folder / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_scenario(path), record
