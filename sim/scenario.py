"""Scenario files (``scenarios/*.yaml``, format in ``scenarios/README.md``) -> ``Scenario``.

Validation happens here, at the boundary, and nowhere else: every problem
becomes a ``Problem`` naming the file, the key path and the bad value; the
loader collects all of them and raises one ``ScenarioError``.  Soft findings
(plausible but suspicious data) are ``Problem``s in ``Scenario.warnings``.

Three layers of checks, all collected rather than stopping at the first:

* the file: readable, UTF-8, one YAML document, no duplicate keys (YAML
  would silently keep the last one), a mapping at the top;
* types and keys: every key known, every number a finite number, every list
  the right length;
* physics: positive masses, inertias and lengths inside the limits of any
  road vehicle (``_VEHICLE_LIMITS``), the CG between the axles and inside the
  track, the track narrower than the body, a radius of gyration that fits in
  the outline, friction and restitution in their physical ranges, bounds not
  inverted, and warnings for the impact point outside a vehicle's outline,
  an inertia far from the box estimate or a measured reference value outside
  the search bounds.

Nothing here raises anything but ``ScenarioError``, whatever the input (the
fuzz test ``tests/test_fuzz.py`` holds it to that).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.evidence import Evidence, read_evidence
from crashrecon.sim.massprops import CRUSHED_ENDS, crashed_mass_properties
from crashrecon.sim.scenario_pre_impact import VehiclePreImpact, read_pre_impact
from crashrecon.sim.scenario_priors import PriorSpec, Uncertainty, read_priors, read_uncertainty
from crashrecon.sim.scenario_reader import Problem, Reader, ScenarioError
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.vehicle import WHEELS, MassProperties, Vehicle

__all__ = [
    "EDGE_TOLERANCE",
    "Pose",
    "Problem",
    "SIDES",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "parse_scenario",
]

SIDES = ("A", "B")

# [m] how far outside a vehicle's outline the impact point O may lie and still
# count as "at its edge": half a centimetre, half the last printed digit of the
# JARI coordinates (0.01 m)
EDGE_TOLERANCE = 0.005

# hard limits that no four-wheeled road vehicle leaves; they catch unit slips
# (millimetres for metres, grams for kilograms) and typing errors, not unusual
# vehicles, and keep the arithmetic far from overflow
_VEHICLE_LIMITS: dict[str, tuple[float, float]] = {
    "mass_kg": (100.0, 100_000.0),  # [kg] a quadricycle to a loaded heavy truck
    "wheelbase_m": (0.5, 20.0),  # [m]
    "track_m": (0.5, 4.0),  # [m]
    "length_m": (1.0, 50.0),  # [m]
    "width_m": (0.5, 5.0),  # [m]
}
_BOX_RATIO_WARNING = (0.5, 1.5)  # [-] yaw inertia / box estimate (paper eq. 7) outside: warn
_MAX_COORDINATE = 10_000.0  # [m] |x|, |y| of any pose or of O: beyond, a unit slip
_MAX_YAW_DEG = 720.0  # [deg] |yaw| of any pose
_MAX_STEPS = 10_000_000  # run-out time steps (max_time_s / dt_s) a case may take

_NOT_ROAD_VEHICLE = "no road vehicle has such a value (a unit slip?)"




@dataclass(frozen=True)
class Pose:
    """Ground position of a vehicle's reference point and its yaw."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario.  Bounds keep the parameters' named units."""

    path: str
    name: str
    vehicles: dict[str, Vehicle]  # "A", "B"
    crush: dict[str, float | None]  # [m] mean residual crush s per vehicle, None if unknown
    impact_point: tuple[float, float]  # [m] O
    at_impact: dict[str, Pose]
    measured_rest: dict[str, Pose]
    admissible_position: float  # [m] E_t_adm
    admissible_yaw: float  # [rad] E_theta_adm
    bounds: dict[str, tuple[float, float]]  # name -> (low, high), named units; low == high: fixed
    reference: dict[str, float]  # measured values; validation reads them, nothing else does
    settings: RunoutSettings
    sha256: str  # of the file's bytes
    document: dict = field(repr=False)  # the parsed file, for result records
    warnings: tuple[Problem, ...] = ()
    bounds_mode: str = "scenario"  # "auto": identify bounds speeds etc. by momentum
    priors: dict[str, PriorSpec] = field(default_factory=dict)  # name -> prior (uniform default)
    uncertainty: Uncertainty | None = None  # rest-pose error model of the posterior
    evidence: Evidence | None = None  # EDR, marks, crush beside the rest poses (sim.evidence)

    @property
    def document_sha256(self) -> str:
        """sha256 of the document as read (canonical JSON): two files that differ only in
        comments or layout have the same one (a calibration's resume is keyed on it)."""
        text = json.dumps(self.document, sort_keys=True, separators=(",", ":"),
                          ensure_ascii=False, default=str)  # fmt: skip
        return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()
    # before the impact (sim.scenario_pre_impact); a vehicle without a section is absent
    pre_impact: dict[str, VehiclePreImpact] = field(default_factory=dict)

    def has_crush_data(self) -> bool:
        return all(self.crush[s] is not None for s in SIDES)

    def middle(self) -> dict[str, float]:
        """Every parameter at the middle of its bounds."""
        return {name: 0.5 * (lo + hi) for name, (lo, hi) in self.bounds.items()}



# ---- the file ---------------------------------------------------------------------------------


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; raise ``ScenarioError`` listing every problem."""
    path = Path(path)
    shown = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(
            [Problem(shown, "<file>", "<unreadable>", exc.strerror or str(exc))]
        ) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            [Problem(shown, "<file>", "<bytes>", f"not UTF-8 text ({exc.reason} at byte "
                     f"{exc.start})")]
        ) from None
    return parse_scenario(text, source=shown, sha256=hashlib.sha256(raw).hexdigest())


def parse_scenario(text: str, *, source: str = "<string>", sha256: str | None = None) -> Scenario:
    """Validate scenario YAML text (``source`` names it in messages)."""
    reader = Reader(source)
    document, readable = _parse_yaml(reader, text)
    if not readable:
        raise ScenarioError(reader.problems)
    if text.strip() == "":
        raise ScenarioError([Problem(source, "<document>", "<empty>", "the file is empty")])
    root = reader.mapping(document, "<document>")
    if root is None:
        raise ScenarioError(reader.problems)
    if sha256 is None:
        sha256 = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()
    try:
        scenario = _build(reader, root, sha256)
    except RecursionError:
        reader.fail("<document>", "<document>", "nested too deeply")
        scenario = None
    if reader.problems or scenario is None:
        raise ScenarioError(reader.problems, reader.warnings)
    return scenario


def _parse_yaml(r: Reader, text: str) -> tuple[Any, bool]:
    """One YAML document as Python data, and whether it could be read at all.

    A parse failure is a problem that ends the reading; a duplicate key is a
    problem too, but the rest of the file is still checked.
    """
    loader = None
    try:
        loader = yaml.SafeLoader(text)  # reads the first characters already
        node = loader.get_single_node()
        if node is None:
            return None, True
        _duplicate_keys(r, node)
        return loader.construct_document(node), True
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown place"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        r.fail("<yaml>", f"<{where}>", f"not valid YAML: {problem}")
    except RecursionError:
        r.fail("<yaml>", "<document>", "nested too deeply")
    except Exception as exc:  # a value PyYAML matches but cannot build: 2021-13-45, !!float x
        r.fail("<yaml>", "<document>", f"a value cannot be read: {exc}")
    finally:
        if loader is not None:
            loader.dispose()
    return None, False


_MERGE_TAG = "tag:yaml.org,2002:merge"


def _duplicate_keys(r: Reader, root: yaml.Node) -> None:
    """Each key given twice in one mapping (YAML would keep the last one silently).

    Walks the node graph once per node, so aliases cost nothing and loops end.
    """
    seen: set[int] = set()
    stack: list[tuple[yaml.Node, str]] = [(root, "")]
    while stack:
        node, path = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            first: dict[tuple[str, str], int] = {}
            for key_node, value_node in node.value:
                if isinstance(key_node, yaml.ScalarNode) and key_node.tag != _MERGE_TAG:
                    name = key_node.value
                    line = key_node.start_mark.line + 1
                    where = f"{path}.{name}" if path else name
                    if (key_node.tag, name) in first:
                        r.fail(where, f"<line {line}>", f"duplicate key (first given on line "
                               f"{first[key_node.tag, name]}); YAML would silently keep the "
                               "last")
                    else:
                        first[key_node.tag, name] = line
                    stack.append((value_node, where))
                else:
                    stack.append((value_node, f"{path}.<key>" if path else "<key>"))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                stack.append((item, f"{path}[{i}]"))


# ---- the document -----------------------------------------------------------------------------

_ROOT_KEYS = {"name", "description", "source", "vehicles", "impact", "rest", "admissible",
              "parameters", "reference", "settings", "identification", "priors",
              "uncertainty", "notes", "evidence", "pre_impact"}
BOUNDS_MODES = ("scenario", "auto")


def _build(r: Reader, root: dict, sha256: str) -> Scenario | None:
    r.known_keys(root, "", _ROOT_KEYS)
    name = r.text(root, "name", "name", default=Path(r.path).stem)
    r.text(root, "description", "description", default="")
    r.text(root, "source", "source", default="")

    vehicles_node = r.section(root, "vehicles", "vehicles")
    r.known_keys(vehicles_node, "vehicles", {*SIDES, "notes"}, "vehicle (expected A and B)")
    vehicles: dict[str, Vehicle] = {}
    shapes: dict[str, Vehicle] = {}  # geometry only, also of a vehicle with other problems
    crush: dict[str, float | None] = {}
    for side in SIDES:
        node = r.section(vehicles_node, side, f"vehicles.{side}")
        built, shape, crush_m = _vehicle(r, node, f"vehicles.{side}")
        if built is not None:
            vehicles[side], crush[side] = built, crush_m
        if shape is not None:
            shapes[side] = shape

    impact = r.section(root, "impact", "impact")
    r.known_keys(impact, "impact", {"point_m", *SIDES, "notes"})
    point = r.pair(impact, "point_m", "impact.point_m", optional=True, default=(0.0, 0.0),
                   limit=_MAX_COORDINATE)
    at_impact = {s: _pose(r, impact, s, f"impact.{s}") for s in SIDES}
    rest_node = r.section(root, "rest", "rest")
    r.known_keys(rest_node, "rest", {*SIDES, "notes"})
    rest = {s: _pose(r, rest_node, s, f"rest.{s}") for s in SIDES}

    adm = r.section(root, "admissible", "admissible")
    r.known_keys(adm, "admissible", {"position_m", "yaw_deg", "notes"})
    adm_pos = r.number(adm, "position_m", "admissible.position_m", positive=True, high=1000.0)
    adm_yaw = r.number(adm, "yaw_deg", "admissible.yaw_deg", positive=True, high=180.0)

    has_crush = len(crush) == 2 and all(crush[s] is not None for s in SIDES)
    bounds = _bounds(r, r.section(root, "parameters", "parameters"), has_crush)
    reference = _reference(r, r.section(root, "reference", "reference", optional=True), bounds)
    settings = _settings(r, r.section(root, "settings", "settings", optional=True))
    priors = read_priors(r, r.section(root, "priors", "priors", optional=True), bounds)
    uncertainty = read_uncertainty(r, r.section(root, "uncertainty", "uncertainty",
                                                optional=True), adm_pos, adm_yaw)
    evidence = read_evidence(r, r.section(root, "evidence", "evidence", optional=True))
    pre_impact = read_pre_impact(r, r.section(root, "pre_impact", "pre_impact", optional=True),
                                 SIDES)
    ident = r.section(root, "identification", "identification", optional=True)
    r.known_keys(ident, "identification", {"bounds", "notes"})
    bounds_mode = r.text(ident, "bounds", "identification.bounds", default="scenario")
    if bounds_mode not in BOUNDS_MODES:
        r.fail("identification.bounds", bounds_mode, f"expected one of {', '.join(BOUNDS_MODES)}")

    if point is not None:
        for side in SIDES:
            pose = at_impact[side]
            if side in shapes and pose is not None:
                _check_contact(r, side, shapes[side], pose, point)

    if (r.problems or len(vehicles) < 2 or point is None or adm_pos is None or adm_yaw is None
            or bounds is None or settings is None or uncertainty is None
            or any(p is None for p in at_impact.values())
            or any(p is None for p in rest.values())):
        return None
    return Scenario(
        path=r.path,
        name=name,
        vehicles=vehicles,
        crush=crush,
        impact_point=point,
        at_impact=at_impact,  # type: ignore[arg-type]
        measured_rest=rest,  # type: ignore[arg-type]
        admissible_position=adm_pos,
        admissible_yaw=math.radians(adm_yaw),
        bounds=bounds,
        reference=reference,
        settings=settings,
        sha256=sha256,
        document=root,
        warnings=tuple(r.warnings),
        bounds_mode=bounds_mode,
        priors=priors,
        uncertainty=uncertainty,
        evidence=evidence,
        pre_impact=pre_impact,
    )


# ---- vehicles ---------------------------------------------------------------------------------

_VEHICLE_KEYS = {"mass_kg", "yaw_inertia_kgm2", "cg_to_front_axle_m", "cg_offset_m", "wheelbase_m",
                 "track_m", "length_m", "width_m", "front_overhang_m", "rolling_resistance",
                 "max_slip_angle_deg", "steer_deg", "blocked_wheels", "post_impact", "crush_m",
                 "notes"}


def _limited(r: Reader, node: dict, name: str, key: str) -> float | None:
    """A positive vehicle quantity inside the road-vehicle limits of ``_VEHICLE_LIMITS``."""
    low, high = _VEHICLE_LIMITS[name]
    return r.number(node, name, f"{key}.{name}", positive=True, low=low, high=high,
                    why=_NOT_ROAD_VEHICLE)


def _vehicle(r: Reader, node: dict | None,
             key: str) -> tuple[Vehicle | None, Vehicle | None, float | None]:
    """The vehicle (None if it has problems), its shape alone (for the contact check), crush_m."""
    if node is None:
        return None, None, None
    r.known_keys(node, key, _VEHICLE_KEYS, "vehicle key")
    before = len(r.problems)
    mass = _limited(r, node, "mass_kg", key)
    inertia = r.number(node, "yaw_inertia_kgm2", f"{key}.yaw_inertia_kgm2", positive=True)
    l_f = r.number(node, "cg_to_front_axle_m", f"{key}.cg_to_front_axle_m", positive=True)
    offset = r.pair(node, "cg_offset_m", f"{key}.cg_offset_m", optional=True, default=(0.0, 0.0),
                    limit=10.0)
    wheelbase = _limited(r, node, "wheelbase_m", key)
    track = _limited(r, node, "track_m", key)
    length = _limited(r, node, "length_m", key)
    width = _limited(r, node, "width_m", key)
    overhang = r.number(node, "front_overhang_m", f"{key}.front_overhang_m", optional=True,
                        nonnegative=True)
    rolling = r.number(node, "rolling_resistance", f"{key}.rolling_resistance", nonnegative=True,
                       high=1.0)
    slip = r.number(node, "max_slip_angle_deg", f"{key}.max_slip_angle_deg", positive=True,
                    high=90.0)
    steer = r.pair(node, "steer_deg", f"{key}.steer_deg", optional=True, default=(0.0, 0.0))
    if steer is not None and any(abs(s) >= 90.0 for s in steer):
        r.fail(f"{key}.steer_deg", list(steer), "steer angles must lie within (-90, 90) degrees")
    blocked = _wheels(r, node.get("blocked_wheels", []), f"{key}.blocked_wheels")
    crush = r.number(node, "crush_m", f"{key}.crush_m", optional=True, nonnegative=True)

    geometry_ok = None not in (l_f, wheelbase, track, length, width) and (
        overhang is not None or "front_overhang_m" not in node)
    if wheelbase is not None and l_f is not None and not l_f < wheelbase:
        r.fail(f"{key}.cg_to_front_axle_m", l_f, f"CG must lie between the axles (wheelbase "
               f"{wheelbase} m)")
        geometry_ok = False
    if length is not None and wheelbase is not None and length < wheelbase:
        r.fail(f"{key}.length_m", length, f"shorter than the wheelbase ({wheelbase} m)")
        geometry_ok = False
    if width is not None and track is not None and not track < width:
        r.fail(f"{key}.width_m", width, f"must be wider than the track ({track} m): the tyres "
               "stand inside the body")
        geometry_ok = False
    if (overhang is not None and length is not None and wheelbase is not None
            and overhang > length - wheelbase):
        r.fail(f"{key}.front_overhang_m", overhang, "longer than length minus wheelbase")
        geometry_ok = False
    if crush is not None and length is not None and crush >= length:
        r.fail(f"{key}.crush_m", crush, f"must be less than the length ({length} m)")

    # the shape alone, to check mass properties against (friction etc. come later)
    geometry = None
    if (geometry_ok and l_f is not None and wheelbase is not None and track is not None
            and length is not None and width is not None):
        geometry = Vehicle(wheelbase=wheelbase, track=track, cg_to_front_axle=l_f,
                           length=length, width=width, pre=MassProperties(1.0, 1.0),
                           post=MassProperties(1.0, 1.0), friction=0.8, rolling_resistance=0.0,
                           max_slip_angle=0.1, front_overhang=overhang)
    pre = None
    if mass is not None and inertia is not None and offset is not None:
        pre = MassProperties(mass, inertia, offset)
        if geometry is not None:
            _check_cg(r, f"{key}.cg_offset_m", geometry, pre)
            _check_inertia(r, f"{key}.yaw_inertia_kgm2", geometry, pre, warn=True)
    post = _post_impact(r, node, key, pre, geometry, crush)

    if (len(r.problems) > before or pre is None or post is None or geometry is None
            or rolling is None or slip is None or steer is None or blocked is None):
        return None, geometry, crush
    vehicle = replace(
        geometry,
        pre=pre,
        post=post,
        friction=0.8,  # replaced by f_A / f_B of each case
        rolling_resistance=rolling,
        max_slip_angle=math.radians(slip),
        steer=(math.radians(steer[0]), math.radians(steer[1])),
        blocked=blocked,
    )
    return vehicle, geometry, crush


_POST_KEYS = ("mass_kg", "yaw_inertia_kgm2", "cg_offset_m", "from_crush", "notes")
_FROM_CRUSH_KEYS = ("crush_m", "crushed_end", "deformed_mass_kg", "deformed_shift_m", "notes")


def _post_impact(r: Reader, node: dict, key: str, pre: MassProperties | None,
                 geometry: Vehicle | None,
                 crush: float | None) -> MassProperties | None:
    """The crashed vehicle of the run-out: as given, built from crush data, or the intact one."""
    key = f"{key}.post_impact"
    post_node = r.mapping(node.get("post_impact"), key, optional=True)
    if post_node is None:
        return None if node.get("post_impact") is not None else pre
    r.known_keys(post_node, key, _POST_KEYS, "post_impact key")
    if "from_crush" in post_node:
        direct = [k for k in ("mass_kg", "yaw_inertia_kgm2", "cg_offset_m") if k in post_node]
        if direct:
            r.fail(f"{key}.from_crush", post_node["from_crush"], "give the crashed vehicle "
                   f"either through from_crush or directly, not both (also given: "
                   f"{', '.join(direct)})")
        post = _from_crush(r, post_node.get("from_crush"), f"{key}.from_crush", pre, geometry,
                           crush)
    else:
        mass = r.number(post_node, "mass_kg", f"{key}.mass_kg", optional=True,
                        default=None if pre is None else pre.mass, positive=True,
                        low=_VEHICLE_LIMITS["mass_kg"][0], high=_VEHICLE_LIMITS["mass_kg"][1],
                        why=_NOT_ROAD_VEHICLE)
        inertia = r.number(post_node, "yaw_inertia_kgm2", f"{key}.yaw_inertia_kgm2",
                           optional=True, default=None if pre is None else pre.yaw_inertia,
                           positive=True)
        offset = r.pair(post_node, "cg_offset_m", f"{key}.cg_offset_m", optional=True,
                        default=None if pre is None else pre.cg_offset, limit=10.0)
        if mass is None or inertia is None or offset is None:
            return None
        post = MassProperties(mass, inertia, offset)
        if pre is not None and mass > pre.mass:
            r.warn(f"{key}.mass_kg", mass, f"the crashed vehicle is heavier than the intact one "
                   f"({pre.mass} kg)")
    if post is not None and geometry is not None:
        _check_cg(r, f"{key}.cg_offset_m", geometry, post)
        _check_inertia(r, f"{key}.yaw_inertia_kgm2", geometry, post, warn=False)
    return post


def _from_crush(r: Reader, value: Any, key: str, pre: MassProperties | None,
                geometry: Vehicle | None,
                vehicle_crush: float | None) -> MassProperties | None:
    """Crashed mass properties from crush data (paper Section 5.1, ``sim.massprops``)."""
    node = r.mapping(value, key)
    if node is None:
        return None
    r.known_keys(node, key, _FROM_CRUSH_KEYS, "from_crush key")
    before = len(r.problems)
    if "crush_m" in node:
        crush = r.number(node, "crush_m", f"{key}.crush_m", nonnegative=True)
    elif vehicle_crush is not None:
        crush = vehicle_crush  # the vehicle's mean residual crush
    else:
        r.fail(f"{key}.crush_m", "<missing>", "required: the crush depth at crushed_end (or give "
               "the vehicle's crush_m)")
        crush = None
    end = node.get("crushed_end")
    if end not in CRUSHED_ENDS:
        r.fail(f"{key}.crushed_end", "<missing>" if "crushed_end" not in node else end,
               f"expected one of {', '.join(CRUSHED_ENDS)}")
        end = None
    deformed_mass = r.number(node, "deformed_mass_kg", f"{key}.deformed_mass_kg", optional=True,
                             nonnegative=True)
    deformed_shift = r.number(node, "deformed_shift_m", f"{key}.deformed_shift_m", optional=True,
                              nonnegative=True)
    if "deformed_shift_m" in node and "deformed_mass_kg" not in node:
        r.fail(f"{key}.deformed_shift_m", node["deformed_shift_m"],
               "given without deformed_mass_kg (the mass of the deforming part)")
    if crush is not None and deformed_shift is not None and deformed_shift > crush:
        r.fail(f"{key}.deformed_shift_m", deformed_shift, f"must not exceed the crush ({crush} m):"
               " no part of the vehicle moves further than the crushed surface")
    if pre is not None and deformed_mass is not None and deformed_mass > pre.mass:
        r.fail(f"{key}.deformed_mass_kg", deformed_mass, f"must not exceed the vehicle's mass "
               f"({pre.mass} kg)")
    if crush is not None and end is not None and geometry is not None:
        size, what = ((geometry.length, "length") if end in ("front", "rear")
                      else (geometry.width, "width"))
        if crush >= size:
            r.fail(f"{key}.crush_m", crush, f"must be less than the vehicle's {what} ({size} m)")
    if len(r.problems) > before or None in (pre, geometry, crush, end):
        return None
    try:
        return crashed_mass_properties(
            pre,  # type: ignore[arg-type]
            length=geometry.length,  # type: ignore[union-attr]
            width=geometry.width,  # type: ignore[union-attr]
            crush=crush,  # type: ignore[arg-type]
            crushed_end=end,  # type: ignore[arg-type]
            deformed_mass=deformed_mass,
            deformed_shift=deformed_shift,
        )
    except ValueError as exc:  # a condition of sim.massprops not repeated above
        r.fail(key, "<from_crush>", str(exc))
        return None


def _check_cg(r: Reader, key: str, vehicle: Vehicle, props: MassProperties) -> None:
    """The actual CG must stay between the axles and inside the track (positive wheel loads)."""
    x = vehicle.cg_to_front_axle - props.cg_offset[0]
    if not 0.0 < x < vehicle.wheelbase:
        r.fail(key, list(props.cg_offset), "moves the CG outside the wheelbase")
    if not abs(props.cg_offset[1]) < 0.5 * vehicle.track:
        r.fail(key, list(props.cg_offset), "moves the CG outside the track")


def _check_inertia(r: Reader, key: str, vehicle: Vehicle, props: MassProperties, *,
                   warn: bool) -> None:
    """A radius of gyration that fits in the outline; a warning far from the box estimate.

    No point of the body lies further from the CG than the farthest corner of
    its outline, so ``J <= m r_max^2`` for any mass distribution.
    """
    dx, dy = props.cg_offset
    r_max = max(math.hypot(cx - dx, cy - dy) for cx, cy in vehicle.outline())
    k = math.sqrt(props.yaw_inertia / props.mass)  # [m] radius of gyration
    if k > r_max:
        r.fail(key, props.yaw_inertia, f"impossible for {props.mass} kg in a {vehicle.length} x "
               f"{vehicle.width} m outline: radius of gyration {k:.3g} m exceeds the distance "
               f"from the CG to the farthest corner ({r_max:.3g} m)")
        return
    box = props.mass * (vehicle.length * vehicle.length + vehicle.width * vehicle.width) / 12.0
    ratio = props.yaw_inertia / box  # paper eq. (7)
    low, high = _BOX_RATIO_WARNING
    if warn and not low <= ratio <= high:
        r.warn(key, props.yaw_inertia, f"{ratio:.2f} times the box estimate m (L^2 + W^2) / 12 = "
               f"{box:.0f} kg m2 (paper eq. 7); check the value and its units")


def _wheels(r: Reader, value: Any, key: str) -> frozenset[str] | None:
    if value is None:
        return frozenset()
    if not isinstance(value, list):
        r.fail(key, value, f"expected a list of wheel names from {', '.join(WHEELS)}")
        return None
    names: list[str] = []
    bad = False
    for i, item in enumerate(value):
        if not isinstance(item, str) or item not in WHEELS:
            r.fail(f"{key}[{i}]", item, f"unknown wheel name (expected one of {', '.join(WHEELS)})")
            bad = True
        elif item in names:
            r.warn(f"{key}[{i}]", item, "wheel listed twice")
        else:
            names.append(item)
    return None if bad else frozenset(names)


def _check_contact(r: Reader, side: str, vehicle: Vehicle, pose: Pose,
                   point: tuple[float, float]) -> None:
    """Warn when O lies outside the vehicle's outline at impact (beyond EDGE_TOLERANCE)."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    dx, dy = point[0] - pose.x, point[1] - pose.y
    local_x, local_y = c * dx + s * dy, -s * dx + c * dy  # O in the body frame of R
    x_front = vehicle.cg_to_front_axle + vehicle.overhang_front
    x_rear = x_front - vehicle.length
    out_x = max(x_rear - local_x, 0.0, local_x - x_front)
    out_y = max(abs(local_y) - 0.5 * vehicle.width, 0.0)
    distance = math.hypot(out_x, out_y)
    if distance > EDGE_TOLERANCE:
        r.warn("impact.point_m", list(point), f"lies {distance:.3f} m outside vehicle {side}'s "
               f"{vehicle.length} x {vehicle.width} m outline at impact (impact.{side}); the "
               "impulse acts at a point the vehicle does not reach")


def _pose(r: Reader, parent: dict | None, side: str, key: str) -> Pose | None:
    node = r.section(parent, side, key)
    if node is None:
        return None
    r.known_keys(node, key, {"x_m", "y_m", "yaw_deg", "notes"})
    far = "farther than 10 km from O (a unit slip?)"
    x = r.number(node, "x_m", f"{key}.x_m", low=-_MAX_COORDINATE, high=_MAX_COORDINATE, why=far)
    y = r.number(node, "y_m", f"{key}.y_m", low=-_MAX_COORDINATE, high=_MAX_COORDINATE, why=far)
    yaw = r.number(node, "yaw_deg", f"{key}.yaw_deg", low=-_MAX_YAW_DEG, high=_MAX_YAW_DEG)
    if x is None or y is None or yaw is None:
        return None
    return Pose(x, y, math.radians(yaw))


# ---- parameters, reference, settings ----------------------------------------------------------

# physical range of each parameter, named units (hard: outside it is an error)
_PARAMETER_RANGES: dict[str, tuple[float | None, float | None]] = {
    "a_deg": (-360.0, 360.0),
    "e": (0.0, 1.0),  # restitution: perfectly plastic to perfectly elastic
    "lambda": (0.0, None),
    "K_A": (0.0, None),
    "K_B": (0.0, None),
    "f_A": (0.0, 2.0),  # tyre-road friction; 0 itself is refused below
    "f_B": (0.0, 2.0),
    "V_A": (0.0, 150.0),  # [m/s] 540 km/h: beyond any road vehicle
    "V_B": (0.0, 150.0),
    "dir_A_deg": (-720.0, 720.0),
    "dir_B_deg": (-720.0, 720.0),
    "omega_A": (-20.0, 20.0),  # [rad/s] three turns a second
    "omega_B": (-20.0, 20.0),
}
_POSITIVE_PARAMETERS = ("f_A", "f_B")  # a tyre on a road always has some friction


def _bounds(r: Reader, node: dict | None,
            has_crush: bool) -> dict[str, tuple[float, float]] | None:
    if node is None:
        return None
    result: dict[str, tuple[float, float]] = {}
    r.known_keys(node, "parameters", (*PARAMETER_NAMES, "notes"), "parameter")
    for name in PARAMETER_NAMES:
        key = f"parameters.{name}"
        if name in ("K_A", "K_B") and not has_crush:
            if node.get(name, 0) not in (0, [0, 0]):
                r.warn(key, node[name], "ignored: the scenario gives no residual crush (crush_m)")
            result[name] = (0.0, 0.0)  # drops out of the energy filter
            continue
        if name not in node:
            r.fail(key, "<missing>", "required parameter bounds are missing")
            continue
        value = node[name]
        low_limit, high_limit = _PARAMETER_RANGES[name]
        positive = name in _POSITIVE_PARAMETERS
        if isinstance(value, list):
            if len(value) != 2:
                r.fail(key, value, "expected [low, high] or a single fixed number")
                continue
            lo = r.check_number(value[0], f"{key}[0]", low=low_limit, high=high_limit,
                                positive=positive)
            hi = r.check_number(value[1], f"{key}[1]", low=low_limit, high=high_limit,
                                positive=positive)
            if lo is None or hi is None:
                continue
            if lo > hi:
                r.fail(key, value, "inverted bounds: low is greater than high")
                continue
            result[name] = (lo, hi)
        else:
            fixed = r.check_number(value, key, low=low_limit, high=high_limit, positive=positive)
            if fixed is not None:
                result[name] = (fixed, fixed)
    return result if len(result) == len(PARAMETER_NAMES) else None


def _reference(r: Reader, node: dict | None,
               bounds: dict[str, tuple[float, float]] | None) -> dict[str, float]:
    """Measured values for validation; a parameter's value outside its bounds is a warning."""
    if node is None:
        return {}
    values = {}
    for k, v in node.items():
        if k == "notes":
            continue
        key = f"reference.{k}"
        number = r.check_number(v, key)
        if number is None:
            continue
        values[str(k)] = number
        if k not in PARAMETER_NAMES:
            r.warn(key, v, f"not a parameter name ({', '.join(PARAMETER_NAMES)}): kept, but "
                   "nothing compares it")
        elif bounds is not None and k in bounds:
            lo, hi = bounds[k]
            if not lo <= number <= hi:
                r.warn(key, v, f"outside the bounds parameters.{k} = [{lo}, {hi}]: the "
                       "identification cannot reach the measured value")
    return values


_SETTING_KEYS = {
    "dt_s": "dt",
    "max_time_s": "max_time",
    "rest_speed_mps": "rest_speed",
    "rest_yaw_rate_radps": "rest_yaw_rate",
    "regularisation_speed_mps": "regularisation_speed",
}
_SETTING_LIMITS = {"dt_s": 0.05, "max_time_s": 600.0}  # [s] upper limits


def _settings(r: Reader, node: dict | None) -> RunoutSettings | None:
    if node is None:
        return RunoutSettings()
    values: dict[str, Any] = {}
    r.known_keys(node, "settings", (*_SETTING_KEYS, "notes"), "setting")
    for k, v in node.items():
        if k not in _SETTING_KEYS:
            continue
        number = r.check_number(v, f"settings.{k}", positive=True)
        if number is None:
            continue
        if k == "dt_s" and number > _SETTING_LIMITS[k]:
            r.fail("settings.dt_s", v, "time step above 50 ms cannot resolve a run-out")
            continue
        if k == "max_time_s" and number > _SETTING_LIMITS[k]:
            r.fail("settings.max_time_s", v, "must be at most 600 s (a run-out lasts seconds)")
            continue
        values[_SETTING_KEYS[k]] = number
    if "dt" in values and "max_time" in values and values["max_time"] < values["dt"]:
        r.fail("settings.max_time_s", node.get("max_time_s"), "shorter than one time step")
        return None
    try:
        settings = RunoutSettings(**values)
    except ValueError as exc:  # a condition of RunoutSettings not repeated above
        r.fail("settings", "<settings>", str(exc))
        return None
    if settings.max_steps > _MAX_STEPS:
        r.fail("settings.dt_s", settings.dt, f"{settings.max_steps} time steps for max_time_s = "
               f"{settings.max_time} s; at most {_MAX_STEPS}")
        return None
    return settings
