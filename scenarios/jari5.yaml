name: JARI 5
description: >-
  Full-scale crash test: lateral impact at high speed; both cars rotate and
  come to rest far from O (paper Section 4.3, Table 3, Appendix 4).
source: >-
  Gobbi, Mastinu & Previati, Appendix 4 and Table 3 (data from the JARI report, ref. [10]).
notes: >-
  PROVISIONAL - being written.
vehicles:
  A:
    mass_kg: 977
    yaw_inertia_kgm2: 1460
    cg_to_front_axle_m: 0.99
    wheelbase_m: 2.5
    track_m: 1.35
    length_m: 3.92              # ASSUMED (not in the paper): a ~980 kg car on a 2.5 m wheelbase; the box estimate m(L^2+W^2)/12 (paper eq. 7) with 3.92 x 1.60 m gives 1460 kg m2, the printed inertia
    width_m: 1.60               # ASSUMED: see length_m
    front_overhang_m: 0.90      # ASSUMED: the printed impact pose puts O 1.86 m ahead of A's CG on its centre line, 0.87 m ahead of the front axle; 0.90 m is a usual front overhang for such a car (centred, 0.71 m, would leave O 0.16 m in front of the bumper)
    rolling_resistance: 0.01
    max_slip_angle_deg: 10
    steer_deg: [0, 0]
    blocked_wheels: [FL]        # Appendix 4 "Left front"
  B:
    mass_kg: 976
    yaw_inertia_kgm2: 1464
    cg_to_front_axle_m: 1.00
    wheelbase_m: 2.5
    track_m: 1.35
    length_m: 3.93              # ASSUMED as A: the box estimate gives 1464 kg m2, the printed inertia
    width_m: 1.60               # ASSUMED; body centred on the wheelbase
    rolling_resistance: 0.01
    max_slip_angle_deg: 10
    steer_deg: [0, 0]
    blocked_wheels: [RL, RR]    # Appendix 4 "Both rear"
impact:
  point_m: [0, 0]
  A: {x_m: -1.713, y_m: -0.730, yaw_deg: 24}
  B: {x_m: 0.322, y_m: 1.586, yaw_deg: 269}
rest:
  A: {x_m: 6.22, y_m: 20.3, yaw_deg: 74}
  B: {x_m: 22.83, y_m: 7.35, yaw_deg: 101}
admissible: {position_m: 1.0, yaw_deg: 17}
parameters:
  a_deg: [-30, 25]
  e: [0.05, 0.1]
  lambda: [0.6, 0.9]
  K_A: 0
  K_B: 0
  f_A: [0.7, 1.0]
  f_B: [0.7, 1.0]
  V_A: [5, 35]
  V_B: [5, 35]
  dir_A_deg: [-6, 54]
  dir_B_deg: [239, 299]
  omega_A: [-1.5, 1.5]
  omega_B: [-1.5, 1.5]
reference:
  V_A: 23.1
