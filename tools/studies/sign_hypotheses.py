"""Sign and angle-reading hypotheses of the JARI cases, pruned and scored.

The text copy of the paper (Appendices 2-4) lost every minus sign, so each
printed coordinate may have lost one, and a printed yaw may also be measured
from the opposite direction of an axis (docs/model.md).  This script

1. enumerates the readings of every printed pose: (+-x, +-y) with the yaw read
   as theta, -theta, 180 - theta or theta + 180;
2. prunes the pairs of readings at impact by geometry: O where the bodies
   touch, the bodies on either side of the contact surface, approaching at O,
   and the case description of Section 4 (no speed is used);
3. groups the survivors into classes of the same physics (the case seen in a
   frame rotated by 180 deg, or mirrored when both cars are left-right
   symmetric, is the same crash) and screens each class on two Sobol' boxes:
   the wide protocol box (speeds 5-35 m/s, never the published speeds) and a
   straight approach inside it (a full-scale crash test guides both cars
   straight: velocity along the axis, no yaw rate); every reading of the rest
   poses is judged by momentum and by the sense of spin, the best few refined;
4. refines the leading pairs harder (a deeper protocol search when nothing
   reaches one admissible error) and chooses (see ``choose``): reachable in
   the protocol box, then the straight-approach cost, then the fewest changes
   to the printed text;
5. writes every hypothesis and its fate to ``docs/sign_hypotheses.md`` and
   checks that ``scenarios/jari*.yaml`` hold the chosen reading, by simulating
   the scenario file itself at the best points found.

The vehicles, the bounds of e, lambda, f and the yaw rates and the admissible
errors come from the scenario files; the unsigned printed poses are
transcribed below.  The result is deterministic for a given --samples/--seed
(and any --workers).

Run:  PYTHONPATH=. python -m tools.studies.sign_hypotheses [--samples 2048] [--workers 2]
      (about 7 minutes on two busy cores)
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from crashrecon.identify.parallel import run_ordered
from crashrecon.identify.search.refine import refine
from crashrecon.identify.search.sample import sobol_samples
from crashrecon.identify.space import ParameterSpace
from crashrecon.sim.case import (
    COLUMN,
    RestArrays,
    cost,
    rest_errors,
    row_to_named,
    simulate_cases,
    wrap_degrees,
)
from crashrecon.sim.scenario import SIDES, Pose, Scenario, load_scenario
from crashrecon.sim.vehicle import Vehicle

ROOT = Path(__file__).resolve().parents[2]

# --- thresholds: each one a judgement, repeated in the report ------------------------------------
OUTLINE_TOLERANCE = 0.3  # [m] O may lie this far outside an intact outline (Fig. A1 pre-deforms)
MAX_CRUSH = 1.0  # [m] deepest plausible residual crush at O for JARI speeds (<= 23 m/s)
SURFACE_HALF_RANGE = 30.0  # [deg] a_deg searched around the paper frame's a (x normal to surface)
DIRECTION_HALF_RANGE = 30.0  # [deg] velocity direction around the yaw at impact (protocol)
SPEED_RANGE = (5.0, 35.0)  # [m/s] the wide protocol: never the published speeds
MIN_APPROACH_FRACTION = 0.01  # [-] share of the box with g_n > 0 below which there is no impact
OBLIQUE_TOLERANCE = 10.0  # [deg] on the 46 deg of JARI 1
LATERAL_MIN_ANGLE = 45.0  # [deg] the axes of a "lateral" impact cross at least this much
MOMENTUM_MARGIN = 45.0  # [deg] displacement allowed outside the cone of pre-impact momentum
SPIN_DOMINANCE = 0.9  # [-] share of samples that makes a sense of spin "the impulse's"
STRAIGHT_DIRECTION = 5.0  # [deg] straight approach: velocity within this of the axis
STRAIGHT_YAW_RATE = 0.1  # [rad/s] straight approach: |yaw rate| below this
REACHABLE = 1.0  # [-] eq. (6) cost of a reconstructed reading: one admissible error in all
TIE_BAND = 1.0  # [-] costs closer than this count as equally good (one admissible error)
SCREEN_READINGS = 2  # rest readings refined per class in the screen: best straight samples, ...
SCREEN_PROTOCOL = 2  # ... best protocol samples ...
SCREEN_PLAIN = 1  # ... and the fewest changes to the printed text
SCREEN_STARTS, SCREEN_EVALUATIONS = 2, 250  # Nelder-Mead starts x evaluations per box, screen
FINAL_PAIRS = 8  # (class, rest reading) pairs of a case refined hard in both boxes
FINAL_STARTS, FINAL_EVALUATIONS = 4, 600
DEEP_PAIRS, DEEP_SAMPLES = 3, 8192  # when no pair is reachable: the best protocol pairs, resampled
DEEP_STARTS, DEEP_EVALUATIONS = 4, 800
BOXES = ("protocol", "straight")


# --- the printed data ----------------------------------------------------------------------------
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
    CaseText(  # Appendix 2; the line "1.05 1.28 (continued)" holds the initial x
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


# --- readings of one printed pose ----------------------------------------------------------------
YAW_READINGS = (  # (label, yaw from the printed theta, changes to the text)
    ("θ", 1.0, 0.0, 0),
    ("−θ", -1.0, 0.0, 1),  # the minus sign was lost
    ("180−θ", -1.0, 180.0, 1),  # measured from the opposite direction of the x axis
    ("θ+180", 1.0, 180.0, 2),  # both at once: the vehicle axis taken front to rear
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

    @property
    def yaw_as_printed(self) -> bool:
        return self.label.endswith(" θ")

    def show(self) -> str:
        return f"({self.x:+g}, {self.y:+g}, {self.yaw_wrapped:+g}°) `{self.label}`"


def readings(printed: Printed) -> list[Reading]:
    """Every distinct reading of ``printed``; of equal ones the fewest-change label is kept."""
    found: dict[tuple[float, float, float], Reading] = {}
    for sx, sy in itertools.product((1.0, -1.0), repeat=2):
        for label, factor, offset, yaw_changes in YAW_READINGS:
            reading = Reading(
                x=sx * printed.x,
                y=sy * printed.y,
                yaw_deg=offset + factor * printed.yaw_deg,
                label=f"{'+' if sx > 0 else '−'}x {'+' if sy > 0 else '−'}y {label}",
                changes=int(sx < 0) + int(sy < 0) + yaw_changes,
            )
            kept = found.get(reading.key())
            if kept is None or reading.changes < kept.changes:
                found[reading.key()] = reading
    return sorted(found.values(), key=lambda r: (r.changes, r.label))


def pair_key(pair: dict[str, Reading]) -> tuple:
    return tuple(pair[s].key() for s in SIDES)


# --- contact geometry at impact ------------------------------------------------------------------
@dataclass(frozen=True)
class Contact:
    """Where O lies on one vehicle's intact outline."""

    outside: float  # [m] distance from O to the outline, 0 when inside
    depth: float  # [m] distance from O to the nearest face when inside: the implied crush
    face: str  # nearest face (inside) or the face O lies beyond (outside)

    def show(self) -> str:
        return (
            f"{self.face} {self.depth:.2f} in"
            if self.outside == 0.0
            else (f"{self.face} {self.outside:.2f} out")
        )


def contact(vehicle: Vehicle, reading: Reading) -> Contact:
    """O = (0, 0) in the frame of a vehicle whose CG and yaw are ``reading``."""
    c, s = math.cos(math.radians(reading.yaw_deg)), math.sin(math.radians(reading.yaw_deg))
    u, v = -c * reading.x - s * reading.y, s * reading.x - c * reading.y  # O - G, body frame
    corners = vehicle.outline()  # front-left, rear-left, rear-right, front-right
    front, rear, half = corners[0][0], corners[1][0], corners[0][1]
    margins = {"front": front - u, "rear": u - rear, "left": half - v, "right": v + half}
    face = min(margins, key=lambda k: margins[k])
    if margins[face] >= 0.0:
        return Contact(0.0, margins[face], face)
    return Contact(math.hypot(max(u - front, rear - u, 0.0), max(abs(v) - half, 0.0)), 0.0, face)


def axis_angle(yaw_a: float, yaw_b: float) -> float:
    """[deg] acute angle between the two vehicle axes (lines, not directions)."""
    d = abs(float(wrap_degrees(np.array(yaw_a - yaw_b))))
    return min(d, 180.0 - d)


def paper_frame_surface(reading_a: Reading) -> float:
    """[deg] a in the paper's frame: Appendix 1 puts x normal to the contact surface, and
    n points from A into B, so a = 0 when A lies on the -x side and 180 otherwise."""
    return 0.0 if reading_a.x < 0.0 else 180.0


# --- hypotheses and their tests ------------------------------------------------------------------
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
    image_of: tuple[int, str] | None = None  # (representative's number, symmetry)

    @property
    def changes(self) -> int:
        return sum(r.changes for r in self.readings.values())

    @property
    def survives(self) -> bool:
        return all(t.passed for t in self.tests)


@dataclass
class Score:
    """Eq. (6) of one rest reading in one box: best sample, then refined."""

    sampled: float = math.inf
    refined: float | None = None
    row: np.ndarray | None = None  # the refined point

    @property
    def best(self) -> float:
        return self.sampled if self.refined is None else min(self.sampled, self.refined)

    def offer(self, value: float, row: np.ndarray) -> None:
        if self.refined is None or value < self.refined:
            self.refined, self.row = value, row


@dataclass
class Rest:
    """A reading of both rest poses, judged under one class."""

    readings: dict[str, Reading]
    changes: int = 0  # fewest changes of (initial, rest) over the class's images
    tests: list[Test] = field(default_factory=list)
    scores: dict[str, Score] = field(default_factory=lambda: {box: Score() for box in BOXES})
    finished: bool = False

    @property
    def survives(self) -> bool:
        return all(t.passed for t in self.tests)

    @property
    def protocol(self) -> float:
        # the straight box lies inside the protocol box: its best point is a protocol point too
        return min(self.scores["protocol"].best, self.scores["straight"].best)

    @property
    def straight(self) -> float:
        return self.scores["straight"].best


# --- step 2: readings at impact ------------------------------------------------------------------
def judge_initial(case: CaseText, scenario: Scenario, initial: Initial, rng) -> None:
    """Attach the geometric tests to ``initial``; none of them uses a speed."""
    for side in SIDES:
        c = initial.contacts[side]
        ok = c.outside <= OUTLINE_TOLERANCE and c.depth <= MAX_CRUSH
        initial.tests.append(Test(f"O on {side}", ok, c.show()))
    ra, rb = initial.readings["A"], initial.readings["B"]
    # Appendix 1: x is normal to the flat contact surface through O, so the two CGs lie
    # on opposite sides of x = 0
    initial.tests.append(Test("opposite sides", ra.x * rb.x < 0.0, f"x_A {ra.x:+g}, x_B {rb.x:+g}"))
    initial.surface_deg = paper_frame_surface(ra)
    share = approach_fraction(scenario, initial, rng)
    initial.tests.append(
        Test("approach", share >= MIN_APPROACH_FRACTION, f"g_n > 0 in {share:.0%}")
    )
    initial.tests.append(description_test(case, initial))


def approach_fraction(scenario: Scenario, initial: Initial, rng, count: int = 4000) -> float:
    """Share of the protocol box where the material points at O approach (g_n > 0)."""
    a = np.radians(
        initial.surface_deg + rng.uniform(-SURFACE_HALF_RANGE, SURFACE_HALF_RANGE, count)
    )
    n = np.stack([np.cos(a), np.sin(a)], axis=-1)
    w = {}
    for side in SIDES:
        r = initial.readings[side]
        heading = np.radians(
            r.yaw_deg + rng.uniform(-DIRECTION_HALF_RANGE, DIRECTION_HALF_RANGE, count)
        )
        speed = rng.uniform(*SPEED_RANGE, count)
        low, high = scenario.bounds[f"omega_{side}"]
        omega = rng.uniform(low, high, count)
        # velocity of the body point at O: v + omega x (O - G), docs/model.md
        w[side] = np.stack(
            [speed * np.cos(heading) + omega * r.y, speed * np.sin(heading) - omega * r.x], axis=-1
        )
    return float(np.mean(np.sum((w["A"] - w["B"]) * n, axis=-1) > 0.0))


def description_test(case: CaseText, initial: Initial) -> Test:
    """Section 4: a front strikes (a crash test drives a car into the other) and the axes
    cross as described: at 46 deg (JARI 1, oblique) or well across (JARI 4, 5, lateral)."""
    angle = axis_angle(initial.readings["A"].yaw_deg, initial.readings["B"].yaw_deg)
    faces = f"{initial.contacts['A'].face}/{initial.contacts['B'].face}"
    fronts = sum(initial.contacts[s].face == "front" for s in SIDES)
    if case.oblique_angle_deg is not None:
        ok_angle = abs(angle - case.oblique_angle_deg) <= OBLIQUE_TOLERANCE
    else:
        ok_angle = angle >= LATERAL_MIN_ANGLE
    return Test("description", fronts >= 1 and ok_angle, f"{faces}, axes {angle:.0f}°")


def initial_hypotheses(case: CaseText, scenario: Scenario, rng) -> list[Initial]:
    found = []
    pairs = itertools.product(readings(case.impact["A"]), readings(case.impact["B"]))
    for number, (ra, rb) in enumerate(pairs, start=1):
        pair = {"A": ra, "B": rb}
        initial = Initial(number, pair, {s: contact(scenario.vehicles[s], pair[s]) for s in SIDES})
        judge_initial(case, scenario, initial, rng)
        found.append(initial)
    return found


# --- step 3a: classes of the same physics --------------------------------------------------------
SYMMETRIES = {  # frame change: (x, y, yaw_deg) -> image; any angle maps like the yaw
    "rot180": (lambda x, y, t: (-x, -y, t + 180.0)),
    "mirror y": (lambda x, y, t: (x, -y, -t)),
    "mirror x": (lambda x, y, t: (-x, y, 180.0 - t)),
}


def mirror_symmetric(vehicle: Vehicle) -> bool:
    """A left-right swap leaves the car unchanged (blocked wheels, steer, CG on the centre line)."""
    swap = {"FL": "FR", "FR": "FL", "RL": "RR", "RR": "RL"}
    return (
        frozenset(swap[w] for w in vehicle.blocked) == vehicle.blocked
        and math.isclose(vehicle.steer[0], -vehicle.steer[1], abs_tol=1e-12)
        and vehicle.pre.cg_offset[1] == 0.0
        and vehicle.post.cg_offset[1] == 0.0
    )


def exact_symmetries(scenario: Scenario) -> list[str]:
    """The frame changes that map the case onto itself exactly: rot180 always, mirrors when
    both cars are left-right symmetric (JARI 5's A has only its left front wheel locked)."""
    if all(mirror_symmetric(scenario.vehicles[s]) for s in SIDES):
        return list(SYMMETRIES)
    return ["rot180"]


def image_key(pair: dict[str, Reading], symmetry: str) -> tuple:
    out = []
    for side in SIDES:
        r = pair[side]
        x, y, t = SYMMETRIES[symmetry](r.x, r.y, r.yaw_deg)
        out.append((round(x, 6), round(y, 6), round(float(wrap_degrees(np.array(t))) % 360.0, 6)))
    return tuple(out)


def group_classes(initials: list[Initial], symmetries: list[str]) -> list[Initial]:
    """Mark the survivors' classes; return one representative (fewest changes) per class."""
    survivors = sorted((i for i in initials if i.survives), key=lambda i: (i.changes, i.number))
    by_key = {pair_key(i.readings): i for i in survivors}
    representatives: list[Initial] = []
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


def map_row(row: np.ndarray, symmetry: str) -> np.ndarray:
    """A parameter row seen in the image frame: angles map like yaws; a mirror reverses spins."""
    mapped = row.copy()
    for name in ("a_deg", "dir_A_deg", "dir_B_deg"):
        mapped[COLUMN[name]] = SYMMETRIES[symmetry](0.0, 0.0, row[COLUMN[name]])[2]
    if symmetry != "rot180":
        for name in ("omega_A", "omega_B"):
            mapped[COLUMN[name]] = -row[COLUMN[name]]
    return mapped


# --- step 3b: screen a class on the protocol box -------------------------------------------------
def box_bounds(
    scenario: Scenario, initial: Initial, straight: bool
) -> dict[str, tuple[float, float]]:
    """The scenario's bounds with a_deg from the paper frame, the protocol speeds and, per
    vehicle, the direction around its yaw (a straight approach also stills the yaw rate)."""
    bounds = dict(scenario.bounds)
    bounds["a_deg"] = (
        initial.surface_deg - SURFACE_HALF_RANGE,
        initial.surface_deg + SURFACE_HALF_RANGE,
    )
    half = STRAIGHT_DIRECTION if straight else DIRECTION_HALF_RANGE
    for side in SIDES:
        yaw = initial.readings[side].yaw_wrapped
        bounds[f"dir_{side}_deg"] = (yaw - half, yaw + half)
        bounds[f"V_{side}"] = SPEED_RANGE
        if straight:
            bounds[f"omega_{side}"] = (-STRAIGHT_YAW_RATE, STRAIGHT_YAW_RATE)
    return bounds


def with_poses(scenario: Scenario, *, at_impact=None, rest=None, bounds=None) -> Scenario:
    return replace(
        scenario,
        at_impact=scenario.at_impact if at_impact is None else at_impact,
        measured_rest=scenario.measured_rest if rest is None else rest,
        bounds=scenario.bounds if bounds is None else bounds,
    )


def poses(pair: dict[str, Reading]) -> dict[str, Pose]:
    return {s: pair[s].pose() for s in SIDES}


@dataclass
class Sample:
    """A Sobol' sample of one class's box, run to rest (rows where both cars stopped)."""

    scenario: Scenario  # the case with the class's poses at impact and the box's bounds
    space: ParameterSpace
    rows: np.ndarray
    rest: RestArrays
    spin_up: dict[str, float]  # share of consistent samples the impulse turns counter-clockwise
    drawn: int

    def costs(self, rest: dict[str, Reading]) -> np.ndarray:
        """Eq. (6) of every sampled run-out against a rest reading (sim.case.cost)."""
        scenario = with_poses(self.scenario, rest=poses(rest))
        return cost(scenario, rest_errors(scenario, self.rest))


def draw_sample(
    scenario: Scenario, initial: Initial, samples: int, seed: int, straight: bool
) -> Sample:
    bounds = box_bounds(scenario, initial, straight)
    variant = with_poses(scenario, at_impact=poses(initial.readings), bounds=bounds)
    space = ParameterSpace.from_bounds(bounds)
    rows = sobol_samples(space, samples, seed)
    batch = simulate_cases(variant, rows)
    rest = batch.rest
    if rest is None:
        raise RuntimeError(f"no consistent sample for #{initial.number}")  # approach test prevents
    keep = np.flatnonzero(batch.consistent)
    # the change of yaw rate the impulse gives each car, eqs. (A12)-(A13)
    change = {
        "A": batch.impact.omega_a - rows[:, COLUMN["omega_A"]],
        "B": batch.impact.omega_b - rows[:, COLUMN["omega_B"]],
    }
    spin_up = {s: float(np.mean(change[s][keep] > 0.0)) for s in SIDES}
    stopped = rest.at_rest["A"] & rest.at_rest["B"]
    kept = RestArrays(
        **{
            f: {s: getattr(rest, f)[s][stopped] for s in SIDES}
            for f in RestArrays.__dataclass_fields__
        }
    )
    return Sample(variant, space, rows[keep][stopped], kept, spin_up, samples)


def momentum_test(initial: Initial, scenario: Scenario, rest: dict[str, Reading]) -> Test:
    """Sum m (rest - impact) is the time integral of the total momentum; it should point
    roughly within the cone of pre-impact momenta (positive speeds, directions +-30 deg)."""
    total = np.zeros(2)
    for side in SIDES:
        start = initial.readings[side]
        total += scenario.vehicles[side].pre.mass * np.array(
            [rest[side].x - start.x, rest[side].y - start.y]
        )
    direction = math.degrees(math.atan2(total[1], total[0]))
    yaw_a, yaw_b = (initial.readings[s].yaw_deg for s in SIDES)
    outside = angle_outside_cone(direction, yaw_a, yaw_b, DIRECTION_HALF_RANGE)
    return Test("momentum", outside <= MOMENTUM_MARGIN, f"{outside:.0f}° outside")


def angle_outside_cone(direction: float, centre_a: float, centre_b: float, half: float) -> float:
    """[deg] how far ``direction`` lies outside the positive span of two arcs centre +- half."""
    gap = float(wrap_degrees(np.array(centre_b - centre_a)))  # the shorter way from a to b
    width = abs(gap) + 2.0 * half
    if width >= 180.0:
        return 0.0  # a half-plane or more: every direction is a positive mix
    off = abs(float(wrap_degrees(np.array(direction - (centre_a + gap / 2.0)))))
    return max(0.0, off - width / 2.0)


def spin_test(
    initial: Initial, sample: Sample, rest: dict[str, Reading], admissible_deg: float
) -> Test:
    """When the impulse turns a car one way in >= 90 % of the samples, some sampled run-out
    turning it that way must end within E_theta_adm of the rest yaw reading."""
    details, ok = [], True
    for side in SIDES:
        up = sample.spin_up[side]
        if 1.0 - SPIN_DOMINANCE < up < SPIN_DOMINANCE:
            details.append(f"{side} either way")
            continue
        sense = 1.0 if up >= SPIN_DOMINANCE else -1.0
        start = initial.readings[side].yaw_deg
        turned = np.degrees(sample.rest.yaw[side]) - start
        same_way = turned[np.sign(turned) == sense]
        reached = (
            same_way.size > 0
            and float(np.abs(wrap_degrees(rest[side].yaw_deg - start - same_way)).min())
            <= admissible_deg
        )
        ok = ok and reached
        details.append(
            f"{side} {'ccw' if sense > 0 else 'cw'} {'reached' if reached else 'unreached'}"
        )
    return Test("spin", ok, ", ".join(details))


def refine_from(
    scenario: Scenario,
    sample: Sample,
    costs: np.ndarray,
    starts: int,
    evaluations: int,
    extra: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """Nelder-Mead (search.refine) from the best sampled rows (and ``extra``); best of all."""
    seeds = [(sample.rows[i], float(costs[i])) for i in np.argsort(costs)[:starts]]
    if extra is not None:
        seeds.append((extra, math.inf))
    best = (math.inf, seeds[0][0])
    for row, start_cost in seeds:
        result = refine(scenario, sample.space, row, start_cost, max_evaluations=evaluations)
        if result.cost < best[0]:
            best = (result.cost, result.row)
    return best


def refine_rest(samples: dict[str, Sample], rest: Rest, starts: int, evaluations: int) -> None:
    """Refine one rest reading in both boxes, starting also from its earlier best points."""
    for box in BOXES:
        sample, score = samples[box], rest.scores[box]
        scenario = with_poses(sample.scenario, rest=poses(rest.readings))
        value, row = refine_from(
            scenario, sample, sample.costs(rest.readings), starts, evaluations, extra=score.row
        )
        score.offer(value, row)


@dataclass
class ClassRun:
    """One class: its representative, a sample of each box and the judged rest readings."""

    representative: Initial
    samples: dict[str, Sample]  # "protocol", "straight"
    rests: list[Rest]
    seconds: float


@dataclass(frozen=True)
class ScreenTask:
    case: CaseText
    scenario: Scenario
    representative: Initial
    members: tuple[Initial, ...]  # the representative's images
    samples: int
    seed: int


def screen_class(task: ScreenTask) -> ClassRun:
    """Sample both boxes, judge every rest reading, refine the most promising ones."""
    started = time.perf_counter()
    rep = task.representative
    samples = {
        box: draw_sample(task.scenario, rep, task.samples, task.seed, straight=box == "straight")
        for box in BOXES
    }
    admissible = math.degrees(task.scenario.admissible_yaw)
    by_key = rest_pairs_by_key(task.case)
    rests = []
    for ra, rb in itertools.product(readings(task.case.rest["A"]), readings(task.case.rest["B"])):
        pair = {"A": ra, "B": rb}
        rest = Rest(pair, changes=fewest_changes(task, pair, by_key))
        rest.tests = [
            momentum_test(rep, task.scenario, pair),
            spin_test(rep, samples["protocol"], pair, admissible),
        ]
        for box in BOXES:
            rest.scores[box].sampled = float(samples[box].costs(pair).min())
        rests.append(rest)
    survivors = [r for r in rests if r.survives]
    chosen: list[Rest] = []
    for order, count in (
        (lambda r: r.straight, SCREEN_READINGS),
        (lambda r: r.protocol, SCREEN_PROTOCOL),
        (lambda r: (r.changes, r.straight), SCREEN_PLAIN),
    ):
        chosen += [r for r in sorted(survivors, key=order) if r not in chosen][:count]
    for rest in chosen:
        refine_rest(samples, rest, SCREEN_STARTS, SCREEN_EVALUATIONS)
    return ClassRun(rep, samples, rests, time.perf_counter() - started)


def fewest_changes(
    task: ScreenTask, rest: dict[str, Reading], by_key: dict[tuple, dict[str, Reading]]
) -> int:
    """Changes of (initial, rest) in the most parsimonious frame of the class."""
    best = task.representative.changes + sum(r.changes for r in rest.values())
    for member in task.members:
        mapped = by_key.get(image_key(rest, member.image_of[1]))  # type: ignore[index]
        if mapped is not None:
            best = min(best, member.changes + sum(r.changes for r in mapped.values()))
    return best


def rest_pairs_by_key(case: CaseText) -> dict[tuple, dict[str, Reading]]:
    return {
        pair_key({"A": a, "B": b}): {"A": a, "B": b}
        for a, b in itertools.product(readings(case.rest["A"]), readings(case.rest["B"]))
    }


# --- step 4: the leading readings, refined hard in both boxes, and the choice --------------------
def finish_pair(task: tuple[ClassRun, Rest]) -> Rest:
    run, rest = task
    refine_rest(run.samples, rest, FINAL_STARTS, FINAL_EVALUATIONS)
    rest.finished = True
    return rest


@dataclass(frozen=True)
class DeepTask:
    scenario: Scenario
    run: ClassRun
    rest: Rest
    seed: int


def deepen_pair(task: DeepTask) -> Rest:
    """A larger fresh protocol sample and a longer refinement, for a case nothing reaches."""
    run, rest = task.run, task.rest
    sample = draw_sample(
        task.scenario, run.representative, DEEP_SAMPLES, task.seed + 1, straight=False
    )
    scenario = with_poses(sample.scenario, rest=poses(rest.readings))
    value, row = refine_from(
        scenario,
        sample,
        sample.costs(rest.readings),
        DEEP_STARTS,
        DEEP_EVALUATIONS,
        extra=rest.scores["protocol"].row,
    )
    rest.scores["protocol"].offer(value, row)
    return rest


def leading_pairs(runs: list[ClassRun]) -> list[tuple[ClassRun, Rest]]:
    """The refined pairs with the best straight-approach costs among those the protocol box
    reaches (all of them if none does), plus any pair within two tie bands of the best that
    changes the printed text less (so that parsimony has its candidates)."""
    refined = [
        (run, r)
        for run in runs
        for r in run.rests
        if r.survives and r.scores["straight"].refined is not None
    ]
    if not refined:
        return []
    reachable = [p for p in refined if p[1].protocol <= REACHABLE] or refined
    reachable.sort(key=lambda p: p[1].straight)
    lead = reachable[:FINAL_PAIRS]
    best = lead[0][1].straight
    fewest = min(r.changes for _, r in lead)
    lead += [
        p
        for p in reachable[FINAL_PAIRS:]
        if p[1].straight <= best + 2 * TIE_BAND and p[1].changes < fewest
    ]
    return lead


def yaw_challengers(run: ClassRun, leader: Rest) -> list[Rest]:
    """Surviving readings of the leader's class with the same rest positions but other rest yaw
    readings that change the printed text less: parsimony's candidates against the leader."""
    where = {s: (leader.readings[s].x, leader.readings[s].y) for s in SIDES}
    return [
        r
        for r in run.rests
        if r is not leader
        and r.survives
        and not r.finished
        and r.changes < leader.changes
        and all((r.readings[s].x, r.readings[s].y) == where[s] for s in SIDES)
    ]


def choose(pairs: list[tuple[ClassRun, Rest]]) -> tuple[tuple[ClassRun, Rest] | None, bool]:
    """(1) Reachable: protocol cost <= REACHABLE (else, when no pair is, within TIE_BAND of the
    best protocol cost); (2) of these, a straight-approach cost within TIE_BAND of their best;
    (3) of these, the fewest changes to the printed text, then the lower straight cost.
    Returns the pair and whether any pair was reachable."""
    if not pairs:
        return None, False
    reachable = [p for p in pairs if p[1].protocol <= REACHABLE]
    found = bool(reachable)
    if not found:
        best = min(p[1].protocol for p in pairs)
        reachable = [p for p in pairs if p[1].protocol <= best + TIE_BAND]
    straight_best = min(p[1].straight for p in reachable)
    plausible = [p for p in reachable if p[1].straight <= straight_best + TIE_BAND]
    return min(plausible, key=lambda p: (p[1].changes, p[1].straight)), found


# --- the chosen frame and the checks -------------------------------------------------------------
@dataclass
class Chosen:
    run: ClassRun
    rest: Rest
    member: Initial  # the class member in the chosen frame
    symmetry: str | None  # frame change from the representative, None for itself
    rest_readings: dict[str, Reading]  # the rest reading in that frame
    rows: dict[str, np.ndarray]  # best point of each box, in that frame
    reachable: bool  # did any pair of the case reach REACHABLE in the protocol box?


def chosen_frame(
    case: CaseText, run: ClassRun, rest: Rest, initials: list[Initial], reachable: bool
) -> Chosen:
    """The member of the class (with the rest reading mapped to it) with the fewest changes;
    of equals, the one that keeps the yaws at impact as printed (the printed 182, 269.5 and
    269 deg show that the source measures yaws in [0, 360), where no minus sign is needed)."""
    by_key = rest_pairs_by_key(case)
    rep = run.representative
    options: list[tuple[Initial, str | None, dict[str, Reading]]] = [(rep, None, rest.readings)]
    for member in initials:
        if member.image_of is None or member.image_of[0] != rep.number:
            continue
        mapped = by_key.get(image_key(rest.readings, member.image_of[1]))
        if mapped is not None:
            options.append((member, member.image_of[1], mapped))

    def order(option) -> tuple[int, int, int]:
        member, _, rest_pair = option
        changes = member.changes + sum(r.changes for r in rest_pair.values())
        reinterpreted = sum(not r.yaw_as_printed for r in member.readings.values())
        return changes, reinterpreted, member.number

    member, symmetry, mapped = min(options, key=order)
    protocol, straight = rest.scores["protocol"], rest.scores["straight"]
    best = {
        "protocol": protocol.row
        if protocol.best <= straight.best
        else straight.row,  # nested boxes
        "straight": straight.row,
    }
    rows = {}
    for box, row in best.items():
        assert row is not None  # a chosen pair has been refined in both boxes
        mapped_row = row if symmetry is None else map_row(row, symmetry)
        rows[box] = near_box(
            mapped_row, box_bounds(run.samples[box].scenario, member, box == "straight")
        )
    return Chosen(run, rest, member, symmetry, mapped, rows, reachable)


def near_box(row: np.ndarray, bounds: dict[str, tuple[float, float]]) -> np.ndarray:
    """The same point with each angle shifted by whole turns to lie nearest its bounds."""
    shifted = row.copy()
    for name in ("a_deg", "dir_A_deg", "dir_B_deg"):
        middle = 0.5 * sum(bounds[name])
        shifted[COLUMN[name]] = middle + float(wrap_degrees(np.array(row[COLUMN[name]] - middle)))
    return shifted


def symmetry_check(scenario: Scenario, run: ClassRun, initials: list[Initial]) -> str:
    """Simulate 32 sampled rows of one image directly; compare with the mapped representative."""
    images = [
        i for i in initials if i.image_of is not None and i.image_of[0] == run.representative.number
    ]
    if not images:
        return "the class has no image among the survivors"
    image = images[0]
    symmetry = image.image_of[1]  # type: ignore[index]
    sample = run.samples["protocol"]
    rows = sample.rows[:32]
    mapped = np.array([map_row(row, symmetry) for row in rows])
    batch = simulate_cases(with_poses(scenario, at_impact=poses(image.readings)), mapped)
    assert batch.rest is not None and batch.consistent.all()
    worst = 0.0
    for side in SIDES:
        for k in range(rows.shape[0]):
            x, y, t = SYMMETRIES[symmetry](
                sample.rest.x[side][k],
                sample.rest.y[side][k],
                math.degrees(sample.rest.yaw[side][k]),
            )
            gap_yaw = abs(float(wrap_degrees(np.array(math.degrees(batch.rest.yaw[side][k]) - t))))
            worst = max(
                worst, math.hypot(batch.rest.x[side][k] - x, batch.rest.y[side][k] - y), gap_yaw
            )
    return (
        f"32 rows of #{image.number} ({symmetry} image of #{run.representative.number}) simulated "
        f"directly differ from the mapped representative by at most {worst:.1e} (m or deg)"
    )


def scenario_check(scenario: Scenario, chosen: Chosen) -> str:
    """Does the scenario file hold the chosen reading? Then its cost at the best points."""
    wrong = []
    for label, held, want in (
        ("impact", scenario.at_impact, chosen.member.readings),
        ("rest", scenario.measured_rest, chosen.rest_readings),
    ):
        for side in SIDES:
            p, r = held[side], want[side]
            yaw_gap = abs(float(wrap_degrees(np.array(math.degrees(p.yaw) - r.yaw_deg))))
            if abs(p.x - r.x) > 1e-9 or abs(p.y - r.y) > 1e-9 or yaw_gap > 1e-9:
                wrong.append(
                    f"{label}.{side} is ({p.x:g}, {p.y:g}, {math.degrees(p.yaw):g}°), "
                    f"chosen {r.show()}"
                )
    if wrong:
        return "MISMATCH: " + "; ".join(wrong)
    costs = {
        box: float(simulate_cases(scenario, chosen.rows[box][None, :]).cost[0]) for box in BOXES
    }
    point = near_box(chosen.rows["protocol"], scenario.bounds)  # angles compared modulo 360
    outside = [
        n
        for n, (lo, hi) in scenario.bounds.items()
        if not lo - 1e-6 <= point[COLUMN[n]] <= hi + 1e-6
    ]
    return (
        f"holds the chosen reading; the file simulated at the best protocol point costs "
        f"{costs['protocol']:.3f}, at the best straight point {costs['straight']:.3f}"
        + (
            f" (the protocol point lies outside the file's bounds of {', '.join(outside)})"
            if outside
            else ""
        )
    )


# --- the report ----------------------------------------------------------------------------------
@dataclass
class CaseResult:
    case: CaseText
    initials: list[Initial]
    runs: list[ClassRun]
    finished: list[tuple[ClassRun, Rest]]
    chosen: Chosen | None
    notes: list[str]


RULES = """\
# Sign and angle-reading hypotheses of the JARI cases

Generated by `tools/studies/sign_hypotheses.py --samples {samples} --seed {seed}`; do not edit
by hand.

The text copy of the paper lost every minus sign. Each printed pose (CG x, y and yaw) is read
as (±x, ±y) with the yaw as θ, −θ (sign lost), 180−θ (measured from the opposite direction
of the x axis) or θ+180 (vehicle axis taken front to rear); equal angles are merged.
*Changes* counts the minus signs added plus the angle reinterpretations (θ+180 counts 2). A
reading is shown as (x, y, yaw wrapped to (−180°, 180°]) and its label.

## Rules

Readings at impact (no speed is used):
- **O on A / O on B**: O lies inside the intact outline or at most {outline} m outside it
  (Fig. A1 pre-deforms the bodies), and at most {crush} m deep (the implied residual crush at
  O). Outlines are the scenario's assumed lengths and widths. `front 0.42 in`: O is 0.42 m
  inside, nearest the front face.
- **opposite sides**: Appendix 1 puts the x axis normal to the flat contact surface through
  O, so the CGs lie on opposite sides of x = 0. This also centres the a_deg range: 0 when A
  is on the −x side (n points from A into B), else 180; ±{surface:g}°.
- **approach**: share of the protocol box (a_deg range, directions ±{direction:g}° around each
  yaw, speeds {v_low:g}–{v_high:g} m/s, the scenario's yaw rates) where the points at O approach
  (g_n > 0); under {approach:.0%} there is no impact.
- **description** (Section 4): at least one front is at O (a crash test drives a car into
  the other); JARI 1, *oblique 46°*: the axes cross at 46 ± {oblique:g}°; JARI 4 and 5,
  *lateral*: they cross at {lateral:g}° or more.

Survivors that are the same crash in another frame (rotated by 180°; mirrored as well when
both cars are left-right symmetric) form a *class*, sampled once per box (Sobol', {samples}
rows, the scenario's bounds for e, lambda and f):
- the **protocol** box: speeds {v_low:g}–{v_high:g} m/s, directions ±{direction:g}° around each
  yaw, the scenario's yaw rates;
- the **straight** box: the same, but directions ±{straight_direction:g}° and |yaw rate| ≤
  {straight_rate:g} rad/s, as in a full-scale crash test, which guides both cars straight into
  the impact. It lies inside the protocol box, so a reading's protocol cost is never above
  its straight cost.

Every rest reading is judged under every class:
- **momentum**: Σ m (rest − impact) is the time integral of the total momentum; it may point
  at most {momentum:g}° outside the cone of pre-impact momenta (positive speeds, directions
  ±{direction:g}°).
- **spin**: when the impulse turns a car one way in ≥ {spin:.0%} of the protocol samples, some
  sampled run-out turning it that way must end within E_θ_adm of the rest yaw reading.
- **cost** (eq. 6) in each box: best sample; of each class, the {screen_straight} best surviving
  readings in the straight box, the {screen_protocol} best in the protocol box and the
  {screen_plain} least changed are refined in both boxes (`search.refine`, {screen_starts} ×
  {screen_evaluations} evaluations), then the {final_pairs} leading pairs of the case again
  ({final_starts} × {final_evaluations}, also from the earlier best points).

**Choice.** With 11 free parameters against 6 rest coordinates, the protocol box fits many
readings almost exactly, so its cost is a test, not a ranking: a reading is *reachable* when
its protocol cost is ≤ {reachable:g} (one admissible error: 1 m or 17° over both cars). When no
pair of a case is, its {deep_pairs} best protocol pairs are searched again, harder
({deep_samples} fresh samples, {deep_starts} × {deep_evaluations} evaluations); if still none is,
the case is reported as not reconstructed and the pairs within {tie:g} of the best protocol
cost stand in for the reachable. Of the reachable, those whose straight-approach cost is
within {tie:g} of the best are equally plausible (the straight box is the discriminating one),
and of these the fewest changes to the printed text wins, then the lower straight cost.
Before the choice is final, every less-changed reading of its class that differs from it
only in the rest yaws is finished too and the choice is made again. The chosen reading is
given in the least-changed frame of its class; of equally changed frames, the one that keeps
the yaws at impact as printed (the printed 182°, 269.5° and 269° show yaws measured in
[0°, 360°)).
"""


def rules(args) -> list[str]:
    text = RULES.format(
        samples=args.samples,
        seed=args.seed,
        outline=OUTLINE_TOLERANCE,
        crush=MAX_CRUSH,
        surface=SURFACE_HALF_RANGE,
        direction=DIRECTION_HALF_RANGE,
        v_low=SPEED_RANGE[0],
        v_high=SPEED_RANGE[1],
        approach=MIN_APPROACH_FRACTION,
        oblique=OBLIQUE_TOLERANCE,
        lateral=LATERAL_MIN_ANGLE,
        straight_direction=STRAIGHT_DIRECTION,
        straight_rate=STRAIGHT_YAW_RATE,
        momentum=MOMENTUM_MARGIN,
        spin=SPIN_DOMINANCE,
        screen_straight=SCREEN_READINGS,
        screen_protocol=SCREEN_PROTOCOL,
        screen_plain=SCREEN_PLAIN,
        screen_starts=SCREEN_STARTS,
        screen_evaluations=SCREEN_EVALUATIONS,
        final_pairs=FINAL_PAIRS,
        final_starts=FINAL_STARTS,
        final_evaluations=FINAL_EVALUATIONS,
        reachable=REACHABLE,
        deep_pairs=DEEP_PAIRS,
        deep_samples=DEEP_SAMPLES,
        deep_starts=DEEP_STARTS,
        deep_evaluations=DEEP_EVALUATIONS,
        tie=TIE_BAND,
    )
    return text.splitlines()


def summary(results: list[CaseResult]) -> list[str]:
    """One line per case: the chosen reading, its changes, its costs, the verdict."""
    out = [
        "## Summary",
        "",
        "| case | chosen reading at impact | at rest | changes | protocol cost | straight cost "
        "| verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for result in results:
        chosen = result.chosen
        if chosen is None:
            out.append(f"| {result.case.name} | – | – | – | – | – | nothing survives the tests |")
            continue
        impact = ", ".join(f"{s} {chosen.member.readings[s].show()}" for s in SIDES)
        rest = ", ".join(f"{s} {chosen.rest_readings[s].show()}" for s in SIDES)
        verdict = "reconstructed" if chosen.reachable else "**not reconstructed** (least bad)"
        out.append(
            f"| {result.case.name} | {impact} | {rest} | {chosen.rest.changes} | "
            f"{chosen.rest.protocol:.3f} | {chosen.rest.straight:.3f} | {verdict} |"
        )
    return out + [""]


def printed(pose: Printed) -> str:
    return f"({pose.x}, {pose.y}, {pose.yaw_deg}°)"


def case_report(result: CaseResult) -> list[str]:
    case, initials, runs = result.case, result.initials, result.runs
    p, q = case.impact, case.rest
    kept = sum(i.survives for i in initials)
    rest_total = sum(len(run.rests) for run in runs)
    rest_kept = sum(r.survives for run in runs for r in run.rests)
    refined = sum(r.scores["straight"].refined is not None for run in runs for r in run.rests)
    reachable = sum(r.survives and r.protocol <= REACHABLE for run in runs for r in run.rests)
    out = [
        f"## {case.name}",
        "",
        f"Printed (unsigned): impact A {printed(p['A'])}, B {printed(p['B'])}; rest A "
        f"{printed(q['A'])}, B {printed(q['B'])}. Section 4: {case.kind}"
        + (f" {case.oblique_angle_deg:g}°." if case.oblique_angle_deg else "."),
        "",
        f"Tried {len(initials)} readings at impact: {kept} kept, in {len(runs)} classes. Tried "
        f"{rest_total} (class, rest reading) pairs: {rest_kept} kept by momentum and spin, "
        f"{refined} refined, {len(result.finished)} finished; {reachable} reach a protocol cost "
        f"≤ {REACHABLE:g}.",
        "",
    ]
    out += result.notes
    out += (
        finished_table(result)
        + classes_table(result)
        + initial_table(initials)
        + rest_matrix(result)
    )
    return out


def finished_table(result: CaseResult) -> list[str]:
    out = [
        "### Finished pairs",
        "",
        "| class | A at rest | B at rest | changes | protocol cost | straight cost | |",
        "|---|---|---|---|---|---|---|",
    ]
    chosen = result.chosen
    for run, rest in sorted(result.finished, key=lambda p: p[1].straight):
        mark = "**chosen**" if chosen is not None and chosen.rest is rest else ""
        out.append(
            f"| {run.representative.symmetry_class} | {rest.readings['A'].show()} | "
            f"{rest.readings['B'].show()} | {rest.changes} | {rest.protocol:.3f} | "
            f"{rest.straight:.3f} | {mark} |"
        )
    return out + [""]


def classes_table(result: CaseResult) -> list[str]:
    out = [
        "### Classes",
        "",
        "| class | members | representative: A, B at impact | a_deg | rows at rest "
        "(protocol) | impulse turns A / B ccw | best protocol / straight cost | s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run in result.runs:
        rep = run.representative
        members = ", ".join(
            f"#{i.number}" for i in result.initials if i.symmetry_class == rep.symmetry_class
        )
        alive = [r for r in run.rests if r.survives]
        best = (
            f"{min(r.protocol for r in alive):.2f} / {min(r.straight for r in alive):.2f}"
            if alive
            else "none survives"
        )
        sample = run.samples["protocol"]
        lo, hi = sample.space.low[COLUMN["a_deg"]], sample.space.high[COLUMN["a_deg"]]
        out.append(
            f"| {rep.symmetry_class} | {members} | #{rep.number}: {rep.readings['A'].show()}, "
            f"{rep.readings['B'].show()} | [{lo:g}, {hi:g}] | {sample.rows.shape[0]}/"
            f"{sample.drawn} | {sample.spin_up['A']:.0%} / {sample.spin_up['B']:.0%} | {best} | "
            f"{run.seconds:.0f} |"
        )
    return out + [""]


def initial_table(initials: list[Initial]) -> list[str]:
    out = [
        "### Readings at impact",
        "",
        "| # | A | B | changes | O on A | O on B | approach | description | fate |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for i in initials:
        tests = {t.name: t for t in i.tests}
        if i.survives:
            fate = f"kept, class {i.symmetry_class}" + (
                "" if i.image_of is None else f" ({i.image_of[1]} of #{i.image_of[0]})"
            )
        else:
            fate = "pruned: " + ", ".join(t.name for t in i.tests if not t.passed)
        out.append(
            f"| {i.number} | {i.readings['A'].show()} | {i.readings['B'].show()} | {i.changes} | "
            f"{i.contacts['A'].show()} | {i.contacts['B'].show()} | {tests['approach'].detail} | "
            f"{tests['description'].detail} | {fate} |"
        )
    return out + [""]


def rest_matrix(result: CaseResult) -> list[str]:
    """Every rest reading under every class, one cell each."""
    runs = result.runs
    if not runs:
        return []
    out = [
        "### Rest readings under each class",
        "",
        "Cell: protocol / straight cost, best sample, or refined (`r`) when refined; `✗m` "
        "pruned by momentum, `✗sA` / `✗sB` by the spin of A / B; **bold**: the chosen pair.",
        "",
        "| A at rest | B at rest | "
        + " | ".join(f"class {r.representative.symmetry_class}" for r in runs)
        + " |",
        "|---|---|" + "---|" * len(runs),
    ]
    chosen = result.chosen
    for index, first in enumerate(runs[0].rests):
        cells = [
            rest_cell(run.rests[index], chosen is not None and chosen.rest is run.rests[index])
            for run in runs
        ]
        out.append(
            f"| {first.readings['A'].show()} | {first.readings['B'].show()} | "
            + " | ".join(cells)
            + " |"
        )
    return out + [""]


def rest_cell(rest: Rest, chosen: bool) -> str:
    failed = [t for t in rest.tests if not t.passed]
    if failed:
        marks = []
        for t in failed:
            if t.name == "momentum":
                marks.append("m")
            else:
                marks += [
                    f"s{part[0]}" for part in t.detail.split(", ") if part.endswith("unreached")
                ]
        return "✗" + ",".join(marks)
    refined = rest.scores["straight"].refined is not None
    text = f"{'r' if refined else ''}{rest.protocol:.2f} / {rest.straight:.2f}"
    return f"**{text}**" if chosen else text


# --- driver --------------------------------------------------------------------------------------
def in_parallel(function, tasks: list, workers: int) -> list:
    """``identify.parallel.run_ordered`` without progress or stopping: results in task order."""
    return run_ordered(
        function, tasks, workers=workers, should_stop=lambda: False, on_result=lambda i, r: None
    )


def finish(pairs: list[tuple[ClassRun, Rest]], workers: int) -> None:
    """Refine the pairs hard; workers return copies, so the scores go back on our Rest objects."""
    for (_, rest), done in zip(pairs, in_parallel(finish_pair, pairs, workers), strict=True):
        rest.scores, rest.finished = done.scores, True


def deepen(scenario: Scenario, pairs: list[tuple[ClassRun, Rest]], args) -> list[Rest]:
    """The deeper protocol search of the best pairs of a case that nothing reaches."""
    deep = sorted(pairs, key=lambda p: p[1].protocol)[:DEEP_PAIRS]
    tasks = [DeepTask(scenario, run, rest, args.seed) for run, rest in deep]
    for (_, rest), done in zip(deep, in_parallel(deepen_pair, tasks, args.workers), strict=True):
        rest.scores = done.scores
    return [rest for _, rest in deep]


def screen(
    case: CaseText, scenario: Scenario, initials: list[Initial], args, log
) -> list[ClassRun]:
    """Step 3: group the survivors into classes and screen each (in parallel)."""
    representatives = group_classes(initials, exact_symmetries(scenario))
    log(
        f"{case.name}: {len(initials)} readings at impact, {sum(i.survives for i in initials)} "
        f"kept, {len(representatives)} classes"
    )
    tasks = [
        ScreenTask(case, scenario, rep, images(initials, rep), args.samples, args.seed)
        for rep in representatives
    ]

    def screened(i: int, run: ClassRun) -> None:
        alive = [r for r in run.rests if r.survives] or run.rests
        log(
            f"  class {i + 1}: best protocol {min(r.protocol for r in alive):.2f}, straight "
            f"{min(r.straight for r in alive):.2f} ({run.seconds:.0f} s)"
        )

    return run_ordered(
        screen_class, tasks, workers=args.workers, should_stop=lambda: False, on_result=screened
    )


def images(initials: list[Initial], representative: Initial) -> tuple[Initial, ...]:
    return tuple(
        i for i in initials if i.image_of is not None and i.image_of[0] == representative.number
    )


def run_case(case: CaseText, args, log) -> CaseResult:
    """Steps 2-5 for one case."""
    scenario = load_scenario(ROOT / case.scenario)
    initials = initial_hypotheses(case, scenario, np.random.default_rng(args.seed))
    runs = screen(case, scenario, initials, args, log)
    pairs = leading_pairs(runs)
    finish(pairs, args.workers)
    deepened: list[Rest] = []
    if pairs and not any(p[1].protocol <= REACHABLE for p in pairs):
        log(f"{case.name}: no pair reaches {REACHABLE:g}; searching the best {DEEP_PAIRS} harder")
        deepened = deepen(scenario, pairs, args)
    picked, reachable = choose(pairs)
    challengers = [] if picked is None else [(picked[0], r) for r in yaw_challengers(*picked)]
    if challengers:
        log(f"{case.name}: finishing {len(challengers)} less-changed rest yaw readings")
        finish(challengers, args.workers)
        pairs += challengers
        picked, reachable = choose(pairs)
    if picked is None:
        notes = ["**No reading survives the tests: this case cannot be reconstructed as printed.**"]
        log(f"{case.name}: nothing survives")
        return CaseResult(case, initials, runs, pairs, None, notes + [""])
    chosen = chosen_frame(case, *picked, initials, reachable)
    notes = chosen_notes(scenario, chosen, initials, deepened)
    for line in (notes[0], notes[6]):  # the choice, the scenario file
        log(f"{case.name}: {line}")
    return CaseResult(case, initials, runs, pairs, chosen, notes)


def chosen_notes(
    scenario: Scenario, chosen: Chosen, initials: list[Initial], deepened: list[Rest]
) -> list[str]:
    rest, member = chosen.rest, chosen.member
    frame = ""
    if chosen.symmetry is not None:
        number = chosen.run.representative.number
        frame = f" (the {chosen.symmetry} image of class representative #{number})"

    def point(box: str) -> str:
        named = row_to_named(chosen.rows[box])
        return ", ".join(f"{k} {v:.3g}" for k, v in named.items() if k not in ("K_A", "K_B"))

    verdict = ""
    if not chosen.reachable:
        reached = ", ".join(f"{r.protocol:.2f}" for r in deepened)
        verdict = (
            f" **No reading reaches a protocol cost of {REACHABLE:g}, even after a deeper search "
            f"of the {len(deepened)} best pairs ({DEEP_SAMPLES} fresh samples, {DEEP_STARTS} × "
            f"{DEEP_EVALUATIONS} evaluations; they reach {reached}): the case is not "
            "reconstructed as read, and this is the least bad reading.**"
        )
    lines = [
        f"**Chosen**: #{member.number}{frame}: impact A {member.readings['A'].show()}, "
        f"B {member.readings['B'].show()}; rest A {chosen.rest_readings['A'].show()}, "
        f"B {chosen.rest_readings['B'].show()}; {rest.changes} changes. Protocol cost "
        f"{rest.protocol:.3f}, straight-approach cost {rest.straight:.3f}.{verdict}",
        f"Best protocol point (chosen frame): {point('protocol')}.",
        f"Best straight-approach point (chosen frame): {point('straight')}.",
        f"Scenario file: {scenario_check(scenario, chosen)}.",
        f"Symmetry check: {symmetry_check(scenario, chosen.run, initials)}.",
    ]
    return [x for line in lines for x in (line, "")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--samples", type=int, default=2048, help="Sobol' rows per class and box (power of 2)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--cases", nargs="*", default=[c.name for c in CASES], help='e.g. "JARI 1"')
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "sign_hypotheses.md")
    args = parser.parse_args(argv)

    def log(message: str) -> None:
        if message:
            print(message, file=sys.stderr, flush=True)

    started = time.perf_counter()
    results = [run_case(case, args, log) for case in CASES if case.name in args.cases]
    text = rules(args) + summary(results)
    for result in results:
        text += case_report(result)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(text) + "\n", encoding="utf-8")
    log(f"wrote {args.out} in {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
