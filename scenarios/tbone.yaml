name: T-bone
description: >-
  Synthetic side impact (T-bone): car A, braking with all four wheels locked, drives
  along +x into the left side of car B, which crosses along +y with its front wheels
  locked. A second geometry for the calibration study (docs/calibration.md): a
  perpendicular impact on the side of B, unlike the oblique front-to-front JARI 1.
source: >-
  Made for crashrecon (not a crash test). The rest poses are the simulated rest of one
  chosen case (V_A 13 m/s, V_B 8 m/s, dir_A 0, dir_B 90 deg, no yaw rates, e 0.15,
  lambda 0.3, f 0.8 on both), rounded to 1 cm and 1 deg; that case is under reference.
notes: >-
  GEOMETRY. O is the contact point at the origin. A heads +x (yaw 0); its front lies 2.0 m
  ahead of its CG (front axle 1.10 m, body centred on the 2.65 m wheelbase of a 4.45 m car),
  so with 0.2 m of crush at the moment of maximum engagement its CG sits 1.80 m behind O.
  B heads +y (yaw 90); its left side lies 0.825 m from its centre line, so its CG sits
  0.62 m beyond O along +x (0.2 m side crush); O is 0.35 m behind B's CG (the B-pillar
  region), so the impulse spins B. The contact surface is B's side, normal +x: a = 0,
  searched in +-15 deg. VEHICLES. A: a 1350 kg medium car, yaw inertia from the box
  estimate m (L^2 + W^2) / 12 (paper eq. 7): 1350 (4.45^2 + 1.75^2) / 12 = 2572, taken
  as 2200 (mass concentrated between the axles). B: a 1050 kg small car,
  1050 (3.90^2 + 1.65^2) / 12 = 1569, taken as 1500. BRAKES. A brakes hard before the
  impact and keeps its wheels locked; B's driver locks the front wheels (as in the JARI
  tests). With B free-rolling it would roll on for more than 30 s (rolling resistance
  alone), which no reconstructionist would model. No crush data: K_A, K_B drop out.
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
