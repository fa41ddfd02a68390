# A reading of JARI 1 for docs/compare.md: scenarios/jari1.yaml with B's front wheels
# rolling instead of locked; the data (rest poses, error model) are that file's, unchanged.
name: JARI 1 B rolling
description: >-
  Full-scale crash test: oblique impact between two small cars at an angle of
  46 deg (paper Section 4.1, Table 3, Appendix 2).
source: >-
  Gobbi, Mastinu & Previati, "The effect of mass properties on road accident
  reconstruction", Appendix 2 and Table 3 (data from the JARI report, ref. [10]).
  The text copy lost every minus sign; the signs below are inferred (see notes).
notes: >-
  SIGNS. The text copy lost every minus sign; tools/studies/sign_hypotheses.py tries
  every reading (+-x, +-y; yaw as printed, -yaw, 180-yaw, yaw+180), prunes
  them by geometry and physics and scores the survivors, without the
  published speeds (docs/sign_hypotheses.md has every hypothesis and its
  fate). At impact, O lies 0.42 m inside A's front, 0.2 m right of its centre
  line, and 0.47 m inside B's front: a front-to-front oblique impact whose
  axes cross at 45 deg (Section 4.1: 46 deg). Appendix 1 puts x normal to the contact
  surface, so the CGs lie on either side of x = 0. Readings that put O on a
  side of A or B also pass the geometry, but none reproduces the rest poses
  with a straight approach (cost >= 4.1 against 2.4). The printed impact yaws
  stand as printed (182 > 180 shows yaws measured in [0, 360)); the sign of
  B's y (0.07 m) and B's yaw 182 vs 178 make no difference the rest poses can
  see (classes 2, 3, 8, 9 of the report are that same crash, costs within
  the optimiser's scatter), so the printed values stand. At rest both yaws
  read 180 - theta (117, 118): the same convention for both cars. With
  either or both rest yaws as printed, the straight approach reaches only
  3.8 (63, 118), 4.2 (117, 62) or 5.8 (63, 62), against 2.4. FIT:
  best protocol cost (eq. 6) 0.33, straight approach (velocity within 5 deg
  of the axis, no yaw rate) 2.42; the wide protocol box reaches about 0 for
  several readings (11 parameters, 6 rest coordinates), so it only tests
  reachability. PARAMETERS: e is a single 0.15 in Appendix 2 and the paper
  identified 0.20, so e is searched in [0.10, 0.20]; lambda keeps the
  appendix range 0.35-0.45 although the paper reports an identified 0.57
  (outside it); K_A, K_B drop out (no crush data). REFERENCE: only V_A (13.9,
  Table 3) is measured; for B the paper gives its identified 13.4 m/s and a
  3 % error, which does not pin the measured value, so none is given.
vehicles:
  A:
    mass_kg: 981                # Appendix 2
    yaw_inertia_kgm2: 1485      # Appendix 2
    cg_to_front_axle_m: 1.03    # Appendix 2
    wheelbase_m: 2.5            # Appendix 2
    track_m: 1.35               # Appendix 2
    length_m: 3.95              # ASSUMED (not in the paper): a ~980 kg car on a 2.5 m wheelbase; the box estimate m(L^2+W^2)/12 (paper eq. 7) with 3.95 x 1.60 m gives 1485 kg m2, the printed inertia
    width_m: 1.60               # ASSUMED: see length_m; body centred on the wheelbase (no front_overhang_m)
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
    blocked_wheels: []          # THE READING COMPARED: B's wheels all rolling (jari1.yaml reads Appendix 2's "Both front" as B's front wheels locked too)
impact:
  point_m: [0, 0]               # O, origin of the paper's Fig. A1 frame (x normal to the contact surface)
  A:
    x_m: -1.05                  # printed 1.05: A's CG on the -x side, opposite B (Appendix 1)
    y_m: -0.84                  # printed 0.84: with -0.84 O lies straight ahead of A (8 deg off its axis, 0.42 m inside the front); +0.84 would leave O 0.54 m outside A's right side
    yaw_deg: 47                 # as printed: A heads towards O and B
  B:
    x_m: 1.28                   # as printed: on the +x side, O 1.28 m ahead of B (0.47 m inside its front)
    y_m: 0.07                   # as printed: the sign of 0.07 m changes nothing the rest poses can tell
    yaw_deg: 182                # as printed (>180: yaws in [0, 360)): B heads back towards O; axes cross at 45 deg
rest:
  A:
    x_m: -1.53                  # printed 1.53: A moves 3.6 m, mostly +y, inside the cone of the two pre-impact momenta
    y_m: 2.73                   # as printed
    yaw_deg: 117                # printed 63, read 180-63: A turns +70 deg, the sense the impulse gives it
  B:
    x_m: 0.7                    # as printed: B stops 0.6 m from its impact position
    y_m: 0.32                   # as printed
    yaw_deg: 118                # printed 62, read 180-62 like A's: B turns -64 deg, the sense the impulse gives it
admissible: {position_m: 1.0, yaw_deg: 17}   # Appendix 2
parameters:
  a_deg: [-30, 30]              # paper frame: x normal to the contact surface and A on the -x side give a = 0; +-30 deg covers the bisector of the two front faces (24.5 deg)
  e: [0.1, 0.2]                 # Appendix 2 prints a single 0.15; the paper identified 0.20: a narrow range around it
  lambda: [0.35, 0.45]          # Appendix 2 (the paper's identified 0.57 lies outside it)
  K_A: 0                        # no crush data: drops out
  K_B: 0
  f_A: [0.8, 0.9]               # Appendix 2
  f_B: [0.8, 0.9]
  V_A: [5, 35]                  # wide protocol, never the measured speed
  V_B: [5, 35]
  dir_A_deg: [17, 77]           # yaw at impact +-30
  dir_B_deg: [152, 212]
  omega_A: [-1.5, 1.5]          # rad/s
  omega_B: [-1.5, 1.5]
priors:                         # docs/posterior.md; what is known before looking at the rest poses
  notes: >-
    A staged crash test: both cars are driven (or towed) straight at a steady speed into the
    impact, so their yaw rates are near zero and their velocities point along their headings.
    Nothing here uses the measured speeds. Unlisted parameters are uniform on their bounds:
    the speeds (the question asked), the impact parameters (the appendix ranges) and the
    friction (f in the Appendix 2 range 0.8-0.9: the appendix gives a range, not a value).
  omega_A: {normal: [0, 0.1]}   # [rad/s] driven straight: no yaw rate; 0.1 rad/s (6 deg/s) covers a steering correction in the last metres
  omega_B: {normal: [0, 0.1]}
  dir_A_deg: {normal: [47, 3]}  # [deg] velocity along the heading at impact (47): the sideslip of a car driven straight is under 1 deg; 3 deg also covers reading the yaw off the test record
  dir_B_deg: {normal: [182, 3]}  # [deg] likewise, heading 182
uncertainty:                    # sd of the rest-pose errors of the likelihood
  position_sd_m: 0.5            # half the admissible 1 m: the paper's admissible errors are its allowance for measurement and for what the model leaves out (load transfer, crush, terrain); within them is about within 2 sd
  yaw_sd_deg: 8.5               # half the admissible 17 deg, the same reasoning
reference:
  V_A: 13.9                     # Table 3, measured (B: not given, see notes)
