"""Dynamics of the ENP arm (seed 000 ch. 4) in the actuated joints, loop bodies included.

The independent check: the eight bodies' poses written here from the seed's transforms
(2.5), (2.8) as 4x4 products, their Jacobians by complex step (exact to rounding), then
Lagrange: M = sum m Jv^T Jv + Jw^T I Jw, V from the Christoffel symbols of M (central
differences), G = dU/dq (complex step). None of this uses the model's recursion.
"""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from umis_control.model import (DynamicsWorkspace, coriolis_centrifugal, forward_dynamics,
                                gravity_torque, inverse_dynamics, kinetic_energy, load_model,
                                mass_matrix, potential_energy)
from umis_control.model.robot import RobotModel

ENP_PATH = Path(__file__).resolve().parents[1] / 'config' / 'enp.yaml'
L2 = L4 = 0.4           # m, seed 000 (2.3.2)
L3 = 0.1                # m, the crank (docs/enp-figures.md section 6)
G0 = 9.81
ALPHA_STOP = math.radians(60.0)


@pytest.fixture(scope='module')
def enp():
    return load_model(ENP_PATH)


def random_inside(enp, rng):
    q = rng.uniform(enp.lower_limits, enp.upper_limits)
    q[2] = q[1] + rng.uniform(-ALPHA_STOP, ALPHA_STOP)
    return q


# --- the seed's bodies, independently ------------------------------------------------------

def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                    dtype=np.result_type(t, float))


def _rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], dtype=float)


def _shift(x=0.0, y=0.0, z=0.0):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def seed_body_frames(q):
    """Frames of bodies 1, 2, c, 4, 5, 6 (modified DH, 2.5) and 3, a (secondary chain 2.8)."""
    t1, t2, t3, t4, t5, t6 = q
    alpha = t3 - t2
    T1 = _rz(t1)
    T2 = T1 @ _rx(math.pi / 2) @ _rz(t2)
    Tc = T2 @ _shift(x=L2) @ _rz(alpha)
    T4 = Tc @ _rx(math.pi / 2) @ _rz(t4) @ _shift(z=L4)
    T5 = T4 @ _rx(-math.pi / 2) @ _rz(t5)
    T6 = T5 @ _rx(math.pi / 2) @ _rz(t6)
    T3 = T1 @ _rx(math.pi / 2) @ _rz(t3)                 # 1T3 = 1T2(theta_3)
    Ta = T3 @ _shift(y=L3) @ _rz(-alpha)                 # 3Ta = [Rz(-alpha), (0, L3, 0)]
    return [T1, T2, Tc, T4, T5, T6, T3, Ta]


def test_the_secondary_chain_closes_the_loop(rng):
    """(2.9): 0Ta aTb bTc = 0Tc, with aTb = [Rz(alpha), (L2, 0, 0)], bTc = [I, (0, -L3, 0)]."""
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 6)
        frames = seed_body_frames(q)
        closed = frames[7] @ _shift(x=L2) @ _rz(q[2] - q[1]) @ _shift(y=-L3)
        assert np.allclose(closed, frames[2], rtol=0.0, atol=1e-15)


def _inertial(enp: RobotModel):
    d = enp.description
    bodies = list(d.links) + [next(b for b in d.loop_bodies if b.name == n)
                              for n in ('crank', 'coupler')]
    return [(b.mass, np.array(b.center_of_mass), np.array(b.inertia)) for b in bodies]


def _body_jacobians(enp, q, h=1e-20):
    """Per body (Jv of the centre of mass, Jw, R) by complex step."""
    inertial = _inertial(enp)
    base = seed_body_frames(np.asarray(q, dtype=float))
    out = [[np.empty((3, 6)), np.empty((3, 6)), T[:3, :3]] for T in base]
    for j in range(6):
        dq = np.array(q, dtype=complex)
        dq[j] += 1j * h
        for k, T in enumerate(seed_body_frames(dq)):
            R = T[:3, :3].real
            dR = T[:3, :3].imag / h
            W = dR @ R.T
            centre = T[:3, :3] @ inertial[k][1] + T[:3, 3]
            out[k][0][:, j] = centre.imag / h
            out[k][1][:, j] = (W[2, 1], W[0, 2], W[1, 0])
    return out


def lagrange_mass_matrix(enp, q):
    M = np.zeros((6, 6))
    for (Jv, Jw, R), (m, _, inertia) in zip(_body_jacobians(enp, q), _inertial(enp)):
        M += m * Jv.T @ Jv + Jw.T @ (R @ inertia @ R.T) @ Jw
    return M


def lagrange_potential(enp, q):
    """U = g sum m z_c (4.5); works on complex q."""
    return sum(G0 * m * (T[2, :3] @ c + T[2, 3])
               for T, (m, c, _) in zip(seed_body_frames(q), _inertial(enp)))


def lagrange_gravity(enp, q, h=1e-20):
    out = np.empty(6)
    for j in range(6):
        dq = np.array(q, dtype=complex)
        dq[j] += 1j * h
        out[j] = lagrange_potential(enp, dq).imag / h
    return out


def lagrange_coriolis(enp, q, qd, h=1e-5):
    """V_i = sum_jk c_ijk qd_j qd_k, c_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2."""
    dM = np.empty((6, 6, 6))                       # dM[:, :, k] = dM/dq_k
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        dM[:, :, k] = (lagrange_mass_matrix(enp, q + e) - lagrange_mass_matrix(enp, q - e)) / (2 * h)
    c = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 1, 0))
    return np.einsum('ijk,j,k->i', c, qd, qd)


# --- the tests ----------------------------------------------------------------------------

def test_mass_matrix_is_the_lagrangian_one_of_all_eight_bodies(enp, rng):
    for _ in range(30):
        q = rng.uniform(-math.pi, math.pi, 6)
        M = mass_matrix(enp, q)
        assert np.allclose(M, M.T, rtol=0.0, atol=0.0)
        assert np.linalg.eigvalsh(M)[0] > 0.0
        assert np.allclose(M, lagrange_mass_matrix(enp, q), rtol=0.0, atol=1e-14)


def test_gravity_is_du_dq_and_the_reference_closed_forms(enp, rng):
    """dU/dtheta_i with the corrected sign (docs/enp-figures.md section 5); G(q) of its section 7."""
    m3, ma, mc, m4, m5, m6 = 0.1404, 0.5616, 2.502, 0.25, 0.15, 0.10
    m2, Lc2, Lca, Lc3, Lc4, Lc5, Lc6 = 0.5616, 0.2, 0.2, 0.05, 0.0, 0.02, 0.03
    Lcc = 0.0153 / 2.502
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 6)
        S, C = np.sin(q), np.cos(q)
        wrist = m5 * Lc5 + m6 * Lc6
        expected = G0 * np.array([
            0.0,
            (m2 * Lc2 + ma * Lca + (mc + m4 + m5 + m6) * L2) * C[1],
            (-m3 * Lc3 - ma * L3 + mc * Lcc + m4 * (L4 + Lc4) + m5 * (L4 + Lc5 * C[4])
             + m6 * (L4 + Lc6 * C[4])) * S[2] + wrist * C[3] * S[4] * C[2],
            -S[2] * S[3] * S[4] * wrist,
            (S[2] * C[3] * C[4] + C[2] * S[4]) * wrist,
            0.0])
        G = gravity_torque(enp, q)
        assert np.allclose(G, expected, rtol=0.0, atol=1e-13)
        assert np.allclose(G, lagrange_gravity(enp, q), rtol=0.0, atol=1e-13)
    q4 = np.radians([30, 100, 80, -40, 60, 25])
    assert gravity_torque(enp, q4) == pytest.approx(
        [0.0, -2.428221, 1.505389, 0.032268, 0.031054, 0.0], abs=2e-6)


def test_inverse_dynamics_is_lagrange(enp, rng):
    """ID(q, qd, qdd) = M qdd + V + G against the independent Lagrangian."""
    for _ in range(10):
        q, qd, qdd = random_inside(enp, rng), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
        expected = (lagrange_mass_matrix(enp, q) @ qdd + lagrange_coriolis(enp, q, qd)
                    + lagrange_gravity(enp, q))
        assert np.allclose(inverse_dynamics(enp, q, qd, qdd), expected, rtol=0.0, atol=1e-8)


def test_id_is_m_qdd_plus_v_plus_g_and_forward_dynamics_inverts_it(enp, rng):
    for _ in range(50):
        q, qd, qdd = random_inside(enp, rng), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
        tau = inverse_dynamics(enp, q, qd, qdd)
        assert np.allclose(mass_matrix(enp, q) @ qdd + coriolis_centrifugal(enp, q, qd)
                           + gravity_torque(enp, q), tau, rtol=0.0, atol=1e-13)
        assert np.allclose(forward_dynamics(enp, q, qd, tau), qdd, rtol=0.0, atol=1e-9)
        assert np.array_equal(DynamicsWorkspace(enp).inverse_dynamics(q, qd, qdd), tau)


def test_energy_balance_v_is_mdot_qd_minus_dt_dq(enp, rng):
    """qd . V = qd^T Mdot qd / 2 (the skew property of Mdot - 2C) along qd."""
    h = 1e-6
    for _ in range(10):
        q, qd = random_inside(enp, rng), rng.uniform(-2, 2, 6)
        Mdot = (mass_matrix(enp, q + h * qd) - mass_matrix(enp, q - h * qd)) / (2 * h)
        assert qd @ coriolis_centrifugal(enp, q, qd) == pytest.approx(0.5 * qd @ Mdot @ qd,
                                                                      abs=1e-8)
        assert potential_energy(enp, q) == pytest.approx(lagrange_potential(enp, q), abs=1e-14)


def test_loop_bodies_kinetic_energies_are_the_reference_closed_forms(enp, rng):
    """T3 and Ta (docs/enp-figures.md section 5, corrected), from the model's own energy."""
    d = enp.description
    without_loop = RobotModel.from_description(dataclasses.replace(d, loop_bodies=()))
    crank, coupler = d.loop_bodies
    I3, Ia = np.diag(crank.inertia), np.diag(coupler.inertia)
    m3, Lc3, ma, Lca = crank.mass, crank.center_of_mass[1], coupler.mass, coupler.center_of_mass[0]
    for _ in range(20):
        q, qd = rng.uniform(-math.pi, math.pi, 6), rng.uniform(-2, 2, 6)
        S, C = np.sin(q), np.cos(q)
        a = q[2] - q[1]
        T3 = (0.5 * m3 * Lc3 ** 2 * (qd[2] ** 2 + S[2] ** 2 * qd[0] ** 2)
              + 0.5 * (I3[0] * S[2] ** 2 * qd[0] ** 2 + I3[1] * C[2] ** 2 * qd[0] ** 2
                       + I3[2] * qd[2] ** 2))
        Ta = (0.5 * ma * ((L3 * math.cos(a) * qd[2]) ** 2 + (Lca * qd[1] - L3 * math.sin(a) * qd[2]) ** 2
                          + (L3 * S[2] - Lca * C[1]) ** 2 * qd[0] ** 2)
              + 0.5 * (Ia[0] * S[1] ** 2 * qd[0] ** 2 + Ia[1] * C[1] ** 2 * qd[0] ** 2
                       + Ia[2] * qd[1] ** 2))
        loop = kinetic_energy(enp, q, qd) - kinetic_energy(without_loop, q, qd)
        assert loop == pytest.approx(T3 + Ta, abs=1e-13)


def test_motor_torques_of_the_chain_are_g_transpose_serial_torques(enp, rng):
    """tau_m = G^T tau_s (docs/enp-figures.md section 1) for the chain's links, G = the coupling."""
    d = enp.description
    coupled = RobotModel.from_description(dataclasses.replace(d, loop_bodies=()))
    serial = RobotModel.from_description(dataclasses.replace(
        d, loop_bodies=(), kinematics=dataclasses.replace(d.kinematics, coupling=())))
    G = enp.coupling
    for _ in range(20):
        q, qd, qdd = random_inside(enp, rng), rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
        tau_s = inverse_dynamics(serial, G @ q, G @ qd, G @ qdd)
        assert np.allclose(inverse_dynamics(coupled, q, qd, qdd), G.T @ tau_s,
                           rtol=0.0, atol=1e-13)


def test_a_perturbation_scales_the_loop_bodies_too(enp):
    from umis_control.model.perturbation import perturb_description
    d = enp.description
    perturbed = perturb_description(d, 10.0, seed=3)
    assert [b.name for b in perturbed.loop_bodies] == ['crank', 'coupler']
    for before, after in zip(d.links + d.loop_bodies, perturbed.links + perturbed.loop_bodies):
        assert 0.9 <= after.mass / before.mass <= 1.1 and after.mass != before.mass
        assert after.center_of_mass == before.center_of_mass
