"""Run-out integration settings: one documented place for every numerical choice."""

from __future__ import annotations

from dataclasses import asdict, dataclass

# The step schemes both engines implement, operation for operation (sim.engine_pymunk,
# sim.batch, sim._batch_numba).  With a = F(pose, velocity) / m (tyre forces, sim.tyres):
#   "euler":     x' = x + v dt;  v' = v + a(x', v) dt          (Chipmunk's own order; 1st order)
#   "trapezoid": v* = v + a dt;  x' = x + (v + v*)/2 dt;  a' = a(x', v*);
#                v' = v + (a + a')/2 dt;  a' is the next step's a   (2nd order, one force
#                evaluation per step; a of the first step is a(x0, v0))
INTEGRATORS = ("euler", "trapezoid")


@dataclass(frozen=True)
class RunoutSettings:
    """Numerical settings of the post-impact run-out.

    The defaults were chosen as follows (MODEL.md leaves them to the project):

    * ``dt`` 1 ms: an early prototype without this regularisation moved
      JARI-like rest positions by 3-26 cm and the yaw by up to 5 degrees at
      5 ms; here 5 ms moves them by 1-2 cm, and halving 1 ms moves them by
      about 2 mm (tests/test_runout.py asserts under 2 cm).
    * ``regularisation_speed`` 0.2 m/s: below it Coulomb friction becomes a
      viscous ramp; the ramp must be wider than the per-step change of speed
      (mu g dt, about 0.009 m/s at 1 ms) by a good margin so the explicit
      update cannot overshoot through zero.  The extra stopping distance it
      causes is about 3 mm on locked wheels.
    * ``rest_speed`` 0.05 m/s and ``rest_yaw_rate`` 0.05 rad/s: well above the
      round-off chatter of explicit friction (mu g dt), and reached tens of
      milliseconds before a real stop, within a few millimetres.
    * ``max_time`` 30 s: a JARI run-out lasts 1-5 s; a vehicle still moving at
      the cap is reported with ``at_rest: false``.
    """

    dt: float = 1e-3  # [s] time step
    max_time: float = 30.0  # [s] cap on simulated time
    rest_speed: float = 0.05  # [m/s] CG speed below which (with the yaw rate) a vehicle is at rest
    rest_yaw_rate: float = 0.05  # [rad/s]
    regularisation_speed: float = 0.2  # [m/s] v_eps of sim.tyres.wheel_force
    trace_every: int = 20  # [steps] trajectory sampling for pictures (pymunk engine only)
    integrator: str = "trapezoid"  # step scheme, one of INTEGRATORS

    def __post_init__(self) -> None:
        for name in ("dt", "max_time", "rest_speed", "rest_yaw_rate", "regularisation_speed"):
            value = getattr(self, name)
            if not (value > 0.0 and value < float("inf")):
                raise ValueError(
                    f"run-out setting {name} must be positive and finite, got {value!r}"
                )
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"run-out setting integrator must be one of "
                             f"{', '.join(INTEGRATORS)}, got {self.integrator!r}")  # fmt: skip
        if self.trace_every < 1:
            raise ValueError(f"run-out setting trace_every must be >= 1, got {self.trace_every!r}")

    @property
    def max_steps(self) -> int:
        return int(round(self.max_time / self.dt))

    def to_dict(self) -> dict:
        return asdict(self)
