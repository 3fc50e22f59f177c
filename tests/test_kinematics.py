"""Forward and inverse kinematics against the seed's figures and pybullet's link frames."""
import math

import numpy as np
import pytest

from conftest import (END_JOINTS_10_1, END_POSE_8_1, JOINTS_3_91, POSE_3_90,
                      random_configuration)
from umis_control.model import (JointLimitError, UnreachablePoseError, euler_xyz_from_rotation,
                                forward_kinematics, inverse_kinematics, load_model,
                                nearest_solution, pose_from_xyz_euler, pose_to_xyz_euler,
                                rotation_from_euler_xyz, solve_ik, tool_pose)
from umis_control.model.kinematics import rotation_error


def _angle_diff(a, b):
    return np.abs(np.remainder(np.asarray(a) - np.asarray(b) + np.pi, 2 * np.pi) - np.pi)


def test_fk_of_3_91_gives_pose_3_90(model):
    pose = pose_to_xyz_euler(tool_pose(model, JOINTS_3_91))
    assert pose[:3] == pytest.approx(POSE_3_90[:3], abs=1e-4)
    # the seed rounds the angles to 3 decimals; the rotations agree to 1e-4 rad
    target = rotation_from_euler_xyz(*POSE_3_90[3:])
    assert rotation_error(tool_pose(model, JOINTS_3_91)[:3, :3], target) < 1e-4
    # and the Euler angles are the ones recomputed in the spec to 1e-4
    assert pose[3:] == pytest.approx((-1.0066, -1.5190, -2.6136), abs=1e-4)


def test_fk_of_table_10_1_gives_end_pose_of_table_8_1(model):
    T = tool_pose(model, END_JOINTS_10_1)
    assert T[:3, 3] == pytest.approx(END_POSE_8_1[:3], abs=1e-4)
    assert rotation_error(T[:3, :3], rotation_from_euler_xyz(*END_POSE_8_1[3:])) < 1e-3
    # the move is a 20 cm straight line along -X at constant orientation (table 8.1)
    T0 = tool_pose(model, JOINTS_3_91)
    assert T0[0, 3] - T[0, 3] == pytest.approx(0.2, abs=1e-4)
    assert rotation_error(T[:3, :3], T0[:3, :3]) < 1e-3


def test_flange_is_the_tool_point_less_the_tool_offset(model):
    frames = forward_kinematics(model, JOINTS_3_91)
    flange, tool = frames[6], frames[7]
    assert tool[:3, 3] == pytest.approx(flange[:3, 3] + 0.11518 * flange[:3, 2], abs=1e-12)
    assert frames[0] == pytest.approx(np.eye(4))


def test_ik_of_3_90_contains_3_91_inside_the_limits(model):
    solutions = inverse_kinematics(model, pose_from_xyz_euler(*POSE_3_90))
    assert 2 <= len(solutions) <= 8
    best = min(solutions, key=lambda s: float(np.max(_angle_diff(s.q, JOINTS_3_91))))
    assert np.max(_angle_diff(best.q, JOINTS_3_91)) < 2e-4   # (3.91) is rounded to 1e-4
    assert best.within_limits
    assert solutions[0] is best     # the only one inside the limits, listed first
    assert sum(s.within_limits for s in solutions) == 1
    for s in solutions:
        assert s.position_error < 1e-9 and s.orientation_error < 1e-9


def test_euler_round_trip_and_gimbal_lock():
    rng = np.random.default_rng(1)
    for _ in range(200):
        phi, psi = rng.uniform(-math.pi, math.pi, 2)
        theta = rng.uniform(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3)
        got = euler_xyz_from_rotation(rotation_from_euler_xyz(phi, theta, psi))
        assert got == pytest.approx((phi, theta, psi), abs=1e-9)
    Q = rotation_from_euler_xyz(0.3, math.pi / 2, 0.4)
    phi, theta, psi = euler_xyz_from_rotation(Q)
    assert theta == pytest.approx(math.pi / 2)
    assert rotation_from_euler_xyz(phi, theta, psi) == pytest.approx(Q, abs=1e-12)


def test_every_solution_reproduces_its_pose_on_1000_random_poses(model, rng):
    recovered, counts = 0, []
    for _ in range(1000):
        q = random_configuration(model, rng)
        T = tool_pose(model, q)
        solutions = inverse_kinematics(model, T, reference=q)
        counts.append(len(solutions))
        for s in solutions:
            Ts = tool_pose(model, s.q)
            assert np.linalg.norm(Ts[:3, 3] - T[:3, 3]) < 1e-9
            assert rotation_error(Ts[:3, :3], T[:3, :3]) < 1e-9
        nearest = nearest_solution(solutions, q)
        if np.max(_angle_diff(nearest.q, q)) < 1e-7:
            recovered += 1
        else:   # only a singular configuration may be lost (free wrist angle)
            assert nearest.wrist_singular or nearest.arm_singular
    assert recovered >= 995
    assert max(counts) == 8


def test_unreachable_pose_raises_a_specific_error(model):
    with pytest.raises(UnreachablePoseError, match='out of reach'):
        inverse_kinematics(model, pose_from_xyz_euler(3.0, 0.0, 0.5, 0.0, 0.0, 0.0))


def test_pose_with_no_solution_inside_the_limits(model):
    # joint 5 at -90 deg (DH) is reachable geometrically but outside the limits 1..179 deg
    q = np.array([1.0, 1.0, 0.2, 0.5, -1.5, 0.5])
    solutions = inverse_kinematics(model, tool_pose(model, q), reference=q)
    same = min(solutions, key=lambda s: float(np.max(_angle_diff(s.q, q))))
    assert np.max(_angle_diff(same.q, q)) < 1e-9
    assert not same.within_limits and 'joint_5' in same.violated_joints
    T = tool_pose(model, np.array([0.0, -0.4, -0.9, 0.0, -0.3, 0.0]))
    with pytest.raises(JointLimitError) as info:
        solve_ik(model, T, reference=np.zeros(6))
    assert info.value.solutions and all(not s.within_limits for s in info.value.solutions)
    assert 'joint_' in str(info.value)


def test_wrist_singularity_is_reported_not_divided_by(model):
    q = np.array([1.0, 1.2, 0.3, 0.4, 0.0, 0.7])    # theta_5 = 0: axes 4 and 6 aligned
    solutions = inverse_kinematics(model, tool_pose(model, q), reference=q)
    assert solutions
    for s in solutions:
        assert np.isfinite(s.q).all()
        assert s.position_error < 1e-9 and s.orientation_error < 1e-9
    assert any(s.wrist_singular for s in solutions)
    # the free angle is taken from the reference: q itself is recovered
    assert min(np.max(_angle_diff(s.q, q)) for s in solutions) < 1e-9


def test_arm_singularity_is_reported(model):
    # elbow stretched: sin(theta_3) such that W is at full reach of the shoulder (det J11 = 0)
    q = np.array([0.5, 1.0, math.pi / 2, 0.3, 1.0, 0.2])
    solutions = inverse_kinematics(model, tool_pose(model, q), reference=q)
    assert any(s.arm_singular for s in solutions)
    for s in solutions:
        assert s.position_error < 1e-8


def test_bad_inputs_name_what_is_wrong(model):
    with pytest.raises(ValueError, match='expected 6 values'):
        tool_pose(model, [0.0] * 5)
    with pytest.raises(ValueError, match='joint_4 is not finite'):
        tool_pose(model, [0, 0, 0, float('nan'), 0, 0])
    with pytest.raises(ValueError, match='theta is not finite'):
        pose_from_xyz_euler(0, 0, 0, 0, float('inf'), 0)
    with pytest.raises(ValueError, match='not a rotation'):
        inverse_kinematics(model, np.diag([2.0, 1.0, 1.0, 1.0]))


def test_pybullet_link_frames_agree_with_fk(model, bullet, rng):
    import pybullet
    client, body = bullet
    names = [pybullet.getJointInfo(body, i, physicsClientId=client)[12].decode()
             for i in range(pybullet.getNumJoints(body, physicsClientId=client))]
    link_index = {n: i for i, n in enumerate(names)}
    revolute = [i for i in range(len(names))
                if pybullet.getJointInfo(body, i, physicsClientId=client)[2] == pybullet.JOINT_REVOLUTE]
    assert len(revolute) == 6
    for _ in range(20):
        q = rng.uniform(-3, 3, 6)
        for j, value in zip(revolute, q):
            pybullet.resetJointState(body, j, value, physicsClientId=client)
        frames = forward_kinematics(model, q)
        for k, name in enumerate([l.name for l in model.description.links] + ['tool']):
            state = pybullet.getLinkState(body, link_index[name], computeForwardKinematics=True,
                                          physicsClientId=client)
            R = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            assert np.array(state[4]) == pytest.approx(frames[k + 1][:3, 3], abs=1e-6)
            assert R == pytest.approx(frames[k + 1][:3, :3], abs=1e-6)


@pytest.mark.parametrize('joint', range(6))
@pytest.mark.parametrize('side', ['lower', 'upper'])
def test_a_joint_exactly_at_its_limit_is_inside(model, rng, joint, side):
    for _ in range(20):
        q = random_configuration(model, rng, margin=0.05)
        q[joint] = model.lower_limits[joint] if side == 'lower' else model.upper_limits[joint]
        s = solve_ik(model, tool_pose(model, q), reference=q)
        assert s.within_limits
        assert np.max(_angle_diff(s.q, q)) < 1e-7 or s.singular
