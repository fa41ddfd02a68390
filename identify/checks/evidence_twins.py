"""The evidence of a calibration twin, drawn from its truth with the stated noise.

A scenario with an ``evidence:`` section is calibrated on twins that carry evidence of the
same kinds, made from each twin's truth as the likelihood says a measurement is made
(docs/evidence.md, "Calibration twins"):

* EDR speed: the true speed plus normal noise of the stated sd;
* EDR delta-V: each true component plus normal noise of sd ``fraction x |true|``, at least
  1 km/h (the likelihood then takes its sd from the twin's measured value, as for a case);
* mark point: a point of the true path of the marked wheel, at a uniform share of the
  run-out's trace between 25 % and 75 % of its points (a mark lies along the path, not at
  its ends), moved by normal noise of the stated sd in x and in y;
* crush energy: the energy the true impulse dissipates, split between the vehicles in the
  shares of the scenario's measured energies, each share plus normal noise of the
  vehicle's sd in J (held as the scenario states it); with one vehicle's crush only, its
  true share is uniform on [0, 1] (the likelihood's own assumption) before the noise.

The randomness is the twin's own stream (``calibration.twin_rng(seed, i, 3)``), so a twin
of a scenario without evidence is what it was before.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from crashrecon.sim.case import COLUMN, quantities_of_rows
from crashrecon.sim.evidence import (
    DELTA_V_SD_FLOOR_KMH,
    CrushRecord,
    Evidence,
    MarkPoint,
)
from crashrecon.sim.impact_quantities import KMH_PER_MS
from crashrecon.sim.mark_paths import wheel_paths
from crashrecon.sim.scenario import Scenario

MARK_SHARE = (0.25, 0.75)  # [-] where along the true path a twin's mark point is taken


def twin_evidence(scenario: Scenario, truth: np.ndarray, rng: np.random.Generator
                  ) -> Evidence | None:
    """The evidence of a twin of truth ``truth`` (13,), each item as the scenario's."""
    evidence = scenario.evidence
    if evidence is None:
        return None
    row = np.atleast_2d(truth)
    quantities = quantities_of_rows(scenario, row)
    edr = {}
    for side, record in evidence.edr.items():
        speed = delta_v = None
        if record.speed_kmh is not None:
            speed = float(row[0, COLUMN[f"V_{side}"]] * KMH_PER_MS
                          + rng.normal(0.0, record.speed_sd_kmh))
        if record.delta_v_kmh is not None:
            true = quantities.delta_v_body[side][0] * KMH_PER_MS
            sd = np.maximum(record.delta_v_sd_fraction * np.abs(true), DELTA_V_SD_FLOOR_KMH)
            noisy = true + rng.normal(0.0, sd)
            delta_v = (float(noisy[0]), float(noisy[1]))
        edr[side] = dataclasses.replace(record, speed_kmh=speed, delta_v_kmh=delta_v)
    marks = _twin_marks(scenario, row, evidence.marks, rng)
    crush = _twin_crush(evidence.crush, float(quantities.energy_lost[0]), rng)
    return Evidence(edr=edr, marks=marks, crush=crush)


def _twin_marks(scenario: Scenario, row: np.ndarray, marks: tuple[MarkPoint, ...],
                rng: np.random.Generator) -> tuple[MarkPoint, ...]:
    if not marks:
        return ()
    paths = wheel_paths(scenario, row, list(dict.fromkeys((m.vehicle, m.wheel) for m in marks)))
    drawn = []
    for mark in marks:
        path = paths[mark.vehicle, mark.wheel][0]
        at = int(rng.uniform(*MARK_SHARE) * (len(path) - 1))
        x, y = path[at] + rng.normal(0.0, mark.sd, 2)
        drawn.append(dataclasses.replace(mark, point=(float(x), float(y))))
    return tuple(drawn)


def _twin_crush(crush: dict[str, CrushRecord], lost: float, rng: np.random.Generator
                ) -> dict[str, CrushRecord]:
    if not crush:
        return {}
    sides = sorted(crush)
    if len(sides) == 1:
        shares = {sides[0]: rng.uniform(0.0, 1.0)}
    else:
        total = sum(crush[s].energy for s in sides)
        shares = {s: crush[s].energy / total for s in sides}
    return {s: CrushRecord(energy=shares[s] * lost + rng.normal(0.0, crush[s].sd),
                           sd=crush[s].sd, source=crush[s].source) for s in sides}

