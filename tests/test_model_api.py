"""The model's public hot-path API, named frames and the one friction function (001 ch. 3-5)."""
import copy

import numpy as np
import pytest
import yaml

from conftest import JOINTS_3_91, POSE_3_90, random_configuration
from umis_control.model import (DynamicsWorkspace, Frame, NotDecoupledError, RobotModel,
                                base_acceleration, flange_pose, forward_kinematics,
                                frame_index, frame_pose, friction_torque,
                                friction_torque_unchecked, geometric_jacobian,
                                inverse_dynamics, jacobian_from_frames, tool_pose, wrist_center)
from umis_control.model import _kernels
from umis_control.model.description import default_description_path, parse_description

TOOL_OFFSET = 0.11518      # m beyond the flange along z_6 (001 section 3.4)
FLANGE_D6 = 0.1611         # m, d_6 of the DH table: the wrist centre to the flange along z_6


def _random_states(model, rng, n=200):
    for _ in range(n):
        yield (random_configuration(model, rng), rng.uniform(-3, 3, model.dof),
               rng.uniform(-30, 30, model.dof))


# --- the workspace equals the kernels, bit for bit ---------------------------------------

def test_workspace_inverse_dynamics_is_the_kernel_bit_for_bit(model, rng):
    ws = DynamicsWorkspace(model)
    for q, qd, qdd in _random_states(model, rng):
        direct = _kernels.rnea(model.alpha, model.a, model.d, model.mass, model.center_of_mass,
                               model.inertia, q, qd, qdd, -model.gravity)
        assert np.array_equal(ws.inverse_dynamics(q, qd, qdd), direct)
        assert np.array_equal(ws.inverse_dynamics(q, qd, qdd), inverse_dynamics(model, q, qd, qdd))


def test_workspace_holds_minus_gravity_as_base_acceleration(model):       # (5.8)
    ws = DynamicsWorkspace(model)
    assert np.array_equal(ws.gravity_base_acceleration, -model.gravity)
    assert np.array_equal(base_acceleration(model, gravity=False), np.zeros(3))


def test_jacobian_from_frames_is_the_kernel_and_geometric_jacobian(model, rng):
    for q, _, _ in _random_states(model, rng, 50):
        frames = forward_kinematics(model, q)
        point = frames[-1, :3, 3]
        direct = _kernels.point_jacobian(frames, np.ascontiguousarray(point))
        assert np.array_equal(jacobian_from_frames(frames, point), direct)
        assert np.array_equal(geometric_jacobian(model, q, Frame.TOOL), direct)
        assert np.array_equal(geometric_jacobian(model, q, 'flange'),
                              _kernels.point_jacobian(frames, np.ascontiguousarray(
                                  frames[model.dof, :3, 3])))


# --- named frames --------------------------------------------------------------------------

def test_named_frames_are_the_indices_they_replace(model, rng):
    assert frame_index(model, Frame.BASE) == 0
    assert frame_index(model, Frame.FLANGE) == model.dof == 6
    assert frame_index(model, Frame.TOOL) == model.dof + 1
    assert frame_index(model, Frame.WRIST_CENTRE) == 4       # origin of frame 4 (3.21)
    for _ in range(20):
        q = random_configuration(model, rng)
        frames = forward_kinematics(model, q)
        assert np.array_equal(tool_pose(model, q), frames[-1])
        assert np.array_equal(frame_pose(model, q, 'tool'), frames[-1])
        assert np.array_equal(flange_pose(model, q), frames[6])
        assert np.array_equal(frame_pose(model, q, Frame.WRIST_CENTRE), frames[4])
        assert np.array_equal(wrist_center(model, q), frames[4][:3, 3])
        assert np.array_equal(frame_pose(model, q, Frame.BASE), np.eye(4))


def test_named_frames_give_the_reference_figures(model):               # 001 section 3.4
    T = tool_pose(model, JOINTS_3_91)
    assert T[:3, 3] == pytest.approx(POSE_3_90[:3], abs=5e-4)
    F = flange_pose(model, JOINTS_3_91)
    # the tool point is 0.11518 m beyond the flange, the flange 0.1611 m beyond W, along z_6
    assert T[:3, 3] - F[:3, 3] == pytest.approx(TOOL_OFFSET * F[:3, 2], abs=1e-12)
    assert F[:3, 3] - wrist_center(model, JOINTS_3_91) == pytest.approx(FLANGE_D6 * F[:3, 2],
                                                                        abs=1e-12)


def test_a_frame_name_is_checked(model):
    with pytest.raises(ValueError, match='frame: expected one of base, wrist_centre, flange, '
                                         "tool, got 'elbow'"):
        frame_index(model, 'elbow')


def test_the_wrist_centre_needs_a_decoupled_arm():
    data = yaml.safe_load(default_description_path().read_text())
    data = copy.deepcopy(data)
    data['joints'][3]['dh']['a'] = 0.05           # a_4 != 0: no spherical wrist
    m = RobotModel.from_description(parse_description(data))
    assert frame_index(m, Frame.TOOL) == m.dof + 1
    with pytest.raises(NotDecoupledError):
        frame_index(m, Frame.WRIST_CENTRE)


def test_frames_are_strings_round_trip():
    for frame in Frame:
        assert Frame(str(frame)) is frame and frame == frame.value


# --- friction: one function, against (5.18)-(5.22) written out here ------------------------

def _friction_by_hand(description, qd, viscous):
    """(5.18): T_sp u(qd) - T_sn u(-qd); (5.19): + T_vp qd u(qd) + T_vn qd u(-qd); u(0) = 0."""
    out = []
    for joint, v in zip(description.joints, qd):
        f = joint.friction
        if v > 0:
            out.append(f.coulomb_positive + f.viscous_positive * v if viscous else f.coulomb_positive)
        elif v < 0:
            out.append(-f.coulomb_negative + f.viscous_negative * v if viscous
                       else -f.coulomb_negative)
        else:
            out.append(0.0)
    return np.array(out)


@pytest.fixture(scope='module')
def asymmetric_model():
    """Direction-dependent coefficients on every joint, so that a mix-up shows."""
    data = yaml.safe_load(default_description_path().read_text())
    for i, j in enumerate(data['joints']):
        j['friction'] = dict(coulomb_positive=10.0 + i, coulomb_negative=20.0 + 3 * i,
                             viscous_positive=1.5 + i, viscous_negative=3.25 + 0.5 * i)
    return RobotModel.from_description(parse_description(data))


@pytest.mark.parametrize('which', ['umis', 'asymmetric'])
def test_friction_is_eqs_5_18_and_5_19(model, asymmetric_model, rng, which):
    m = model if which == 'umis' else asymmetric_model
    ws = DynamicsWorkspace(m)
    for _ in range(500):
        qd = rng.uniform(-2, 2, m.dof)
        qd[rng.random(m.dof) < 0.2] = 0.0          # exact zeros: u(0) = 0 (5.22)
        for viscous in (True, False):
            want = _friction_by_hand(m.description, qd, viscous)
            assert np.array_equal(friction_torque(m, qd, viscous=viscous), want)
            assert np.array_equal(friction_torque_unchecked(m, qd, viscous=viscous), want)
            assert np.array_equal(ws.friction_torque(qd, viscous=viscous), want)
    assert np.array_equal(friction_torque(m, np.full(m.dof, 0.5)),
                          friction_torque(m, np.full(m.dof, 0.5), viscous=True))   # the default


def test_the_law_compensates_with_the_model_friction(model, rng):
    from umis_control.control import ComputedTorque, hand_tuned_gains
    c = model.description.control
    gains = hand_tuned_gains(c.hand_tuned_kp, c.hand_tuned_kv)
    for friction, viscous in (('coulomb', False), ('full', True)):
        law = ComputedTorque(model, gains, 0.0025, friction=friction)
        for _ in range(50):
            qd = rng.uniform(-1, 1, model.dof)
            assert np.array_equal(law.friction_compensation(qd),
                                  _friction_by_hand(model.description, qd, viscous))
    law = ComputedTorque(model, gains, 0.0025, friction='none')
    assert np.array_equal(law.friction_compensation(rng.uniform(-1, 1, 6)), np.zeros(6))
