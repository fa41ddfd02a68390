name: T-bone with evidence
description: >-
  The T-bone of scenarios/tbone.yaml (car A, all wheels locked, drives along +x into the
  left side of car B, which crosses along +y with its front wheels locked), with the
  evidence a reconstructionist usually has beside the rest poses: both cars' event data
  recorders, two points of tyre marks and the crush energy of both cars
  (docs/evidence.md).
source: >-
  Made for crashrecon (not a crash test). The rest poses are those of tbone.yaml, the
  simulated rest of one chosen case (V_A 13 m/s, V_B 8 m/s, dir_A 0, dir_B 90 deg, no yaw
  rates, e 0.15, lambda 0.3, f 0.8 on both), rounded to 1 cm and 1 deg. The evidence is
  made from that same case with the noise each item's sd states, by
  `python -m tools.studies.evidence scenario --seed 29` (tools/studies/evidence.py): the
  EDR speed and delta-V of the case plus normal noise of sd 1 km/h and 10 % (at least
  1 km/h), two points of the true paths of A's front left and B's rear right wheel moved
  by normal noise of sd 0.25 m in x and y, 45 % of the energy the impact dissipates as A's
  crush and 55 % as B's (a CRASH3 profile scaled to it), each plus 20 % noise.
notes: >-
  See tbone.yaml for the geometry, the vehicles and the brakes; everything but the
  evidence section is the same.
vehicles:
  A:
    mass_kg: 1350
    yaw_inertia_kgm2: 2200      # box estimate 2572 (paper eq. 7) reduced: mass between the axles
    cg_to_front_axle_m: 1.10
    wheelbase_m: 2.65
    track_m: 1.50
    length_m: 4.45
    width_m: 1.75
    rolling_resistance: 0.015
    max_slip_angle_deg: 8
    blocked_wheels: [FL, FR, RL, RR]   # braking hard into the impact
  B:
    mass_kg: 1050
    yaw_inertia_kgm2: 1500      # box estimate 1569 (paper eq. 7)
    cg_to_front_axle_m: 0.95
    wheelbase_m: 2.45
    track_m: 1.42
    length_m: 3.90
    width_m: 1.65
    rolling_resistance: 0.015
    max_slip_angle_deg: 8
    blocked_wheels: [FL, FR]    # front wheels locked by the struck car's driver
impact:
  point_m: [0, 0]               # O: the contact point on B's left side
  A:
    x_m: -1.80                  # front 2.0 m ahead of the CG, 0.2 m crush
    y_m: 0.0                    # A's centre line passes through O
    yaw_deg: 0
  B:
    x_m: 0.62                   # half width 0.825 m less 0.2 m side crush
    y_m: 0.35                   # O lies 0.35 m behind B's CG
    yaw_deg: 90
rest:
  A: {x_m: 1.56, y_m: 0.84, yaw_deg: 57}     # simulated (see source), rounded
  B: {x_m: 6.62, y_m: 4.38, yaw_deg: 222}    # B spins 132 deg and slides 7.4 m
admissible: {position_m: 0.6, yaw_deg: 10}   # a closer survey than the JARI report's 1 m / 17 deg
parameters:
  a_deg: [-15, 15]              # contact surface = B's side (a = 0), +-15 deg for the crushed panel
  e: [0.05, 0.30]               # side impacts: little restitution
  lambda: [0.2, 0.5]
  K_A: 0                        # no crush data: drops out
  K_B: 0
  f_A: [0.7, 0.9]               # dry asphalt
  f_B: [0.7, 0.9]
  V_A: [4, 25]                  # wide: the question asked
  V_B: [3, 20]
  dir_A_deg: [-20, 20]          # heading 0 +- 20
  dir_B_deg: [70, 110]          # heading 90 +- 20
  omega_A: [-1.0, 1.0]          # rad/s
  omega_B: [-1.0, 1.0]
priors:
  notes: >-
    Both cars were going straight through the junction: yaw rates near zero, velocities
    along the headings (as for the JARI tests, a little wider: a driver may swerve in the
    last metres). Speeds, impact parameters and friction uniform on their bounds.
  omega_A: {normal: [0, 0.15]}  # [rad/s] a late swerve
  omega_B: {normal: [0, 0.15]}
  dir_A_deg: {normal: [0, 4]}   # [deg] sideslip of a braking car, and the heading read off the scene
  dir_B_deg: {normal: [90, 4]}
uncertainty:
  position_sd_m: 0.3            # half the admissible 0.6 m (docs/posterior.md default reasoning)
  yaw_sd_deg: 5                 # half the admissible 10 deg
reference:
  V_A: 13.0                     # the case the rest poses were simulated from
  V_B: 8.0
evidence:
  notes: >-
    Made from the known case of the source with the stated noise (seed 29), not measured.
  edr:
    A:
      speed_kmh: 46.4             # truth 46.8 (13 m/s)
      speed_sd_kmh: 1.0           # 49 CFR 563: +-1 km/h
      delta_v_kmh: [-21.8, 6.4]   # body frame: forward, left
      delta_v_sd_fraction: 0.1    # 49 CFR 563: +-10 %
    B:
      delta_v_kmh: [-8.6, -28.0]  # hit on its left side: pushed to the right
      delta_v_sd_fraction: 0.1
  marks:                          # points of the tyre marks of the run-out
  - {vehicle: A, wheel: FL, x_m: 0.5, y_m: 1.55, sd_m: 0.25}
  - {vehicle: B, wheel: RR, x_m: 4.96, y_m: 2.44, sd_m: 0.25}
  crush:
    A: {energy_J: 19900.0, sd_J: 4800.0}       # front crush
    B:
      crash3:                     # side crush profile, stiffness of a small car's side
        width_m: 1.2
        A_N_per_m: 30000.0
        B_N_per_m2: 250000.0
        depths_m: [0.124, 0.217, 0.31, 0.31, 0.217, 0.124]
      sd_fraction: 0.2
