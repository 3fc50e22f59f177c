"""Gains, control laws and the supervisor (001 ch. 7, §9.3) against independent computations."""
import numpy as np
import pytest

from conftest import JOINTS_3_91
from umis_control.control import (ComputedTorque, IndependentPID, ReferenceSample, Supervisor,
                                  build_law, hand_tuned_gains, natural_frequency_gains,
                                  response_time_gains, response_time_pid_gains)
from umis_control.model import (coriolis_centrifugal, friction_torque, gravity_torque,
                                mass_matrix)

PERIOD = 0.0025


def test_response_time_gains_are_the_seed_figures():          # (9.3)-(9.5)
    g = response_time_gains(0.2)
    assert np.allclose(g.kp, 559.32, atol=5e-3) and np.allclose(g.kv, 47.30, atol=1e-9)
    n = natural_frequency_gains(23.65)
    assert np.allclose(n.kp, g.kp) and np.allclose(n.kv, g.kv)   # the same double pole


def test_pid_gains_put_a_triple_pole_that_settles_in_the_response_time():   # (7.19)-(7.20)
    g = response_time_pid_gains(0.2)
    roots = np.roots([1.0, g.kv[0], g.kp[0], g.ki[0]])
    assert np.allclose(roots.real, roots.real.mean(), atol=0.05) and np.allclose(roots.imag, 0, atol=0.05)
    # error dynamics e''' + Kv e'' + Kp e' + Ki e = 0 from a unit error: 5% at Tr
    x = np.array([1.0, 0.0, 0.0])
    A = np.array([[0, 1, 0], [0, 0, 1], [-g.ki[0], -g.kp[0], -g.kv[0]]])
    dt, t, last_above = 1e-5, 0.0, 0.0
    while t < 0.4:
        x = x + dt * (A @ x)
        t += dt
        if abs(x[0]) > 0.05:
            last_above = t
    assert abs(last_above - 0.2) < 0.005


def test_computed_torque_is_m_tau_prime_plus_v_g_f(model, rng):          # (7.1)-(7.5)
    law = ComputedTorque(model, hand_tuned_gains(), PERIOD, friction='full')
    law.limits[:] = np.inf
    for _ in range(5):
        q = JOINTS_3_91 + rng.uniform(-0.2, 0.2, 6)
        qd, q_d, qd_d, qdd_d = (rng.uniform(-0.5, 0.5, 6) for _ in range(4))
        q_d = q + 0.01 * q_d
        tau_p = qdd_d + law.gains.kv * (qd_d - qd) + law.gains.kp * (q_d - q)
        want = mass_matrix(model, q) @ tau_p + coriolis_centrifugal(model, q, qd) \
            + gravity_torque(model, q) + friction_torque(model, qd_d)
        assert np.allclose(law.torque(q, qd, q_d, qd_d, qdd_d), want, rtol=1e-9, atol=1e-9)


def test_saturation_and_anti_windup(model):
    law = build_law(model, 'computed_torque_pid', 'hand_tuned', PERIOD, friction='none')
    q = JOINTS_3_91
    far = q + np.array([0, 0, 1.0, 0, 0, 0])          # a huge error on axis 3
    for _ in range(200):
        tau = law.torque(q, np.zeros(6), far, np.zeros(6), np.zeros(6))
    assert abs(tau[2]) == pytest.approx(model.effort_limits[2])
    assert law.integral[2] < 0.01       # no wind-up while saturated (200 cycles would give 0.5)
    assert np.all(np.abs(law.gains.ki * law.integral) <= model.description.control.integral_limit + 1e-9)


def test_independent_pid_preload_holds_gravity(model):
    law = build_law(model, 'independent_pid', 'hand_tuned', PERIOD, q_start=JOINTS_3_91)
    assert isinstance(law, IndependentPID)
    law.preload(gravity_torque(model, JOINTS_3_91))
    tau = law.torque(JOINTS_3_91, np.zeros(6), JOINTS_3_91, np.zeros(6), np.zeros(6))
    assert np.allclose(tau, gravity_torque(model, JOINTS_3_91), atol=1e-9)


def test_supervisor_modes(model):
    law = build_law(model, 'computed_torque', 'hand_tuned', PERIOD, friction='none')
    sup = Supervisor(law)
    q = JOINTS_3_91
    r = sup.cycle(0.0, q, np.zeros(6))
    assert r.mode == 'holding' and np.allclose(r.effort, gravity_torque(model, q), atol=1e-9)
    ref = ReferenceSample(0.0025, q + 0.001, np.zeros(6), np.zeros(6), 0.005, 'm')
    assert sup.cycle(0.0025, q, np.zeros(6), ref).event == 'started'
    r = sup.cycle(0.005, q, np.zeros(6), ReferenceSample(0.005, q + 0.002, np.zeros(6), np.zeros(6), 0.005, 'm'))
    assert r.event == 'finished' and r.mode == 'holding' and np.allclose(sup.hold_position, q + 0.002)
    sup.cycle(0.0075, q, np.zeros(6), ReferenceSample(0.0075, q, np.zeros(6), np.zeros(6), 1.0, 'n'))
    r = sup.cycle(0.01, q + 0.003, np.zeros(6), None, 'joint_board_3 in fault')
    assert r.mode == 'stopped' and r.event.startswith('stopped') and np.allclose(sup.hold_position, q + 0.003)
    r = sup.cycle(0.0125, q, np.zeros(6), ReferenceSample(0.0125, q, np.zeros(6), np.zeros(6), 1.0, 'n'), 'still')
    assert r.mode == 'stopped' and np.allclose(r.q_desired, q + 0.003)      # references ignored
    assert sup.cycle(0.015, q, np.zeros(6)).event == 'recovered'
