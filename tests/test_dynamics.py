"""Newton-Euler dynamics against pybullet (an independent implementation) and physics."""
import numpy as np
import pytest

from conftest import JOINTS_3_91
from umis_control.model import (coriolis_centrifugal, forward_dynamics, friction_torque,
                                gravity_torque, inverse_dynamics, kinetic_energy, mass_matrix,
                                potential_energy)


def _random_state(rng):
    return rng.uniform(-np.pi, np.pi, 6), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-12))


def test_inverse_dynamics_agrees_with_pybullet_on_200_states(model, bullet, rng):
    import pybullet
    client, body = bullet
    worst_tau = worst_m = worst_g = 0.0
    for _ in range(200):
        q, qd, qdd = _random_state(rng)
        tau = inverse_dynamics(model, q, qd, qdd)
        ref = pybullet.calculateInverseDynamics(body, q.tolist(), qd.tolist(), qdd.tolist(),
                                                physicsClientId=client)
        worst_tau = max(worst_tau, _rel(tau, ref))
        M_ref = pybullet.calculateMassMatrix(body, q.tolist(), physicsClientId=client)
        worst_m = max(worst_m, _rel(mass_matrix(model, q), M_ref))
        G_ref = pybullet.calculateInverseDynamics(body, q.tolist(), [0.0] * 6, [0.0] * 6,
                                                  physicsClientId=client)
        worst_g = max(worst_g, _rel(gravity_torque(model, q), G_ref))
    assert worst_tau < 1e-8
    assert worst_m < 1e-8
    assert worst_g < 1e-8


def test_dynamics_decomposes_into_m_v_g(model, rng):
    for _ in range(50):
        q, qd, qdd = _random_state(rng)
        tau = inverse_dynamics(model, q, qd, qdd)
        rebuilt = mass_matrix(model, q) @ qdd + coriolis_centrifugal(model, q, qd) + gravity_torque(model, q)
        assert tau == pytest.approx(rebuilt, rel=1e-10, abs=1e-9)


def test_mass_matrix_is_symmetric_positive_definite(model, rng):
    for _ in range(200):
        M = mass_matrix(model, rng.uniform(-np.pi, np.pi, 6))
        assert np.allclose(M, M.T, rtol=0, atol=1e-12)
        assert np.linalg.eigvalsh(M)[0] > 0.0


def test_skew_symmetry_of_mdot_minus_2c(model, rng):
    """qd^T (Mdot - 2C) qd = 0, i.e. qd . V = 1/2 qd^T Mdot qd (passivity)."""
    for _ in range(50):
        q, qd, _ = _random_state(rng)
        h = 1e-6
        Mdot = (mass_matrix(model, q + h * qd) - mass_matrix(model, q - h * qd)) / (2 * h)
        lhs = qd @ coriolis_centrifugal(model, q, qd)
        assert lhs == pytest.approx(0.5 * qd @ Mdot @ qd, rel=1e-6, abs=1e-7)


def test_gravity_is_the_gradient_of_potential_energy(model, rng):
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        h = 1e-6
        grad = np.array([(potential_energy(model, q + h * e) - potential_energy(model, q - h * e)) / (2 * h)
                         for e in np.eye(6)])
        assert gravity_torque(model, q) == pytest.approx(grad, abs=1e-6)


def test_free_motion_conserves_energy(model):
    """RK4 of the forward dynamics (5.24), tau = 0: kinetic + potential energy stays."""
    q, qd = JOINTS_3_91.copy(), np.array([0.5, -0.3, 0.4, 1.0, -0.8, 0.6])
    energy = lambda q, qd: kinetic_energy(model, q, qd) + potential_energy(model, q)
    e0 = energy(q, qd)
    dt = 1e-3
    f = lambda q, qd: (qd, forward_dynamics(model, q, qd, np.zeros(6)))
    for _ in range(500):
        k1 = f(q, qd)
        k2 = f(q + 0.5 * dt * k1[0], qd + 0.5 * dt * k1[1])
        k3 = f(q + 0.5 * dt * k2[0], qd + 0.5 * dt * k2[1])
        k4 = f(q + dt * k3[0], qd + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd = qd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    assert abs(energy(q, qd) - e0) < 1e-6 * max(abs(e0), 1.0)


def test_forward_dynamics_inverts_inverse_dynamics(model, rng):
    for _ in range(50):
        q, qd, qdd = _random_state(rng)
        tau = inverse_dynamics(model, q, qd, qdd) + friction_torque(model, qd)
        assert forward_dynamics(model, q, qd, tau, friction=True) == pytest.approx(qdd, rel=1e-8, abs=1e-8)


def test_friction_is_direction_dependent(model):
    k = model.friction_coefficients
    qd = np.array([0.2, -0.2, 0.0, 0.1, -0.1, 0.3])
    F = friction_torque(model, qd)
    assert F[0] == pytest.approx(k[0, 0] + k[0, 2] * 0.2)
    assert F[1] == pytest.approx(-k[1, 1] - k[1, 3] * 0.2)
    assert F[2] == 0.0                       # u_-1(0) = 0 (5.22)
    assert F[5] == pytest.approx(k[5, 0] + k[5, 2] * 0.3)


def test_friction_uses_the_negative_coefficients_for_negative_rates():
    from umis_control.model.description import parse_description, default_description_path
    from umis_control.model.robot import RobotModel
    import yaml
    data = yaml.safe_load(default_description_path().read_text())
    data['joints'][0]['friction'].update(coulomb_positive=10.0, coulomb_negative=20.0,
                                         viscous_positive=1.0, viscous_negative=3.0)
    m = RobotModel.from_description(parse_description(data))
    F = friction_torque(m, [1.0, 0, 0, 0, 0, 0]), friction_torque(m, [-1.0, 0, 0, 0, 0, 0])
    assert F[0][0] == pytest.approx(11.0)
    assert F[1][0] == pytest.approx(-23.0)


def test_bad_inputs_name_the_joint(model):
    with pytest.raises(ValueError, match='qd: value for joint_2 is not finite'):
        inverse_dynamics(model, np.zeros(6), [0, np.inf, 0, 0, 0, 0], np.zeros(6))
    with pytest.raises(ValueError, match=r'qdd: expected 6 values'):
        inverse_dynamics(model, np.zeros(6), np.zeros(6), np.zeros(7))
    with pytest.raises(ValueError, match='tau: value for joint_6 is not finite'):
        forward_dynamics(model, np.zeros(6), np.zeros(6), [0, 0, 0, 0, 0, np.nan])


def _random_inertia(rng):
    while True:
        p = rng.uniform(0.01, 0.5, 3)
        if p[0] + p[1] > p[2] and p[0] + p[2] > p[1] and p[1] + p[2] > p[0]:
            break
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I = Q @ np.diag(p) @ Q.T
    return ((I + I.T) / 2).tolist()


def test_random_arms_agree_with_pybullet(rng, tmp_path):
    """Beyond UMIS: random DH rows (a and alpha on one joint, d everywhere), rotated
    inertias, a tilted gravity and a rotated tool, against pybullet on the generated URDF."""
    import pybullet
    import yaml
    from umis_control.model import geometric_jacobian
    from umis_control.model.description import default_description_path, parse_description
    from umis_control.model.robot import RobotModel
    from umis_control.model.urdf import write_urdf
    base = yaml.safe_load(default_description_path().read_text())
    for trial in range(10):
        data = dict(base, joints=[dict(j) for j in base['joints']], links=[dict(l) for l in base['links']])
        for j in data['joints']:
            j['dh'] = {k: float(rng.uniform(-lim, lim)) for k, lim in (('alpha', 3), ('a', 0.5), ('d', 0.5))}
        for l in data['links']:
            l.update(mass=float(rng.uniform(0.5, 10)), center_of_mass=rng.uniform(-0.3, 0.3, 3).tolist(),
                     inertia=_random_inertia(rng))
        data['tool'] = dict(name='tool', xyz=rng.uniform(-0.2, 0.2, 3).tolist(), rpy=rng.uniform(-1, 1, 3).tolist())
        data['gravity'] = rng.uniform(-10, 10, 3).tolist()
        desc = parse_description(data, f'random-{trial}')
        m = RobotModel.from_description(desc)
        path = write_urdf(desc, tmp_path / f'r{trial}.urdf')
        client = pybullet.connect(pybullet.DIRECT)
        try:
            pybullet.setGravity(*m.gravity, physicsClientId=client)
            body = pybullet.loadURDF(str(path), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                     physicsClientId=client)
            tool_link = pybullet.getNumJoints(body, physicsClientId=client) - 1
            for _ in range(10):
                q, qd, qdd = _random_state(rng)
                ref = pybullet.calculateInverseDynamics(body, q.tolist(), qd.tolist(), qdd.tolist(),
                                                        physicsClientId=client)
                assert _rel(inverse_dynamics(m, q, qd, qdd), ref) < 1e-8
                assert _rel(mass_matrix(m, q), pybullet.calculateMassMatrix(body, q.tolist(), physicsClientId=client)) < 1e-8
                for i, value in enumerate(q):
                    pybullet.resetJointState(body, 2 * i, value, physicsClientId=client)
                lin, ang = pybullet.calculateJacobian(body, tool_link, [0, 0, 0], q.tolist(), [0.0] * 6,
                                                      [0.0] * 6, physicsClientId=client)
                assert geometric_jacobian(m, q) == pytest.approx(np.vstack([lin, ang]), abs=1e-9)
        finally:
            pybullet.disconnect(client)
