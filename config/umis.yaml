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
      coulomb_positive: 44.0  # N*m, T_sp: annex IV 110 N*cm / 3 x 120 (assumptions)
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
      coulomb_positive: 1.26  # 2% of the 63 N*m continuous rating (assumptions)
      coulomb_negative: 1.26
      viscous_positive: 0.902
      viscous_negative: 0.902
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
      coulomb_positive: 1.30  # 2% of 65 N*m
      coulomb_negative: 1.30
      viscous_positive: 1.241
      viscous_negative: 1.241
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
      coulomb_positive: 0.12  # 2% of 6 N*m (as printed)
      coulomb_negative: 0.12
      viscous_positive: 0.115
      viscous_negative: 0.115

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

# The emulated robot's imperfections (umis_sim.fidelity): named profiles of options of the
# plant, the boards and the controller. Each value's source is under assumptions:.
fidelity:
  as_the_robot:                    # the real UMIS of the seed's chapter 10, as far as we know it
    friction_factor: [2.0, 2.0, 2.0, 1.0, 1.0, 1.0]   # the arm's friction over the controller's estimate, per axis
    model_error_percent: 10.0      # the controller's masses and inertias off the arm's (+-%)
    model_error_seed: 1
    board_phase_seed: 1            # the two control boards' phases against the frame, drawn
    torque_constant_error_percent: 10.0   # each drive's torque constant off nominal (+-%)
    torque_constant_seed: 1
    current_loop_bandwidth: 1000.0 # Hz, the drives' current loop
    pid_position_gain: 5.9         # 1/s, the PID baseline as a drive's cascade: position P loop
    pid_response_time: 0.1         # s, ... over a velocity PI loop of this response time (assumptions)

assumptions:
  joints.*.drive.encoder_counts_per_rev: >-
    The seed names Netzer absolute hollow-shaft encoders read over BiSS but gives no
    resolution; 17 bits (131072 counts/rev, 4.8e-5 rad) is assumed, on the joint output.
  joints.*.limits.velocity: >-
    Only axis 3's motor speed is given (800 rpm, table X.1); every motor is assumed to reach
    800 rpm, so the output limit is 800 rpm * 2*pi/60 / ratio.
  joints.*.friction.coulomb_positive: >-
    Not identified in the seed (section 10.2: no test bench, Coulomb compensation only, from
    the catalogue). These are the controller's estimate of the arm's running friction, output
    side, and the plant's friction by default (the `as_the_robot` profile puts the arm's own
    friction at the catalogue's maximum: fidelity.profiles). Axes 1-3: annex IV's maximum
    starting torque at the input of the 2UH units (N*cm: 110, 105, 68) over 3 (the catalogue:
    typical values are 1/2 to 1/3 of the maximum; the running friction is below the
    starting one) times the ratio: 44, 56, 27.2 N*m, 8-10% of the continuous ratings of
    table XI.1 (531, 531, 262 N*m). Axes 4-6: the same rule (48, 31, 47 N*cm: 19.2, 16.5,
    25.1 N*m) is physically impossible there: 30%, 25% and 418% of the continuous ratings
    (63, 65, 6 N*m), and the seed's own robot rules it out: with the computed-torque law the
    wrist resists a torque error with M_ii * Kp = 64, 72, 9.5 N*m/rad only (M_ii at the start
    of the reference move: 0.059, 0.068, 0.0091 kg*m^2; Kp of (9.6)), so the robot's wrist
    errors (table 10.3: 0.0245, 0.0079, 0.0172 rad) bound the friction it did not compensate
    to 1.6, 0.6, 0.16 N*m, 1-3% of the continuous ratings; with 25 N*m the emulated wrist
    stuck (0.073 rad steady error on axis 6, half its move). So the wrist's running friction
    is taken as 2% of each axis's continuous rating: 1.26, 1.30, 0.12 N*m. This value is
    chosen with table 10.3 of the robot in view (the profile is compared with it); the
    catalogue's starting torques of the wrist units (a no-load breakaway at the input) are
    not a running friction at the output of these axes.
  joints.*.friction.coulomb_negative: >-
    Same as coulomb_positive: (5.20)-(5.22) allow T_sn != T_sp, but nothing in the seed or
    the catalogue gives a direction dependence for these units, so it is symmetric. No
    Stribeck term: the seed's model (5.17)-(5.22) has none (the plant's friction motor holds
    a joint at rest up to the Coulomb torque: static friction = Coulomb friction).
  joints.*.friction.viscous_positive: >-
    The seed never identified viscous friction (section 10.2) and thinks it the main cause of
    its tracking error (discussion of tables 10.3-10.4). Assumed such that the viscous
    torque at the velocity limit is half the Coulomb torque: 0.5 * coulomb / velocity
    (axes 1-3: 31.5, 53.5, 19.5 N*m*s/rad; wrist 0.90, 1.24, 0.115). The computed-torque
    law of the seed does not compensate it (Coulomb only).
  joints.*.friction.viscous_negative: >-
    Same as viscous_positive.
  fidelity.as_the_robot.friction_factor: >-
    Per axis. Axes 1-3: the controller compensates the description's Coulomb friction (annex
    IV's maximum starting torque / 3: the catalogue's typical figure); the arm's own friction
    is not known (section 10.2) and the catalogue puts a unit anywhere between its typical
    figure (1/2 to 1/3 of the maximum) and the maximum. A factor 2 puts the arm at 2/3 of the
    catalogue's maximum, inside that spread, so that the controller compensates half of it
    (factors 2, 2.5 and 3 were tried against table 10.3: 3 puts the computed-torque errors
    of axes 1-3 at 1.7-2x the robot's, 2 at 0.7-1.2x). Wrist (axes 4-6): 1. Their
    description value is not a catalogue figure but already the robot's own bound on the
    friction its controller left uncompensated (joints.*.friction.coulomb_positive: 2% of
    the continuous rating); doubling it again made the computed-torque wrist errors 2.5x
    (axis 4) and 4.9x (axis 6) the robot's: axes 4 and 6 move together against the small
    M-weighted stiffness of the wrist (theta_5 = 150 deg DH), and the robot's errors on them
    have the same opposite signs (table 10.1: +0.0127, -0.0043). The robot's steady-state
    errors (table 10.1) all lag the move, as an under-compensated friction makes them (held
    out: not used to choose it).
  fidelity.as_the_robot.model_error_percent: >-
    The seed's own simulation perturbs the masses and inertias by a random percentage
    (section 9.2; its demo here: 10%); its recommendations say the CATIA model leaves out the
    arm's cabling. 10% applied to the controller's model (the arm keeps the description's),
    seed 1.
  fidelity.as_the_robot.board_phase_seed: >-
    Section 8 and the recommendations: the two control boards sample and drive
    independently, not synchronised; which axes each serves is not said: 1-3 and 4-6 are
    assumed. Each board's phase is drawn in 0..4 servo periods (seed 1).
  fidelity.as_the_robot.torque_constant_error_percent: >-
    The drives regulate the phase current (section 8.4); the torque is the motor's torque
    constant times it, and the seed gives Kt for axis 3 only (table X.1, 0.6159 N*m/A),
    without a tolerance: +-10% is the usual catalogue tolerance of a motor's torque constant
    (assumed), drawn per axis (seed 1).
  fidelity.as_the_robot.current_loop_bandwidth: >-
    The ELMO Piccolo's current loop is not described in the seed. Its electrical time
    constant (axis 3: L/R = 2.75 mH / 0.78 ohm = 3.5 ms) is closed by the drive's PI loop;
    1 kHz is assumed (a current loop must be well above the 400 Hz control loop).
  fidelity.as_the_robot.pid_position_gain: >-
    The seed gives no gains and no structure for its independent PID baseline (section
    10.4.3: "un controle de type PID axial"), but its figures show the structure: on every
    axis the maximum PID error of table 10.3 is 0.15-0.18 s times that axis's peak speed
    on the reference move (peak speeds 0.033, 0.215, 0.153, 0.082, 0.069, 0.078 rad/s; e/v
    = 0.181, 0.176, 0.177, 0.164, 0.147, 0.155 s), although the axes' inertias differ 800x
    (M_ii 0.009 to 7 kg*m^2) and their friction 400x; and the error "stays constant for
    three quarters of the move" (10.4.3). A plant effect would scale with each axis's
    inertia or friction; a uniform lag proportional to speed is the following error of a
    drive's axis loop: a position P loop over a velocity PI loop without velocity
    feed-forward, whose following error is v / K_pos and whose velocity integrator takes
    the friction (which is why the robot's PID tracks axis 1 better than its computed torque
    does, 0.0060 against 0.0172 rad). K_pos = 1 / 0.17 s = 5.9 1/s: the median of the six
    e/v, so this one value is fitted on the six PID figures of table 10.3 (it reaches them
    with one number instead of six; the tool figures of table 10.4 are not used).
  fidelity.as_the_robot.pid_response_time: >-
    With the cascade: the velocity PI loop's response time (a critically damped double pole,
    gains 2a, a^2 with a = 4.73 / Tr, scaled by M_ii). The seed's boards servo the motors at
    2 kHz but the baseline runs in the 400 Hz loop here; 0.1 s was chosen: 0.05 s is
    unstable on the wrist at 400 Hz with the ten-period velocity filter, 0.3 s lets friction
    through (the PID's axis-1 and wrist errors 3-7x the robot's).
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
    path and goal tolerances do. They are wide (0.2 rad, 5 cm): several times the robot's
    errors, so that the `as_the_robot` profile's runs (errors of the robot's order) and
    robustness studies succeed. The hold tolerance (0.05 rad)
    reports a hold that drifts (an unmodelled payload sagging).
  singularity: >-
    The seed detects singularities (4.33, 4.34) without giving a threshold; these margins
    are ours (det J11 of UMIS is about 0.2 m^3 in its work space; det J22 = sin(theta_5)).
