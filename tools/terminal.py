"""What commands print besides progress: the short impact table and the warnings.

Numbers have the precision of ``tools.render.quantities`` (the report's): speeds 2
decimals in m/s and 1 in km/h, the impulse in N s with thousands separators, energy in kJ.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import TextIO

from crashrecon.identify.checks.findings import Finding, unique_findings
from crashrecon.sim.impact_quantities import SPLIT_BY_CRUSH
from crashrecon.sim.scenario import SIDES
from crashrecon.tools.render.quantities import impact_quantity


def _num(value: float | None, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def impact_table(quantities: dict) -> str:
    """delta-V, PDOF and EES of both vehicles from ``sim.impact_quantities.quantities_record``."""
    lines = [f"{'impact':<8}{'delta-V [m/s]':>14}{'[km/h]':>8}{'PDOF [deg]':>12}{'clock':>7}"
             f"{'EES [km/h]':>12}"]  # fmt: skip
    for s in SIDES:
        q = quantities[s]
        clock = "-" if q["pdof_clock"] is None else f"{q['pdof_clock']}h"
        speed, kmh = q["delta_v_magnitude_m_s"], q["delta_v_magnitude_kmh"]
        lines.append(f"{s:<8}{speed:>14.2f}{kmh:>8.1f}{_num(q['pdof_deg'], '.0f'):>12}"
                     f"{clock:>7}{_num(q['ees_kmh'], '.1f'):>12}")  # fmt: skip
    gap = quantities["common_velocity_at_O"]
    ees = ("EES split by the crush energies 1/2 K s^2" if quantities["ees_split"] ==
        SPLIT_BY_CRUSH else f"EES split not determined (no crush data); the total's "
        f"equivalent speed (both masses) {quantities['ees_total_kmh']:.1f} km/h")  # fmt: skip
    impulse = impact_quantity("impulse_N_s").text(quantities["impulse_N_s"], unit=True)
    energy = impact_quantity("energy_lost_J").text(quantities["energy_lost_J"], unit=True)
    lines.append(f"impulse {impulse}, energy lost {energy}; {ees}; velocity gap at O "
                 f"{gap['gap_m_s']:.2f} m/s (0 = common velocity)")  # fmt: skip
    lines.append("PDOF: where the force on the vehicle comes from, deg clockwise from straight "
                 "ahead (0 / 12h head-on, 90 / 3h from the right)")  # fmt: skip
    return "\n".join(lines)


def print_findings(findings: Iterable[Finding], stream: TextIO | None = None) -> None:
    """``warning: <message>`` on stderr, each once; ``--quiet`` does not silence them."""
    out = stream or sys.stderr
    for f in unique_findings(findings):
        print(f"warning: {f.message}", file=out)
