"""The scenario's ``evidence:`` section: EDR speed and delta-V, tyre-mark points, crush energy.

Only the *reading* lives here, like the rest of the format (docs/evidence.md says what
each item means to the posterior).  The section is optional; without it the scenario
is what it was before the section existed.

    evidence:
      edr:                       # per vehicle, each key optional
        B: {speed_kmh: 30.6, speed_sd_kmh: 1.0, delta_v_kmh: [-28.0, 6.0],
            delta_v_sd_fraction: 0.10}
      marks:                     # points of tyre marks of the run-out
        - {vehicle: A, wheel: FL, x_m: 2.9, y_m: 1.4, sd_m: 0.3}
      crush:                     # energy absorbed in crush, per vehicle
        A: {energy_J: 60000, sd_J: 15000}
        B: {crash3: {width_m: 1.5, depths_m: [...six...], A_N_per_m: .., B_N_per_m2: ..},
            sd_fraction: 0.2}

``Evidence.items()`` flattens the section into scalar items, the order of posterior.json's
``evidence`` list and of draws.csv's ``ev_<i>`` columns: EDR items vehicle by vehicle
(speed, delta-V forward, delta-V left), the marks in the file's order, then the crush.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from crashrecon.sim.crash3 import DEPTHS, crash3_energy
from crashrecon.sim.scenario_reader import Reader
from crashrecon.sim.vehicle import WHEELS

SIDES = ("A", "B")  # sim.scenario.SIDES (that module imports this one)
MARK_POINTS = (*WHEELS, "cg")  # a wheel's centre, or the run-out vehicle's CG
KINDS = ("edr_speed", "edr_delta_v", "mark", "crush_energy")

# defaults of the key table, from the EDR rule 49 CFR 563, Table III
DEFAULT_SPEED_SD_KMH = 1.0  # [km/h] +-1 km/h
DEFAULT_DELTA_V_SD_FRACTION = 0.10  # [-] +-10 %
DELTA_V_SD_FLOOR_KMH = 1.0  # [km/h] the rule's resolution: no delta-V sd below it
DEFAULT_CRUSH_SD_FRACTION = 0.20  # [-] crush energy is evidence with a wide, honest sd

_SPEED_LIMIT_KMH = 400.0  # [km/h] beyond: a unit slip, no road vehicle
_COORDINATE_LIMIT = 10_000.0  # [m] sim.scenario's limit on any position
_EDR_KEYS = ("speed_kmh", "speed_sd_kmh", "delta_v_kmh", "delta_v_sd_fraction", "notes")
_MARK_KEYS = ("vehicle", "wheel", "x_m", "y_m", "sd_m", "notes")
_CRUSH_KEYS = ("energy_J", "crash3", "sd_J", "sd_fraction", "notes")
_CRASH3_KEYS = ("width_m", "depths_m", "A_N_per_m", "B_N_per_m2", "notes")


@dataclass(frozen=True)
class EdrRecord:
    """One vehicle's event data recorder: speed at impact and delta-V, each optional."""

    speed_kmh: float | None  # [km/h] recorded pre-crash speed, read as the speed at impact
    speed_sd_kmh: float  # [km/h]
    delta_v_kmh: tuple[float, float] | None  # [km/h] body frame at impact: forward, left
    delta_v_sd_fraction: float  # [-] of each measured component, floor DELTA_V_SD_FLOOR_KMH


@dataclass(frozen=True)
class MarkPoint:
    """A point of a tyre mark: the path of ``wheel`` of ``vehicle`` passed through it."""

    vehicle: str  # "A" or "B"
    wheel: str  # one of MARK_POINTS
    point: tuple[float, float]  # [m] ground frame
    sd: float  # [m] how far the path may pass from the point (survey and mark width)


@dataclass(frozen=True)
class CrushRecord:
    """The energy one vehicle's crush absorbed, given or from a CRASH3 profile."""

    energy: float  # [J]
    sd: float  # [J]
    source: str  # "energy_J" or "crash3"


@dataclass(frozen=True)
class EvidenceItem:
    """One scalar piece of evidence: what the model predicts is compared with ``measured``.

    ``lower_bound``: the measured value bounds the prediction from below only (one
    vehicle's crush energy against the energy both vehicles absorbed).
    """

    kind: str  # one of KINDS
    vehicle: str  # "A", "B", or "A+B" (the crush of both)
    measured: float  # in ``unit``; a mark's measured distance is 0
    sd: float  # in ``unit``
    unit: str
    component: str | None = None  # edr_delta_v: "forward" or "left"
    mark: MarkPoint | None = None
    lower_bound: bool = False

    def to_dict(self) -> dict[str, Any]:
        record: dict[str, Any] = {"kind": self.kind, "vehicle": self.vehicle,
                                  "measured": self.measured, "sd": self.sd, "unit": self.unit}
        if self.component is not None:
            record["component"] = self.component
        if self.mark is not None:
            record["wheel"] = self.mark.wheel
            record["point_m"] = list(self.mark.point)
        if self.kind == "crush_energy":
            record["lower_bound"] = self.lower_bound
        return record


@dataclass(frozen=True)
class Evidence:
    """The ``evidence:`` section, read and checked."""

    edr: dict[str, EdrRecord]  # side -> record
    marks: tuple[MarkPoint, ...]
    crush: dict[str, CrushRecord]  # side -> record

    def items(self) -> tuple[EvidenceItem, ...]:
        """The scalar items, in the order of posterior.json's list and draws.csv's columns."""
        items: list[EvidenceItem] = []
        for side in SIDES:
            record = self.edr.get(side)
            if record is None:
                continue
            if record.speed_kmh is not None:
                items.append(EvidenceItem("edr_speed", side, record.speed_kmh,
                                          record.speed_sd_kmh, "km/h"))
            if record.delta_v_kmh is not None:
                for component, value in zip(("forward", "left"), record.delta_v_kmh,
                                            strict=True):
                    sd = max(record.delta_v_sd_fraction * abs(value), DELTA_V_SD_FLOOR_KMH)
                    items.append(EvidenceItem("edr_delta_v", side, value, sd, "km/h",
                                              component=component))
        for mark in self.marks:
            items.append(EvidenceItem("mark", mark.vehicle, 0.0, mark.sd, "m", mark=mark))
        if self.crush:
            sides = [s for s in SIDES if s in self.crush]
            energy = sum(self.crush[s].energy for s in sides)
            sd = math.sqrt(sum(self.crush[s].sd ** 2 for s in sides))
            items.append(EvidenceItem("crush_energy", "+".join(sides), energy, sd, "J",
                                      lower_bound=len(sides) < len(SIDES)))
        return tuple(items)

    def has_marks(self) -> bool:
        return bool(self.marks)


def read_evidence(r: Reader, node: dict | None) -> Evidence | None:
    """The section as given (None without it or when it holds no item); problems in ``r``."""
    if node is None:
        return None
    r.known_keys(node, "evidence", ("edr", "marks", "crush", "notes"), "evidence kind")
    edr = _per_vehicle(r, node, "edr", _edr)
    marks = _marks(r, node.get("marks"), "evidence.marks") if "marks" in node else ()
    crush = _per_vehicle(r, node, "crush", _crush)
    evidence = Evidence(edr=edr, marks=marks, crush=crush)
    if not evidence.items():
        r.warn("evidence", node, "holds no item: the posterior uses the rest poses alone")
        return None
    return evidence


def _per_vehicle(r: Reader, node: dict, name: str, read) -> dict:
    key = f"evidence.{name}"
    return r.per_vehicle(r.section(node, name, key, optional=True), key, SIDES, read)


def _edr(r: Reader, node: dict, key: str) -> EdrRecord | None:
    r.known_keys(node, key, _EDR_KEYS, "EDR key")
    speed = r.number(node, "speed_kmh", f"{key}.speed_kmh", optional=True, nonnegative=True,
                     high=_SPEED_LIMIT_KMH)
    speed_sd = r.number(node, "speed_sd_kmh", f"{key}.speed_sd_kmh", optional=True,
                        default=DEFAULT_SPEED_SD_KMH, positive=True, high=_SPEED_LIMIT_KMH)
    delta_v = r.pair(node, "delta_v_kmh", f"{key}.delta_v_kmh", optional=True,
                     limit=_SPEED_LIMIT_KMH)
    fraction = r.number(node, "delta_v_sd_fraction", f"{key}.delta_v_sd_fraction",
                        optional=True, default=DEFAULT_DELTA_V_SD_FRACTION, positive=True,
                        high=1.0)
    for name, needs in (("speed_sd_kmh", "speed_kmh"), ("delta_v_sd_fraction", "delta_v_kmh")):
        if name in node and needs not in node:
            r.fail(f"{key}.{name}", node[name], f"given without {needs}: an sd of nothing")
    if speed_sd is None or fraction is None:
        return None
    if speed is None and delta_v is None:
        if "speed_kmh" not in node and "delta_v_kmh" not in node:
            r.fail(key, node, "expected speed_kmh, delta_v_kmh or both")
        return None
    return EdrRecord(speed, speed_sd, delta_v, fraction)


def _marks(r: Reader, value: Any, key: str) -> tuple[MarkPoint, ...]:
    if not isinstance(value, list):
        r.fail(key, value, "expected a list of mark points")
        return ()
    marks = []
    for i, item in enumerate(value):
        mark = _mark(r, item, f"{key}[{i}]")
        if mark is not None:
            marks.append(mark)
    return tuple(marks)


def _mark(r: Reader, value: Any, key: str) -> MarkPoint | None:
    node = r.mapping(value, key)
    if node is None:
        return None
    r.known_keys(node, key, _MARK_KEYS, "mark key")
    vehicle = r.child(node, "vehicle", f"{key}.vehicle")
    if vehicle is not None and vehicle not in SIDES:
        r.fail(f"{key}.vehicle", vehicle, "no such vehicle (expected A or B)")
        vehicle = None
    wheel = r.child(node, "wheel", f"{key}.wheel")
    if wheel is not None and wheel not in MARK_POINTS:
        r.fail(f"{key}.wheel", wheel, f"unknown wheel (expected one of {', '.join(MARK_POINTS)})")
        wheel = None
    x = r.number(node, "x_m", f"{key}.x_m", low=-_COORDINATE_LIMIT, high=_COORDINATE_LIMIT)
    y = r.number(node, "y_m", f"{key}.y_m", low=-_COORDINATE_LIMIT, high=_COORDINATE_LIMIT)
    sd = r.number(node, "sd_m", f"{key}.sd_m", positive=True, high=1000.0)
    if vehicle is None or wheel is None or x is None or y is None or sd is None:
        return None
    return MarkPoint(vehicle, wheel, (x, y), sd)


def _crush(r: Reader, node: dict, key: str) -> CrushRecord | None:
    r.known_keys(node, key, _CRUSH_KEYS, "crush key")
    given = [k for k in ("energy_J", "crash3") if k in node]
    spreads = [k for k in ("sd_J", "sd_fraction") if k in node]
    if len(given) != 1:
        r.fail(key, node, "expected exactly one of energy_J, crash3")
        return None
    if len(spreads) > 1:
        r.fail(key, node, "give either sd_J or sd_fraction, not both")
        return None
    if given[0] == "energy_J":
        energy = r.number(node, "energy_J", f"{key}.energy_J", positive=True, high=1e8)
    else:
        energy = _crash3(r, node["crash3"], f"{key}.crash3")
    if energy is None:
        return None
    if spreads == ["sd_J"]:
        sd = r.number(node, "sd_J", f"{key}.sd_J", positive=True, high=1e8)
    else:
        fraction = r.number(node, "sd_fraction", f"{key}.sd_fraction", optional=True,
                            default=DEFAULT_CRUSH_SD_FRACTION, positive=True, high=10.0)
        sd = None if fraction is None else fraction * energy
    return None if sd is None else CrushRecord(energy, sd, given[0])


def _crash3(r: Reader, value: Any, key: str) -> float | None:
    node = r.mapping(value, key)
    if node is None:
        return None
    r.known_keys(node, key, _CRASH3_KEYS, "CRASH3 key")
    width = r.number(node, "width_m", f"{key}.width_m", positive=True, high=20.0)
    a = r.number(node, "A_N_per_m", f"{key}.A_N_per_m", positive=True, high=1e9)
    b = r.number(node, "B_N_per_m2", f"{key}.B_N_per_m2", positive=True, high=1e10)
    depths_value = r.child(node, "depths_m", f"{key}.depths_m")
    depths: list[float | None] = []
    if depths_value is not None:
        if not isinstance(depths_value, list) or len(depths_value) != DEPTHS:
            r.fail(f"{key}.depths_m", depths_value,
                   f"expected a list of {DEPTHS} crush depths (CRASH3's equally spaced points)")
            return None
        depths = [r.check_number(c, f"{key}.depths_m[{i}]", nonnegative=True, high=10.0)
                  for i, c in enumerate(depths_value)]
    if width is None or a is None or b is None or not depths or None in depths:
        return None
    return crash3_energy(width, [float(c) for c in depths if c is not None], a, b)
