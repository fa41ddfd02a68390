"""Sign and angle-reading hypotheses of the JARI cases, pruned and scored.

The text copy of the paper (Appendices 2-4) lost every minus sign, so each
printed coordinate may have lost one, and a printed yaw may also be measured
from the opposite direction of an axis (MODEL.md).  This script

1. enumerates the readings of every printed pose: (+-x, +-y) and the yaw read
   as theta, -theta, 180 - theta or theta + 180;
2. prunes the pairs of readings at impact by geometry (O where the bodies
   touch, the bodies on either side of the contact surface, approaching at O,
   the case description of Section 4);
3. groups the survivors into classes of the same physics (a frame rotated by
   180 deg, or mirrored when both cars are left-right symmetric, is the same
   crash), simulates each class once on a Sobol' sample of the *wide* protocol
   box (speeds 5-35 m/s: never the published speeds) and prunes the readings
   of the rest poses by momentum and by the sense of spin;
4. scores the survivors by the cost of paper eq. (6) reachable from the
   sample, refined by Nelder-Mead, and picks the lowest cost, preferring the
   reading with the fewest changes to the printed text among near-ties;
5. writes every hypothesis and its fate to ``docs/sign_hypotheses.md`` and
   says whether ``scenarios/jari*.yaml`` hold the chosen reading.

The vehicles, the parameter bounds other than ``a_deg`` and ``dir_*_deg`` and
the admissible errors come from the scenario files; the unsigned printed
poses are transcribed below.

Run:  PYTHONPATH=. python tools/sign_hypotheses.py [--samples 4096] [--seed 0]
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from identify.refine import refine
from identify.sample import sobol_samples
from identify.space import ParameterSpace
from sim.case import COLUMN, cost, rest_errors, simulate_cases, wrap_degrees
from sim.scenario import SIDES, Pose, Scenario, load_scenario
from sim.vehicle import Vehicle

ROOT = Path(__file__).resolve().parent.parent

# --- thresholds (each one a judgement; the report repeats them) -------------------
OUTLINE_TOLERANCE = 0.3  # [m] O may lie this far outside an intact outline (Fig. A1 pre-deforms)
MAX_CRUSH = 1.0  # [m] deepest plausible residual crush at O for JARI speeds (<= 23 m/s)
SURFACE_HALF_RANGE = 30.0  # [deg] a_deg searched around the paper frame's a (x normal to surface)
DIRECTION_HALF_RANGE = 30.0  # [deg] velocity direction around the yaw at impact (protocol)
SPEED_RANGE = (5.0, 35.0)  # [m/s] the wide protocol: never the published speeds
MIN_APPROACH_FRACTION = 0.01  # [-] share of the box with g_n > 0 below which there is no impact
OBLIQUE_TOLERANCE = 10.0  # [deg] on the 46 deg of JARI 1
LATERAL_MIN_ANGLE = 45.0  # [deg] axes crossing at least this much for a "lateral" impact
MOMENTUM_MARGIN = 45.0  # [deg] displacement allowed outside the cone of pre-impact momentum
SPIN_DOMINANCE = 0.9  # [-] share of samples that makes a sense of spin "the impulse's"
TIE_FRACTION = 0.10  # [-] costs within 10 % of the best are equally good: fewest changes wins
REFINE_CANDIDATES = 3  # rest readings refined per class
REFINE_STARTS = 2  # Nelder-Mead starts per refined reading (best sampled rows)
REFINE_EVALUATIONS = 300  # Nelder-Mead evaluations per start


# --- the printed data ------------------------------------------------------------
@dataclass(frozen=True)
class Printed:
    """A pose as the text copy prints it: unsigned CG x, y [m] and yaw [deg]."""

    x: float
    y: float
    yaw_deg: float


@dataclass(frozen=True)
class CaseText:
    """What the paper says about one case, signs lost."""

    name: str
    scenario: str  # path relative to the repository
    impact: dict[str, Printed]
    rest: dict[str, Printed]
    kind: str  # "oblique" or "lateral" (Section 4, Table 3)
    oblique_angle_deg: float | None = None


CASES = (
    CaseText(  # Appendix 2; "1.05 1.28 (continued)" is the line of the initial x
        name="JARI 1",
        scenario="scenarios/jari1.yaml",
        impact={"A": Printed(1.05, 0.84, 47.0), "B": Printed(1.28, 0.07, 182.0)},
        rest={"A": Printed(1.53, 2.73, 63.0), "B": Printed(0.7, 0.32, 62.0)},
        kind="oblique",
        oblique_angle_deg=46.0,
    ),
    CaseText(  # Appendix 3; "269,5" is 269.5 deg
        name="JARI 4",
        scenario="scenarios/jari4.yaml",
        impact={"A": Printed(0.74, 0.97, 269.5), "B": Printed(1.36, 0.69, 149.5)},
        rest={"A": Printed(3.49, 14.74, 65.0), "B": Printed(10.51, 14.98, 141.0)},
        kind="lateral",
    ),
    CaseText(  # Appendix 4; the stray line "24 269" holds the initial angles
        name="JARI 5",
        scenario="scenarios/jari5.yaml",
        impact={"A": Printed(1.713, 0.730, 24.0), "B": Printed(0.322, 1.586, 269.0)},
        rest={"A": Printed(6.22, 20.3, 74.0), "B": Printed(22.83, 7.35, 101.0)},
        kind="lateral",
    ),
)


# --- readings of one printed pose --------------------------------------------------
YAW_READINGS = (  # (label, function of the printed theta, changes to the text)
    ("θ", lambda t: t, 0),
    ("−θ", lambda t: -t, 1),  # the minus sign was lost
    ("180−θ", lambda t: 180.0 - t, 1),  # measured from the opposite direction of the x axis
    ("θ+180", lambda t: t + 180.0, 2),  # both: the vehicle axis taken front to rear
)


@dataclass(frozen=True)
class Reading:
    """One signed reading of a printed pose."""

    x: float  # [m]
    y: float  # [m]
    yaw_deg: float  # [deg] as the reading gives it (not wrapped)
    label: str  # e.g. "−x +y 180−θ"
    changes: int  # minus signs added + angle reinterpretations

    @property
    def yaw_wrapped(self) -> float:
        return float(wrap_degrees(np.array(self.yaw_deg)))

    def key(self) -> tuple[float, float, float]:
        return (round(self.x, 6), round(self.y, 6), round(self.yaw_wrapped % 360.0, 6))

    def pose(self) -> Pose:
        return Pose(self.x, self.y, math.radians(self.yaw_deg))


def readings(printed: Printed) -> list[Reading]:
    """Every distinct reading of ``printed``, the fewest-change label kept for duplicates."""
    found: dict[tuple[float, float, float], Reading] = {}
    for sx, sy in itertools.product((1.0, -1.0), repeat=2):
        for label, yaw_of, yaw_changes in YAW_READINGS:
            reading = Reading(
                x=sx * printed.x,
                y=sy * printed.y,
                yaw_deg=yaw_of(printed.yaw_deg),
                label=f"{'+' if sx > 0 else '−'}x {'+' if sy > 0 else '−'}y {label}",
                changes=(sx < 0) + (sy < 0) + yaw_changes,
            )
            kept = found.get(reading.key())
            if kept is None or reading.changes < kept.changes:
                found[reading.key()] = reading
    return sorted(found.values(), key=lambda r: (r.changes, r.label))


# --- contact geometry at impact ----------------------------------------------------
@dataclass(frozen=True)
class Contact:
    """Where O lies on one vehicle's intact outline (body frame of the vehicle)."""

    longitudinal: float  # [m] O ahead of the CG
    lateral: float  # [m] O left of the centre line
    outside: float  # [m] distance from O to the outline, 0 when inside
    depth: float  # [m] distance from O to the nearest face when inside: the implied crush
    face: str  # nearest face (inside) or the face O lies beyond (outside)

    def describe(self) -> str:
        where = f"{self.depth:.2f} in" if self.outside == 0.0 else f"{self.outside:.2f} out"
        return f"{self.face} {where}"


def contact(vehicle: Vehicle, reading: Reading, point=(0.0, 0.0)) -> Contact:
    """O in the frame of a vehicle whose CG and yaw are ``reading`` (cg_offset is zero)."""
    c, s = math.cos(math.radians(reading.yaw_deg)), math.sin(math.radians(reading.yaw_deg))
    dx, dy = point[0] - reading.x, point[1] - reading.y
    u, v = c * dx + s * dy, -s * dx + c * dy
    corners = vehicle.outline()  # (front-left, rear-left, rear-right, front-right)
    front, rear, half = corners[0][0], corners[1][0], corners[0][1]
    margins = {"front": front - u, "rear": u - rear, "left": half - v, "right": v + half}
    if min(margins.values()) >= 0.0:
        face = min(margins, key=margins.get)  # type: ignore[arg-type]
        return Contact(u, v, 0.0, margins[face], face)
    beyond = min(margins, key=margins.get)  # type: ignore[arg-type]
    ox = max(u - front, rear - u, 0.0)
    oy = max(abs(v) - half, 0.0)
    return Contact(u, v, math.hypot(ox, oy), 0.0, beyond)


def axis_angle(yaw_a: float, yaw_b: float) -> float:
    """[deg] acute angle between the two vehicle axes (lines, not directions)."""
    d = abs(float(wrap_degrees(np.array(yaw_a - yaw_b))))
    return min(d, 180.0 - d)


def paper_frame_surface(reading_a: Reading) -> float:
    """[deg] a in the paper's frame: Appendix 1 puts x normal to the contact surface, and
    n points from A into B, so a = 0 when A lies on the -x side and 180 otherwise."""
    return 0.0 if reading_a.x < 0.0 else 180.0


def face_normal(reading: Reading, face: str) -> float:
    """[deg] outward normal of a face of the outline, ground frame."""
    offset = {"front": 0.0, "left": 90.0, "rear": 180.0, "right": -90.0}[face]
    return float(wrap_degrees(np.array(reading.yaw_deg + offset)))


# --- one hypothesis: what is tested and what happened ---------------------------------
@dataclass
class Test:
    name: str
    passed: bool
    detail: str


@dataclass
class Initial:
    """A reading of both poses at impact and its tests."""

    number: int
    readings: dict[str, Reading]
    contacts: dict[str, Contact]
    tests: list[Test] = field(default_factory=list)
    surface_deg: float = 0.0  # centre of the a_deg range
    symmetry_class: int | None = None
    image_of: tuple[int, str] | None = None  # (representative number, symmetry) or None

    @property
    def changes(self) -> int:
        return sum(r.changes for r in self.readings.values())

    @property
    def survives(self) -> bool:
        return all(t.passed for t in self.tests)

    def fate(self) -> str:
        failed = [t for t in self.tests if not t.passed]
        return "kept" if not failed else "pruned: " + "; ".join(f"{t.name} ({t.detail})" for t in failed)


@dataclass
class Rest:
    """A reading of both rest poses, judged under one class of initial readings."""

    readings: dict[str, Reading]
    tests: list[Test] = field(default_factory=list)
    sampled_cost: float = math.inf
    refined_cost: float | None = None
    refined_row: np.ndarray | None = None

    @property
    def changes(self) -> int:
        return sum(r.changes for r in self.readings.values())

    @property
    def survives(self) -> bool:
        return all(t.passed for t in self.tests)

    @property
    def best_cost(self) -> float:
        return self.sampled_cost if self.refined_cost is None else min(self.refined_cost,
                                                                       self.sampled_cost)


# --- step 2: prune readings at impact ----------------------------------------------------
def judge_initial(case: CaseText, scenario: Scenario, initial: Initial, rng) -> None:
    """Attach the geometric tests to ``initial`` (none of them uses a speed)."""
    for side in SIDES:
        c = initial.contacts[side]
        ok = c.outside <= OUTLINE_TOLERANCE and c.depth <= MAX_CRUSH
        initial.tests.append(Test(f"O on {side}", ok, c.describe()))
    ra, rb = initial.readings["A"], initial.readings["B"]
    # Appendix 1: x is normal to the flat contact surface through O, so the two CGs
    # must lie on opposite sides of x = 0
    initial.tests.append(Test("opposite sides", ra.x * rb.x < 0.0, f"x_A {ra.x:+.2f}, x_B {rb.x:+.2f}"))
    initial.surface_deg = paper_frame_surface(ra)
    share = approach_fraction(scenario, initial, rng)
    initial.tests.append(Test("approach", share >= MIN_APPROACH_FRACTION, f"g_n>0 in {share:.0%}"))
    initial.tests.append(description_test(case, initial))


def approach_fraction(scenario: Scenario, initial: Initial, rng, count: int = 4000) -> float:
    """Share of the box (a, directions, protocol speeds, yaw rates) where O's points approach."""
    a = np.radians(initial.surface_deg + rng.uniform(-SURFACE_HALF_RANGE, SURFACE_HALF_RANGE, count))
    n = np.stack([np.cos(a), np.sin(a)], axis=-1)
    w = {}
    for side in SIDES:
        r = initial.readings[side]
        heading = np.radians(r.yaw_deg + rng.uniform(-DIRECTION_HALF_RANGE, DIRECTION_HALF_RANGE, count))
        speed = rng.uniform(*SPEED_RANGE, count)
        low, high = scenario.bounds[f"omega_{side}"]
        omega = rng.uniform(low, high, count) if high > low else np.full(count, low)
        lever = np.array([-r.x, -r.y])  # O - G
        w[side] = np.stack([speed * np.cos(heading) - omega * lever[1],
                            speed * np.sin(heading) + omega * lever[0]], axis=-1)  # fmt: skip
    g_n = np.sum((w["A"] - w["B"]) * n, axis=-1)
    return float(np.mean(g_n > 0.0))


def description_test(case: CaseText, initial: Initial) -> Test:
    """Section 4: a front strikes (a crash test drives a car into the other) and the axes
    cross as described: at 46 deg (JARI 1, oblique) or well across (JARI 4, 5, lateral)."""
    ra, rb = initial.readings["A"], initial.readings["B"]
    angle = axis_angle(ra.yaw_deg, rb.yaw_deg)
    faces = f"{initial.contacts['A'].face}/{initial.contacts['B'].face}"
    fronts = sum(initial.contacts[s].face == "front" for s in SIDES)
    if case.kind == "oblique":
        ok_angle = abs(angle - case.oblique_angle_deg) <= OBLIQUE_TOLERANCE  # type: ignore[operator]
    else:
        ok_angle = angle >= LATERAL_MIN_ANGLE
    return Test("description", fronts >= 1 and ok_angle, f"{faces}, axes {angle:.0f}°")


def initial_hypotheses(case: CaseText, scenario: Scenario, rng) -> list[Initial]:
    found = []
    pairs = itertools.product(readings(case.impact["A"]), readings(case.impact["B"]))
    for number, (ra, rb) in enumerate(pairs, start=1):
        initial = Initial(number, {"A": ra, "B": rb},
                          {"A": contact(scenario.vehicles["A"], ra),
                           "B": contact(scenario.vehicles["B"], rb)})  # fmt: skip
        judge_initial(case, scenario, initial, rng)
        found.append(initial)
    return found


# --- step 3a: classes of the same physics --------------------------------------------------
SYMMETRIES = {  # (x, y, yaw_deg) -> image; a_deg likewise through the same map of angles
    "rot180": (lambda x, y, t: (-x, -y, t + 180.0)),
    "mirror y": (lambda x, y, t: (x, -y, -t)),
    "mirror x": (lambda x, y, t: (-x, y, 180.0 - t)),
}


def mirror_symmetric(vehicle: Vehicle) -> bool:
    """A left-right swap leaves the car unchanged (blocked wheels, steer, CG on the centre line)."""
    swap = {"FL": "FR", "FR": "FL", "RL": "RR", "RR": "RL"}
    return (frozenset(swap[w] for w in vehicle.blocked) == vehicle.blocked
            and math.isclose(vehicle.steer[0], -vehicle.steer[1], abs_tol=1e-12)
            and vehicle.pre.cg_offset[1] == 0.0 and vehicle.post.cg_offset[1] == 0.0)  # fmt: skip


def exact_symmetries(scenario: Scenario) -> list[str]:
    """The frame changes that map this case onto itself exactly (rot180 always)."""
    if all(mirror_symmetric(scenario.vehicles[s]) for s in SIDES):
        return list(SYMMETRIES)
    return ["rot180"]


def image_key(readings_: dict[str, Reading], symmetry: str) -> tuple:
    out = []
    for side in SIDES:
        r = readings_[side]
        x, y, t = SYMMETRIES[symmetry](r.x, r.y, r.yaw_deg)
        out.append((round(x, 6), round(y, 6), round(float(wrap_degrees(np.array(t))) % 360.0, 6)))
    return tuple(out)


def pose_key(readings_: dict[str, Reading]) -> tuple:
    return tuple(readings_[s].key() for s in SIDES)


def group_classes(initials: list[Initial], symmetries: list[str]) -> list[Initial]:
    """Mark the survivors' classes; return one representative (fewest changes) per class."""
    survivors = sorted((i for i in initials if i.survives), key=lambda i: (i.changes, i.number))
    by_key = {pose_key(i.readings): i for i in survivors}
    representatives = []
    for initial in survivors:
        if initial.symmetry_class is not None:
            continue
        initial.symmetry_class = len(representatives) + 1
        representatives.append(initial)
        for symmetry in symmetries:
            image = by_key.get(image_key(initial.readings, symmetry))
            if image is not None and image.symmetry_class is None:
                image.symmetry_class = initial.symmetry_class
                image.image_of = (initial.number, symmetry)
    return representatives


# --- step 3b: simulate a class on the protocol box -------------------------------------------
@dataclass
class ClassRun:
    """The Sobol' sample of one class and its run-outs."""

    representative: Initial
    scenario: Scenario  # the case with this class's poses and bounds
    space: ParameterSpace
    rows: np.ndarray  # consistent sampled rows
    rest_x: dict[str, np.ndarray]
    rest_y: dict[str, np.ndarray]
    rest_yaw_deg: dict[str, np.ndarray]  # unwrapped
    spin_up: dict[str, float]  # share of samples the impulse turns counter-clockwise
    sampled: int
    seconds: float
    rests: list[Rest] = field(default_factory=list)


def hypothesis_bounds(scenario: Scenario, initial: Initial) -> dict[str, tuple[float, float]]:
    """The scenario's bounds with a_deg, dir_*_deg and the speeds of the protocol."""
    bounds = dict(scenario.bounds)
    bounds["a_deg"] = (initial.surface_deg - SURFACE_HALF_RANGE, initial.surface_deg + SURFACE_HALF_RANGE)
    for side in SIDES:
        yaw = initial.readings[side].yaw_deg
        bounds[f"dir_{side}_deg"] = (yaw - DIRECTION_HALF_RANGE, yaw + DIRECTION_HALF_RANGE)
        bounds[f"V_{side}"] = SPEED_RANGE
    return bounds


def with_poses(scenario: Scenario, at_impact=None, rest=None, bounds=None) -> Scenario:
    return replace(
        scenario,
        at_impact=at_impact if at_impact is not None else scenario.at_impact,
        measured_rest=rest if rest is not None else scenario.measured_rest,
        bounds=bounds if bounds is not None else scenario.bounds,
    )


def simulate_class(scenario: Scenario, initial: Initial, samples: int, seed: int) -> ClassRun:
    started = time.perf_counter()
    bounds = hypothesis_bounds(scenario, initial)
    variant = with_poses(scenario, at_impact={s: initial.readings[s].pose() for s in SIDES},
                         bounds=bounds)  # fmt: skip
    space = ParameterSpace.from_bounds(bounds)
    rows = sobol_samples(space, samples, seed)
    batch = simulate_cases(variant, rows)
    keep = np.flatnonzero(batch.consistent)
    rest = batch.rest
    assert rest is not None, "no consistent sample"  # the approach test guarantees some
    stopped = rest.at_rest["A"] & rest.at_rest["B"]
    # the change of yaw rate the impulse gives each car, eqs. (A12)-(A13)
    change = {"A": batch.impact.omega_a - rows[:, COLUMN["omega_A"]],
              "B": batch.impact.omega_b - rows[:, COLUMN["omega_B"]]}  # fmt: skip
    spin_up = {s: float(np.mean(change[s][keep] > 0.0)) for s in SIDES}
    return ClassRun(
        representative=initial,
        scenario=variant,
        space=space,
        rows=rows[keep][stopped],
        rest_x={s: rest.x[s][stopped] for s in SIDES},
        rest_y={s: rest.y[s][stopped] for s in SIDES},
        rest_yaw_deg={s: np.degrees(rest.yaw[s][stopped]) for s in SIDES},
        spin_up=spin_up,
        sampled=samples,
        seconds=time.perf_counter() - started,
    )


# --- step 3c: prune readings of the rest poses ------------------------------------------------
def momentum_test(run: ClassRun, rest: Rest) -> Test:
    """The mass-weighted displacement to rest, sum m (rest - impact), is the time integral of
    the total momentum; it should point roughly within the cone of pre-impact momenta
    (positive speeds, directions within +-30 deg of each yaw)."""
    init = run.representative.readings
    total = np.zeros(2)
    arcs = []
    for side in SIDES:
        m = run.scenario.vehicles[side].pre.mass
        total += m * np.array([rest.readings[side].x - init[side].x, rest.readings[side].y - init[side].y])
        arcs.append(init[side].yaw_deg)
    direction = math.degrees(math.atan2(total[1], total[0]))
    outside = angle_outside_cone(direction, arcs, DIRECTION_HALF_RANGE)
    return Test("momentum", outside <= MOMENTUM_MARGIN, f"{outside:.0f}° outside")


def angle_outside_cone(direction: float, centres: Iterable[float], half: float) -> float:
    """[deg] how far ``direction`` lies outside the positive span of arcs centre +- half."""
    centres = list(centres)
    a, b = centres
    gap = float(wrap_degrees(np.array(b - a)))  # from arc A's centre to arc B's, shorter way
    width = abs(gap) + 2.0 * half
    if width >= 180.0:
        return 0.0  # the span covers a half-plane or more: any direction is a positive mix
    middle = a + gap / 2.0
    off = abs(float(wrap_degrees(np.array(direction - middle))))
    return max(0.0, off - width / 2.0)


def spin_test(run: ClassRun, rest: Rest, admissible_deg: float) -> Test:
    """When the impulse turns a car one way in >= 90 % of the samples, some sampled run-out
    turning it that way must end within E_theta_adm of the reading."""
    details, ok = [], True
    for side in SIDES:
        up = run.spin_up[side]
        if SPIN_DOMINANCE > up > 1.0 - SPIN_DOMINANCE:
            details.append(f"{side} either way")
            continue
        sense = 1.0 if up >= SPIN_DOMINANCE else -1.0
        turned = run.rest_yaw_deg[side] - run.representative.readings[side].yaw_deg
        same_way = turned[np.sign(turned) == sense]
        miss = np.abs(wrap_degrees(rest.readings[side].yaw_deg - run.representative.readings[side].yaw_deg
                                   - same_way))  # fmt: skip
        reached = same_way.size > 0 and float(miss.min()) <= admissible_deg
        ok &= reached
        details.append(f"{side} {'ccw' if sense > 0 else 'cw'} {'reached' if reached else 'unreached'}")
    return Test("spin", ok, ", ".join(details))


def sampled_costs(run: ClassRun, rest: Rest) -> np.ndarray:
    """Eq. (6) of every sampled run-out against this rest reading (sim.case.cost)."""
    scenario = with_poses(run.scenario, rest={s: rest.readings[s].pose() for s in SIDES})
    from sim.case import RestArrays  # the case module's own container

    arrays = RestArrays(
        x=run.rest_x, y=run.rest_y, yaw={s: np.radians(run.rest_yaw_deg[s]) for s in SIDES},
        time={s: np.zeros(run.rows.shape[0]) for s in SIDES},
        at_rest={s: np.ones(run.rows.shape[0], bool) for s in SIDES},
    )  # fmt: skip
    return cost(scenario, rest_errors(scenario, arrays))


def judge_rests(case: CaseText, run: ClassRun) -> None:
    admissible = math.degrees(run.scenario.admissible_yaw)
    for ra, rb in itertools.product(readings(case.rest["A"]), readings(case.rest["B"])):
        rest = Rest({"A": ra, "B": rb})
        rest.tests.append(momentum_test(run, rest))
        rest.tests.append(spin_test(run, rest, admissible))
        costs = sampled_costs(run, rest)
        rest.sampled_cost = float(costs.min())
        run.rests.append(rest)


# --- step 4: refine and choose -----------------------------------------------------------------
def refine_best(run: ClassRun) -> None:
    """Nelder-Mead (identify.refine) from the best sampled rows of the top surviving readings."""
    survivors = sorted((r for r in run.rests if r.survives), key=lambda r: r.sampled_cost)
    for rest in survivors[:REFINE_CANDIDATES]:
        scenario = with_poses(run.scenario, rest={s: rest.readings[s].pose() for s in SIDES})
        costs = sampled_costs(run, rest)
        for index in np.argsort(costs)[:REFINE_STARTS]:
            result = refine(scenario, run.space, run.rows[index], float(costs[index]),
                            max_evaluations=REFINE_EVALUATIONS)  # fmt: skip
            if rest.refined_cost is None or result.cost < rest.refined_cost:
                rest.refined_cost, rest.refined_row = result.cost, result.row


@dataclass
class Choice:
    run: ClassRun
    rest: Rest
    initial: Initial  # the most parsimonious member of the class's images
    rest_readings: dict[str, Reading]
    changes: int


def choose(case: CaseText, runs: list[ClassRun], initials: list[Initial]) -> tuple[Choice | None, float]:
    """Lowest cost among survivors; among costs within TIE_FRACTION of it, fewest changes."""
    candidates = [(run, rest) for run in runs for rest in run.rests
                  if rest.survives and rest.refined_cost is not None]  # fmt: skip
    if not candidates:
        return None, math.inf
    best = min(rest.best_cost for _, rest in candidates)
    tied = [(run, rest) for run, rest in candidates if rest.best_cost <= best * (1.0 + TIE_FRACTION)]
    options = []
    for run, rest in tied:
        for member, rest_readings in class_members(case, run, rest, initials):
            changes = member.changes + sum(r.changes for r in rest_readings.values())
            options.append((changes, rest.best_cost, member.number, run, rest, member, rest_readings))
    changes, _, _, run, rest, member, rest_readings = min(options, key=lambda o: o[:3])
    return Choice(run, rest, member, rest_readings, changes), best


def class_members(case: CaseText, run: ClassRun, rest: Rest, initials: list[Initial]):
    """Every member of the class of run.representative, with the rest reading mapped to it."""
    rep = run.representative
    rest_lookup = {}
    for ra, rb in itertools.product(readings(case.rest["A"]), readings(case.rest["B"])):
        rest_lookup[pose_key({"A": ra, "B": rb})] = {"A": ra, "B": rb}
    yield rep, rest.readings
    for member in initials:
        if member.image_of is None or member.image_of[0] != rep.number:
            continue
        mapped = rest_lookup.get(image_key(rest.readings, member.image_of[1]))
        if mapped is not None:
            yield member, mapped


# --- a numerical check of the symmetry argument --------------------------------------------------
def symmetry_check(case: CaseText, scenario: Scenario, run: ClassRun, initials: list[Initial]) -> str:
    """Simulate 32 rows of one image directly and compare with the mapped representative."""
    images = [i for i in initials if i.image_of is not None and i.image_of[0] == run.representative.number]
    if not images:
        return "no image among the survivors"
    image = images[0]
    symmetry = image.image_of[1]  # type: ignore[index]
    rows = run.rows[:32].copy()
    mapped = rows.copy()
    for col in ("a_deg", "dir_A_deg", "dir_B_deg"):
        mapped[:, COLUMN[col]] = [SYMMETRIES[symmetry](0.0, 0.0, t)[2] for t in rows[:, COLUMN[col]]]
    if symmetry != "rot180":  # a mirror reverses every sense of rotation
        for col in ("omega_A", "omega_B"):
            mapped[:, COLUMN[col]] = -rows[:, COLUMN[col]]
    variant = with_poses(scenario, at_impact={s: image.readings[s].pose() for s in SIDES})
    batch = simulate_cases(variant, mapped)
    worst = 0.0
    for side in SIDES:
        for k in range(rows.shape[0]):
            x, y, t = SYMMETRIES[symmetry](run.rest_x[side][k], run.rest_y[side][k], run.rest_yaw_deg[side][k])
            rest = batch.rest
            assert rest is not None
            worst = max(worst, math.hypot(rest.x[side][k] - x, rest.y[side][k] - y),
                        abs(float(wrap_degrees(np.array(math.degrees(rest.yaw[side][k]) - t)))) / 100.0)
    return f"#{image.number} ({symmetry} of #{run.representative.number}): max rest difference {worst:.1e} m"


# --- the report ----------------------------------------------------------------------------------
def fmt_reading(r: Reading) -> str:
    return f"({r.x:+g}, {r.y:+g}, {r.yaw_wrapped:+g}°) `{r.label}`"


@dataclass
class CaseResult:
    case: CaseText
    initials: list[Initial]
    runs: list[ClassRun]
    choice: Choice | None
    best_cost: float
    symmetry_note: str
    yaml_note: str
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)


def yaml_agreement(scenario: Scenario, choice: Choice) -> str:
    """Do the scenario file's poses equal the chosen reading?"""
    wrong = []
    for label, poses, chosen in (("impact", scenario.at_impact, choice.initial.readings),
                                 ("rest", scenario.measured_rest, choice.rest_readings)):  # fmt: skip
        for side in SIDES:
            p, r = poses[side], chosen[side]
            yaw_gap = abs(float(wrap_degrees(np.array(math.degrees(p.yaw) - r.yaw_deg))))
            if abs(p.x - r.x) > 1e-9 or abs(p.y - r.y) > 1e-9 or yaw_gap > 1e-9:
                wrong.append(f"{label}.{side} is ({p.x:g}, {p.y:g}, {math.degrees(p.yaw):g}°), "
                             f"chosen {fmt_reading(r)}")  # fmt: skip
    return "the scenario file holds the chosen reading" if not wrong else "MISMATCH: " + "; ".join(wrong)


def report(results: list[CaseResult], args) -> str:
    out = [
        "# Sign and angle-reading hypotheses of the JARI cases",
        "",
        "Generated by `tools/sign_hypotheses.py` "
        f"(`--samples {args.samples} --seed {args.seed}`); do not edit by hand.",
        "",
        "The text copy of the paper lost every minus sign. Each printed pose (CG x, y and yaw) is",
        "read as (±x, ±y) with the yaw as θ, −θ (sign lost), 180−θ (measured from the opposite",
        "direction of the x axis) or θ+180 (vehicle axis taken front to rear); equal angles are",
        "merged. *Changes* counts the minus signs added plus the angle reinterpretations (θ+180",
        "counts 2). Readings are shown as (x, y, yaw wrapped to (−180, 180]).",
        "",
        "## Rules",
        "",
        "At impact (no speed is used):",
        f"- **O on A / O on B**: O lies inside the intact outline, or at most {OUTLINE_TOLERANCE} m",
        "  outside it (the paper's Fig. A1 pre-deforms the bodies), and at most "
        f"{MAX_CRUSH} m deep (the implied residual crush at O). Outlines use the scenario's",
        "  assumed length and width. `front 0.43 in` = O is 0.43 m inside, nearest the front face.",
        "- **opposite sides**: Appendix 1 puts the x axis normal to the flat contact surface through",
        "  O, so the CGs of A and B lie on opposite sides of x = 0. This also fixes the centre of the",
        f"  a_deg range: 0 when A is on the −x side (n points from A into B), else 180; ±{SURFACE_HALF_RANGE:g}°.",
        "- **approach**: share of the box (a_deg range, directions within "
        f"±{DIRECTION_HALF_RANGE:g}° of each yaw, speeds",
        f"  {SPEED_RANGE[0]:g}–{SPEED_RANGE[1]:g} m/s, the scenario's yaw rates) where O's material points approach",
        f"  (g_n > 0); below {MIN_APPROACH_FRACTION:.0%} there is no impact.",
        "- **description** (Section 4): at least one front is at O (a crash test drives a car into",
        f"  the other); JARI 1 *oblique 46°*: the axes cross at 46 ± {OBLIQUE_TOLERANCE:g}°; JARI 4, 5 *lateral*:",
        f"  the axes cross at {LATERAL_MIN_ANGLE:g}° or more.",
        "",
        "Survivors that are the same crash in another frame (rotated by 180°; mirrored too when both",
        "cars are left-right symmetric) form a *class*; each class is simulated once, on a Sobol'",
        "sample of the wide protocol box (never the published speeds), with the scenario's bounds",
        "for e, lambda, f and the yaw rates. The readings of the rest poses are then judged per class:",
        f"- **momentum**: Σ m (rest − impact) is the time integral of the total momentum; it may lie at",
        f"  most {MOMENTUM_MARGIN:g}° outside the cone of pre-impact momenta (positive speeds, directions ±30°).",
        f"- **spin**: when the impulse turns a car one way in ≥ {SPIN_DOMINANCE:.0%} of the samples, some sampled",
        "  run-out turning it that way must end within E_θ_adm of the rest yaw reading.",
        f"- **cost**: eq. (6) at the best sample; the {REFINE_CANDIDATES} best surviving readings of each class are refined",
        f"  by Nelder-Mead (`identify.refine`, {REFINE_STARTS} starts × {REFINE_EVALUATIONS} evaluations).",
        "",
        f"Choice: the lowest cost among survivors; readings within {TIE_FRACTION:.0%} of it count as equally good",
        "and the one with the fewest changes to the printed text wins (so that noise in the cost",
        "does not add minus signs).",
        "",
    ]
    for result in results:
        out += case_report(result)
    return "\n".join(out) + "\n"


def case_report(result: CaseResult) -> list[str]:
    case, initials, runs, choice = result.case, result.initials, result.runs, result.choice
    rest_count = sum(len(run.rests) for run in runs)
    kept_initial = sum(i.survives for i in initials)
    kept_rest = sum(r.survives for run in runs for r in run.rests)
    out = [f"## {case.name}", ""]
    p = case.impact
    q = case.rest
    out += [
        f"Printed (unsigned): impact A ({p['A'].x}, {p['A'].y}, {p['A'].yaw_deg}°), "
        f"B ({p['B'].x}, {p['B'].y}, {p['B'].yaw_deg}°); rest A ({q['A'].x}, {q['A'].y}, "
        f"{q['A'].yaw_deg}°), B ({q['B'].x}, {q['B'].y}, {q['B'].yaw_deg}°). "
        f"Description: {case.kind}" + (f" {case.oblique_angle_deg:g}°." if case.oblique_angle_deg else "."),
        "",
        f"Tried {len(initials)} readings at impact ({kept_initial} kept, in {len(runs)} classes) and "
        f"{rest_count} (class, rest reading) pairs ({kept_rest} kept by momentum and spin).",
        "",
    ]
    if choice is None:
        out += ["**No reading survives: this case cannot be reconstructed as printed.**", ""]
    else:
        rest = choice.rest
        out += [
            f"**Chosen**: impact A {fmt_reading(choice.initial.readings['A'])}, "
            f"B {fmt_reading(choice.initial.readings['B'])}; rest A {fmt_reading(choice.rest_readings['A'])}, "
            f"B {fmt_reading(choice.rest_readings['B'])}; {choice.changes} changes; class "
            f"{choice.initial.symmetry_class}; best cost {rest.best_cost:.3f} "
            f"(sampled {rest.sampled_cost:.3f}).",
            "",
        ]
        if rest.refined_row is not None:
            named = {n: float(v) for n, v in zip(_names(), rest.refined_row, strict=True)}
            shown = ", ".join(f"{k} {v:.3g}" for k, v in named.items())
            out += [f"Best point (class representative's frame): {shown}.", ""]
        out += [f"Scenario file: {result.yaml_note}.", "", f"Symmetry check: {result.symmetry_note}.", ""]
    out += ["### Classes", "", "| class | representative | members | a_deg | consistent samples | "
            "best rest reading | cost sampled | cost refined | s |", "|---|---|---|---|---|---|---|---|---|"]
    for run in runs:
        rep = run.representative
        members = [i.number for i in initials if i.symmetry_class == rep.symmetry_class]
        best = min((r for r in run.rests if r.survives), key=lambda r: r.best_cost, default=None)
        reading = "none survives" if best is None else (
            f"A {fmt_reading(best.readings['A'])}, B {fmt_reading(best.readings['B'])}")
        refined = "" if best is None or best.refined_cost is None else f"{best.refined_cost:.3f}"
        sampled = "" if best is None else f"{best.sampled_cost:.3f}"
        lo, hi = run.space.low[COLUMN["a_deg"]], run.space.high[COLUMN["a_deg"]]
        out.append(f"| {rep.symmetry_class} | #{rep.number} | {', '.join(f'#{m}' for m in members)} | "
                   f"[{lo:g}, {hi:g}] | {run.rows.shape[0]}/{run.sampled} | {reading} | {sampled} | "
                   f"{refined} | {run.seconds:.1f} |")  # fmt: skip
    out += ["", "### Readings at impact", "",
            "| # | A | B | changes | O on A | O on B | fate |", "|---|---|---|---|---|---|---|"]
    for i in initials:
        fate = i.fate()
        if i.survives:
            fate = (f"kept, class {i.symmetry_class}" + ("" if i.image_of is None else
                    f" ({i.image_of[1]} image of #{i.image_of[0]})"))  # fmt: skip
            fate += "; " + "; ".join(f"{t.name}: {t.detail}" for t in i.tests[2:])
        out.append(f"| {i.number} | {fmt_reading(i.readings['A'])} | {fmt_reading(i.readings['B'])} | "
                   f"{i.changes} | {i.contacts['A'].describe()} | {i.contacts['B'].describe()} | {fate} |")
    for run in runs:
        out += ["", f"### Rest readings under class {run.representative.symmetry_class} "
                f"(#{run.representative.number})", "",
                f"Impulse turns A counter-clockwise in {run.spin_up['A']:.0%} of the samples, "
                f"B in {run.spin_up['B']:.0%}.", "",
                "| A at rest | B at rest | changes | momentum | spin | cost sampled | cost refined | fate |",
                "|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for rest in sorted(run.rests, key=lambda r: (not r.survives, r.best_cost)):
            tests = {t.name: t for t in rest.tests}
            fate = "kept" if rest.survives else "pruned: " + ", ".join(t.name for t in rest.tests if not t.passed)
            refined = "" if rest.refined_cost is None else f"{rest.refined_cost:.3f}"
            out.append(f"| {fmt_reading(rest.readings['A'])} | {fmt_reading(rest.readings['B'])} | "
                       f"{rest.changes} | {tests['momentum'].detail} | {tests['spin'].detail} | "
                       f"{rest.sampled_cost:.2f} | {refined} | {fate} |")
    out.append("")
    return out


def _names():
    from sim.conditions import PARAMETER_NAMES

    return PARAMETER_NAMES


# --- driver ------------------------------------------------------------------------------------
def run_case(case: CaseText, samples: int, seed: int, log) -> CaseResult:
    scenario = load_scenario(ROOT / case.scenario)
    rng = np.random.default_rng(seed)
    initials = initial_hypotheses(case, scenario, rng)
    representatives = group_classes(initials, exact_symmetries(scenario))
    log(f"{case.name}: {len(initials)} readings at impact, {sum(i.survives for i in initials)} kept, "
        f"{len(representatives)} classes")
    runs = []
    for rep in representatives:
        run = simulate_class(scenario, rep, samples, seed)
        judge_rests(case, run)
        refine_best(run)
        runs.append(run)
        best = min((r.best_cost for r in run.rests if r.survives), default=math.inf)
        log(f"  class {rep.symmetry_class} (#{rep.number}): best cost {best:.3f} ({run.seconds:.1f} s)")
    choice, best_cost = choose(case, runs, initials)
    symmetry_note = symmetry_check(case, scenario, choice.run, initials) if choice else "n/a"
    yaml_note = yaml_agreement(scenario, choice) if choice else "n/a"
    return CaseResult(case, initials, runs, choice, best_cost, symmetry_note, yaml_note)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=4096, help="Sobol' rows per class (power of two)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cases", nargs="*", default=[c.name for c in CASES], help='e.g. "JARI 1"')
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "sign_hypotheses.md")
    args = parser.parse_args(argv)

    def log(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    results = [run_case(case, args.samples, args.seed, log) for case in CASES if case.name in args.cases]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(report(results, args), encoding="utf-8")
    for result in results:
        log(f"{result.case.name}: {result.yaml_note}")
    log(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
