name: JARI 4
description: >-
  Full-scale crash test: lateral impact at low speed; both cars rotate after
  the impact (paper Section 4.2, Table 3, Appendix 3).
source: >-
  Gobbi, Mastinu & Previati, Appendix 3 and Table 3 (data from the JARI report, ref. [10]).
notes: >-
  SIGNS. The text copy lost every minus sign; tools/studies/sign_hypotheses.py tries
  every reading (+-x, +-y; yaw as printed, -yaw, 180-yaw, yaw+180), prunes
  them by geometry and physics and scores the survivors, without the
  published speeds (docs/sign_hypotheses.md has every hypothesis and its
  fate). At impact the axes cross at 60 deg; O lies 0.08 m inside a side of A
  (0.96 m from its CG along the axis) and 0.41 m inside B's front: B's front
  strikes A's side (Section 4.2, lateral). Appendix 1 puts x normal to the
  contact surface, so the CGs lie on either side of x = 0 and A's side is
  that surface (A's axis is parallel to y). The geometry leaves A heading +y
  or -y, hit ahead of or behind its CG, and B coming from either end: 8
  classes. With the wide protocol box several of them reach a cost near 0
  (11 parameters against 6 rest coordinates), among them readings in which
  B glances off A's side and the cars end 30 m apart, with 20-30 deg between
  velocity and heading. With a straight approach (velocity within 5 deg of
  the axis, no yaw rate: a guided crash test) only this reading reproduces
  the rest poses: cost 0.001 in both boxes (eq. 6); the only other reading
  that does so is the same crash mirrored, with A's yaw 1 deg different
  (class 6 of the report, 7 changes). Readings with B glancing off A need
  2.5 or more. Both cars continue ~15 m the way A was heading. The reading
  changes 6 printed values; per car the yaw at impact and at rest are read
  the same way (A: -theta, B: 180 - theta). PARAMETERS: e is a single 0.2 in Appendix 3; as for JARI 1
  (printed 0.15, identified 0.20) it is searched in a narrow range, 0.15-0.25.
  Appendix 3 prints no E_theta_adm (the line is cut); 17 deg as for JARI 1 and
  5. K_A, K_B drop out (no crush data). REFERENCE: only V_A (13.8, Table 3) is
  measured; the paper gives B's identified speed only, so none is given.
vehicles:
  A:
    mass_kg: 1737               # Appendix 3
    yaw_inertia_kgm2: 3325      # Appendix 3
    cg_to_front_axle_m: 1.10    # Appendix 3
    wheelbase_m: 2.84           # Appendix 3
    track_m: 1.55               # Appendix 3
    length_m: 4.50              # ASSUMED (not in the paper): a ~1740 kg saloon on a 2.84 m wheelbase; the box estimate m(L^2+W^2)/12 (paper eq. 7) with 4.50 x 1.65 m gives 3325 kg m2, the printed inertia
    width_m: 1.65               # ASSUMED: see length_m; body centred on the wheelbase
    rolling_resistance: 0.01    # Appendix 3
    max_slip_angle_deg: 10      # Appendix 3
    steer_deg: [0, 0]           # Appendix 3 "dx/sx 0/0"
    blocked_wheels: [FL, FR]    # Appendix 3 "Both front"
  B:
    mass_kg: 1728
    yaw_inertia_kgm2: 3307
    cg_to_front_axle_m: 1.10
    wheelbase_m: 2.84
    track_m: 1.55
    length_m: 4.50              # ASSUMED as A: the box estimate gives 3308 kg m2 (printed 3307)
    width_m: 1.65
    rolling_resistance: 0.01
    max_slip_angle_deg: 10
    steer_deg: [0, 0]
    blocked_wheels: [FL, FR]
impact:
  point_m: [0, 0]               # O, origin of the paper's Fig. A1 frame (x normal to the contact surface)
  A:
    x_m: 0.74                   # as printed: A's CG on the +x side, B's on the -x side (Appendix 1); O lies 0.08 m inside A's left side
    y_m: 0.97                   # as printed: O 0.96 m behind A's CG (rear door)
    yaw_deg: 90.5               # printed 269.5, read -269.5 = 90.5: A heads +y, its left side to the contact surface x = 0
  B:
    x_m: -1.36                  # printed 1.36: B on the -x side, its front at O (0.41 m inside)
    y_m: -0.69                  # printed 0.69: O then lies 1.52 m straight ahead of B (4 deg off its axis); +0.69 would leave O 0.46 m outside B
    yaw_deg: 30.5               # printed 149.5, read 180-149.5: B heads into A's left side; axes cross at 60 deg
rest:
  A:
    x_m: 3.49                   # as printed
    y_m: 14.74                  # as printed: A carries on 14 m the way it was heading
    yaw_deg: -65                # printed 65, read -65 like A's yaw at impact: A turns by -155.5 deg
  B:
    x_m: 10.51                  # as printed
    y_m: 14.98                  # as printed: B is carried along with A
    yaw_deg: 39                 # printed 141, read 180-141 like B's yaw at impact: B turns +8.5 deg
admissible: {position_m: 1.0, yaw_deg: 17}   # E_t_adm printed; E_theta_adm cut from Appendix 3, 17 as for JARI 1 and 5
parameters:
  a_deg: [150, 210]             # paper frame: x normal to the contact surface (A's side), A on the +x side: n from A into B points -x, a = 180, +-30
  e: [0.15, 0.25]               # Appendix 3 prints a single 0.2: a narrow range around it (see notes)
  lambda: [0.8, 1.8]            # Appendix 3
  K_A: 0                        # no crush data: drops out
  K_B: 0
  f_A: [0.7, 0.9]               # Appendix 3
  f_B: [0.6, 0.8]
  V_A: [5, 35]                  # wide protocol, never the measured speed
  V_B: [5, 35]
  dir_A_deg: [60.5, 120.5]      # yaw at impact +-30
  dir_B_deg: [0.5, 60.5]
  omega_A: [-1.5, 1.5]          # rad/s
  omega_B: [-1.5, 1.5]
priors:                         # docs/posterior.md; what is known before looking at the rest poses
  notes: >-
    A staged crash test: both cars are driven (or towed) straight at a steady speed into the
    impact, so their yaw rates are near zero and their velocities point along their headings.
    Nothing here uses the measured speeds. Unlisted parameters are uniform on their bounds:
    the speeds (the question asked), the impact parameters (the appendix ranges) and the
    friction (f in the Appendix 3 ranges: the appendix gives a range, not a value).
  omega_A: {normal: [0, 0.1]}   # [rad/s] driven straight: no yaw rate; 0.1 rad/s (6 deg/s) covers a steering correction in the last metres
  omega_B: {normal: [0, 0.1]}
  dir_A_deg: {normal: [90.5, 3]}  # [deg] velocity along the heading at impact (90.5): the sideslip of a car driven straight is under 1 deg; 3 deg also covers reading the yaw off the test record
  dir_B_deg: {normal: [30.5, 3]}  # [deg] likewise, heading 30.5
uncertainty:                    # sd of the rest-pose errors of the likelihood
  position_sd_m: 0.5            # half the admissible 1 m: the paper's admissible errors are its allowance for measurement and for what the model leaves out (load transfer, crush, terrain); within them is about within 2 sd
  yaw_sd_deg: 8.5               # half the admissible 17 deg, the same reasoning
reference:
  V_A: 13.8                     # Table 3, measured (B: not given, see notes)
