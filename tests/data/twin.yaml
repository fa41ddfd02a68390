# A synthetic two-car case for the test suite (not a real crash): A drives +x,
# B drives -y into A's front-right; O at the origin between A's front and B's
# left side.  Rest positions are placeholders that the twin tests overwrite
# with forward-model output.
name: twin
description: synthetic lateral impact for the tests
vehicles:
  A:
    mass_kg: 1200
    yaw_inertia_kgm2: 1900
    cg_to_front_axle_m: 1.1
    wheelbase_m: 2.6
    track_m: 1.45
    length_m: 4.2
    width_m: 1.7
    rolling_resistance: 0.01
    max_slip_angle_deg: 10
    steer_deg: [0, 0]
    blocked_wheels: [FL, FR]
  B:
    mass_kg: 1000
    yaw_inertia_kgm2: 1500
    cg_to_front_axle_m: 1.0
    wheelbase_m: 2.5
    track_m: 1.4
    length_m: 4.0
    width_m: 1.65
    rolling_resistance: 0.01
    max_slip_angle_deg: 10
    steer_deg: [0, 0]
    blocked_wheels: [RL, RR]
impact:
  point_m: [0, 0]
  A: {x_m: -1.8, y_m: 0.3, yaw_deg: 0}
  B: {x_m: 0.6, y_m: 0.8, yaw_deg: -90}
rest:
  A: {x_m: 3.0, y_m: -2.0, yaw_deg: -20}
  B: {x_m: 4.0, y_m: -3.0, yaw_deg: -60}
admissible: {position_m: 1.0, yaw_deg: 17}
parameters:
  a_deg: [-20, 20]
  e: [0.1, 0.3]
  lambda: [0.2, 0.6]
  K_A: 0
  K_B: 0
  f_A: [0.7, 0.9]
  f_B: [0.7, 0.9]
  V_A: [8, 16]
  V_B: [4, 10]
  dir_A_deg: [-10, 10]
  dir_B_deg: [-100, -80]
  omega_A: [-0.5, 0.5]
  omega_B: [-0.5, 0.5]
