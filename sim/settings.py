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

    The defaults and their reasons (docs/model.md, "Post-impact vehicle", describes the
    model they integrate):

    * ``integrator`` "trapezoid" and ``dt`` 1 ms, from an error budget: the largest shift
      of a rest pose (reference point, either vehicle) against the same scheme at 0.25 ms
      must stay below 1 % of the admissible errors, 10 mm and 0.17 deg for the JARI
      tests.  The table of shifts is docs/dt_budget.md, written by
      ``python -m tools.studies.dt_budget --write docs/dt_budget.md`` from 1000 random
      consistent cases of each JARI scenario and of tests/data/twin.yaml.  Chipmunk's
      Euler order is first order (a straight slide overshoots by v0 dt / 2) and misses
      the budget even at 1 ms, so both engines step with the trapezoid scheme
      (``INTEGRATORS``; one force evaluation per step, the cost of Euler).  At 1 ms it
      meets the budget on JARI 1, JARI 4 and the twin; on JARI 5 only the most extreme
      cases miss it (fast spins with long run-outs; the 99th percentile is well inside).
      0.5 ms meets it everywhere, at twice the cost of every run-out; a scenario may ask
      for it with ``settings: {dt_s: 0.0005}``.  Euler remains selectable, for comparison.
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
                             f"{', '.join(INTEGRATORS)}, got {self.integrator!r}")
        if self.trace_every < 1:
            raise ValueError(f"run-out setting trace_every must be >= 1, got {self.trace_every!r}")

    @property
    def max_steps(self) -> int:
        return int(round(self.max_time / self.dt))

    def to_dict(self) -> dict:
        return asdict(self)
