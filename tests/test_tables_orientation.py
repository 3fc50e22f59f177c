"""Table 10.4's orientation as one angle (the rotation between the desired and measured tool
frames) beside the seed's Euler X-Y-Z differences, and table 10.1's relative error of a joint
that does not move."""
import math

import numpy as np

from umis_control.analysis import move_tables
from umis_control.model import euler_xyz_from_rotation, rotation_from_euler_xyz, tool_pose


def _angle_by_quaternion(R_a, R_b) -> float:
    """Independent of the tables' formula: the relative rotation's quaternion, w = cos(angle / 2)."""
    R = np.asarray(R_a).T @ np.asarray(R_b)
    w = math.sqrt(max(0.0, 1.0 + np.trace(R))) / 2.0
    if w < 1e-6:
        return math.pi
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (4.0 * w)
    return 2.0 * math.atan2(np.linalg.norm(v), w)


def _record(model, q0, dq, n=50):
    """A move whose measured joints lag the desired ones by ``dq`` (constant)."""
    times = np.arange(n) * 0.0025
    q_desired = np.array([q0 + (k / n) * 0.05 for k in range(n)])
    q_measured = q_desired - dq
    tool_desired = [tool_pose(model, q) for q in q_desired]
    return times, q_measured, q_desired - q_measured, times, tool_desired


def test_the_rotation_angle_is_the_frames_angle_and_small_where_euler_angles_trade_off(model):
    # a desired orientation at theta = -pi/2 + 0.01: phi and psi are nearly the same axis there
    q0 = np.array(model.description.move('reference').start)
    rng = np.random.default_rng(5)
    dq = rng.uniform(-0.02, 0.02, model.dof)
    times, qm, err, rt, td = _record(model, q0, dq)
    t = move_tables(model, times, qm, err, rt, td, 0.0, times[-1])
    angles = [_angle_by_quaternion(T[:3, :3], tool_pose(model, q)[:3, :3]) for T, q in zip(td, qm)]
    assert abs(t.max_rotation_error - max(angles)) < 1e-12
    end = _angle_by_quaternion(tool_pose(model, t.final_desired)[:3, :3], tool_pose(model, qm[-1])[:3, :3])
    assert abs(t.rotation_steady_state_error - end) < 1e-12 and end > 1e-3
    # the angle never exceeds the sum of the three Euler differences (three rotations compose it)
    assert t.max_rotation_error <= t.max_tool_error['phi'] + t.max_tool_error['theta'] + t.max_tool_error['psi'] + 1e-12

    # near theta = -pi/2, a 0.01 rad rotation shows as large opposite phi and psi differences
    R_d = rotation_from_euler_xyz(0.3, -math.pi / 2 + 1e-3, 0.2)
    axis = np.array([1.0, 0.0, 0.0])                                 # about the tool's own x
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R_small = np.eye(3) + math.sin(0.01) * K + (1 - math.cos(0.01)) * K @ K
    R_m = R_d @ R_small
    e_d, e_m = np.array(euler_xyz_from_rotation(R_d)), np.array(euler_xyz_from_rotation(R_m))
    d = (e_d - e_m + np.pi) % (2 * np.pi) - np.pi
    assert abs(d[0]) > 1.0 and abs(d[2]) > 1.0                      # Euler: over a radian each
    assert abs(_angle_by_quaternion(R_d, R_m) - 0.01) < 1e-9         # the frames: 0.01 rad


def test_a_joint_that_does_not_move_has_no_relative_error(model):
    q0 = np.array(model.description.move('reference').start)
    times = np.arange(40) * 0.0025
    q_desired = np.tile(q0, (40, 1))
    q_desired[:, 0] += np.linspace(0, 0.1, 40)                       # only axis 1 moves
    q_measured = q_desired - 1e-4
    td = [tool_pose(model, q) for q in q_desired]
    t = move_tables(model, times, q_measured, q_desired - q_measured, times, td, 0.0, times[-1])
    assert math.isfinite(t.relative_error_percent[0])
    assert all(math.isnan(x) for x in t.relative_error_percent[1:])   # n/a, not a division by 0
