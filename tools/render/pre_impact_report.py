"""The report's "Before the impact": V0, the diagram, each probability in one sentence.

Read from posterior.json's ``pre_impact`` and the draws.csv beside it
(identify.posterior.pre_impact, docs/pre_impact.md); a record without it adds nothing.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from html import escape
from pathlib import Path

import numpy as np
from crashrecon.sim.scenario import SIDES

KMH = 3.6  # [km/h per m/s]


def pre_impact_records(records: list) -> list:
    return [r for r in records if r.kind == "posterior" and isinstance(
        r.data.get("pre_impact"), Mapping) and r.data["pre_impact"]]


def before_the_impact(records: list, *, figure, png_of) -> str:
    """The section's body, or "" when no record has a pre_impact answer.

    ``figure`` and ``png_of`` are the report's own helpers (a captioned image, a PNG).
    """
    parts = []
    for record in pre_impact_records(records):
        name = str(record.data.get("scenario_name") or "posterior")
        columns = read_columns(record.draws) if record.draws is not None else None
        for side in SIDES:
            entry = record.data["pre_impact"].get(side)
            if not isinstance(entry, Mapping):
                continue
            parts.append(f"<h3>Vehicle {side} <small>(<code>{escape(str(record.path))}</code>)"
                         "</small></h3>")
            parts.append("<ul>" + "".join(f"<li>{s}</li>" for s in sentences(side, entry))
                         + "</ul>")
            parts.append(diagram(columns, side, entry, name, figure=figure, png_of=png_of,
                                 draws=record.draws))
            parts.append("<p class=\"note\">Assumptions: " + "; ".join(
                escape(a) for a in entry.get("assumptions") or []) + ".</p>")
    return "".join(parts)


def _p(value: object, error: object) -> str:
    if not isinstance(value, int | float):
        return "not defined"
    if not isinstance(error, int | float):
        return f"<b>{value:.2f}</b>"
    places = 2 if error >= 0.005 else 3  # 0.999 +- 0.001 must not read 1.00 +- 0.00
    return f"<b>{value:.{places}f}</b> (&#177; {error:.{places}f}, Monte Carlo)"


def sentences(side: str, entry: Mapping) -> list[str]:
    """Each answer in one plain sentence."""
    v0 = entry["speed_at_braking_onset_mps"]
    low, high = v0["interval_90"]
    limit = entry["speed_limit_kmh"]
    errors = entry.get("mc_error") or {}
    lines = [
        f"When {side} began to brake it was doing about <b>{v0['median'] * KMH:.0f} km/h</b> "
        f"({v0['median']:.1f} m/s); 90 % of the reconstructions lie between "
        f"{low * KMH:.0f} and {high * KMH:.0f} km/h.",
        f"The probability that {side} was faster than the {limit:g} km/h limit when braking "
        f"began is {_p(entry['p_speeding'], errors.get('p_speeding'))}.",
        f"The probability that {side}, driving at {limit:g} km/h and reacting in the same way "
        "from the moment the driver perceived the danger, would have stopped before the point "
        f"of impact is {_p(entry['p_avoidable_at_limit'], errors.get('p_avoidable_at_limit'))}.",
    ]
    if isinstance(entry.get("p_necessity"), int | float):
        lines.append(f"If {side} was speeding, the probability that the crash would not have "
                     "happened at the limit (Davis's probability of necessity) is "
                     f"{_p(entry['p_necessity'], errors.get('p_necessity'))}.")
    else:
        lines.append(f"No reconstruction has {side} over the limit, so the probability that "
                     "the crash would not have happened at the limit, given speeding, is not "
                     "defined.")
    return lines


def read_columns(path: Path) -> dict[str, np.ndarray] | None:
    try:
        with path.open(encoding="utf-8", newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader)
            rows = [[float(x) for x in row] for row in reader]
    except (OSError, StopIteration, ValueError):
        return None
    if not rows or any(len(row) != len(header) for row in rows):
        return None
    table = np.array(rows)
    return {name: table[:, k] for k, name in enumerate(header)}


def diagram(columns, side: str, entry: Mapping, name: str, *, figure, png_of, draws) -> str:
    needed = (f"V_{side}", f"V0_{side}", f"drag_factor_{side}", f"reaction_time_{side}_s",
              f"perception_distance_{side}_m")
    if columns is None or not all(k in columns for k in needed):
        return (f"<p>No draws.csv with {side}'s pre-impact columns beside the record: no "
                "time-distance diagram.</p>")
    from crashrecon.tools.render.pre_impact_plots import time_distance_figure

    limit = float(entry["speed_limit_mps"])
    png = png_of(time_distance_figure(columns, side, limit,
                                      title=f"{name}: {side}'s approach to O"))
    return figure(png, f"Distance of {side} before the point of impact O against the time "
                  "since the driver perceived the danger: the reconstructed approach (blue: "
                  "the speed at braking onset kept for the reaction time, then braking down "
                  "to the speed at impact at O) and the same driver at the "
                  f"{entry['speed_limit_kmh']:g} km/h limit from the same point (green: a "
                  "curve that levels off above 0 stops before O); lines the median, bands "
                  f"5-95 % of the draws (drawn from <code>{escape(str(draws))}</code>).")
