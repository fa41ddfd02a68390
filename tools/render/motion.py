"""The crash as a movie's worth of poses: both vehicles from just before the impact to rest.

No drawing here: ``tools.render.animation`` (GIF, MP4) and ``tools.render.player`` (the
report's inline SVG) both draw the same ``Motion``.

Time 0 is the impact.  After it, the poses are the pymunk engine's trace of each
vehicle's reference point R (``sim.case.simulate_case``).  Before it nothing is
simulated: the approach is the pre-impact motion extrapolated backwards for
``LEAD_TIME`` at constant velocity and yaw rate, and every picture says so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import yaml
from crashrecon.sim.case import named_to_row, pre_impact, simulate_case
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import SIDES, Scenario, ScenarioError, parse_scenario
from crashrecon.tools.output import UsageError

LEAD_TIME = 0.5  # [s] of extrapolated approach shown before the impact
HOLD_TIME = 1.0  # [s] the rest poses stay on screen at the end of a loop
APPROACH_NOTE = (f"t < 0: the approach, the pre-impact velocity and yaw rate extrapolated "
                 f"backwards for {LEAD_TIME:g} s (not simulated)")  # fmt: skip


@dataclass(frozen=True)
class Motion:
    """Poses of R [m, m, rad] of both vehicles at the frame times [s] (0 = impact)."""

    scenario: Scenario
    parameters: dict[str, float]  # named units
    label: str  # which conditions these are ("best point of identify", ...)
    times: np.ndarray  # (n,) [s]
    poses: dict[str, np.ndarray]  # side -> (n, 3): x [m], y [m], yaw [rad]
    stop_time: dict[str, float]  # side -> [s] when the run-out ended
    cost: float | None  # [-] eq. (6) of these conditions, when simulated

    @property
    def frames(self) -> int:
        return int(self.times.size)


def scenario_of(record: Mapping, path: str) -> Scenario:
    """The scenario a record was computed from, rebuilt from its ``scenario_document``."""
    document = record.get("scenario_document")
    if not isinstance(document, dict):
        raise UsageError(f"{path}: key 'scenario_document' is missing or not an object, so the "
                         "crash cannot be re-simulated from this file")  # fmt: skip
    try:
        return parse_scenario(yaml.safe_dump(document, sort_keys=False),
                              source=f"{path}: scenario_document")  # fmt: skip
    except ScenarioError as exc:
        raise UsageError("; ".join(str(p) for p in exc.problems)) from None


def check_parameters(values: object, path: str, key: str) -> dict[str, float]:
    """Every parameter as a finite number, else a ``UsageError`` naming file and key."""
    if not isinstance(values, Mapping):
        raise UsageError(f"{path}: key '{key}' is missing or not an object")
    checked = {}
    for name in PARAMETER_NAMES:
        value = values.get(name)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            value
        ):
            raise UsageError(f"{path}: {key}.{name} = {value!r}: expected a finite number")
        checked[name] = float(value)
    return checked


def frame_times(stop_time: float, *, fps: float, speed: float) -> np.ndarray:
    """Frame times [s] from -LEAD_TIME to the last vehicle's stop, ``speed`` x real time."""
    step = speed / fps  # [s] of crash time per frame
    count = int(math.floor((stop_time + LEAD_TIME) / step + 1e-9)) + 1
    times = -LEAD_TIME + step * np.arange(count)
    return times if times[-1] >= stop_time - 1e-12 else np.append(times, stop_time)


def motion_from_traces(scenario: Scenario, parameters: Mapping[str, float], traces: Mapping,
                       *, fps: float, speed: float, label: str,
                       cost: float | None = None) -> Motion:  # fmt: skip
    """The motion from run-out traces (side -> [(t, x, y, yaw)] of R, t from 0 at impact)."""
    pre = pre_impact(scenario, named_to_row(parameters)[None, :])
    stop_time = {s: float(traces[s][-1][0]) if traces.get(s) else 0.0 for s in SIDES}
    times = frame_times(max(stop_time.values()), fps=fps, speed=speed)
    poses = {}
    for side in SIDES:
        at = scenario.at_impact[side]
        # velocity of R, not of the CG: v_R = v_G + omega x (R - G)
        rx, ry = at.x - pre.cg[side][0][0], at.y - pre.cg[side][0][1]
        omega = float(pre.omega[side][0])
        vx, vy = pre.velocity[side][0] + omega * np.array([-ry, rx])
        trace = np.asarray(traces.get(side) or [(0.0, at.x, at.y, at.yaw)], dtype=float)
        after = times >= 0.0
        before = times[~after]
        pose = np.empty((times.size, 3))
        pose[~after] = np.column_stack([at.x + vx * before, at.y + vy * before,
                                        at.yaw + omega * before])  # fmt: skip
        yaw = np.unwrap(trace[:, 3])
        # np.interp holds the last value after the end: a vehicle at rest stays put
        pose[after] = np.column_stack([np.interp(times[after], trace[:, 0], trace[:, k])
                                       for k in (1, 2)] + [np.interp(times[after], trace[:, 0],
                                                                     yaw)])  # fmt: skip
        poses[side] = pose
    return Motion(scenario=scenario, parameters=dict(parameters), label=label, times=times,
                  poses=poses, stop_time=stop_time, cost=cost)  # fmt: skip


def simulate_motion(scenario: Scenario, parameters: Mapping[str, float], *, fps: float,
                    speed: float, label: str) -> Motion:  # fmt: skip
    """Re-simulate the conditions with the pymunk engine (the reference) and sample the motion."""
    case = simulate_case(scenario, parameters, engine="pymunk")
    return motion_from_traces(scenario, parameters, case.traces, fps=fps, speed=speed,
                              label=label, cost=case.cost)  # fmt: skip


def extent(motion: Motion, margin: float = 1.0) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) [m] holding every pose, the measured rest and O."""
    scenario = motion.scenario
    reach = max(math.hypot(v.length, v.width) for v in scenario.vehicles.values()) / 2 + margin
    xs = [p[:, 0] for p in motion.poses.values()]
    ys = [p[:, 1] for p in motion.poses.values()]
    xs.append(np.array([scenario.measured_rest[s].x for s in SIDES] + [scenario.impact_point[0]]))
    ys.append(np.array([scenario.measured_rest[s].y for s in SIDES] + [scenario.impact_point[1]]))
    x, y = np.concatenate(xs), np.concatenate(ys)
    return (float(x.min() - reach), float(x.max() + reach), float(y.min() - reach),
            float(y.max() + reach))  # fmt: skip


# which conditions of each kind of record the movie shows, best first
MOTION_PREFERENCE = ("identify", "replay", "posterior", "sensitivity")


def conditions(kind: str, data: Mapping, path: str) -> tuple[dict[str, float], str]:
    """The parameters a record's movie shows, and a label that says what they are."""
    if kind == "identify":
        if data.get("parameters") is None:
            raise UsageError(f"{path}: the identification found no case "
                             f"({data.get('message', 'parameters: null')}): nothing to animate")
        return check_parameters(data["parameters"], path, "parameters"), "best case of identify"
    if kind == "replay":
        return check_parameters(data.get("parameters"), path, "parameters"), "replayed case"
    if kind == "sensitivity":
        reference = data.get("reference")
        values = reference.get("parameters") if isinstance(reference, Mapping) else None
        return (check_parameters(values, path, "reference.parameters"),
                "reference case of the sensitivity study")  # fmt: skip
    if kind == "posterior":
        representative = data.get("representative")
        if isinstance(representative, Mapping) and isinstance(representative.get("parameters"),
                                                              Mapping):  # fmt: skip
            return (check_parameters(representative["parameters"], path,
                                     "representative.parameters"),
                    "posterior draw of highest density (one case, not the distribution)")
        table = data.get("parameters")
        if not isinstance(table, Mapping):
            raise UsageError(f"{path}: key 'parameters' is missing or not an object")
        values = {name: entry.get("median", entry.get("value")) if isinstance(entry, Mapping)
                  else None for name, entry in table.items()}  # fmt: skip
        return (check_parameters(values, path, "parameters.<name>.median"),
                "posterior medians (one case, not the distribution)")  # fmt: skip
    raise UsageError(f"{path}: a {kind} record holds no case to animate")
