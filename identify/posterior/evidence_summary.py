"""How the posterior fits each evidence item: posterior.json's ``evidence`` list.

The model's value of every item for every kept draw (``draw_predictions``: the draws
re-simulated once, with the mark points, in the batch engine) gives per item its
median and 90 % interval, the median standardised residual ``z`` and the posterior
predictive p-value (``evidence_terms.predictive_p_value``).  An item that no draw
reproduces is named in a warning (``misfits``), not silently outweighed by the rest.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from crashrecon.identify.posterior.evidence_terms import (
    mark_layout,
    predict,
    predictive_p_value,
    standardised,
)
from crashrecon.sim.case import simulate_cases
from crashrecon.sim.evidence import EvidenceItem
from crashrecon.sim.scenario import Scenario

MISFIT_P = 0.01  # [-] below it, the draws do not reproduce the item at its stated sd


def draw_predictions(scenario: Scenario, draws: np.ndarray) -> np.ndarray | None:
    """(N, items) each item's predicted value for each draw; None without evidence.

    The draws have a finite likelihood, so every one is physically consistent and comes
    to rest; the batch engine gives each vehicle the same numbers whatever the batch.
    """
    if scenario.evidence is None:
        return None
    draws = np.atleast_2d(draws)
    layout = mark_layout(scenario)
    distance = None
    if layout is not None and draws.shape[0]:
        batch = simulate_cases(scenario, draws, marks=layout)
        distance = np.full((draws.shape[0], len(layout.slots)), np.nan)
        if batch.rest is not None and batch.rest.mark_distance is not None:
            distance[batch.consistent] = batch.rest.mark_distance
    elif layout is not None:
        distance = np.zeros((0, len(layout.slots)))
    return predict(scenario, draws, distance)


def item_summary(item: EvidenceItem, predicted: np.ndarray) -> dict[str, Any]:
    """One entry of posterior.json's ``evidence`` list."""
    finite = predicted[np.isfinite(predicted)]
    entry = item.to_dict()
    if finite.size == 0:
        entry.update(predicted=None, z=None, p_value=None)
        return entry
    low, median, high = np.quantile(finite, [0.05, 0.5, 0.95])
    entry["predicted"] = {"median": float(median), "interval_90": [float(low), float(high)]}
    entry["z"] = float(np.median(standardised(item, finite)))
    entry["p_value"] = predictive_p_value(item, finite)
    return entry


def evidence_record(scenario: Scenario, predicted: np.ndarray | None) -> list[dict[str, Any]]:
    """posterior.json's ``evidence``: one entry per item, in ``Evidence.items()`` order."""
    if scenario.evidence is None or predicted is None:
        return []
    return [item_summary(item, predicted[:, j])
            for j, item in enumerate(scenario.evidence.items())]


def describe(entry: dict[str, Any]) -> str:
    """A short name of an item, e.g. "EDR delta-V forward of B", "mark 2 (A FL)"."""
    kind, vehicle = entry["kind"], entry["vehicle"]
    if kind == "edr_speed":
        return f"EDR speed of {vehicle}"
    if kind == "edr_delta_v":
        return f"EDR delta-V {entry['component']} of {vehicle}"
    if kind == "mark":
        x, y = entry["point_m"]
        return f"mark of {vehicle} {entry['wheel']} at ({x:g}, {y:g}) m"
    return f"crush energy of {vehicle}" + (" (lower bound)" if entry.get("lower_bound") else "")


def misfits(record: list[dict[str, Any]]) -> list[tuple[str, float]]:
    """(message, p-value) of every item the draws do not reproduce (p below MISFIT_P)."""
    found = []
    for i, entry in enumerate(record):
        p = entry.get("p_value")
        if p is None or p >= MISFIT_P:
            continue
        found.append((f"evidence item {i} ({describe(entry)}): measured {entry['measured']:g} "
                      f"{entry['unit']}, the draws predict {entry['predicted']['median']:.4g} "
                      f"(z {entry['z']:.2f}, predictive p = {p:.3g}): the posterior does not "
                      "reproduce it; check the item, its sd, and the reading of the scene",
                      p))
    return found
