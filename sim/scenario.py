"""Scenario files (``scenarios/*.yaml``, format in ``scenarios/README.md``) -> ``Scenario``.

Validation happens here, at the boundary, and nowhere else: every problem
becomes a ``Problem`` naming the file, the key path and the bad value; the
loader collects all of them and raises one ``ScenarioError``.  Soft findings
(plausible but suspicious data) are ``Problem``s in ``Scenario.warnings``.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sim.conditions import PARAMETER_NAMES
from sim.settings import RunoutSettings
from sim.vehicle import WHEELS, MassProperties, Vehicle

SIDES = ("A", "B")


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a scenario file."""

    path: str  # the file
    key: str  # dotted key path, e.g. "vehicles.A.mass_kg"
    value: Any  # the offending value (or "<missing>")
    message: str  # what is wrong

    def __str__(self) -> str:
        shown = self.value if isinstance(self.value, str) and self.value.startswith("<") else repr(
            self.value
        )
        if len(shown) > 80:
            shown = shown[:77] + "..."
        return f"{self.path}: {self.key} = {shown}: {self.message}"


class ScenarioError(ValueError):
    """A scenario file that cannot be used; ``problems`` lists every finding."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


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

    def has_crush_data(self) -> bool:
        return all(self.crush[s] is not None for s in SIDES)

    def middle(self) -> dict[str, float]:
        """Every parameter at the middle of its bounds."""
        return {name: 0.5 * (lo + hi) for name, (lo, hi) in self.bounds.items()}


class _Reader:
    """Typed access to the parsed YAML that records problems instead of raising."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []

    def fail(self, key: str, value: Any, message: str) -> None:
        self.problems.append(Problem(self.path, key, value, message))

    def warn(self, key: str, value: Any, message: str) -> None:
        self.warnings.append(Problem(self.path, key, value, message))

    def mapping(self, node: Any, key: str, *, optional: bool = False) -> dict | None:
        if node is None and optional:
            return None
        if not isinstance(node, dict):
            self.fail(key, "<missing>" if node is None else node, "expected a mapping")
            return None
        return node

    def child(self, node: dict | None, name: str, key: str, *, optional: bool = False) -> Any:
        if node is None:
            return None
        if name not in node:
            if not optional:
                self.fail(key, "<missing>", "required key is missing")
            return None
        return node[name]

    def number(
        self,
        node: dict | None,
        name: str,
        key: str,
        *,
        optional: bool = False,
        default: float | None = None,
        positive: bool = False,
        nonnegative: bool = False,
        low: float | None = None,
        high: float | None = None,
    ) -> float | None:
        if node is not None and name not in node and optional:
            return default
        value = self.child(node, name, key)
        if value is None:
            if node is not None and name in node:
                self.fail(key, value, "expected a number, got nothing")
            return None
        return self.check_number(
            value, key, positive=positive, nonnegative=nonnegative, low=low, high=high
        )

    def check_number(
        self,
        value: Any,
        key: str,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        low: float | None = None,
        high: float | None = None,
    ) -> float | None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, value, f"expected a number, got {type(value).__name__}")
            return None
        number = float(value)
        if not math.isfinite(number):
            self.fail(key, value, "must be a finite number")
            return None
        if positive and number <= 0.0:
            self.fail(key, value, "must be positive")
            return None
        if nonnegative and number < 0.0:
            self.fail(key, value, "must not be negative")
            return None
        if low is not None and number < low or high is not None and number > high:
            self.fail(key, value, f"must lie in [{low}, {high}]")
            return None
        return number

    def pair(self, node: dict | None, name: str, key: str, *, optional: bool = False,
             default: tuple[float, float] | None = None) -> tuple[float, float] | None:  # fmt: skip
        if node is not None and name not in node and optional:
            return default
        value = self.child(node, name, key)
        if value is None:
            return None
        if not isinstance(value, list) or len(value) != 2:
            self.fail(key, value, "expected a list of two numbers")
            return None
        a = self.check_number(value[0], f"{key}[0]")
        b = self.check_number(value[1], f"{key}[1]")
        return None if a is None or b is None else (a, b)

    def text(self, node: dict | None, name: str, key: str, *, default: str) -> str:
        if node is None or name not in node:
            return default
        value = node[name]
        if not isinstance(value, str):
            self.fail(key, value, f"expected text, got {type(value).__name__}")
            return default
        return value


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; raise ``ScenarioError`` listing every problem."""
    path = Path(path)
    shown = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError([Problem(shown, "<file>", "<unreadable>", exc.strerror or str(exc))])
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError([Problem(shown, "<file>", "<bytes>", f"not UTF-8 text ({exc.reason})")])
    return parse_scenario(text, source=shown, sha256=hashlib.sha256(raw).hexdigest())


def parse_scenario(text: str, *, source: str = "<string>", sha256: str | None = None) -> Scenario:
    """Validate scenario YAML text (``source`` names it in messages)."""
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown place"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioError([Problem(source, "<yaml>", f"<{where}>", f"not valid YAML: {problem}")])
    except RecursionError:
        raise ScenarioError([Problem(source, "<yaml>", "<document>", "nested too deeply")])
    reader = _Reader(source)
    root = reader.mapping(document, "<document>")
    if root is None:
        raise ScenarioError(reader.problems)
    scenario = _build(reader, root, sha256 or hashlib.sha256(text.encode()).hexdigest())
    if reader.problems or scenario is None:
        raise ScenarioError(reader.problems)
    return scenario


def _build(r: _Reader, root: dict, sha256: str) -> Scenario | None:
    known = {"name", "description", "source", "vehicles", "impact", "rest", "admissible",
             "parameters", "reference", "settings", "notes"}  # fmt: skip
    for key in root:
        if key not in known:
            r.fail(str(key), root[key], f"unknown key (expected one of {', '.join(sorted(known))})")
    name = r.text(root, "name", "name", default=Path(r.path).stem)

    vehicles_node = r.mapping(r.child(root, "vehicles", "vehicles"), "vehicles")
    vehicles: dict[str, Vehicle] = {}
    crush: dict[str, float | None] = {}
    for side in SIDES:
        node = r.mapping(r.child(vehicles_node, side, f"vehicles.{side}"), f"vehicles.{side}")
        built = _vehicle(r, node, f"vehicles.{side}")
        if built is not None:
            vehicles[side] = built[0]
            crush[side] = built[1]

    impact = r.mapping(r.child(root, "impact", "impact"), "impact")
    point = r.pair(impact, "point_m", "impact.point_m", optional=True, default=(0.0, 0.0))
    at_impact = {s: _pose(r, impact, s, f"impact.{s}") for s in SIDES}
    rest_node = r.mapping(r.child(root, "rest", "rest"), "rest")
    rest = {s: _pose(r, rest_node, s, f"rest.{s}") for s in SIDES}

    adm = r.mapping(r.child(root, "admissible", "admissible"), "admissible")
    adm_pos = r.number(adm, "position_m", "admissible.position_m", positive=True)
    adm_yaw = r.number(adm, "yaw_deg", "admissible.yaw_deg", positive=True)

    has_crush = bool(crush) and all(crush.get(s) is not None for s in SIDES)
    bounds = _bounds(r, r.mapping(r.child(root, "parameters", "parameters"), "parameters"),
                     has_crush)  # fmt: skip
    reference = _reference(r, r.mapping(r.child(root, "reference", "reference", optional=True),
                                        "reference", optional=True))  # fmt: skip
    settings = _settings(r, r.mapping(r.child(root, "settings", "settings", optional=True),
                                      "settings", optional=True))  # fmt: skip

    if (r.problems or len(vehicles) < 2 or point is None or adm_pos is None or adm_yaw is None
            or bounds is None or settings is None or any(p is None for p in at_impact.values())
            or any(p is None for p in rest.values())):  # fmt: skip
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
    )


_VEHICLE_KEYS = {"mass_kg", "yaw_inertia_kgm2", "cg_to_front_axle_m", "cg_offset_m", "wheelbase_m",
                 "track_m", "length_m", "width_m", "front_overhang_m", "rolling_resistance",
                 "max_slip_angle_deg", "steer_deg", "blocked_wheels", "post_impact", "crush_m",
                 "notes"}  # fmt: skip


def _vehicle(r: _Reader, node: dict | None, key: str) -> tuple[Vehicle, float | None] | None:
    if node is None:
        return None
    for k in node:
        if k not in _VEHICLE_KEYS:
            r.fail(f"{key}.{k}", node[k], "unknown vehicle key")
    before = len(r.problems)
    mass = r.number(node, "mass_kg", f"{key}.mass_kg", positive=True)
    inertia = r.number(node, "yaw_inertia_kgm2", f"{key}.yaw_inertia_kgm2", positive=True)
    l_f = r.number(node, "cg_to_front_axle_m", f"{key}.cg_to_front_axle_m", positive=True)
    offset = r.pair(node, "cg_offset_m", f"{key}.cg_offset_m", optional=True, default=(0.0, 0.0))
    wheelbase = r.number(node, "wheelbase_m", f"{key}.wheelbase_m", positive=True)
    track = r.number(node, "track_m", f"{key}.track_m", positive=True)
    length = r.number(node, "length_m", f"{key}.length_m", positive=True)
    width = r.number(node, "width_m", f"{key}.width_m", positive=True)
    overhang = r.number(node, "front_overhang_m", f"{key}.front_overhang_m", optional=True,
                        nonnegative=True)  # fmt: skip
    rolling = r.number(node, "rolling_resistance", f"{key}.rolling_resistance", nonnegative=True,
                       high=1.0)  # fmt: skip
    slip = r.number(node, "max_slip_angle_deg", f"{key}.max_slip_angle_deg", positive=True,
                    high=90.0)  # fmt: skip
    steer = r.pair(node, "steer_deg", f"{key}.steer_deg", optional=True, default=(0.0, 0.0))
    if steer is not None and any(abs(s) >= 90.0 for s in steer):
        r.fail(f"{key}.steer_deg", list(steer), "steer angles must lie within (-90, 90) degrees")
    blocked = _wheels(r, node.get("blocked_wheels", []), f"{key}.blocked_wheels")
    crush = r.number(node, "crush_m", f"{key}.crush_m", optional=True, nonnegative=True)

    if wheelbase is not None and l_f is not None and not l_f < wheelbase:
        r.fail(f"{key}.cg_to_front_axle_m", l_f, f"CG must lie between the axles (wheelbase "
               f"{wheelbase} m)")  # fmt: skip
    if length is not None and wheelbase is not None and length < wheelbase:
        r.fail(f"{key}.length_m", length, f"shorter than the wheelbase ({wheelbase} m)")
    if width is not None and track is not None and width < track:
        r.fail(f"{key}.width_m", width, f"narrower than the track ({track} m)")
    if (overhang is not None and length is not None and wheelbase is not None
            and overhang > length - wheelbase):  # fmt: skip
        r.fail(f"{key}.front_overhang_m", overhang, "longer than length minus wheelbase")
    if len(r.problems) > before or None in (mass, inertia, l_f, offset, wheelbase, track, length,
                                             width, rolling, slip, steer, blocked):  # fmt: skip
        return None
    pre = MassProperties(mass, inertia, offset)  # type: ignore[arg-type]
    post = _post_impact(r, node, key, pre, wheelbase, track, l_f)  # type: ignore[arg-type]
    if post is None:
        return None
    vehicle = Vehicle(
        wheelbase=wheelbase,  # type: ignore[arg-type]
        track=track,  # type: ignore[arg-type]
        cg_to_front_axle=l_f,  # type: ignore[arg-type]
        length=length,  # type: ignore[arg-type]
        width=width,  # type: ignore[arg-type]
        pre=pre,
        post=post,
        friction=0.8,  # replaced by f_A / f_B of each case
        rolling_resistance=rolling,  # type: ignore[arg-type]
        max_slip_angle=math.radians(slip),  # type: ignore[arg-type]
        steer=(math.radians(steer[0]), math.radians(steer[1])),  # type: ignore[index]
        blocked=blocked,  # type: ignore[arg-type]
        front_overhang=overhang,
    )
    _check_cg(r, f"{key}.cg_offset_m", vehicle, pre)
    return vehicle, crush


def _post_impact(r: _Reader, node: dict, key: str, pre: MassProperties, wheelbase: float,
                 track: float, l_f: float) -> MassProperties | None:  # fmt: skip
    post_node = r.mapping(node.get("post_impact"), f"{key}.post_impact", optional=True)
    if post_node is None:
        return None if "post_impact" in node and node["post_impact"] is not None else pre
    for k in post_node:
        if k not in ("mass_kg", "yaw_inertia_kgm2", "cg_offset_m", "notes"):
            r.fail(f"{key}.post_impact.{k}", post_node[k], "unknown post_impact key")
    mass = r.number(post_node, "mass_kg", f"{key}.post_impact.mass_kg", optional=True,
                    default=pre.mass, positive=True)  # fmt: skip
    inertia = r.number(post_node, "yaw_inertia_kgm2", f"{key}.post_impact.yaw_inertia_kgm2",
                       optional=True, default=pre.yaw_inertia, positive=True)  # fmt: skip
    offset = r.pair(post_node, "cg_offset_m", f"{key}.post_impact.cg_offset_m", optional=True,
                    default=pre.cg_offset)  # fmt: skip
    if mass is None or inertia is None or offset is None:
        return None
    return MassProperties(mass, inertia, offset)


def _check_cg(r: _Reader, key: str, vehicle: Vehicle, props: MassProperties) -> None:
    """The actual CG must stay between the axles and inside the track."""
    x = vehicle.cg_to_front_axle - props.cg_offset[0]
    if not 0.0 < x < vehicle.wheelbase:
        r.fail(key, list(props.cg_offset), "moves the CG outside the wheelbase")
    if not abs(props.cg_offset[1]) < 0.5 * vehicle.track:
        r.fail(key, list(props.cg_offset), "moves the CG outside the track")


def _wheels(r: _Reader, value: Any, key: str) -> frozenset[str] | None:
    if value is None:
        return frozenset()
    if not isinstance(value, list):
        r.fail(key, value, f"expected a list of wheel names from {', '.join(WHEELS)}")
        return None
    names = []
    for i, item in enumerate(value):
        if item not in WHEELS:
            r.fail(f"{key}[{i}]", item, f"unknown wheel name (expected one of {', '.join(WHEELS)})")
            return None
        names.append(item)
    return frozenset(names)


def _pose(r: _Reader, parent: dict | None, side: str, key: str) -> Pose | None:
    node = r.mapping(r.child(parent, side, key), key) if parent is not None else None
    if node is None:
        return None
    x = r.number(node, "x_m", f"{key}.x_m")
    y = r.number(node, "y_m", f"{key}.y_m")
    yaw = r.number(node, "yaw_deg", f"{key}.yaw_deg")
    if x is None or y is None or yaw is None:
        return None
    return Pose(x, y, math.radians(yaw))


# physical range of each parameter, named units
_PARAMETER_RANGES: dict[str, tuple[float | None, float | None]] = {
    "a_deg": (-360.0, 360.0),
    "e": (0.0, 1.0),
    "lambda": (0.0, None),
    "K_A": (0.0, None),
    "K_B": (0.0, None),
    "f_A": (0.0, 2.0),
    "f_B": (0.0, 2.0),
    "V_A": (0.0, None),
    "V_B": (0.0, None),
    "dir_A_deg": (-720.0, 720.0),
    "dir_B_deg": (-720.0, 720.0),
    "omega_A": (None, None),
    "omega_B": (None, None),
}


def _bounds(r: _Reader, node: dict | None, has_crush: bool) -> dict[str, tuple[float, float]] | None:
    if node is None:
        return None
    result: dict[str, tuple[float, float]] = {}
    for k in node:
        if k not in PARAMETER_NAMES:
            r.fail(f"parameters.{k}", node[k], f"unknown parameter (expected one of "
                   f"{', '.join(PARAMETER_NAMES)})")  # fmt: skip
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
        if isinstance(value, list):
            if len(value) != 2:
                r.fail(key, value, "expected [low, high] or a single fixed number")
                continue
            lo = r.check_number(value[0], f"{key}[0]", low=low_limit, high=high_limit)
            hi = r.check_number(value[1], f"{key}[1]", low=low_limit, high=high_limit)
            if lo is None or hi is None:
                continue
            if lo > hi:
                r.fail(key, value, "inverted bounds: low is greater than high")
                continue
            result[name] = (lo, hi)
        else:
            fixed = r.check_number(value, key, low=low_limit, high=high_limit)
            if fixed is not None:
                result[name] = (fixed, fixed)
    return result if len(result) == len(PARAMETER_NAMES) else None


def _reference(r: _Reader, node: dict | None) -> dict[str, float]:
    if node is None:
        return {}
    values = {}
    for k, v in node.items():
        if k == "notes":
            continue
        number = r.check_number(v, f"reference.{k}")
        if number is not None:
            values[str(k)] = number
    return values


_SETTING_KEYS = {
    "dt_s": "dt",
    "max_time_s": "max_time",
    "rest_speed_mps": "rest_speed",
    "rest_yaw_rate_radps": "rest_yaw_rate",
    "regularisation_speed_mps": "regularisation_speed",
}


def _settings(r: _Reader, node: dict | None) -> RunoutSettings | None:
    if node is None:
        return RunoutSettings()
    values = {}
    for k, v in node.items():
        if k not in _SETTING_KEYS:
            r.fail(f"settings.{k}", v, f"unknown setting (expected one of "
                   f"{', '.join(sorted(_SETTING_KEYS))})")  # fmt: skip
            continue
        number = r.check_number(v, f"settings.{k}", positive=True)
        if number is not None:
            values[_SETTING_KEYS[k]] = number
    if "dt" in values and "max_time" in values and values["max_time"] < values["dt"]:
        r.fail("settings.max_time_s", node.get("max_time_s"), "shorter than one time step")
        return None
    if "dt" in values and values["dt"] > 0.05:
        r.fail("settings.dt_s", values["dt"], "time step above 50 ms cannot resolve a run-out")
        return None
    return RunoutSettings(**values)
