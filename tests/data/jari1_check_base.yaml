# A frozen copy of scenarios/jari1.yaml (commit 493e90d, provisional signs) for tests/test_check.py,
# which plants errors by text replacement and must not break when the real file changes.
name: JARI 1
description: >-
  Full-scale crash test: oblique impact between two small cars at an angle of
  46 deg (paper Section 4.1, Table 3, Appendix 2).
source: >-
  Gobbi, Mastinu & Previati, "The effect of mass properties on road accident
  reconstruction", Appendix 2 and Table 3 (data from the JARI report, ref. [10]).
  The text copy lost every minus sign; the signs below are inferred (see notes).
notes: >-
  PROVISIONAL - being written.
vehicles:
  A:
    mass_kg: 981                # Appendix 2
    yaw_inertia_kgm2: 1485      # Appendix 2
    cg_to_front_axle_m: 1.03    # Appendix 2
    wheelbase_m: 2.5            # Appendix 2
    track_m: 1.35               # Appendix 2
    length_m: 3.95              # ASSUMED: small car; box estimate m(L^2+W^2)/12 (paper eq. 7) with 3.95 x 1.60 gives 1485 kg m2, the printed inertia
    width_m: 1.60               # ASSUMED: see length_m
    rolling_resistance: 0.01    # Appendix 2
    max_slip_angle_deg: 10      # Appendix 2
    steer_deg: [0, 0]           # Appendix 2 "dx/sx 0/0"
    blocked_wheels: [FL, FR]    # Appendix 2 "Both front"
  B:
    mass_kg: 974
    yaw_inertia_kgm2: 1475
    cg_to_front_axle_m: 1.03
    wheelbase_m: 2.5
    track_m: 1.35
    length_m: 3.95              # ASSUMED: as A; box estimate gives 1474 kg m2 (printed 1475)
    width_m: 1.60               # ASSUMED
    rolling_resistance: 0.01
    max_slip_angle_deg: 10
    steer_deg: [0, 0]
    blocked_wheels: [FL, FR]
impact:
  point_m: [0, 0]
  A: {x_m: -1.05, y_m: -0.84, yaw_deg: 47}
  B: {x_m: 1.28, y_m: 0.07, yaw_deg: 182}
rest:
  A: {x_m: -1.53, y_m: 2.73, yaw_deg: 63}
  B: {x_m: 0.7, y_m: 0.32, yaw_deg: 62}
admissible: {position_m: 1.0, yaw_deg: 17}
parameters:
  a_deg: [-25, 50]
  e: [0.1, 0.2]
  lambda: [0.35, 0.45]
  K_A: 0
  K_B: 0
  f_A: [0.8, 0.9]
  f_B: [0.8, 0.9]
  V_A: [5, 35]
  V_B: [5, 35]
  dir_A_deg: [17, 77]
  dir_B_deg: [152, 212]
  omega_A: [-1.5, 1.5]
  omega_B: [-1.5, 1.5]
reference:
  V_A: 13.9
