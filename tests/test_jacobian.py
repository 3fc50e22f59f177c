"""Jacobian, Jdot*qd and the joint rates of (4.17) and (6.8), against finite differences."""
import numpy as np
import pytest

from conftest import JOINTS_3_91, random_configuration
from umis_control.model import (SingularityError, check_singularity, geometric_jacobian,
                                jacobian_dot_qd, joint_accelerations_from_twist,
                                joint_rates_from_twist, singularity_measures, tool_pose)


def _twist_by_differences(model, q, qd, h=1e-6):
    """[v; w] of the tool point from FK at q +- h qd (central differences)."""
    Tp, Tm = tool_pose(model, q + h * qd), tool_pose(model, q - h * qd)
    v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
    dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h)
    W = dR @ tool_pose(model, q)[:3, :3].T
    return np.concatenate([v, [W[2, 1], W[0, 2], W[1, 0]]])


def test_jacobian_matches_finite_differences(model, rng):
    for _ in range(50):
        q, qd = rng.uniform(-3, 3, 6), rng.uniform(-1, 1, 6)
        J = geometric_jacobian(model, q)
        assert J @ qd == pytest.approx(_twist_by_differences(model, q, qd), abs=1e-7)


def test_jacobian_dot_qd_matches_finite_differences(model, rng):
    for _ in range(50):
        q, qd = rng.uniform(-3, 3, 6), rng.uniform(-1, 1, 6)
        h = 1e-6
        Jdot = (geometric_jacobian(model, q + h * qd) - geometric_jacobian(model, q - h * qd)) / (2 * h)
        assert jacobian_dot_qd(model, q, qd) == pytest.approx(Jdot @ qd, abs=1e-6)
        assert jacobian_dot_qd(model, q, qd, point='flange') == pytest.approx(
            ((geometric_jacobian(model, q + h * qd, 'flange')
              - geometric_jacobian(model, q - h * qd, 'flange')) / (2 * h)) @ qd, abs=1e-6)


def test_joint_rates_and_accelerations_round_trip(model, rng):
    n = 0
    while n < 50:
        q = random_configuration(model, rng, margin=0.05)
        try:
            check_singularity(model, q)
        except SingularityError:
            continue
        n += 1
        qd, qdd = rng.uniform(-0.5, 0.5, 6), rng.uniform(-1, 1, 6)
        J = geometric_jacobian(model, q)
        twist = J @ qd
        assert joint_rates_from_twist(model, q, twist) == pytest.approx(qd, abs=1e-9)
        twist_dot = J @ qdd + jacobian_dot_qd(model, q, qd)
        assert joint_accelerations_from_twist(model, q, qd, twist_dot) == pytest.approx(qdd, abs=1e-8)


def test_determinant_factorises_at_the_wrist_centre(model, rng):
    """det J = det J11 det J22 (4.21) for the Jacobian of the wrist centre's motion."""
    from umis_control.model.kinematics import forward_kinematics
    from umis_control.model._kernels import point_jacobian
    for _ in range(20):
        q = rng.uniform(-3, 3, 6)
        frames = forward_kinematics(model, q)
        Jw = point_jacobian(frames, np.ascontiguousarray(frames[4, :3, 3]))
        m = singularity_measures(model, q)
        assert np.linalg.det(Jw) == pytest.approx(m.arm * m.wrist, rel=1e-9, abs=1e-12)
    # UMIS: det J22 = -sin(theta_5) in DH, zero at theta_5 = 0 (4.33)
    q = JOINTS_3_91.copy()
    assert abs(singularity_measures(model, q).wrist) == pytest.approx(abs(np.sin(q[4])), abs=1e-12)


def test_near_singularity_a_clear_error(model):
    q = np.array([1.0, 1.2, 0.3, 0.4, 1e-4, 0.7])
    with pytest.raises(SingularityError, match='wrist singularity') as info:
        joint_rates_from_twist(model, q, np.ones(6))
    assert info.value.kind == 'wrist'
    q = np.array([0.5, 1.0, np.pi / 2, 0.3, 1.0, 0.2])
    with pytest.raises(SingularityError, match='shoulder/elbow') as info:
        joint_accelerations_from_twist(model, q, np.zeros(6), np.ones(6))
    assert info.value.kind == 'arm'


def test_bad_twist_is_named(model):
    with pytest.raises(ValueError, match='wy is not finite'):
        joint_rates_from_twist(model, JOINTS_3_91, [0, 0, 0, 0, np.nan, 0])
    with pytest.raises(ValueError, match='expected 6 values'):
        joint_rates_from_twist(model, JOINTS_3_91, [0, 0, 0])
    with pytest.raises(ValueError, match="point: expected 'tool' or 'flange'"):
        geometric_jacobian(model, JOINTS_3_91, point='elbow')
