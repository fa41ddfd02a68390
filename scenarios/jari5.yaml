name: JARI 5
description: >-
  Full-scale crash test: lateral impact at high speed; both cars rotate and
  come to rest far from O (paper Section 4.3, Table 3, Appendix 4).
source: >-
  Gobbi, Mastinu & Previati, Appendix 4 and Table 3 (data from the JARI report, ref. [10]).
notes: >-
  NOT RECONSTRUCTED. The text copy lost every minus sign;
  tools/studies/sign_hypotheses.py tries every reading (+-x, +-y; yaw as printed,
  -yaw, 180-yaw, yaw+180), prunes them by geometry and physics and scores the
  survivors, without the published speeds (docs/sign_hypotheses.md has every
  hypothesis and its fate). The geometry is clear at impact: O lies on A's
  centre line 1.86 m ahead of its CG (A's front) and 0.12-0.14 m inside B's
  front, 0.29-0.35 m from its centre line (B's front corner); the axes cross
  at 65 deg
  (Section 4.3, lateral); Appendix 1 puts the CGs on either side of x = 0,
  which fixes A at (-1.713, -0.730) heading 24 deg (or its rotated image).
  B's heading (+y or -y, 89 or 91 deg) and all rest readings are left open by
  the geometry, and NO reading reproduces the rest poses: the best protocol
  cost (eq. 6) after the script's deeper search is about 10-11, with a
  straight approach about 17-19, against 0.001 for JARI 4 and 0.33 for
  JARI 1. A separate, longer search (16384 samples, 4 x 600 Nelder-Mead
  evaluations) of the reading with B heading -y (269 as printed) and rest
  A (6.22, 20.3, 74), B (22.83, -7.35, -101) reached 7.1, still far from
  reconstructed. The poses below are the script's choice by its rule (the
  least bad reachable cost, then the straight approach, then the fewest
  changes); they are the least bad reading found, not a reconstruction,
  and the signs of B and of the rest poses should be treated as unknown.
  PARAMETERS: Appendix 4 ranges for e, lambda and f; K_A, K_B drop out (no
  crush data). REFERENCE: only V_A (23.1, Table 3) is measured.
vehicles:
  A:
    mass_kg: 977                # Appendix 4
    yaw_inertia_kgm2: 1460      # Appendix 4
    cg_to_front_axle_m: 0.99    # Appendix 4
    wheelbase_m: 2.5            # Appendix 4
    track_m: 1.35               # Appendix 4
    length_m: 3.92              # ASSUMED (not in the paper): a ~980 kg car on a 2.5 m wheelbase; the box estimate m(L^2+W^2)/12 (paper eq. 7) with 3.92 x 1.60 m gives 1460 kg m2, the printed inertia
    width_m: 1.60               # ASSUMED: see length_m
    front_overhang_m: 0.90      # ASSUMED: the printed impact pose puts O 1.86 m ahead of A's CG on its centre line, 0.87 m ahead of the front axle; 0.90 m is a usual front overhang for such a car (centred, 0.71 m, would leave O 0.16 m in front of the bumper)
    rolling_resistance: 0.01    # Appendix 4
    max_slip_angle_deg: 10      # Appendix 4
    steer_deg: [0, 0]           # Appendix 4 "dx/sx 0/0"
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
  point_m: [0, 0]               # O, origin of the paper's Fig. A1 frame (x normal to the contact surface)
  A:
    x_m: -1.713                 # printed 1.713: A's CG on the -x side, B's on the +x side (Appendix 1)
    y_m: -0.730                 # printed 0.730: O then lies 1.86 m straight ahead of A, on its centre line (A's front)
    yaw_deg: 24                 # as printed: A heads into O
  B:
    x_m: 0.322                  # as printed: O 0.35 m left of B's centre line
    y_m: -1.586                 # printed 1.586: O 1.58 m ahead of B, 0.13 m inside its front (front-left corner)
    yaw_deg: 89                 # printed 269, read 269+180 (axis taken front to rear): B heads +y into O; axes cross at 65 deg
rest:
  A:
    x_m: 6.22                   # as printed
    y_m: 20.3                   # as printed
    yaw_deg: 106                # printed 74, read 180-74
  B:
    x_m: 22.83                  # as printed
    y_m: 7.35                   # as printed
    yaw_deg: -101               # printed 101, read -101
admissible: {position_m: 1.0, yaw_deg: 17}   # E_t_adm printed (1 m); E_theta_adm as for JARI 1 (the line is cut in Appendix 4)
parameters:
  a_deg: [-30, 30]              # paper frame: x normal to the contact surface, A on the -x side: a = 0; +-30 covers the normal of A's front (24 deg)
  e: [0.05, 0.1]                # Appendix 4
  lambda: [0.6, 0.9]            # Appendix 4
  K_A: 0                        # no crush data: drops out
  K_B: 0
  f_A: [0.7, 1.0]               # Appendix 4
  f_B: [0.7, 1.0]
  V_A: [5, 35]                  # wide protocol, never the measured speed
  V_B: [5, 35]
  dir_A_deg: [-6, 54]           # yaw at impact +-30
  dir_B_deg: [59, 119]
  omega_A: [-1.5, 1.5]          # rad/s
  omega_B: [-1.5, 1.5]
priors:                         # docs/posterior.md; what is known before looking at the rest poses
  notes: >-
    A staged crash test: both cars are driven (or towed) straight at a steady speed into the
    impact, so their yaw rates are near zero and their velocities point along their headings.
    Nothing here uses the measured speeds. Unlisted parameters are uniform on their bounds:
    the speeds (the question asked), the impact parameters (the appendix ranges) and the
    friction (f in the Appendix 4 range 0.7-1.0: the appendix gives a range, not a value).
  omega_A: {normal: [0, 0.1]}   # [rad/s] driven straight: no yaw rate; 0.1 rad/s (6 deg/s) covers a steering correction in the last metres
  omega_B: {normal: [0, 0.1]}
  dir_A_deg: {normal: [24, 3]}  # [deg] velocity along the heading at impact (24): the sideslip of a car driven straight is under 1 deg; 3 deg also covers reading the yaw off the test record
  dir_B_deg: {normal: [89, 3]}  # [deg] likewise, heading 89
uncertainty:                    # sd of the rest-pose errors of the likelihood
  position_sd_m: 0.5            # half the admissible 1 m: the paper's admissible errors are its allowance for measurement and for what the model leaves out (load transfer, crush, terrain); within them is about within 2 sd
  yaw_sd_deg: 8.5               # half the admissible 17 deg, the same reasoning
reference:
  V_A: 23.1                     # Table 3, measured
