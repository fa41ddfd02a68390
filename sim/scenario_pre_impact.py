"""The ``pre_impact:`` section of a scenario: what happened before the impact (docs/pre_impact.md).

Only the *reading* lives here, like the rest of the format; what the section *does*
(the draws, V0, the stopping distance at the limit) is ``identify.posterior.pre_impact``.
The section is optional and per vehicle; a vehicle without it gets no pre-impact answer::

    pre_impact:
      A:
        braking_distance_m: {normal: [14.0, 0.5]}   # skid marks before O
        drag_factor: {uniform: [0.55, 0.75]}        # deceleration over g on that distance
        reaction_time_s: {lognormal: [1.5, 0.25]}   # perception-reaction time
        speed_limit_kmh: 50

Each of the first three is a number (exact) or a prior: ``{uniform: [low, high]}``,
``{normal: [mean, sd]}`` (truncated to the quantity's physical range) or
``{lognormal: [median, sigma_of_log]}``.  The speed limit is a number: it is the law at
the place, not a measurement with an error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from crashrecon.sim.scenario_reader import Reader

__all__ = ["DOMAINS", "KMH", "QuantitySpec", "VehiclePreImpact", "read_pre_impact"]

KINDS = ("fixed", "uniform", "normal", "lognormal")
QUANTITY_KEYS = ("braking_distance_m", "drag_factor", "reaction_time_s")
VEHICLE_KEYS = (*QUANTITY_KEYS, "speed_limit_kmh", "notes")
KMH = 1.0 / 3.6  # [m/s per km/h]


@dataclass(frozen=True)
class Domain:
    """The physical range of a quantity: low <= x <= high (low excluded when ``open_low``)."""

    low: float
    high: float
    open_low: bool
    unit: str  # as written in prose: "m", "s", "" (dimensionless)
    what: str  # the words of an error message

    def admits(self, x: float) -> bool:
        above = x > self.low if self.open_low else x >= self.low
        return above and x <= self.high

    def text(self) -> str:
        return f"{'(' if self.open_low else '['}{self.low:g}, {self.high:g}]"


# the upper limits catch unit slips (millimetres, milliseconds), not unusual cases
DOMAINS = {
    "braking_distance_m": Domain(0.0, 1000.0, False, "m", "a distance"),
    # above 1.5 g no tyre on a road decelerates a car (race tyres on dry asphalt reach ~1.3)
    "drag_factor": Domain(0.0, 1.5, True, "", "a drag factor (deceleration over g)"),
    "reaction_time_s": Domain(0.0, 10.0, False, "s", "a time"),
}
SPEED_LIMIT_KMH = Domain(0.0, 300.0, True, "km/h", "a speed limit")


@dataclass(frozen=True)
class QuantitySpec:
    """One pre-impact quantity: exact (``fixed``) or a prior, in the quantity's unit.

    ``a, b``: fixed (value, value); uniform (low, high); normal (mean, sd);
    lognormal (median, sigma of the log).  Normal and lognormal are truncated to
    ``domain`` when sampled.
    """

    name: str  # the scenario key, e.g. "drag_factor"
    kind: str
    a: float
    b: float

    @property
    def domain(self) -> Domain:
        return DOMAINS[self.name]

    def to_dict(self) -> dict[str, Any]:
        if self.kind == "fixed":
            return {"kind": "fixed", "value": self.a}
        keys = {"uniform": ("low", "high"), "normal": ("mean", "sd"),
                "lognormal": ("median", "sigma_log")}[self.kind]
        return {"kind": self.kind, keys[0]: self.a, keys[1]: self.b}

    def in_words(self) -> str:
        """The prior in one phrase, e.g. "normal, mean 14 m, sd 0.5 m, truncated to [0, 1000]"."""
        unit = f" {self.domain.unit}" if self.domain.unit else ""
        if self.kind == "fixed":
            return f"exactly {self.a:g}{unit}"
        if self.kind == "uniform":
            return f"uniform on [{self.a:g}, {self.b:g}]{unit}"
        cut = f", truncated to {self.domain.text()}{unit}"
        if self.kind == "normal":
            return f"normal, mean {self.a:g}{unit}, sd {self.b:g}{unit}{cut}"
        return f"lognormal, median {self.a:g}{unit}, sd of the log {self.b:g}{cut}"


@dataclass(frozen=True)
class VehiclePreImpact:
    """One vehicle's pre-impact section (SI inside: the limit in m/s)."""

    braking_distance: QuantitySpec  # [m] d, from braking onset to O
    drag_factor: QuantitySpec  # [-] mu, deceleration over g on d
    reaction_time: QuantitySpec  # [s] t_r, perception to braking onset
    speed_limit: float  # [m/s] v_L
    notes: str = ""

    def quantities(self) -> tuple[QuantitySpec, QuantitySpec, QuantitySpec]:
        return (self.braking_distance, self.drag_factor, self.reaction_time)

    def to_dict(self) -> dict[str, Any]:
        return {**{q.name: q.to_dict() for q in self.quantities()},
                "speed_limit_kmh": self.speed_limit / KMH, "speed_limit_mps": self.speed_limit}


def read_pre_impact(r: Reader, node: dict | None,
                    sides: tuple[str, ...]) -> dict[str, VehiclePreImpact]:
    """Each vehicle's section (vehicles without one are absent); problems recorded in ``r``."""
    return r.per_vehicle(node, "pre_impact", sides, _vehicle)


def _vehicle(r: Reader, node: dict, key: str) -> VehiclePreImpact | None:
    r.known_keys(node, key, VEHICLE_KEYS, "pre_impact key")
    specs = {}
    for name in QUANTITY_KEYS:
        if name not in node:
            r.fail(f"{key}.{name}", "<missing>", "required key is missing (a number, or a "
                   "prior: uniform, normal or lognormal)")
            continue
        specs[name] = _quantity(r, node[name], f"{key}.{name}", name)
    limit = r.number(node, "speed_limit_kmh", f"{key}.speed_limit_kmh", positive=True,
                     high=SPEED_LIMIT_KMH.high, why="no road has such a limit (a unit slip?)")
    notes = r.text(node, "notes", f"{key}.notes", default="")
    if limit is None or len(specs) < 3 or any(s is None for s in specs.values()):
        return None
    return VehiclePreImpact(specs["braking_distance_m"], specs["drag_factor"],  # type: ignore[arg-type]
                            specs["reaction_time_s"], limit * KMH, notes)  # type: ignore[arg-type]


def _quantity(r: Reader, value: Any, key: str, name: str) -> QuantitySpec | None:
    domain = DOMAINS[name]
    if not isinstance(value, dict):
        number = r.check_number(value, key)
        if number is None:
            return None
        if not domain.admits(number):
            r.fail(key, value, _outside(domain))
            return None
        return QuantitySpec(name, "fixed", number, number)
    before = len(r.problems)
    r.known_keys(value, key, ("uniform", "normal", "lognormal", "notes"), "prior kind")
    kinds = [k for k in value if k in KINDS]
    if not kinds and len(r.problems) > before:
        return None  # the unknown kind is the one problem: said already
    if len(kinds) != 1:
        r.fail(key, value, "expected a number or exactly one of {uniform: [low, high]}, "
               "{normal: [mean, sd]}, {lognormal: [median, sigma_of_log]}")
        return None
    kind = kinds[0]
    pair = value[kind]
    where = f"{key}.{kind}"
    names = {"uniform": "[low, high]", "normal": "[mean, sd]",
             "lognormal": "[median, sigma_of_log]"}[kind]
    if not isinstance(pair, list) or len(pair) != 2:
        r.fail(where, pair, f"expected {names}")
        return None
    a = r.check_number(pair[0], f"{where}[0]")
    b = r.check_number(pair[1], f"{where}[1]")
    if a is None or b is None:
        return None
    if kind == "uniform":
        return _uniform(r, name, where, pair, a, b)
    if kind == "normal":
        if b <= 0.0:
            r.fail(f"{where}[1]", pair[1], "the sd must be positive")
            return None
        # the mean must be a possible value: a normal centred outside the physical range
        # is a contradiction (or a sign slip), not a prior
        if not domain.admits(a):
            r.fail(f"{where}[0]", pair[0], "the mean " + _outside(domain))
            return None
        return QuantitySpec(name, "normal", a, b)
    if b <= 0.0:
        r.fail(f"{where}[1]", pair[1], "sigma_of_log must be positive")
        return None
    if not (a > 0.0 and domain.admits(a)):
        r.fail(f"{where}[0]", pair[0], "the median of a lognormal must be positive and "
               + _outside(domain).replace("must ", "", 1))
        return None
    return QuantitySpec(name, "lognormal", a, b)


def _uniform(r: Reader, name: str, where: str, pair: list, low: float,
             high: float) -> QuantitySpec | None:
    domain = DOMAINS[name]
    if low > high:
        r.fail(where, pair, "inverted bounds: low is greater than high")
        return None
    for i, x in enumerate((low, high)):
        if not domain.admits(x):
            r.fail(f"{where}[{i}]", pair[i], _outside(domain))
            return None
    return QuantitySpec(name, "uniform", low, high)


def _outside(domain: Domain) -> str:
    unit = f" {domain.unit}" if domain.unit else ""
    return f"must lie in {domain.text()}{unit} ({domain.what})"
