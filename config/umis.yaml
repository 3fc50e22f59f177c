# UMIS 6-axis electric arm (Hydro-Quebec research institute): the robot description.
#
# The one source of truth for the robot. The model, the URDF, the plant and the boards read
# only this file. Units are SI (m, kg, rad, s, N*m); angles in radians (degrees in comments).
# Source: seed 001 (Zanaboni, ETS 2009); where each figure comes from: docs/umis-figures.md.
#   DH table: eq. (3.5) and table of section 2.4 (standard DH, not Craig's modified DH).
#   Links: annex VII / VIII. Limits: table 2.2. Drive train: annexes IV, X, XI.
# Every value not taken from the seed is listed under `assumptions` with its reason; the
# loader checks that every path listed there exists.

schema_version: 1
name: umis
description: UMIS 6-axis electric arm, Hydro-Quebec research institute (seed 001)

# Gravity as a vector in the base frame (z up). Newton-Euler uses -gravity as the base
# acceleration, eq. (5.8): [0, 0, 9.81].
gravity: [0.0, 0.0, -9.81]

# Standard DH, link transform i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), eq. (3.5), (3.10).
# The joint variable q_i is the DH angle theta_i (the seed's joint values are DH angles).
# Joint limits are mechanical angles (table 2.2); DH angle = mechanical angle + dh_offset.
joints:
  - name: joint_1
    dh: {alpha: 1.5707963267948966, a: 0.0, d: 0.454}
    limits:
      min: -1.361357          # -78 deg, mechanical
      max: 4.502949           # 258 deg, mechanical
      dh_offset: 0.0
      velocity: 0.698132      # rad/s: 800 rpm motor / ratio 120
      effort: 783.0           # N*m, max during manoeuvre (5 s), table XI.1
      effort_peak: 802.0      # N*m, repeated peak of the reducer, table XI.1
      effort_continuous: 531.0
    drive:
      ratio: 120.0
      reducer: SHG-40-120-2UH
      brake: true
      encoder_counts_per_rev: 131072
    friction:                 # eq. (5.17)-(5.22), output side
      coulomb_positive: 44.0  # N*m, T_sp
      coulomb_negative: 44.0  # N*m, T_sn
      viscous_positive: 31.513  # N*m*s/rad, T_vp
      viscous_negative: 31.513  # N*m*s/rad, T_vn
  - name: joint_2
    dh: {alpha: 0.0, a: 0.570, d: 0.0}
    limits:
      min: -0.488692          # -28 deg
      max: 2.583087           # 148 deg
      dh_offset: 0.0
      velocity: 0.523599      # 800 rpm / 160
      effort: 783.0
      effort_peak: 841.0
      effort_continuous: 531.0
    drive:
      ratio: 160.0
      reducer: SHG-40-160-2UH
      brake: true
      encoder_counts_per_rev: 131072
    friction:
      coulomb_positive: 56.0
      coulomb_negative: 56.0
      viscous_positive: 53.476
      viscous_negative: 53.476
  - name: joint_3
    dh: {alpha: 1.5707963267948966, a: 0.0, d: -0.0385}
    limits:
      min: -1.012291          # -58 deg
      max: 1.535890           # 88 deg
      dh_offset: 0.0
      velocity: 0.698132      # 800 rpm (table X.1) / 120
      effort: 424.0
      effort_peak: 459.0
      effort_continuous: 262.0
    drive:
      ratio: 120.0
      reducer: SHG-32-120-2UH
      brake: true
      encoder_counts_per_rev: 131072
      motor:                  # table X.1, winding 8
        max_torque: 8.26      # N*m at the motor
        max_speed: 83.78      # rad/s (800 rpm)
        torque_constant: 0.6159   # N*m/A
        resistance: 0.78      # ohm, line-neutral
        inductance: 0.00275   # H, line-neutral
        pole_pairs: 6
    friction:
      coulomb_positive: 27.2
      coulomb_negative: 27.2
      viscous_positive: 19.481
      viscous_negative: 19.481
  - name: joint_4
    dh: {alpha: 1.5707963267948966, a: 0.0, d: 0.6755}   # 0.4859 + 0.1896
    limits:
      min: -1.745329          # -100 deg
      max: 1.745329           # 100 deg
      dh_offset: 0.0
      velocity: 0.698132
      effort: 117.0
      effort_peak: 217.0
      effort_continuous: 63.0
    drive:
      ratio: 120.0
      reducer: SHG-25-120-2UH
      brake: false
      encoder_counts_per_rev: 131072
    friction:
      coulomb_positive: 19.2
      coulomb_negative: 19.2
      viscous_positive: 13.751
      viscous_negative: 13.751
  - name: joint_5
    dh: {alpha: 1.5707963267948966, a: 0.0, d: 0.0}
    limits:
      min: -1.553343          # -89 deg
      max: 1.553343           # 89 deg
      dh_offset: 1.5707963267948966   # +90 deg: the reference move (DH 150 deg) is at +60 deg
      velocity: 0.523599
      effort: 119.0
      effort_peak: 120.0
      effort_continuous: 65.0
    drive:
      ratio: 160.0
      reducer: SHG-20-160-2UH
      brake: false
      encoder_counts_per_rev: 131072
    friction:
      coulomb_positive: 16.533
      coulomb_negative: 16.533
      viscous_positive: 15.788
      viscous_negative: 15.788
  - name: joint_6
    dh: {alpha: 0.0, a: 0.0, d: 0.1611}   # d_6 to the flange
    limits:
      min: -1.326450          # -76 deg
      max: 4.468043           # 256 deg
      dh_offset: 0.0
      velocity: 0.523599
      effort: 80.0
      effort_peak: 123.0
      effort_continuous: 6.0  # as printed in table XI.1
    drive:
      ratio: 160.0
      reducer: SHD-25-160-2SH
      brake: false
      encoder_counts_per_rev: 131072
    friction:
      coulomb_positive: 25.067
      coulomb_negative: 25.067
      viscous_positive: 23.937
      viscous_negative: 23.937

# Link i is rigidly attached to DH frame i (the seed writes "frame i+1"). Centre of mass and
# inertia about the centre of mass are expressed in that frame. Annex VII.
# Inertia rows: [xx xy xz; xy yy yz; xz yz zz], kg*m^2.
links:
  - name: link_1
    mass: 21.285
    center_of_mass: [0.0001, -0.0300, -0.0165]
    inertia: [[0.2350, -0.0004, -0.0003], [-0.0004, 0.1650, 0.0320], [-0.0003, 0.0320, 0.1660]]
  - name: link_2
    mass: 17.096
    center_of_mass: [-0.1390, 0.0004, 0.0821]
    inertia: [[0.0930, -0.0004, -0.0920], [-0.0004, 0.7810, 0.0002], [-0.0920, 0.0002, 0.7480]]
  - name: link_3
    mass: 8.629
    center_of_mass: [-0.0006, -0.0054, 0.3048]
    inertia: [[0.2790, 0.0001, 0.0002], [0.0001, 0.2840, 0.0100], [0.0002, 0.0100, 0.0190]]
  - name: link_4
    mass: 4.642
    center_of_mass: [0.0, -0.0423, -0.0336]
    inertia: [[0.0161, 0.0060, 0.0], [0.0060, 0.0229, 0.0012], [0.0, 0.0012, 0.0220]]
  - name: link_5
    mass: 2.662
    center_of_mass: [0.0001, 0.0141, 0.1046]
    inertia: [[0.0130, 0.0, 0.0], [0.0, 0.0110, -0.0030], [0.0, -0.0030, 0.0050]]
  - name: link_6
    mass: 5.049
    center_of_mass: [-0.0004, -0.0034, -0.1623]
    inertia: [[0.0280, 0.0001, -0.0003], [0.0001, 0.0270, -0.0020], [-0.0003, -0.0020, 0.0090]]

# Tool point relative to the flange (DH frame 6): the kinematic examples of the seed use
# d_6 = 0.1611 + 0.11518 m (section 3.4); the dynamics use the flange.
tool:
  name: tool
  xyz: [0.0, 0.0, 0.11518]
  rpy: [0.0, 0.0, 0.0]

# Payload limits at the tool, section 2.2: 14 kg continuous, 29 kg for at most 5 s.
payload:
  max_continuous: 14.0
  max_peak: 29.0

# Thresholds of the singularity tests of section 4.4: |det J11| (m^3, eq. 4.34) at the
# wrist centre and |det J22| = |z4 . (z5 x z6)| (eq. 4.21, 4.23; sin(theta_5) on UMIS).
singularity:
  arm_det_min: 1.0e-3
  wrist_det_min: 1.0e-2

# The control PC (001 §7, §8, §9.3): 400 Hz loop, the seed's gains and supervision limits.
control:
  rate: 400.0                      # Hz, INTime real-time loop (§8)
  hand_tuned:                      # the default gains, used in simulation and on the robot
    kp: [1100.0, 1050.0, 1050.0, 1100.0, 1050.0, 1050.0]    # 1/s^2, (9.6)
    kv: [25.0, 25.0, 25.0, 25.0, 25.0, 25.0]                # 1/s, (9.7)
  response_time: 0.2               # s, method 2 (7.17): Kp 559.32, Kv 47.30 (9.3)-(9.5)
  natural_frequency: 23.65         # rad/s, method 1 (7.10): same double pole as Tr = 0.2 s
  pid_response_time: 0.2           # s, triple pole of the PID variants (7.19)-(7.20)
  integral_limit: 50.0             # rad/s^2, largest integral contribution (anti-windup)
  max_data_age: 0.0075             # s, board data older than 3 periods stops a move
  tolerances:                      # a move succeeds only within these (else: aborted: tolerance)
    path: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]    # rad, |q_d - q| while the move runs
    goal: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]    # rad, |q_end - q| met within goal_time of the end
    goal_time: 0.5                          # s
    tool: 0.05                              # m, |p(q) - p(q_d)| of the tool point during the move
    hold: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]   # rad, a hold drifting further is reported

# Named joint configurations (DH angles, rad).
poses:
  reference_start: [2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645]   # (3.91), table 10.1

# Named moves. A move starts from the arm's current configuration; `start` is where `umis up`
# puts the plant before it (the seed's initial conditions, 9.1). Times: s from the start.
moves:
  reference:                       # table 8.1: 20 cm along -X in 4 s, orientation kept
    type: cartesian
    start: reference_start
    translations: [[-0.2, 0.0, 0.0]]
    times: [4.0]
  reference_bounded_deviation:     # the same line from Taylor's knots, epsilon 0.1 mm (§8.2.2)
    type: cartesian
    start: reference_start
    translations: [[-0.2, 0.0, 0.0]]
    times: [4.0]
    method: bounded_deviation
    tolerance: 1.0e-4
  reference_joint:                 # joint space to the end of the reference move (table 10.1)
    type: joint
    start: reference_start
    positions: [[3.0355, 1.6388, -0.6859, -0.1032, 2.4934, 1.6193]]
    times: [4.0]
  wrist_wave:                      # via points: wrist out and back, continuous velocity/acceleration
    type: joint
    start: reference_start
    positions: [[2.9677, 2.0966, -1.0120, 0.2, 2.3, 2.2], [2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645]]
    times: [2.0, 4.0]

assumptions:
  joints.*.drive.encoder_counts_per_rev: >-
    The seed names Netzer absolute hollow-shaft encoders read over BiSS but gives no
    resolution; 17 bits (131072 counts/rev, 4.8e-5 rad) is assumed, on the joint output.
  joints.*.limits.velocity: >-
    Only axis 3's motor speed is given (800 rpm, table X.1); every motor is assumed to reach
    800 rpm, so the output limit is 800 rpm * 2*pi/60 / ratio.
  joints.*.friction.coulomb_positive: >-
    Not identified in the seed. Annex IV gives the maximum starting torque at the reducer
    input (N*cm: 110, 105, 68, 48, 31, 47); typical values are 1/2 to 1/3 of it. We take 1/3
    (running friction is below starting friction) times the ratio: output-side Coulomb torque.
  joints.*.friction.coulomb_negative: >-
    Same as coulomb_positive: no direction dependence is known for these units.
  joints.*.friction.viscous_positive: >-
    The seed never identified viscous friction (section 10.2). Assumed such that the viscous
    torque at the velocity limit is half the Coulomb torque: 0.5 * coulomb / velocity.
  joints.*.friction.viscous_negative: >-
    Same as viscous_positive.
  joints.joint_5.limits.dh_offset: >-
    Table 2.2 is in mechanical zero convention: the reference move has theta_5 = 150 deg
    (DH), outside -89..89. A +90 deg offset on axis 5 puts it at +60 deg. Other axes: 0,
    which keeps every reference pose of the seed (3.91, table 10.1) inside the limits.
  tool.rpy: >-
    The seed gives only the tool offset along z_6 (0.11518 m); no rotation is assumed.
  control.pid_response_time: >-
    The seed documents the PID variant (7.18) but gives no gains; the same 0.2 s as (9.3).
    The independent PID baseline (10.4.3) uses it too, scaled by each axis's inertia M_ii
    at the start of the run (the seed gives no baseline gains either).
  control.integral_limit: >-
    Not in the seed (it rejects the PID variant for wind-up, 7.4); a clamp we chose.
  control.max_data_age: >-
    Not in the seed; three controller periods.
  control.tolerances: >-
    Not in the seed (its tables 10.1-10.4 report errors up to 0.04 rad and 8 mm on the real
    arm). A move that exceeds them ends "aborted: tolerance", as joint_trajectory_controller's
    path and goal tolerances do. They are wide (0.2 rad, 5 cm) because the emulated wrist's
    assumed Coulomb friction leaves the independent PID baseline 0.15 rad off on joint 6
    today; tighten them once the friction is calibrated. The hold tolerance (0.05 rad)
    reports a hold that drifts (an unmodelled payload sagging).
  singularity: >-
    The seed detects singularities (4.33, 4.34) without giving a threshold; these margins
    are ours (det J11 of UMIS is about 0.2 m^3 in its work space; det J22 = sin(theta_5)).
