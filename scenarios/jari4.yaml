name: JARI 4
description: >-
  Full-scale crash test: lateral impact at low speed; both cars rotate after
  the impact (paper Section 4.2, Table 3, Appendix 3).
source: >-
  Gobbi, Mastinu & Previati, Appendix 3 and Table 3 (data from the JARI report, ref. [10]).
notes: >-
  PROVISIONAL - being written.
vehicles:
  A:
    mass_kg: 1737
    yaw_inertia_kgm2: 3325
    cg_to_front_axle_m: 1.10
    wheelbase_m: 2.84
    track_m: 1.55
    length_m: 4.50              # ASSUMED: mid-size saloon; box estimate with 4.50 x 1.65 gives 3325 kg m2
    width_m: 1.65
    rolling_resistance: 0.01
    max_slip_angle_deg: 10
    steer_deg: [0, 0]
    blocked_wheels: [FL, FR]
  B:
    mass_kg: 1728
    yaw_inertia_kgm2: 3307
    cg_to_front_axle_m: 1.10
    wheelbase_m: 2.84
    track_m: 1.55
    length_m: 4.50
    width_m: 1.65
    rolling_resistance: 0.01
    max_slip_angle_deg: 10
    steer_deg: [0, 0]
    blocked_wheels: [FL, FR]
impact:
  point_m: [0, 0]
  A: {x_m: -0.74, y_m: 0.97, yaw_deg: 269.5}
  B: {x_m: 1.36, y_m: -0.69, yaw_deg: 149.5}
rest:
  A: {x_m: -3.49, y_m: -14.74, yaw_deg: 65}
  B: {x_m: -10.51, y_m: -14.98, yaw_deg: 141}
admissible: {position_m: 1.0, yaw_deg: 17}
parameters:
  a_deg: [-30, 25]
  e: 0.2
  lambda: [0.8, 1.8]
  K_A: 0
  K_B: 0
  f_A: [0.7, 0.9]
  f_B: [0.6, 0.8]
  V_A: [5, 35]
  V_B: [5, 35]
  dir_A_deg: [239.5, 299.5]
  dir_B_deg: [119.5, 179.5]
  omega_A: [-1.5, 1.5]
  omega_B: [-1.5, 1.5]
reference:
  V_A: 13.8
