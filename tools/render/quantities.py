"""Plain names, units and precision of what the records hold: one table for the report and
the terminal.

Each record key a person reads (a parameter, an impact quantity, a run-out setting) maps
once to a ``Quantity``: its plain name, the symbol as the scenario and ``--exceed`` spell
it, the unit it is shown in and its decimals.  The numbers are formatted here, so the
report and the terminal agree: fixed decimals per quantity (the median and both ends of
an interval alike), but never finer than the figure's Monte Carlo error allows
(``places_allowed``), thousands separators, and never exponent notation.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass

from crashrecon.sim.conditions import PARAMETER_UNITS

KMH = 3.6  # [km/h per m/s]
# decimals by unit: a speed to the cm/s, an angle to the tenth of a degree, a yaw rate to
# the mrad/s, a ratio (friction, restitution) to three places
UNIT_DECIMALS = {"m/s": 2, "km/h": 1, "m": 2, "deg": 1, "rad/s": 3, "-": 3, "kJ": 1,
                 "J": 0, "N s": 0, "N/m": 0, "kg": 0, "kg m²": 0, "mm": 0, "ms": 1,
                 "s": 2, "%": 0, "cost": 2}  # fmt: skip
MISSING = "—"  # a value the record does not hold (None, NaN)


@dataclass(frozen=True)
class Quantity:
    """How one record key reads: ``name`` in plain words, ``symbol`` as the files spell it
    (``V_A``; empty: none), ``unit`` as shown and ``decimals`` (None: by magnitude)."""

    name: str
    symbol: str = ""
    unit: str = "-"
    decimals: int | None = None
    scale: float = 1.0  # shown value = record value * scale (J -> kJ: 1e-3)

    @property
    def symbol_html(self) -> str:
        return symbol_html(self.symbol)

    def places(self, *values: object) -> int:
        """The decimals of these values: the quantity's own, else by the largest magnitude."""
        if self.decimals is not None:
            return self.decimals
        return decimals_for(*(v * self.scale for v in finite(values)))

    def text(self, value: object, *, unit: bool = False, places: int | None = None) -> str:
        """``value`` formatted (scaled, fixed decimals), with the unit when ``unit``."""
        if not is_number(value):
            return MISSING
        shown = fixed(float(value) * self.scale, self.places(value) if places is None else places)
        return f"{shown} {self.unit}" if unit and self.unit != "-" else shown

    def interval(self, low: object, high: object, *, sep: str = " – ",
                 places: int | None = None) -> str:  # fmt: skip
        """``low – high`` with the same decimals on both ends."""
        if not (is_number(low) and is_number(high)):
            return MISSING
        places = self.places(low, high) if places is None else places
        return f"{self.text(low, places=places)}{sep}{self.text(high, places=places)}"

    def places_allowed(self, *values: object, errors: Iterable[object] = ()) -> int:
        """The decimals of ``values``, but no finer than their Monte Carlo ``errors`` allow."""
        places = self.places(*values)
        known = [abs(float(e)) * self.scale for e in errors if is_number(e) and float(e) > 0]
        return min(places, error_places(max(known))) if known else places

    def error_text(self, error: object) -> str:
        """A Monte Carlo error to its own precision (one significant digit, two from 1)."""
        if not (is_number(error) and float(error) > 0):
            return MISSING
        return fixed(float(error) * self.scale, max(error_places(float(error) * self.scale), 0))


def is_number(value: object) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value))  # fmt: skip


def finite(values: Iterable[object]) -> list[float]:
    return [float(v) for v in values if is_number(v)]


def decimals_for(*values: float) -> int:
    """Decimals that show these values sensibly without an exponent: 0 from 1000 up, 1 from
    100, 2 from 1, else enough for three significant digits of the largest."""
    largest = max((abs(v) for v in values), default=0.0)
    if largest >= 1000:
        return 0
    if largest >= 100:
        return 1
    if largest >= 1 or largest == 0:
        return 2
    return min(2 - math.floor(math.log10(largest)), 9)


def error_places(error: float) -> int:
    """The decimals a Monte Carlo error allows: down to its first significant digit, or
    its second when the first is a 1 (0.056 -> 2, 0.012 -> 3, 0.4 -> 1, 3.2 -> 0)."""
    first = math.floor(math.log10(error))
    leading = int(error / 10.0**first + 1e-9)
    return max(0, -first + (1 if leading == 1 else 0))


def fixed(value: float, places: int) -> str:
    """``value`` with ``places`` decimals and thousands separators; never an exponent, never
    "-0.0" (a rounded zero has no sign)."""
    text = f"{value:,.{places}f}"
    if text.startswith("-") and not any(c in "123456789" for c in text):
        text = text[1:]
    return text


def plain(value: object) -> str:
    """A value as a person typed it (a bound, a prior's mean): at most 10 decimals, no
    trailing zeros, no exponent."""
    if not is_number(value):
        return MISSING if value is None else str(value)
    text = f"{float(value):,.10f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def symbol_html(symbol: str) -> str:
    """``V_A`` as V<sub>A</sub>, ``lambda`` as λ, ``omega_A`` as ω<sub>A</sub> (italic)."""
    if not symbol:
        return ""
    head, _, tail = symbol.partition("_")
    head = {"lambda": "λ", "omega": "ω"}.get(head, head)
    return f"<i>{head}</i><sub>{tail}</sub>" if tail else f"<i>{head}</i>"


# ---- the 13 unknowns --------------------------------------------------------------------------

_PLAIN = {
    "a_deg": ("impact-surface angle", "a"),
    "e": ("restitution", "e"),
    "lambda": ("impulse ratio (tangential / normal)", "lambda"),
    "K_A": ("crush stiffness of A", "K_A"),
    "K_B": ("crush stiffness of B", "K_B"),
    "f_A": ("tyre-road friction of A", "f_A"),
    "f_B": ("tyre-road friction of B", "f_B"),
    "V_A": ("speed of A before the impact", "V_A"),
    "V_B": ("speed of B before the impact", "V_B"),
    "dir_A_deg": ("direction of A's velocity", "dir_A"),
    "dir_B_deg": ("direction of B's velocity", "dir_B"),
    "omega_A": ("yaw rate of A before the impact", "omega_A"),
    "omega_B": ("yaw rate of B before the impact", "omega_B"),
}  # fmt: skip
PARAMETERS = {key: Quantity(name, symbol, PARAMETER_UNITS[key],
                            UNIT_DECIMALS.get(PARAMETER_UNITS[key]))
              for key, (name, symbol) in _PLAIN.items()}  # fmt: skip


def parameter(key: str) -> Quantity:
    """The quantity of a parameter name; an unknown name reads as itself."""
    return PARAMETERS.get(key) or Quantity(key.replace("_", " "), key)


# ---- the impact, over the posterior draws (identify.posterior.summary.impact_summary) ----------

_SUFFIX_UNITS = (("_m_s", "m/s"), ("_kmh", "km/h"), ("_deg", "deg"), ("_N_s", "N s"),
                 ("_J", "J"), ("_m", "m"), ("_s", "s"))  # fmt: skip
_IMPACT = {
    "impulse_N_s": Quantity("impulse of the impact", "", "N s", 0),
    "energy_lost_J": Quantity("energy lost in the impact", "", "kJ", 1, 1e-3),
    "ees_total_kmh": Quantity("energy equivalent speed of the loss (both masses)", "", "km/h",
                              1),
    "common_velocity_gap_m_s": Quantity("velocity gap at O after the impact (0: a common "
                                        "velocity)", "", "m/s", 2),
}  # fmt: skip
_PER_SIDE = {"delta_v": "change of velocity of {} (delta-V)",
             "pdof_signed": "direction of the impact force on {} (PDOF)",
             "ees": "energy equivalent speed of {} (EES)"}  # fmt: skip


def impact_quantity(key: str) -> Quantity:
    """The plain quantity of an ``impact`` key of posterior.json (unknown keys by suffix)."""
    match = re.fullmatch(r"(delta_v|pdof_signed|ees)_([AB])_(m_s|kmh|deg)", key)
    if match:
        what, side, unit = match.groups()
        shown = {"m_s": "m/s", "kmh": "km/h", "deg": "deg"}[unit]
        return Quantity(_PER_SIDE[what].format(side), "", shown,
                        0 if what == "pdof_signed" else UNIT_DECIMALS[shown])  # fmt: skip
    if key in _IMPACT:
        return _IMPACT[key]
    for suffix, unit in _SUFFIX_UNITS:
        if key.endswith(suffix):
            stem = key[: -len(suffix)].replace("_", " ")
            if unit == "J":
                return Quantity(stem, "", "kJ", 1, 1e-3)
            return Quantity(stem, "", unit, UNIT_DECIMALS.get(unit))
    return Quantity(key.replace("_", " "))


# ---- run-out settings (sim.settings.RunoutSettings) and the error model ------------------------

SETTINGS = {
    "dt": Quantity("time step", "", "ms", None, 1e3),
    "max_time": Quantity("longest run-out simulated", "", "s", None),
    "rest_speed": Quantity("at rest below a speed of", "", "m/s", None),
    "rest_yaw_rate": Quantity("and a yaw rate of", "", "rad/s", None),
    "regularisation_speed": Quantity("Coulomb friction smoothed below", "", "m/s", None),
    "trace_every": Quantity("trajectory kept every", "", "steps", 0),
}  # fmt: skip
INTEGRATORS = {"trapezoid": "the trapezoid scheme (second order)",
               "euler": "Euler's scheme (first order, Chipmunk's own)"}  # fmt: skip
UNCERTAINTY = {
    "position_sd_m": Quantity("sd of each rest position coordinate", "", "m", 2),
    "yaw_sd_deg": Quantity("sd of each rest yaw", "", "deg", 1),
}  # fmt: skip
