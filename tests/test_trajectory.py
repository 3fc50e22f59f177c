"""Trajectory core against the seed (ch. 6, §8.2.2, tables 8.1 / 10.1) and by differentiation."""
import dataclasses

import numpy as np
import pytest

from conftest import END_JOINTS_10_1, JOINTS_3_91
from umis_control.model import forward_kinematics, load_description
from umis_control.model.robot import RobotModel
from umis_control.trajectory import (CartesianPath, GoalRejected, PiecewiseQuintic, Quintic,
                                     check_trajectory, joint_samples, plan_cartesian_move,
                                     plan_joint_move, plan_named_move)

PERIOD = 0.0025


def test_quintic_meets_its_six_boundary_conditions():            # (6.2)
    start, end = (0.3, -0.2, 1.5), (1.1, 0.4, -0.7)
    p = Quintic(0.5, 2.5, start, end)
    for t, want in ((0.5, start), (2.5, end)):
        got = [float(x[0]) for x in p.evaluate(t)]
        assert np.allclose(got, want, atol=1e-12)
    # velocity and acceleration are the derivatives of position (central differences)
    h = 1e-5
    for t in (0.9, 1.7, 2.2):
        q_plus, q_minus = p.evaluate(t + h)[0], p.evaluate(t - h)[0]
        assert abs((q_plus - q_minus)[0] / (2 * h) - p.evaluate(t)[1][0]) < 1e-7
        v_plus, v_minus = p.evaluate(t + h)[1], p.evaluate(t - h)[1]
        assert abs((v_plus - v_minus)[0] / (2 * h) - p.evaluate(t)[2][0]) < 1e-6


def test_via_points_keep_velocity_and_acceleration_continuous():
    times = [0.0, 1.0, 2.5, 4.0]
    points = np.array([[0.0, 1.0], [0.5, 0.2], [1.5, 0.9], [1.0, 0.0]])
    spline = PiecewiseQuintic(times, points)
    for t, q in zip(times, points):
        assert np.allclose(spline.evaluate(t)[0], q, atol=1e-12)
    for t in times[1:-1]:
        left, right = spline.evaluate(t - 1e-9), spline.evaluate(t + 1e-9)
        assert np.allclose(left[1], right[1], atol=1e-6)
        assert np.allclose(left[2], right[2], atol=1e-6)
    assert np.allclose(spline.evaluate(0.0)[1], 0) and np.allclose(spline.evaluate(4.0)[2], 0)


@pytest.fixture(scope='module')
def reference(model):
    T0 = forward_kinematics(model, JOINTS_3_91)[-1]
    T1 = T0.copy()
    T1[0, 3] -= 0.2                                              # table 8.1
    return T0, T1, plan_cartesian_move(model, JOINTS_3_91, [T1], [4.0], PERIOD)


def test_reference_move_is_the_seed_line(model, reference):
    T0, T1, traj = reference
    assert len(traj) == 1601                                     # 1600 periods of 2.5 ms (§8.2.2)
    assert traj.info['max_line_deviation'] < 1e-9
    reached = np.array([forward_kinematics(model, q)[-1] for q in traj.positions])
    assert np.allclose(reached[:, 1:3, 3], T0[1:3, 3], atol=1e-9)         # straight along X
    assert np.allclose(reached[:, :3, :3], T0[:3, :3], atol=1e-9)         # orientation kept
    assert np.all(np.diff(reached[:, 0, 3]) <= 1e-12)
    assert np.max(np.abs(traj.positions[-1] - END_JOINTS_10_1)) < 2e-4    # table 10.1, rounded
    assert np.allclose(traj.velocities[[0, -1]], 0, atol=1e-12)


def test_joint_rates_match_differentiated_positions(model, reference):   # (4.17), (6.8)
    _, _, traj = reference
    dq = np.gradient(traj.positions, traj.times, axis=0)
    ddq = np.gradient(traj.velocities, traj.times, axis=0)
    assert np.max(np.abs(dq - traj.velocities)[1:-1]) < 1e-5
    assert np.max(np.abs(ddq - traj.accelerations)[1:-1]) < 1e-3


def test_bounded_deviation_needs_fifteen_points_at_a_tenth_of_a_mm(model, reference):
    T0, T1, ik = reference
    traj = plan_cartesian_move(model, JOINTS_3_91, [T1], [4.0], PERIOD,
                               method='bounded_deviation', tolerance=1e-4)
    assert traj.info['knots'] == 15                              # §8.2.2: epsilon 0.1 mm -> 15
    assert traj.info['max_line_deviation'] < 1e-4
    coarse = plan_cartesian_move(model, JOINTS_3_91, [T1], [4.0], PERIOD,
                                 method='bounded_deviation', tolerance=1e-2)
    assert coarse.info['knots'] < 15 and coarse.info['max_line_deviation'] > traj.info['max_line_deviation']
    assert np.max(np.abs(traj.positions - ik.positions)) < 1e-3


def test_fallback_to_differentiation_near_a_singularity():
    d = load_description()
    wide = RobotModel.from_description(dataclasses.replace(
        d, singularity=dataclasses.replace(d.singularity, wrist_det_min=0.49)))
    q0 = JOINTS_3_91                                             # |det J22| = sin(theta_5) ~ 0.50
    T0 = forward_kinematics(wide, q0)[-1]
    T1 = forward_kinematics(wide, q0 + np.array([0, 0, 0, 0, 0.05, 0]))[-1]
    path = CartesianPath([T0, T1], [0.0, 1.0])
    s = joint_samples(wide, path, q0, PERIOD)
    assert len(s.fallback_samples) > 10                         # sin(theta_5) < 0.49 there
    dq = np.gradient(s.positions, s.times, axis=0)
    assert np.max(np.abs(dq - s.velocities)) < 1e-3
    with pytest.raises(GoalRejected, match='singularity'):
        check_trajectory(wide, plan_cartesian_move(wide, q0, [T1], [1.0], PERIOD))


def test_goal_checks_name_what_is_wrong(model):
    q0 = JOINTS_3_91
    with pytest.raises(GoalRejected, match='joint_1 reaches'):
        check_trajectory(model, plan_joint_move(model, q0, [q0 + [1.6, 0, 0, 0, 0, 0]], [4.0], PERIOD))
    with pytest.raises(GoalRejected, match='too fast: joint_2'):
        check_trajectory(model, plan_joint_move(model, q0, [q0 + [0, -0.8, 0, 0, 0, 0]], [0.5], PERIOD))
    with pytest.raises(GoalRejected, match='torque limit'):
        check_trajectory(model, plan_joint_move(model, q0, [q0 + [0, 0, 0.005, 0, 0, 0]], [0.015], PERIOD))
    far = forward_kinematics(model, q0)[-1].copy()
    far[0, 3] = 3.0
    with pytest.raises(GoalRejected, match='unreachable'):
        plan_cartesian_move(model, q0, [far], [4.0], PERIOD)
    with pytest.raises(GoalRejected, match='not a multiple'):
        plan_joint_move(model, q0, [q0], [1.0001], PERIOD)


def test_named_moves_of_the_config_plan_and_pass_the_checks(model):
    d = model.description
    for move in d.moves:
        traj = plan_named_move(model, move, move.start, PERIOD)
        peaks = check_trajectory(model, traj)
        assert np.all(peaks['peak_torque'] <= model.effort_limits)
