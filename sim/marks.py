"""Mark points of the run-out: how close the path of a wheel (or the CG) comes to a point.

A tyre mark tells where a wheel went.  For each mark point the run-out engines keep the
smallest distance between the point and the wheel's simulated path, over the whole
run-out, as they step (no trace is kept): the path is the wheel's position at the start
and after every step (1 ms apart by default, so at 15 m/s the vertices lie 15 mm apart,
far below any mark's sd).

The engines take the marks as plain arrays (``BatchMarks``): for every vehicle of a
batch, up to M marks, each a point of the body (relative to the run-out CG, body frame)
and a point of the ground.  The ground position of a body point at CG ``(x, y)`` and yaw
``psi`` is ``(x + cos psi bx - sin psi by, y + sin psi bx + cos psi by)``, written the same
way in every engine so that they agree to round-off.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from crashrecon.sim.evidence import MarkPoint
from crashrecon.sim.vehicle import WHEELS, Vehicle

# body x, body y [m] (relative to the run-out CG), ground x, ground y [m]
MarkGeometry = tuple[float, float, float, float]


def body_point(vehicle: Vehicle, wheel: str) -> tuple[float, float]:
    """[m] the wheel centre (or the CG for "cg") relative to the run-out CG, body frame."""
    if wheel == "cg":
        return (0.0, 0.0)
    dx, dy = vehicle.post.cg_offset
    px, py = vehicle.wheel_positions()[WHEELS.index(wheel)]
    return (px - dx, py - dy)  # as sim.tyres.TyreSetup places the wheels


def mark_geometry(vehicle: Vehicle, marks: Sequence[MarkPoint]) -> tuple[MarkGeometry, ...]:
    """The engines' form of one vehicle's marks."""
    return tuple((*body_point(vehicle, m.wheel), *m.point) for m in marks)


@dataclass(frozen=True)
class MarkLayout:
    """Where each mark of the scenario sits in the engines' per-vehicle arrays."""

    per_side: tuple[tuple[MarkGeometry, ...], ...]  # in the order of ``sides``
    slots: tuple[tuple[int, int], ...]  # each mark, in the file's order: (side index, slot)

    @classmethod
    def of(cls, vehicles: Mapping[str, Vehicle], marks: Sequence[MarkPoint],
           sides: Sequence[str]) -> MarkLayout:
        per_side = tuple(mark_geometry(vehicles[side], [m for m in marks if m.vehicle == side])
                         for side in sides)
        seen = dict.fromkeys(sides, 0)
        slots = []
        for mark in marks:
            slots.append((list(sides).index(mark.vehicle), seen[mark.vehicle]))
            seen[mark.vehicle] += 1
        return cls(per_side, tuple(slots))

    def in_file_order(self, per_side: Sequence[np.ndarray]) -> np.ndarray:
        """(N, marks) from each side's (N, M) distances."""
        if not self.slots:
            return np.zeros((len(per_side[0]), 0))
        return np.stack([per_side[j][:, slot] for j, slot in self.slots], axis=1)


def ground_point(x: float, y: float, yaw: float, bx: float, by: float) -> tuple[float, float]:
    """[m] ground position of body point (bx, by) of a body with CG (x, y) and yaw [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * bx - s * by, y + s * bx + c * by)


@dataclass(frozen=True)
class BatchMarks:
    """The marks of N vehicles: (N, M) arrays, vehicle i's first ``count[i]`` slots in use."""

    body_x: np.ndarray  # [m]
    body_y: np.ndarray  # [m]
    ground_x: np.ndarray  # [m]
    ground_y: np.ndarray  # [m]
    count: np.ndarray  # (N,) int64

    @classmethod
    def alternate(cls, per_side: Sequence[Sequence[MarkGeometry]], rows: int) -> BatchMarks:
        """Vehicle ``i k + j`` has side j's marks (k sides), as ``BatchSetups.alternate``."""
        k = len(per_side)
        width = max(1, *(len(m) for m in per_side))
        table = np.zeros((k, width, 4))
        count = np.zeros(k, dtype=np.int64)
        for j, marks in enumerate(per_side):
            count[j] = len(marks)
            if marks:
                table[j, : len(marks)] = marks
        tiled = np.ascontiguousarray(np.tile(table, (rows, 1, 1)))  # (rows k, width, 4)
        body_x, body_y, ground_x, ground_y = (np.ascontiguousarray(tiled[:, :, i])
                                              for i in range(4))
        return cls(body_x, body_y, ground_x, ground_y, count=np.tile(count, rows))

    def __len__(self) -> int:
        return len(self.count)

    def take(self, idx: np.ndarray) -> BatchMarks:
        return BatchMarks(self.body_x[idx], self.body_y[idx], self.ground_x[idx],
                          self.ground_y[idx], self.count[idx])

    def squared_distances(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """(N, M) squared distance of every mark's body point, at these CG poses, to its point."""
        c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        dx = x[:, None] + c * self.body_x - s * self.body_y - self.ground_x
        dy = y[:, None] + s * self.body_x + c * self.body_y - self.ground_y
        return dx * dx + dy * dy

    def unused(self) -> np.ndarray:
        """(N, M) True for the padding slots beyond each vehicle's count."""
        return np.arange(self.body_x.shape[1])[None, :] >= self.count[:, None]
