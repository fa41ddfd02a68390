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

    The defaults were chosen as follows (docs/model.md leaves them to the project):

    * ``integrator`` "trapezoid" and ``dt`` 1 ms, from an error budget
      (``python tools/studies/dt_budget.py``): on 1000 random consistent cases
      of each JARI scenario and of tests/data/twin.yaml (Sobol' samples of the
      scenario bounds), the largest shift of a rest pose (reference point, either
      vehicle) against the same scheme at 0.25 ms, position [mm] / yaw [deg]:

      ========= ======= ============= ============= ============= =============
      scheme    dt [ms] JARI 1        JARI 4        JARI 5        twin
      ========= ======= ============= ============= ============= =============
      euler     1       30.7 / 0.60   195 / 3.2     740 / 7.3     10.1 / 0.27
      euler     2       71.2 / 1.39   447 / 7.7     1630 / 17.9   23.7 / 0.62
      euler     5       196 / 3.8     1410 / 21.9   4220 / 56.1   64.5 / 1.68
      euler     10      392 / 7.9     8260 / 320    8020 / 138    133 / 3.44
      trapezoid 0.5     0.27 / 0.007  0.25 / 0.011  1.85 / 0.017  0.03 / 0.001
      trapezoid 1       1.84 / 0.044  0.97 / 0.040  10.5 / 0.066  0.11 / 0.002
      trapezoid 2       2.66 / 0.090  3.43 / 0.175  36.4 / 0.199  0.40 / 0.006
      trapezoid 5       15.4 / 0.40   24.3 / 0.30   236 / 1.26    1.56 / 0.028
      trapezoid 10      57.2 / 1.49   52.9 / 1.37   670 / 3.86    7.44 / 0.102
      ========= ======= ============= ============= ============= =============

      The budget is 1 % of the admissible errors: 10 mm and 0.17 deg.  Chipmunk's
      Euler order is first order (a straight slide overshoots by v0 dt / 2) and
      misses it even at 1 ms, so both engines step with the trapezoid scheme
      (``INTEGRATORS``; one force evaluation per step, the cost of Euler).
      At 1 ms it meets the budget on JARI 1, JARI 4 and the twin, with 5 to 90
      times margin; on JARI 5 the 99th percentile is 0.46 mm but the single worst
      of the 1000 cases (27 m/s and 20 rad/s after the impact, 40 m of run-out)
      moves 10.5 mm.  Strictly, only 0.5 ms meets the budget everywhere
      (largest 1.85 mm, 0.017 deg), at twice the cost of every run-out; a
      scenario may ask for it with ``settings: {dt_s: 0.0005}``.  2, 5 and 10 ms
      miss the budget on every JARI scenario.  Euler remains selectable, for
      comparison.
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
