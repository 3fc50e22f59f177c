# The seed's published results for UMIS (001, Zanaboni 2009), to compare runs against.
# Golden values, not robot data: umis_control.analysis.SEED reads this file and the run
# report prints it next to the emulator's figures. Units: rad, m, percent.
# Source: seed 001 tables 9.1, 10.1-10.4 and section 3.4; docs/umis-figures.md section 8.

table_10_1:                       # robot, computed torque: the move and its steady-state error
  initial: [2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645]
  final: [3.0355, 1.6388, -0.6859, -0.1032, 2.4934, 1.6193]
  steady_state_error: [0.0058, -0.0043, 0.0014, 0.0127, -0.0044, -0.0043]
  relative_error_percent: [8.55, 0.94, 0.43, 8.10, 3.69, 2.96]
table_10_2:                       # tool steady-state error
  steady_state_error: {phi: -0.0285, theta: -0.0025, psi: -0.0344, x: 0.0015, y: 0.0024, z: 0.0007}
table_10_3:                       # max joint tracking error during the move
  computed_torque: [0.0172, 0.0157, 0.0083, 0.0245, 0.0079, 0.0172]
  independent_pid: [0.0060, 0.0379, 0.0271, 0.0134, 0.0101, 0.0120]
table_10_4:                       # max tool tracking error during the move
  computed_torque: {phi: 0.0587, theta: 0.0057, psi: 0.0614, x: 0.0060, y: 0.0070, z: 0.0024}
  independent_pid: {phi: 0.0301, theta: 0.0011, psi: 0.0309, x: 0.0172, y: 0.0008, z: 0.0043}
table_9_1:                        # simulation: max X deviation on the reference move (m)
  response_time: 1.07e-3
  hand_tuned: 1.19e-4
section_3_4:                      # the reference pose: tool pose (3.90) and its joints (3.91)
  pose_3_90: [-0.5890, 0.0280, 0.6390, -1.0070, -1.5190, -2.6140]     # x, y, z (m), phi, theta, psi (rad)
  joints_3_91: [2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645]
table_8_1:                        # the reference move's end pose (x, y, z, phi, theta, psi)
  end_pose: [-0.7890, 0.0280, 0.6390, -1.0070, -1.5190, -2.6140]
