"""The reference run-out: each vehicle a pymunk ``Body`` on a flat plane.

This is the only module that imports pymunk.  Nothing of pymunk leaves it:
callers get ``RunoutResult`` objects of plain floats.

Each body has no shape (vehicles do not touch again after the impulse), no
gravity (the plane is horizontal; static wheel loads stand in for it) and a
custom ``velocity_func`` that computes the tyre forces with
``sim.tyres.body_force`` and advances the velocity.  Chipmunk steps each
body's position first (its own cpBodyUpdatePosition), then its velocity; the
batch engine in ``sim.batch`` repeats the same operations in the same order,
so both agree to round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pymunk
from crashrecon.sim.impact import BodyState
from crashrecon.sim.marks import MarkGeometry, ground_point
from crashrecon.sim.settings import RunoutSettings
from crashrecon.sim.tyres import TyreSetup, wheel_rows, wheels_force


@dataclass(frozen=True)
class RunoutResult:
    """Where and when one vehicle stopped (CG, ground frame)."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad], unwrapped (continuous from the impact yaw)
    time: float  # [s] when it came to rest, or the time cap
    at_rest: bool  # False: still moving at the time cap
    trace: tuple[tuple[float, float, float, float], ...] = field(default=(), repr=False)
    # (t [s], x [m], y [m], yaw [rad]) every settings.trace_every steps
    mark_distances: tuple[float, ...] = ()  # [m] nearest approach to each mark (sim.marks)


class _TyreCallback:
    """The tyre step of one body (its ``velocity_func``; Chipmunk moves the pose first).

    The step schemes are those of ``sim.settings.INTEGRATORS``.  Chipmunk moves
    the pose itself (cpBodyUpdatePosition: ``p + v * dt``, ``angle + w * dt``) with
    the velocity the body holds; the callback decides what that velocity is.

    * ``"euler"``: the body holds its velocity; ``euler_velocity`` applies the
      tyre force at the new pose, with the arithmetic of cpBodyUpdateVelocity,
      ``v + (f * m_inv) * dt``;
    * ``"trapezoid"``: the callback keeps the velocity ``v`` and the acceleration
      ``a`` itself, and hands the body the velocity of the coming position step,
      ``(v + q) * 0.5`` with ``q = v + a dt`` predicted.  ``trapezoid_velocity``
      evaluates the force at the new pose and ``q``, applies the mean of both
      accelerations to ``v`` and keeps the new one for the next step.

    Then the rest test.  The batch kernels repeat these operations in this order.
    """

    def __init__(self, setup: TyreSetup, settings: RunoutSettings, start: BodyState,
                 stopped: list[int], index: int) -> None:
        self.v_eps = settings.regularisation_speed
        self.rest_speed = settings.rest_speed
        self.rest_yaw_rate = settings.rest_yaw_rate
        self.inv_mass = 1.0 / setup.mass
        self.inv_inertia = 1.0 / setup.yaw_inertia
        self.dt = settings.dt
        self.at_rest = False
        self.stopped, self.index = stopped, index  # run_out's list of bodies that came to rest
        # trapezoid state: velocity, acceleration (first step: at the start state), prediction
        self.velocity = (start.vx, start.vy, start.omega)
        self.wheels = wheel_rows(setup)
        self.law = (setup.mu, setup.rolling, setup.alpha_max)
        fx, fy, mz = wheels_force(self.wheels, *self.law, start.yaw, start.vx, start.vy,
                                  start.omega, self.v_eps)
        self.accel = (fx * self.inv_mass, fy * self.inv_mass, mz * self.inv_inertia)
        self.predicted = self.velocity

    def start(self, body: pymunk.Body, integrator: str) -> None:
        """Give the body the velocity of its first position step."""
        if integrator == "trapezoid":
            (vx, vy, omega), (ax, ay, aw), dt = self.velocity, self.accel, self.dt
            qx, qy, qw = vx + ax * dt, vy + ay * dt, omega + aw * dt
            self.predicted = (qx, qy, qw)
            body.velocity = ((vx + qx) * 0.5, (vy + qy) * 0.5)
            body.angular_velocity = (omega + qw) * 0.5
            body.velocity_func = self.trapezoid_velocity
        else:
            body.velocity_func = self.euler_velocity

    # The two callbacks run once per body and step, so they are written flat: every
    # Python call, attribute lookup and pymunk property set costs here (the body's
    # setters are called through _SET_*, which skips pymunk's __setattr__ wrapper).  The
    # arithmetic is that of the plain version, operation for operation.

    def trapezoid_velocity(self, body: pymunk.Body, gravity, damping: float, dt: float) -> None:
        """Apply the mean of both accelerations; hand the body the next step's velocity."""
        if self.at_rest:
            return
        (vx, vy, omega), (ax, ay, aw) = self.velocity, self.accel
        qx, qy, qw = self.predicted
        mu, rolling, alpha_max = self.law
        fx, fy, mz = wheels_force(self.wheels, mu, rolling, alpha_max, body.angle, qx, qy, qw,
                                  self.v_eps)
        inv_mass = self.inv_mass
        bx, by, bw = fx * inv_mass, fy * inv_mass, mz * self.inv_inertia
        self.accel = (bx, by, bw)
        vx = vx + ((ax + bx) * 0.5) * dt
        vy = vy + ((ay + by) * 0.5) * dt
        omega = omega + ((aw + bw) * 0.5) * dt
        if math.sqrt(vx * vx + vy * vy) < self.rest_speed and abs(omega) < self.rest_yaw_rate:
            self._stop(body)
            return
        self.velocity = (vx, vy, omega)
        # predict the end-of-step velocity; the body moves with the mean of both
        qx, qy, qw = vx + bx * dt, vy + by * dt, omega + bw * dt
        self.predicted = (qx, qy, qw)
        _SET_VELOCITY(body, ((vx + qx) * 0.5, (vy + qy) * 0.5))
        _SET_ANGULAR_VELOCITY(body, (omega + qw) * 0.5)

    def euler_velocity(self, body: pymunk.Body, gravity, damping: float, dt: float) -> None:
        if self.at_rest:
            return
        vx, vy = body.velocity
        omega = body.angular_velocity
        fx, fy, mz = wheels_force(self.wheels, *self.law, body.angle, vx, vy, omega, self.v_eps)
        # the same arithmetic as Chipmunk's cpBodyUpdateVelocity: v + (f * m_inv) * dt
        vx = vx + (fx * self.inv_mass) * dt
        vy = vy + (fy * self.inv_mass) * dt
        omega = omega + (mz * self.inv_inertia) * dt
        if math.sqrt(vx * vx + vy * vy) < self.rest_speed and abs(omega) < self.rest_yaw_rate:
            self._stop(body)
            return
        _SET_VELOCITY(body, (vx, vy))
        _SET_ANGULAR_VELOCITY(body, omega)

    def _stop(self, body: pymunk.Body) -> None:
        """At rest (the rest test on the new velocity): the body stops for good."""
        self.at_rest = True
        self.stopped.append(self.index)
        _SET_VELOCITY(body, (0.0, 0.0))
        _SET_ANGULAR_VELOCITY(body, 0.0)


_SET_VELOCITY = pymunk.Body.velocity.fset
_SET_ANGULAR_VELOCITY = pymunk.Body.angular_velocity.fset


def run_out(
    setups: list[TyreSetup], starts: list[BodyState], settings: RunoutSettings,
    marks: list[tuple[MarkGeometry, ...]] | None = None,
) -> list[RunoutResult]:
    """Simulate each vehicle from its post-impact state until rest or the time cap.

    ``marks``: per body, its mark points (``sim.marks``); each result then holds the
    nearest distance of each, over the start and every step, as the batch engine keeps it.
    """
    space = pymunk.Space()
    space.gravity = (0.0, 0.0)
    bodies, callbacks = [], []
    stopped: list[int] = []  # indices of bodies that came to rest in the last step
    for index, (setup, start) in enumerate(zip(setups, starts, strict=True)):
        body = pymunk.Body(setup.mass, setup.yaw_inertia)
        body.position = (start.x, start.y)
        body.angle = start.yaw
        body.velocity = (start.vx, start.vy)
        body.angular_velocity = start.omega
        callback = _TyreCallback(setup, settings, start, stopped, index)
        callback.start(body, settings.integrator)
        space.add(body)
        bodies.append(body)
        callbacks.append(callback)

    traces: list[list[tuple[float, float, float, float]]] = [
        [(0.0, s.x, s.y, s.yaw)] for s in starts
    ]
    marks = marks or [()] * len(bodies)
    nearest = [[_squared_distance(s.x, s.y, s.yaw, m) for m in body_marks]
               for s, body_marks in zip(starts, marks, strict=True)]
    stop_time = [settings.max_time] * len(bodies)
    moving = len(bodies)
    dt, trace_every = settings.dt, settings.trace_every
    step_space = space.step
    for step in range(1, settings.max_steps + 1):
        step_space(dt)
        for i, body_marks in enumerate(marks):
            if body_marks:  # a body at rest does not move: measuring it again changes nothing
                body = bodies[i]
                x, y = body.position
                yaw = body.angle
                nearest[i] = [min(d, _squared_distance(x, y, yaw, m))
                              for d, m in zip(nearest[i], body_marks, strict=True)]
        if stopped:
            for i in stopped:
                stop_time[i] = step * dt
                body = bodies[i]
                traces[i].append((stop_time[i], body.position.x, body.position.y, body.angle))
            moving -= len(stopped)
            stopped.clear()
            if not moving:
                break
        if step % trace_every == 0:
            for i, body in enumerate(bodies):
                if not callbacks[i].at_rest:
                    traces[i].append((step * dt, body.position.x, body.position.y, body.angle))

    results = []
    for i, (body, callback) in enumerate(zip(bodies, callbacks, strict=True)):
        if not callback.at_rest and traces[i][-1][0] != stop_time[i]:
            traces[i].append((stop_time[i], body.position.x, body.position.y, body.angle))
        results.append(
            RunoutResult(
                x=body.position.x,
                y=body.position.y,
                yaw=body.angle,
                time=stop_time[i],
                at_rest=callback.at_rest,
                trace=tuple(traces[i]),
                mark_distances=tuple(math.sqrt(d) for d in nearest[i]),
            )
        )
    return results


def _squared_distance(x: float, y: float, yaw: float, mark: MarkGeometry) -> float:
    """[m2] of the mark's body point, at CG (x, y) and yaw [rad], from its ground point."""
    bx, by, gx, gy = mark
    px, py = ground_point(x, y, yaw, bx, by)
    dx, dy = px - gx, py - gy
    return dx * dx + dy * dy
