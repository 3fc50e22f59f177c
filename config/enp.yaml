# ENP 6R arm with a planar parallelogram at the shoulder (LCP laboratory, ENP Algiers): the
# robot description.
#
# Source: seed 000 (Chakir, ENP 2002), see docs/enp-figures.md. Units are SI
# (m, kg, rad, s, N*m); angles in radians (degrees in comments).
#   Structure: section 1.3, 2.2.3, fig. 2.3-2.7. DH table: combined table of section 2.2.3,
#   modified DH (2.5), with its misprint a_{c-1} = L4 read as L2. Bodies: section 4.5.
# The seed gives only L2 = L4 = 0.4 m (section 2.3.2) and six 0.6 kg gearmotors; every other
# value is listed under `assumptions` with its reason (docs/enp-figures.md section 6).
#
# Joints are the actuated joints q = (theta_1, theta_2, theta_3, theta_4, theta_5, theta_6):
# motor 3 at the base turns the crank, so theta_3 is the forearm's absolute angle. The DH
# table is the serial-equivalent chain 0-1-2-c-4-5-6, whose variables are
# q_s = (theta_1, theta_2, alpha, theta_4, theta_5, theta_6) = G q with alpha = theta_3 - theta_2
# the passive elbow angle; joints[i].dh is row i of that chain, joints[i].limits, drive and
# friction belong to actuated joint i. tau = G^T tau_s.

schema_version: 1
name: enp
description: ENP 6R arm with a parallelogram shoulder loop and a spherical wrist (seed 000)

gravity: [0.0, 0.0, -9.81]

kinematics:
  convention: modified_dh          # ^{i-1}T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i) (2.5)
  kind: parallelogram_shoulder     # closed forms (2.13)-(2.29), (3.25)-(3.30)
  coupling:                        # q_s = G q: row 3 is alpha = theta_3 - theta_2
    - [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, -1.0, 1.0, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    - [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
  serial_joints:
    - {name: theta_1}
    - {name: theta_2}
    - {name: alpha, min: -1.0471975511965976, max: 1.0471975511965976}   # |alpha| < theta_m = 60 deg (3.3.1)
    - {name: theta_4}
    - {name: theta_5}
    - {name: theta_6}

joints:
  - name: joint_1
    dh: {alpha: 0.0, a: 0.0, d: 0.0}
    limits: &arm_limits
      min: -2.9670597283903604      # -170 deg ("nearly 360 deg", 1.3)
      max: 2.9670597283903604       # 170 deg
      dh_offset: 0.0
      velocity: 1.26                # rad/s: 5993 rpm / 500
      effort: 44.0                  # N*m: peak motor torque * N * efficiency
      effort_peak: 44.0
      effort_continuous: 6.6
    drive: &arm_drive
      ratio: 500.0
      reducer: Pittman GM9000 gearhead with a self-locking helical stage
      brake: true                   # self-locking: the joint holds unless its motor drives it
      encoder_counts_per_rev: 1000000   # 2000 counts per motor revolution * 500
    friction: &arm_friction
      coulomb_positive: 2.1         # N*m at the joint: 500 * 4.2e-3
      coulomb_negative: 2.1
      viscous_positive: 0.575       # N*m*s/rad: 500^2 * 2.3e-6
      viscous_negative: 0.575
  - name: joint_2
    dh: {alpha: 1.5707963267948966, a: 0.0, d: 0.0}
    limits:
      <<: *arm_limits
      min: 0.3490658503988659       # 20 deg
      max: 2.792526803190927        # 160 deg
    drive: *arm_drive
    friction: *arm_friction
  - name: joint_3                   # the crank's motor; the chain's row c has alpha = theta_3 - theta_2
    dh: {alpha: 0.0, a: 0.4, d: 0.0}    # a_{c-1} = L2 (printed L4, a misprint)
    limits:
      <<: *arm_limits
      min: -0.6981317007977318      # -40 deg = 20 - 60
      max: 3.839724354387525        # 220 deg = 160 + 60
    drive: *arm_drive
    friction: *arm_friction
  - name: joint_4
    dh: {alpha: 1.5707963267948966, a: 0.0, d: 0.4}     # d_4 = L4, P is the origin of R4
    limits: &wrist_limits
      min: -3.141592653589793       # -180 deg
      max: 3.141592653589793
      dh_offset: 0.0
      velocity: 6.3                 # rad/s: 5993 rpm / 100
      effort: 15.4
      effort_peak: 15.4
      effort_continuous: 2.3
    drive: &wrist_drive
      ratio: 100.0
      reducer: Pittman GM9000 gearhead
      brake: false
      encoder_counts_per_rev: 200000    # 2000 * 100
    friction: &wrist_friction
      coulomb_positive: 0.42
      coulomb_negative: 0.42
      viscous_positive: 0.023
      viscous_negative: 0.023
  - name: joint_5
    dh: {alpha: -1.5707963267948966, a: 0.0, d: 0.0}
    limits:
      <<: *wrist_limits
      min: -2.0943951023931953      # -120 deg
      max: 2.0943951023931953
    drive: *wrist_drive
    friction: *wrist_friction
  - name: joint_6
    dh: {alpha: 1.5707963267948966, a: 0.0, d: 0.0}     # R6 at P, no tool offset
    limits: *wrist_limits
    drive: *wrist_drive
    friction: *wrist_friction

# Link i is attached to modified-DH frame i (R1, R2, Rc, R4, R5, R6 of section 4.5); centre
# of mass and inertia about it in that frame. The bars are symmetric: diagonal inertias
# (Ix, Iy, Iz) with axes parallel to the frame (section 1.3). docs/enp-figures.md section 6.
links:
  - name: turret                    # body 1
    mass: 3.2
    center_of_mass: [0.0, 0.0, -0.05]       # (0, 0, -Lc1)
    inertia: [[0.0143, 0.0, 0.0], [0.0, 0.0143, 0.0], [0.0, 0.0, 0.0143]]
  - name: upper_arm                 # body 2, O to c
    mass: 0.5616
    center_of_mass: [0.2, 0.0, 0.0]         # (Lc2, 0, 0)
    inertia: [[4.38e-5, 0.0, 0.0], [0.0, 7.49e-3, 0.0], [0.0, 0.0, 7.53e-3]]
  - name: forearm                   # body c, b to P through the elbow c, with motors 4-6
    mass: 2.502
    center_of_mass: [0.0, -0.006115107913669065, 0.0]   # (0, -Lcc, 0): (0.702 * 0.15 - 1.8 * 0.05) / 2.502
    inertia: [[3.483e-2, 0.0, 0.0], [0.0, 4.15e-4, 0.0], [0.0, 0.0, 3.488e-2]]
  - name: wrist_4
    mass: 0.25
    center_of_mass: [0.0, 0.0, 0.0]         # (0, 0, Lc4), Lc4 = 0
    inertia: [[1.141e-4, 0.0, 0.0], [0.0, 1.141e-4, 0.0], [0.0, 0.0, 7.81e-5]]
  - name: wrist_5
    mass: 0.15
    center_of_mass: [0.0, -0.02, 0.0]       # (0, -Lc5, 0)
    inertia: [[4.0e-5, 0.0, 0.0], [0.0, 4.0e-5, 0.0], [0.0, 0.0, 4.0e-5]]
  - name: wrist_6
    mass: 0.10
    center_of_mass: [0.0, 0.0, 0.03]        # (0, 0, Lc6)
    inertia: [[2.33e-5, 0.0, 0.0], [0.0, 2.33e-5, 0.0], [0.0, 0.0, 4.5e-5]]

# The loop's bodies off the chain, secondary chain (2.8). Frame = DH frame `from_frame` times
# the steps Rx(alpha) Tx(a) Rz(theta) Tz(d), theta = theta_offset + theta_of_joints . q.
loop_bodies:
  - name: crank                     # body 3, O to a, length L3; R3 = R1 Rx(pi/2) Rz(theta_3)
    from_frame: 1
    steps:
      - {alpha: 1.5707963267948966, theta_of_joints: [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]}
    mass: 0.1404
    center_of_mass: [0.0, 0.05, 0.0]        # (0, Lc3, 0)
    inertia: [[1.174e-4, 0.0, 0.0], [0.0, 1.095e-5, 0.0], [0.0, 0.0, 1.275e-4]]
  - name: coupler                   # body a, a to b, parallel to the upper arm; Ra: R2's
    from_frame: 1                   # orientation at O + L3 y3: R3 Rz(pi/2) Tx(L3) Rz(-alpha - pi/2)
    steps:
      - {alpha: 1.5707963267948966, theta_offset: 1.5707963267948966,
         theta_of_joints: [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]}
      - {a: 0.1, theta_offset: -1.5707963267948966,
         theta_of_joints: [0.0, 1.0, -1.0, 0.0, 0.0, 0.0]}
    mass: 0.5616
    center_of_mass: [0.2, 0.0, 0.0]         # (Lca, 0, 0)
    inertia: [[4.38e-5, 0.0, 0.0], [0.0, 7.49e-3, 0.0], [0.0, 0.0, 7.53e-3]]

tool:
  name: tool
  xyz: [0.0, 0.0, 0.0]
  rpy: [0.0, 0.0, 0.0]

payload:
  max_continuous: 0.0
  max_peak: 0.0

# |det B| (m^3, 3.26) at the wrist centre and |det E| = |S5| (3.30).
singularity:
  arm_det_min: 1.0e-3
  wrist_det_min: 1.0e-2

control:
  rate: 400.0
  hand_tuned:
    kp: [400.0, 400.0, 400.0, 400.0, 400.0, 400.0]
    kv: [40.0, 40.0, 40.0, 40.0, 40.0, 40.0]
  response_time: 0.2
  natural_frequency: 20.0
  pid_response_time: 0.2
  integral_limit: 50.0
  max_data_age: 0.0075

# Actuated joint angles (rad).
poses:
  ik_example: [0.0, 1.5707963267948966, 1.5707963267948966, 0.0, 0.0, 0.0]   # 2.3.2, fig. 2.8
  verification_4: [0.5235987755982988, 1.7453292519943295, 1.3962634015954636,
                   -0.6981317007977318, 1.0471975511965976, 0.4363323129985824]  # (30, 100, 80, -40, 60, 25) deg

assumptions:
  joints.joint_3.dh.a: >-
    The combined DH table of section 2.2.3 prints a_{c-1} = L4; the printed direct model
    (2.13)-(2.14) and the secondary chain (2.8) need L2, the upper arm. L2 = L4 = 0.4 m in
    the seed's only numeric example (2.3.2), so the misprint is invisible there.
  joints.joint_4.dh.d: >-
    L4 = 0.4 m, the seed's example (2.3.2); it is the only length the seed gives.
  kinematics.coupling: >-
    The seed calls the elbow "differential": the forearm's absolute angle theta_3 is driven,
    alpha = theta_3 - theta_2 is passive. The wrist motors' layout is unspecified (fig. 1.4
    suggests a belt for motor 4); each is assumed to turn its own joint (G = I on the wrist).
  kinematics.serial_joints: >-
    The seed requires |alpha| < theta_m < pi/2 (3.3.1) without a value; theta_m = 60 deg
    reproduces the verdicts of the example (2.3.2) and keeps singularity 1 out of reach.
  joints.*.limits.min: >-
    Fig. 3.2 and 3.4 draw the stops without values. theta_1 +-170 deg ("nearly 360 deg"),
    theta_2 20..160 deg, theta_4 +-180, theta_5 +-120, theta_6 +-180 deg (+-270 for theta_6
    would be more than the one turn a description allows). theta_3's
    range -40..220 deg is the one theta_2 and alpha leave it.
  joints.*.limits.max: >-
    Same as joints.*.limits.min.
  joints.*.limits.velocity: >-
    Not in the seed. Pittman 9233S013 (outside the seed): 5993 rpm no load, divided by the
    assumed ratio.
  joints.*.limits.effort: >-
    Not in the seed. Stall torque 0.22 N*m and continuous 0.033 N*m at the motor, times the
    ratio and the efficiency (0.4 self-locking on axes 1-3, 0.7 on 4-6).
  joints.*.drive.ratio: >-
    The seed gives no ratio: 500 on axes 1-3 (gearhead times the self-locking helical stage
    of annex A1, helix angle above 84 deg), 100 on the wrist.
  joints.*.drive.reducer: >-
    The seed names Pittman GM8000/9000/14900 gearmotors [22]; the 9000 series is assumed.
  joints.*.drive.brake: >-
    Axes 1-3 are self-locking (annex A1, efficiency below 0.5): they hold like a brake.
  joints.*.drive.encoder_counts_per_rev: >-
    Not in the seed: a 500 CPR quadrature encoder per motor (2000 counts), times the ratio.
  joints.*.friction: >-
    Not in the seed: the ratio times the motor's friction torque 4.2e-3 N*m (Coulomb), the
    ratio squared times its damping 2.3e-6 N*m*s (viscous).
  links: >-
    The seed has no masses, centres of mass or inertias (4.5). Steel flat bars 30 x 6 mm
    (1.404 kg/m), motors 0.6 kg each (1.4): M1 on the base, M2, M3 on the turret, M4-M6 on
    the forearm 0.05 m behind the elbow. docs/enp-figures.md section 6.
  links.turret.inertia: >-
    Only Iz acts on the turret (it turns about the vertical axis 1); Ix = Iy = Iz is a
    placeholder that keeps the tensor valid.
  loop_bodies: >-
    L3 = 0.1 m (the crank, and the forearm's rear part) is not in the seed; the crank and the
    coupler are steel bars as the links.
  tool: >-
    No tool is described; R6 at the wrist centre P.
  payload: >-
    No payload figures in the seed.
  singularity: >-
    The seed tests det B = 0 and det E = -S5 = 0 (3.26)-(3.30) without a margin; ours.
  control: >-
    The seed has no controller; these are placeholders of the same kind as UMIS's (a double
    pole at 20 rad/s), for the emulator to run.
  gravity: >-
    The seed places the shoulder 0 at the base frame's origin; the shoulder's height above
    the floor (0.3 m assumed, docs/enp-figures.md section 6) is a base transform for the
    plant, not in this file.
