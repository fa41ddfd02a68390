"""The report's table of the evidence beside the rest poses and how the posterior fits it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from html import escape

from crashrecon.identify.posterior.evidence_summary import MISFIT_P, describe

_DECIMALS = {"km/h": 1, "m": 2, "J": -2}  # a recorder's 0.1 km/h, a survey's cm, 100 J


def _value(value: object, unit: str) -> str:
    if not isinstance(value, int | float):
        return "&#8211;"
    decimals = _DECIMALS.get(unit, 3)
    text = f"{round(value, decimals):,.0f}" if decimals < 0 else f"{value:.{decimals}f}"
    return text.replace("-", "&#8722;")


def evidence_html(entries: Sequence[Mapping], table) -> str:
    """The evidence used and each item's fit; ``table`` is the report's table builder."""
    rows = []
    for i, entry in enumerate(entries):
        unit = str(entry.get("unit", ""))
        predicted = entry.get("predicted") or {}
        low, high = (predicted.get("interval_90") or [None, None])[:2]
        measured = _value(entry.get("measured"), unit)
        if entry.get("kind") == "mark":
            measured = f"0 (passes through the point; sd {_value(entry.get('sd'), unit)})"
        else:
            measured += f" &#177; {_value(entry.get('sd'), unit)}"
        p = entry.get("p_value")
        verdict = ("not reproduced" if isinstance(p, int | float) and p < MISFIT_P
                   else "reproduced" if isinstance(p, int | float) else "&#8211;")
        z = entry.get("z")
        rows.append((str(i), escape(describe(entry)), measured,
                     f"{_value(predicted.get('median'), unit)} ({_value(low, unit)} &#8211; "
                     f"{_value(high, unit)})", escape(unit),
                     f"{z:.2f}".replace("-", "&#8722;") if isinstance(z, int | float) else "",
                     f"{p:.2f}" if isinstance(p, int | float) else "", verdict))
    note = ('<p class="note">Each item is an independent normal term of the likelihood beside '
            "the rest poses (docs/evidence.md). Predicted: the model's value over the posterior "
            "draws, median and 90 % interval; for a mark, the nearest approach of the wheel's "
            "path to the point. z: median of (predicted &#8722; measured) / sd. p: posterior "
            f"predictive p-value; below {MISFIT_P:g} the draws do not reproduce the item.</p>")
    return table(("#", "evidence", "measured", "predicted (90 %)", "unit", "z", "p", "fit"),
                 rows) + note
