"""The compiled IK against the pure-Python reference it replaced: bit for bit, marks included."""
import math

import numpy as np
import pytest

from conftest import POSE_3_90
from umis_control.model import (UnreachablePoseError, inverse_kinematics, pose_from_xyz_euler,
                                tool_pose)
from umis_control.model._ik_reference import inverse_kinematics_reference

FIELDS = ('within_limits', 'violated_joints', 'arm_measure', 'wrist_measure', 'arm_singular',
          'wrist_singular', 'position_error', 'orientation_error')


def _outcome(solver, model, T, reference):
    """The solutions as comparable tuples, or the error's type and message."""
    try:
        solutions = solver(model, T, reference)
    except (UnreachablePoseError, ValueError) as exc:
        return type(exc).__name__, str(exc)
    return [(s.q.tobytes(),) + tuple(getattr(s, f) for f in FIELDS) for s in solutions]


def _assert_same(model, T, reference=None):
    want = _outcome(inverse_kinematics_reference, model, T, reference)
    got = _outcome(inverse_kinematics, model, T, reference)
    assert got == want
    return want


def _flange_to_tool(model, R, p_flange):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p_flange
    return T @ model.tool_transform


def test_the_seed_pose_3_90(model):
    assert len(_assert_same(model, pose_from_xyz_euler(*POSE_3_90))) == 8


def test_thousands_of_random_poses_reachable_or_not(model):
    rng = np.random.default_rng(20091215)
    outcomes = {'solved': 0, 'unreachable': 0}
    for i in range(3000):
        q = rng.uniform(-4.0, 4.0, 6)
        T = tool_pose(model, q)
        if i % 5 == 0:                      # stretched or shrunk: some out of reach
            T[:3, 3] *= rng.uniform(0.2, 2.5)
        reference = None if i % 3 == 0 else rng.uniform(-3.0, 3.0, 6)
        result = _assert_same(model, T, reference)
        outcomes['unreachable' if isinstance(result, tuple) else 'solved'] += 1
    assert outcomes['solved'] > 2000 and outcomes['unreachable'] > 100


@pytest.mark.parametrize('q5', [0.0, 1e-13, -1e-9, math.pi, 1e-5])
def test_singular_and_nearly_singular_wrist(model, q5):
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = rng.uniform(-3.0, 3.0, 6)
        q[4] = q5
        result = _assert_same(model, tool_pose(model, q), q)
        assert result and not isinstance(result, tuple)


def test_arm_singularity_elbow_stretched(model):
    for q3 in (math.pi / 2, math.pi / 2 + 1e-12, -math.pi / 2):
        for q1 in (0.5, -2.0, 3.0):
            q = np.array([q1, 1.0, q3, 0.3, 1.0, 0.2])
            result = _assert_same(model, tool_pose(model, q), q)
            assert any(row[FIELDS.index('arm_singular') + 1] for row in result)


def test_wrist_centre_on_the_shoulder_axis_and_at_the_edge_of_reach(model):
    R = np.eye(3)
    d6 = model.d[5]
    for z in (0.2, 0.454, 0.9, 1.3):        # W on z_0: no shoulder angle (the offset d_3)
        assert _assert_same(model, _flange_to_tool(model, R, (0.0, 0.0, z + d6)))[0] == \
            'UnreachablePoseError'
    # along a ray from the shoulder, through the edge of the work space
    shoulder = np.array([0.0, 0.0, model.d[0]])
    direction = np.array([0.6, -0.3, 0.5]) / np.linalg.norm([0.6, -0.3, 0.5])
    for r in np.linspace(1.20, 1.30, 41):
        w = shoulder + r * direction
        _assert_same(model, _flange_to_tool(model, R, w + R @ (0.0, 0.0, d6)))


def test_bad_poses_are_refused_alike(model):
    for T in (np.diag([2.0, 1.0, 1.0, 1.0]), np.diag([1.0, 1.0, -1.0, 1.0]),
              np.full((4, 4), np.nan), np.eye(3)):
        assert _assert_same(model, T)[0] == 'ValueError'
