"""The ENP arm of seed 000: its description, direct and inverse models, Jacobian, singularities.

Golden figures: seed 000 (L2 = L4 = 0.4 m, the example of section 2.3.2) and the
verification figures of docs/enp-figures.md section 7. q are the actuated
joints (theta_1, theta_2, theta_3, theta_4, theta_5, theta_6), theta_3 the forearm's absolute
angle; alpha = theta_3 - theta_2.
"""
import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from umis_control.model import (DescriptionError, DynamicsWorkspace, UnreachablePoseError,
                                forward_kinematics, geometric_jacobian, inverse_dynamics,
                                inverse_kinematics, jacobian_dot_qd, load_description,
                                load_model, mass_matrix, singularity_measures, tool_pose,
                                wrist_center)
from umis_control.model import _kernels
from umis_control.model.description import default_description_path, parse_description
from umis_control.model.description_records import ArmKind, DHConvention, Kinematics
from umis_control.model.parallelogram_ik import shoulder_solutions

ENP_PATH = Path(__file__).resolve().parents[1] / 'config' / 'enp.yaml'
L2 = L4 = 0.4                      # m, the seed's example (2.3.2)
ALPHA_STOP = math.radians(60.0)    # theta_m, docs/enp-figures.md section 6


@pytest.fixture(scope='module')
def enp():
    return load_model(ENP_PATH)


def deg(*values):
    return np.radians(np.array(values, dtype=float))


def random_inside(enp, rng):
    """Actuated joints inside every stop: theta_2 and alpha drawn, theta_3 = theta_2 + alpha."""
    q = rng.uniform(enp.lower_limits, enp.upper_limits)
    q[2] = q[1] + rng.uniform(-ALPHA_STOP, ALPHA_STOP)
    return q


def wrapped_difference(a, b) -> float:
    return float(np.max(np.abs(np.remainder(np.asarray(a) - b + math.pi, 2 * math.pi) - math.pi)))


def euler_zxz(A):
    """(psi, beta, phi) of A = Rz(psi) Rx(beta) Rz(phi), eq. (2.15)-(2.17), beta > 0."""
    beta = math.acos(A[2, 2])
    s = math.sin(beta)
    return (math.atan2(A[0, 2] / s, -A[1, 2] / s), beta, math.atan2(A[2, 0] / s, A[2, 1] / s))


# --- the description ------------------------------------------------------------------------

def test_enp_description_says_what_the_arm_is():
    d = load_description(ENP_PATH)
    k = d.kinematics
    assert k.convention is DHConvention.MODIFIED and k.kind is ArmKind.PARALLELOGRAM_SHOULDER
    assert k.coupling[2] == (0.0, -1.0, 1.0, 0.0, 0.0, 0.0)        # alpha = theta_3 - theta_2
    assert k.serial_names == ('theta_1', 'theta_2', 'alpha', 'theta_4', 'theta_5', 'theta_6')
    (stop,) = k.passive_limits
    assert (stop.name, stop.index) == ('alpha', 2)
    assert stop.min == pytest.approx(-ALPHA_STOP) and stop.max == pytest.approx(ALPHA_STOP)
    assert [j.dh.a for j in d.joints] == [0.0, 0.0, L2, 0.0, 0.0, 0.0]   # a_{c-1} = L2 (§10)
    assert [j.dh.d for j in d.joints] == [0.0, 0.0, 0.0, L4, 0.0, 0.0]
    assert [b.name for b in d.loop_bodies] == ['crank', 'coupler']
    assert 'joints.joint_3.dh.a' in d.assumptions and 'loop_bodies' in d.assumptions
    assert all(len(reason) > 20 for reason in d.assumptions.values())


def test_umis_loads_exactly_as_before(model, rng):
    raw = yaml.safe_load(default_description_path().read_text())
    assert 'kinematics' not in raw and 'loop_bodies' not in raw
    assert model.description.kinematics == Kinematics() and model.description.loop_bodies == ()
    assert model.is_standard_serial and np.array_equal(model.coupling, np.eye(6))
    assert type(DynamicsWorkspace(model)) is DynamicsWorkspace
    for _ in range(20):
        q, qd, qdd = rng.uniform(-3, 3, (3, 6))
        args = (model.alpha, model.a, model.d)
        assert np.array_equal(forward_kinematics(model, q),
                              _kernels.link_frames(*args, q, model.tool_transform))
        inertial = (model.mass, model.center_of_mass, model.inertia)
        assert np.array_equal(inverse_dynamics(model, q, qd, qdd),
                              _kernels.rnea(*args, *inertial, q, qd, qdd, -model.gravity))
        assert np.array_equal(mass_matrix(model, q), _kernels.mass_matrix(*args, *inertial, q))


def _expect(data, key, fragment):
    with pytest.raises(DescriptionError) as info:
        parse_description(data, 'enp.yaml')
    assert info.value.key == key, str(info.value)
    assert fragment in str(info.value)


@pytest.fixture(scope='module')
def enp_raw():
    return yaml.safe_load(ENP_PATH.read_text())


def test_the_new_keys_are_validated(enp_raw):
    data = copy.deepcopy(enp_raw)
    data['kinematics']['convention'] = 'standard_dh'
    _expect(data, 'kinematics.convention', 'modified DH')
    data = copy.deepcopy(enp_raw)
    data['kinematics']['kind'] = 'delta'
    _expect(data, 'kinematics.kind', 'must be one of serial, parallelogram_shoulder')
    data = copy.deepcopy(enp_raw)
    data['kinematics']['coupling'][2] = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    _expect(data, 'kinematics.coupling', 'invertible')
    data = copy.deepcopy(enp_raw)
    data['kinematics']['serial_joints'][2]['min'] = 2.0
    _expect(data, 'kinematics.serial_joints[2].min', 'must be below max')
    data = copy.deepcopy(enp_raw)
    data['loop_bodies'][0]['from_frame'] = 7
    _expect(data, 'loop_bodies[0].from_frame', 'DH frame index 0..6')
    data = copy.deepcopy(enp_raw)
    data['loop_bodies'][1]['steps'][0]['beta'] = 0.0
    _expect(data, 'loop_bodies[1].steps[0].beta', 'unknown key')
    data = copy.deepcopy(enp_raw)
    data['loop_bodies'][1]['name'] = 'upper_arm'
    _expect(data, 'loop_bodies[1].name', 'already a link name')
    data = copy.deepcopy(enp_raw)
    data['loop_bodies'][0]['inertia'][0][0] = -1.0
    _expect(data, 'loop_bodies[0].inertia', 'positive definite')


# --- direct model -------------------------------------------------------------------------

def test_fk_is_the_printed_direct_model(enp, rng):
    """(2.14) for P, (2.10) x (2.12) for the rotation, and the approach vector r_13..r_33."""
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, 6)
        S, C = np.sin(q), np.cos(q)
        T = tool_pose(enp, q)
        k = L2 * C[1] + L4 * S[2]
        assert np.allclose(T[:3, 3], [C[0] * k, S[0] * k, L2 * S[1] - L4 * C[2]],
                           rtol=0.0, atol=1e-15)                                   # (2.14)
        R0c = np.array([[C[0] * C[2], -C[0] * S[2], S[0]], [S[0] * C[2], -S[0] * S[2], -C[0]],
                        [S[2], C[2], 0.0]])                                        # (2.10)
        c4, s4, c5, s5, c6, s6 = C[3], S[3], C[4], S[4], C[5], S[5]
        Rc6 = np.array([[c4 * c5 * c6 - s4 * s6, -c4 * c5 * s6 - s4 * c6, c4 * s5],
                        [s5 * c6, -s5 * s6, -c5],
                        [s4 * c5 * c6 + c4 * s6, -s4 * c5 * s6 + c4 * c6, s4 * s5]])  # (2.12)
        assert np.allclose(T[:3, :3], R0c @ Rc6, rtol=0.0, atol=1e-15)
        approach = [(C[2] * c4 * s5 + S[2] * c5) * C[0] + S[0] * s4 * s5,
                    (C[2] * c4 * s5 + S[2] * c5) * S[0] - C[0] * s4 * s5,
                    S[2] * c4 * s5 - C[2] * c5]
        assert np.allclose(T[:3, 2], approach, rtol=0.0, atol=1e-15)
        assert np.allclose(wrist_center(enp, q), T[:3, 3], rtol=0.0, atol=1e-15)


# --- inverse model ------------------------------------------------------------------------

def test_the_seeds_ik_example_has_four_shoulders_and_one_inside(enp):
    """2.3.2: P = (0.4, 0, 0.4), rho = 0.32, R = 0; only (0, 90, 90) passes the stops."""
    shoulders = shoulder_solutions(enp, (0.4, 0.0, 0.4))
    found = sorted((round(math.degrees(s.theta_1)) % 360, round(math.degrees(s.theta_2)) % 360,
                    round(math.degrees(s.theta_3)) % 360) for s in shoulders)
    assert found == sorted([(0, 0, 180), (180, 180, 180), (180, 90, 270), (0, 90, 90)])
    rho, Z = 0.32, 0.4
    for s in shoulders:      # S2 is a root of (2.22), C3 follows from (2.23)
        lam, R = math.sin(s.theta_2), 0.0
        assert rho * lam ** 2 - 2 * Z * (R * L4 + L2) * lam + L4 ** 2 * (R ** 2 - 1) + Z ** 2 \
            == pytest.approx(0.0, abs=1e-15)
        assert math.cos(s.theta_3) == pytest.approx((L2 * lam - Z) / L4, abs=1e-15)
    T = tool_pose(enp, deg(0, 90, 90, 20, 50, -30))
    solutions = inverse_kinematics(enp, T)
    assert len(solutions) == 8
    for s in solutions:
        assert s.position_error < 1e-15 and s.orientation_error < 1e-14
        if wrapped_difference(s.q[:3], deg(0, 90, 90)) < 1e-12:
            assert s.within_limits
        else:            # a mechanical stop: alpha = +-pi, theta_1 = pi or theta_2 in {0, pi}
            assert not s.within_limits and s.violated_joints
    assert sum(s.within_limits for s in solutions) == 2


def _inside_shoulders(solutions):
    return sorted({tuple(np.round(np.degrees(s.q), 6)) for s in solutions if s.within_limits})


def test_verification_case_2_wrist_singular(enp):
    q = deg(0, 90, 90, 0, 0, 0)
    T = tool_pose(enp, q)
    assert np.allclose(T[:3], [[0, 0, 1, 0.4], [0, -1, 0, 0], [1, 0, 0, 0.4]], atol=1e-15)
    m = singularity_measures(enp, q)
    assert m.arm == pytest.approx(0.064, abs=1e-15) and m.wrist == pytest.approx(0.0, abs=1e-15)
    best = inverse_kinematics(enp, T, q)[0]
    assert best.within_limits and best.wrist_singular and best.position_error < 1e-15


def test_verification_case_3(enp):
    q = deg(0, 90, 90, 30, 45, 60)
    T = tool_pose(enp, q)
    assert np.allclose(T[:3], [[-0.353553, 0.612372, 0.707107, 0.4],
                               [-0.926777, -0.126826, -0.353553, 0.0],
                               [-0.126826, -0.780330, 0.612372, 0.4]], rtol=0.0, atol=1e-6)
    assert np.degrees(euler_zxz(T)) == pytest.approx([63.434949, 52.238756, -170.768480],
                                                     abs=1e-6)
    solutions = inverse_kinematics(enp, T, q)
    assert len(solutions) == 8
    assert _inside_shoulders(solutions) == sorted([(0.0, 90.0, 90.0, 30.0, 45.0, 60.0),
                                                   (0.0, 90.0, 90.0, -150.0, -45.0, -120.0)])


def test_verification_case_4(enp):
    q = deg(30, 100, 80, -40, 60, 25)
    T = tool_pose(enp, q)
    assert np.allclose(T[:3], [[-0.560117, 0.790463, 0.247866, 0.280994],
                               [-0.360868, -0.502142, 0.785893, 0.162232],
                               [0.745683, 0.350745, 0.566511, 0.324464]], rtol=0.0, atol=1e-6)
    assert np.degrees(euler_zxz(T)) == pytest.approx([162.495051, 55.492709, 64.809228],
                                                     abs=1e-6)
    J = geometric_jacobian(enp, q)
    assert np.allclose(J[:3, :3], [[-0.162232, -0.341147, 0.060153],
                                   [0.280994, -0.196962, 0.034730],
                                   [0.0, -0.069459, 0.393923]], rtol=0.0, atol=1e-6)
    m = singularity_measures(enp, q)
    assert m.arm == pytest.approx(0.0487834, abs=1e-7)
    assert m.wrist == pytest.approx(-0.866025, abs=1e-6)
    assert np.linalg.det(J) == pytest.approx(-0.0422477, abs=1e-7)
    solutions = inverse_kinematics(enp, T, q)
    assert len(solutions) == 8
    assert _inside_shoulders(solutions) == sorted([(30.0, 100.0, 80.0, -40.0, 60.0, 25.0),
                                                   (30.0, 100.0, 80.0, 140.0, -60.0, -155.0)])
    outside = {}
    for s in solutions:
        if not s.within_limits:
            shoulder = tuple(round(math.degrees(math.remainder(v, 2 * math.pi))) for v in s.q[:3])
            outside.setdefault(shoulder, set()).update(s.violated_joints)
    assert set(outside) == {(30, -10, -170), (-150, -170, 170), (-150, 80, -80)}
    assert 'alpha' in outside[(30, -10, -170)] and 'alpha' in outside[(-150, 80, -80)]
    assert 'joint_2' in outside[(-150, -170, 170)]


def test_verification_case_5_theta_1_is_free_on_axis_1(enp):
    q = deg(0, 135, 135, 0, 90, 0)
    T = tool_pose(enp, q)
    assert np.allclose(T[:3, 3], [0.0, 0.0, 0.565685], rtol=0.0, atol=1e-6)
    assert singularity_measures(enp, q).arm == pytest.approx(0.0, abs=1e-15)
    for theta_1 in (-1.0, 0.3, 2.0):                # any theta_1 reaches the pose
        reference = q.copy()
        reference[0] = theta_1
        best = inverse_kinematics(enp, T, reference)[0]
        assert best.within_limits and best.arm_singular
        assert best.q[0] == pytest.approx(theta_1, abs=1e-15)
        assert best.position_error < 1e-12 and best.orientation_error < 1e-12


def test_ik_recovers_1000_random_configurations_inside_the_stops(enp, rng):
    for _ in range(1000):
        q = random_inside(enp, rng)
        solutions = inverse_kinematics(enp, tool_pose(enp, q), q)
        assert all(s.position_error <= 1e-9 and s.orientation_error <= 1e-9 for s in solutions)
        assert solutions[0].within_limits
        assert wrapped_difference(solutions[0].q, q) < 1e-7, (q, solutions[0].q)
        assert len(solutions) == 8


def test_an_unreachable_pose_raises(enp):
    T = np.eye(4)
    T[:3, 3] = (0.9, 0.0, 0.0)
    with pytest.raises(UnreachablePoseError, match='out of reach'):
        inverse_kinematics(enp, T)


# --- Jacobian and singularities -----------------------------------------------------------

def _finite_difference_jacobian(enp, q, h=1e-6):
    J = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        Tp, Tm = tool_pose(enp, q + e), tool_pose(enp, q - e)
        J[:3, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ tool_pose(enp, q)[:3, :3].T
        J[3:, j] = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    return J


def test_jacobian_against_finite_differences_of_fk(enp, rng):
    for _ in range(50):
        q, qd = random_inside(enp, rng), rng.uniform(-2, 2, 6)
        assert np.allclose(geometric_jacobian(enp, q), _finite_difference_jacobian(enp, q),
                           rtol=0.0, atol=1e-8)
        h = 1e-6
        Jdot_qd = (geometric_jacobian(enp, q + h * qd)
                   - geometric_jacobian(enp, q - h * qd)) @ qd / (2 * h)
        assert np.allclose(jacobian_dot_qd(enp, q, qd), Jdot_qd, rtol=0.0, atol=1e-7)


def test_singularity_determinants_are_the_seeds(enp, rng):
    """J = [[B, 0], [D, E]] (3.25) at P; det B (3.26), det E = -S5 (3.30)."""
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, 6)
        S, C = np.sin(q), np.cos(q)
        J = geometric_jacobian(enp, q)                     # at P: no tool offset
        assert np.allclose(J[:3, 3:], 0.0, rtol=0.0, atol=1e-15)
        k = L2 * C[1] + L4 * S[2]
        B = [[-S[0] * k, -L2 * C[0] * S[1], L4 * C[0] * C[2]],
             [C[0] * k, -L2 * S[0] * S[1], L4 * S[0] * C[2]],
             [0.0, L2 * C[1], L4 * S[2]]]                  # (3.21)
        assert np.allclose(J[:3, :3], B, rtol=0.0, atol=1e-15)
        assert np.allclose(J[3:, 1], 0.0, atol=1e-15)     # theta_2 does not turn the forearm
        m = singularity_measures(enp, q)
        assert m.arm == pytest.approx(L2 * L4 * k * math.cos(q[2] - q[1]), abs=1e-15)
        assert m.wrist == pytest.approx(-S[4], abs=1e-15)


def test_the_urdf_generator_writes_the_loops_tree_not_a_wrong_serial_chain(enp):
    """The mechanism's tree, the loop left for the plant to close (tests/test_enp_plant.py)."""
    from umis_control.model.urdf import urdf_string
    text = urdf_string(enp.description)
    assert 'loop closure: coupler' in text and '"coupler_joint"' in text and '"alpha"' in text


def test_the_loop_arms_workspace_keeps_the_friction_of_its_joints(enp, rng):
    from umis_control.model import friction_torque
    qd = rng.uniform(-2, 2, 6)
    assert np.array_equal(DynamicsWorkspace(enp).friction_torque(qd), friction_torque(enp, qd))
    assert friction_torque(enp, np.ones(6)) == pytest.approx([2.675] * 3 + [0.443] * 3)


def test_the_batch_functions_planning_uses_agree_with_the_generic_ones_on_the_loop_arm():
    from umis_control.model import load_description, RobotModel, tool_pose
    from umis_control.model.dynamics import inverse_dynamics, inverse_dynamics_many
    from umis_control.model.jacobian import singularity_measures, singularity_measures_many
    from umis_control.model.kinematics import tool_poses
    from pathlib import Path
    enp = RobotModel.from_description(load_description(Path(__file__).parents[1] / 'config' / 'enp.yaml'))
    rng = np.random.default_rng(4)
    Q = rng.uniform(-0.5, 0.5, (5, 6)) + np.array([0.0, 1.2, 1.4, 0.0, 1.0, 0.0])
    assert np.array_equal(tool_poses(enp, Q), [tool_pose(enp, q) for q in Q])
    m = singularity_measures_many(enp, Q)
    assert np.array_equal(m.arm, [singularity_measures(enp, q).arm for q in Q])
    QD = rng.normal(size=Q.shape)
    assert np.array_equal(inverse_dynamics_many(enp, Q, QD, QD),
                          [inverse_dynamics(enp, q, qd, qd) for q, qd in zip(Q, QD)])
