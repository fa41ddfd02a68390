"""The numbers a reconstruction is quoted in: delta-V, PDOF, impulse, energy lost, EES.

Everything here is derived from the pre-impact states and the impulse of
``sim.impact.collide``; nothing new is simulated.  Every function works on
arrays with a leading axis of N rows (one per case, like ``sim.impact``), so
the identification's samples or a posterior's draws get their quantities in
one call; ``quantities_record`` turns one row into a JSON-ready dict.

Conventions (stated once, also written into every record):

* **delta-V** of a vehicle: the change of its CG velocity in the impact,
  ``v' - v`` of the intact vehicle (the impulse uses the intact mass
  properties, docs/model.md).  Impulse-momentum: ``m_B dV_B = P`` and
  ``m_A dV_A = -P`` (paper eqs. (A12), (A13)).
* **PDOF** (principal direction of force), as US crash databases (NASS CDS)
  code it: the direction the impact force on the vehicle comes *from*, in
  degrees clockwise from straight ahead, seen from above: 0 = head-on,
  90 = from the right, 180 = from behind, 270 = from the left; in [0, 360).
  The force on a vehicle is parallel to its delta-V, so the force comes from
  ``-dV``, read in the vehicle's body frame at impact (x forward, y left).
  Clock direction: the nearest hour, 12 = head-on, 3 = from the right
  (each hour covers +/- 15 deg).  Undefined (NaN) when there is no impulse.
* **EES** (energy equivalent speed): the speed at which a vehicle's own mass
  carries the energy its deformation absorbed, ``E = 1/2 m EES^2``.  The
  impact's kinetic-energy loss ``dE`` (paper eq. (2)) is split between the
  vehicles in proportion to their crush energies ``1/2 K s^2`` (paper
  eq. (1)) when the scenario gives the residual crush s of both; without
  crush data the split is *not determined*: the per-vehicle EES is NaN and
  only the total's equivalent speed ``sqrt(2 dE / (m_A + m_B))`` (both
  vehicles' mass carrying the whole loss) and each vehicle's upper bound
  ``sqrt(2 dE / m)`` (had it absorbed all of it) are given.
* **Common velocity at O**: a "full impact" (e = 0, no sliding left) ends
  with both bodies' material points at O moving together; the gap
  ``|w_A' - w_B'|`` says how far from that the impact stops.  By
  construction its normal part is ``-e g_n`` (restitution, paper eq. (A5)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.impact import ImpactArrays, crush_energy, point_velocity
from crashrecon.sim.scenario import SIDES, Scenario

if TYPE_CHECKING:  # sim.case imports this module: no import cycle at run time
    from crashrecon.sim.case import PreImpact

__all__ = [
    "KMH_PER_MS",
    "PDOF_CONVENTION",
    "SPLIT_BY_CRUSH",
    "SPLIT_UNDETERMINED",
    "ImpactQuantities",
    "clock_direction",
    "impact_quantities",
    "pdof_degrees",
    "quantities_record",
    "scalar_columns",
    "to_body_frame",
    "wrap_pdof",
]

KMH_PER_MS = 3.6  # [km/h per m/s]
HOUR_DEG = 30.0  # [deg] one hour of the clock face
PDOF_CONVENTION = (
    "PDOF (NASS): the direction the impact force on the vehicle comes from, degrees clockwise "
    "from straight ahead seen from above (0 = head-on, 90 = from the right, 180 = from behind, "
    "270 = from the left); clock: 12 = head-on, 3 = from the right"
)
SPLIT_BY_CRUSH = "energy lost split in proportion to the crush energies 1/2 K s^2 (paper eq. (1))"
SPLIT_UNDETERMINED = (
    "not determined: the scenario gives no residual crush, so the energy lost cannot be split "
    "between the vehicles; see ees_total and each vehicle's ees_upper_bound"
)


@dataclass(frozen=True)
class ImpactQuantities:
    """Impact quantities of N cases; per-vehicle fields are dicts side -> array."""

    delta_v: dict[str, np.ndarray]  # [m/s] (N, 2) change of CG velocity, ground frame
    delta_v_body: dict[str, np.ndarray]  # [m/s] (N, 2) the same in the body frame (fwd, left)
    delta_v_speed: dict[str, np.ndarray]  # [m/s] (N,) |delta-V|
    pdof_deg: dict[str, np.ndarray]  # [deg] (N,) in [0, 360), NaN without impulse
    pdof_clock: dict[str, np.ndarray]  # [h] (N,) 1..12 as floats, NaN without impulse
    impulse: np.ndarray  # [N s] (N,) |P|
    energy_lost: np.ndarray  # [J] (N,) dE, paper eq. (2)
    crush_energy: dict[str, np.ndarray]  # [J] (N,) 1/2 K s^2, NaN without crush data
    energy_share: dict[str, np.ndarray]  # [J] (N,) the vehicle's part of dE, NaN if undetermined
    ees: dict[str, np.ndarray]  # [m/s] (N,) NaN where the split is undetermined
    ees_upper_bound: dict[str, np.ndarray]  # [m/s] (N,) sqrt(2 dE / m): all of dE in one vehicle
    ees_total: np.ndarray  # [m/s] (N,) sqrt(2 dE / (m_A + m_B))
    split_by_crush: bool  # True: EES split by 1/2 K s^2; False: split not determined
    relative_speed_before: np.ndarray  # [m/s] (N,) |w_A - w_B| at O before the impulse
    common_velocity_gap: np.ndarray  # [m/s] (N,) |w_A' - w_B'| at O after it
    gap_normal: np.ndarray  # [m/s] (N,) (w_A' - w_B') . n = -e g_n
    gap_tangential: np.ndarray  # [m/s] (N,) (w_A' - w_B') . t

    def take(self, rows: np.ndarray) -> ImpactQuantities:
        """The quantities of some rows only (an index array or a boolean mask)."""
        values: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, dict):
                values[f.name] = {s: v[rows] for s, v in value.items()}
            elif isinstance(value, np.ndarray):
                values[f.name] = value[rows]
            else:
                values[f.name] = value
        return ImpactQuantities(**values)


def to_body_frame(vector: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 2) ground-frame vectors in the body frame of heading ``yaw`` [rad] (x fwd, y left)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * vector[..., 0] + s * vector[..., 1],
                     -s * vector[..., 0] + c * vector[..., 1]], axis=-1)


def pdof_degrees(delta_v_body: np.ndarray) -> np.ndarray:
    """[deg] PDOF in [0, 360) from the body-frame delta-V (module docstring, NASS).

    The force comes from ``-dV``; its counter-clockwise angle from the body x
    axis is ``atan2(-dV_y, -dV_x)``, and PDOF counts clockwise: the negative of it.
    """
    dvx, dvy = delta_v_body[..., 0], delta_v_body[..., 1]
    ccw = np.degrees(np.arctan2(-dvy, -dvx))
    pdof = np.mod(-ccw, 360.0)
    pdof = np.where(pdof >= 360.0, 0.0, pdof)  # -tiny mod 360 rounds to 360.0
    return np.where(np.hypot(dvx, dvy) > 0.0, pdof, np.nan)


def clock_direction(pdof_deg: np.ndarray) -> np.ndarray:
    """[h] nearest clock hour of a PDOF, 1..12 (12 = head-on: 345 <= PDOF < 15); NaN stays NaN.

    Half hours round up (15 deg -> 1 o'clock), the same way for every row.
    """
    hour = np.floor(np.asarray(pdof_deg, float) / HOUR_DEG + 0.5)
    return np.mod(hour - 1.0, 12.0) + 1.0


def _crush_moduli(params: np.ndarray) -> dict[str, np.ndarray]:
    return {s: params[:, PARAMETER_NAMES.index(f"K_{s}")] for s in SIDES}


def impact_quantities(
    scenario: Scenario, params: np.ndarray, pre: PreImpact, impact: ImpactArrays
) -> ImpactQuantities:
    """The quantities of every row, from ``sim.case.pre_impact`` and ``apply_impact``.

    ``params`` is the (N, 13) parameter matrix (only K_A, K_B are read, for the
    crush energies); ``pre`` and ``impact`` are those of the same rows.
    """
    params = np.atleast_2d(np.asarray(params, float))
    after = {"A": (impact.v_a, impact.omega_a), "B": (impact.v_b, impact.omega_b)}
    mass = {s: scenario.vehicles[s].pre.mass for s in SIDES}  # intact: the impulse's masses
    delta_v, delta_v_body, speed, pdof, clock = {}, {}, {}, {}, {}
    for s in SIDES:
        delta_v[s] = after[s][0] - pre.velocity[s]  # (A12), (A13): m dV = +-P
        delta_v_body[s] = to_body_frame(delta_v[s], pre.yaw[s])
        speed[s] = np.hypot(delta_v[s][:, 0], delta_v[s][:, 1])
        pdof[s] = pdof_degrees(delta_v_body[s])
        clock[s] = clock_direction(pdof[s])

    lost = impact.energy_lost
    lost_nonnegative = np.maximum(lost, 0.0)  # an inconsistent row may create energy
    n = params.shape[0]
    nan = np.full(n, np.nan)
    split = scenario.has_crush_data()
    crush, share, ees = {}, {}, {}
    if split:
        moduli = _crush_moduli(params)
        crush = {s: np.asarray(crush_energy(moduli[s], scenario.crush[s]), float) * np.ones(n)
                 for s in SIDES}
        total = crush["A"] + crush["B"]
        with np.errstate(invalid="ignore", divide="ignore"):
            for s in SIDES:
                # no crush energy at all (K = 0 or s = 0): the split is undefined
                share[s] = np.where(total > 0.0, lost_nonnegative * crush[s] / total, np.nan)
                ees[s] = np.sqrt(2.0 * share[s] / mass[s])  # E = 1/2 m EES^2
    else:
        crush = {s: nan.copy() for s in SIDES}
        share = {s: nan.copy() for s in SIDES}
        ees = {s: nan.copy() for s in SIDES}
    upper = {s: np.sqrt(2.0 * lost_nonnegative / mass[s]) for s in SIDES}
    ees_total = np.sqrt(2.0 * lost_nonnegative / (mass["A"] + mass["B"]))

    point = np.asarray(scenario.impact_point, float)
    lever = {s: point - pre.cg[s] for s in SIDES}  # r = O - G (docs/model.md)
    before = point_velocity(pre.velocity["A"], pre.omega["A"], lever["A"]) - point_velocity(
        pre.velocity["B"], pre.omega["B"], lever["B"]
    )
    gap = point_velocity(*after["A"], lever["A"]) - point_velocity(*after["B"], lever["B"])
    normal = impact.normal
    tangent = np.stack([-normal[..., 1], normal[..., 0]], axis=-1)
    return ImpactQuantities(
        delta_v=delta_v,
        delta_v_body=delta_v_body,
        delta_v_speed=speed,
        pdof_deg=pdof,
        pdof_clock=clock,
        impulse=np.hypot(impact.impulse_on_b[:, 0], impact.impulse_on_b[:, 1]),
        energy_lost=lost,
        crush_energy=crush,
        energy_share=share,
        ees=ees,
        ees_upper_bound=upper,
        ees_total=ees_total,
        split_by_crush=split,
        relative_speed_before=np.hypot(before[:, 0], before[:, 1]),
        common_velocity_gap=np.hypot(gap[:, 0], gap[:, 1]),
        gap_normal=np.sum(gap * normal, axis=-1),
        gap_tangential=np.sum(gap * tangent, axis=-1),
    )


def _number(value: float) -> float | None:
    """A JSON number, or None for NaN (an undefined quantity)."""
    value = float(value)
    return value if math.isfinite(value) else None


def quantities_record(q: ImpactQuantities, row: int = 0) -> dict:
    """One row as a JSON-ready dict, units in the key names, conventions written out."""

    def side_record(s: str) -> dict:
        clock = q.pdof_clock[s][row]
        return {
            "delta_v_m_s": [float(v) for v in q.delta_v[s][row]],
            "delta_v_body_m_s": [float(v) for v in q.delta_v_body[s][row]],
            "delta_v_magnitude_m_s": float(q.delta_v_speed[s][row]),
            "delta_v_magnitude_kmh": KMH_PER_MS * float(q.delta_v_speed[s][row]),
            "pdof_deg": _number(q.pdof_deg[s][row]),
            "pdof_clock": None if math.isnan(clock) else int(clock),
            "crush_energy_J": _number(q.crush_energy[s][row]),
            "energy_share_J": _number(q.energy_share[s][row]),
            "ees_m_s": _number(q.ees[s][row]),
            "ees_kmh": _number(KMH_PER_MS * q.ees[s][row]),
            "ees_upper_bound_m_s": float(q.ees_upper_bound[s][row]),
            "ees_upper_bound_kmh": KMH_PER_MS * float(q.ees_upper_bound[s][row]),
        }

    return {
        "pdof_convention": PDOF_CONVENTION,
        "delta_v_convention": "change of the intact vehicle's CG velocity in the impact; "
        "delta_v_m_s in the ground frame, delta_v_body_m_s as (forward, left)",
        **{s: side_record(s) for s in SIDES},
        "impulse_N_s": float(q.impulse[row]),
        "energy_lost_J": float(q.energy_lost[row]),
        "ees_split": SPLIT_BY_CRUSH if q.split_by_crush else SPLIT_UNDETERMINED,
        "ees_total_m_s": float(q.ees_total[row]),
        "ees_total_kmh": KMH_PER_MS * float(q.ees_total[row]),
        "common_velocity_at_O": {
            "relative_speed_before_m_s": float(q.relative_speed_before[row]),
            "gap_m_s": float(q.common_velocity_gap[row]),
            "gap_normal_m_s": float(q.gap_normal[row]),
            "gap_tangential_m_s": float(q.gap_tangential[row]),
            "note": "a full impact (common velocity at O) has gap 0; the normal part is -e g_n",
        },
    }


def wrap_pdof(pdof_deg: np.ndarray) -> np.ndarray:
    """[deg] PDOF in (-180, 180]: continuous through head-on, for medians and intervals."""
    wrapped = np.mod(np.asarray(pdof_deg, float) + 180.0, 360.0) - 180.0
    return np.where(wrapped == -180.0, 180.0, wrapped)


def scalar_columns(q: ImpactQuantities) -> dict[str, np.ndarray]:
    """Named (N,) arrays of the scalar quantities, ready for medians and intervals.

    PDOF is an angle: its [0, 360) value jumps at head-on (359 -> 0), so the
    columns for statistics are ``pdof_signed_<side>_deg`` in (-180, 180]
    (positive from the right), continuous through head-on; they jump instead
    at 180 (a force from straight behind), where the [0, 360) value is smooth.
    """
    columns: dict[str, np.ndarray] = {}
    for s in SIDES:
        columns[f"delta_v_{s}_m_s"] = q.delta_v_speed[s]
        columns[f"delta_v_{s}_kmh"] = KMH_PER_MS * q.delta_v_speed[s]
        columns[f"pdof_signed_{s}_deg"] = wrap_pdof(q.pdof_deg[s])
        columns[f"ees_{s}_kmh"] = KMH_PER_MS * q.ees[s]
    columns["impulse_N_s"] = q.impulse
    columns["energy_lost_J"] = q.energy_lost
    columns["ees_total_kmh"] = KMH_PER_MS * q.ees_total
    columns["common_velocity_gap_m_s"] = q.common_velocity_gap
    return columns
