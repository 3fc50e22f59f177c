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
HAND_TUNED_KP = (1100.0, 1050.0, 1050.0, 1100.0, 1050.0, 1050.0)     # (9.6), 1/s^2
HAND_TUNED_KV = (25.0,) * 6                                          # (9.7), 1/s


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
    law = ComputedTorque(model, hand_tuned_gains(HAND_TUNED_KP, HAND_TUNED_KV), PERIOD,
                         friction='full')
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


def _sup(model, **tol):
    from umis_control.control.supervisor import Tolerances
    law = build_law(model, 'computed_torque', 'hand_tuned', PERIOD, friction='none')
    t = Tolerances(**{k: (np.full(6, v) if k in ('path', 'goal', 'hold') else v) for k, v in tol.items()})
    return Supervisor(law, tolerances=t, tool_position=lambda q: np.asarray(q)[:3])


def test_a_joint_beyond_its_path_tolerance_aborts_the_move_and_holds(model):
    sup = _sup(model, path=0.01)
    q = JOINTS_3_91
    sup.cycle(0.0, q, np.zeros(6))
    assert sup.cycle(0.0025, q, np.zeros(6), ReferenceSample(0.0025, q + 0.005, np.zeros(6), np.zeros(6), 1.0, 'm')).event == 'started'
    off = q.copy()
    off[4] -= 0.02
    r = sup.cycle(0.005, off, np.zeros(6), ReferenceSample(0.005, q, np.zeros(6), np.zeros(6), 1.0, 'm'))
    assert r.event == 'aborted: tolerance: joint 5 path error 0.02 rad > 0.01 rad'
    assert r.mode == 'holding' and np.allclose(r.q_desired, off)          # holds where measured
    # the rest of the aborted move's stream is ignored; a new move is taken
    r = sup.cycle(0.0075, off, np.zeros(6), ReferenceSample(0.0075, q, np.zeros(6), np.zeros(6), 1.0, 'm'))
    assert r.mode == 'holding' and not r.event and np.allclose(r.q_desired, off)
    r = sup.cycle(0.01, off, np.zeros(6), ReferenceSample(0.01, off, np.zeros(6), np.zeros(6), 1.0, 'n'))
    assert r.event == 'started'


def test_the_tool_deviation_is_a_path_tolerance_too(model):
    sup = _sup(model, tool=0.005)
    q = JOINTS_3_91
    sup.cycle(0.0, q, np.zeros(6))
    r = sup.cycle(0.0025, q, np.zeros(6), ReferenceSample(0.0025, q + np.r_[0.006, 0, 0, 0, 0, 0], np.zeros(6), np.zeros(6), 1.0, 'm'))
    assert r.event == 'aborted: tolerance: tool deviation 0.006 m > 0.005 m'


def test_the_goal_must_be_met_within_goal_time(model):
    q = JOINTS_3_91
    end = q + np.r_[0.05, 0.01, 0.01, 0.01, 0.01, 0.01]
    for reach, expected in ((True, 'finished'), (False, 'aborted: tolerance: joint 1 goal error 0.05 rad > 0.02 rad 0.01 s after the end')):
        sup = _sup(model, goal=0.02, goal_time=0.01)
        sup.cycle(0.0, q, np.zeros(6))
        r = sup.cycle(0.0025, q, np.zeros(6), ReferenceSample(0.0025, end, np.zeros(6), np.zeros(6), 0.0025, 'm'))
        assert r.event == 'started' and r.mode == 'settling'           # the end passed, not yet within
        events = []
        for k in range(2, 8):
            r = sup.cycle(k * PERIOD, end if reach and k == 4 else q, np.zeros(6))
            events += [r.event] if r.event else []
        assert events == [expected]
        assert r.mode == 'holding' and np.allclose(sup.hold_position, end if reach else q)


def test_a_drifting_hold_is_reported_once(model):
    sup = _sup(model, hold=0.05)
    q = JOINTS_3_91
    sup.cycle(0.0, q, np.zeros(6))
    events = [sup.cycle(k * PERIOD, q - np.r_[0, 0, 0, 0, 0.001 * k, 0], np.zeros(6)).event for k in range(1, 80)]
    drifts = [e for e in events if e]
    assert drifts == ['drifting: joint 5 drifted 0.051 rad > 0.05 rad from where the hold began']


def test_no_tolerances_change_no_outcome(model):
    sup = Supervisor(build_law(model, 'computed_torque', 'hand_tuned', PERIOD, friction='none'))
    q = JOINTS_3_91
    sup.cycle(0.0, q, np.zeros(6))
    sup.cycle(0.0025, q, np.zeros(6), ReferenceSample(0.0025, q + 1.0, np.zeros(6), np.zeros(6), 0.005, 'm'))
    assert sup.cycle(0.005, q, np.zeros(6), ReferenceSample(0.005, q + 1.0, np.zeros(6), np.zeros(6), 0.005, 'm')).event == 'finished'


def test_a_late_stream_never_finishes_a_move_early(model):
    """Real time: samples may come late; the move tracks its last sample a few cycles, then
    stops; it never counts as finished before its end (a run once 'succeeded' after 1.8 s of 4)."""
    sup = _sup(model)
    q = JOINTS_3_91
    sup.cycle(0.0, q, np.zeros(6))
    assert sup.cycle(0.0025, q, np.zeros(6), ReferenceSample(0.0025, q + 0.001, np.zeros(6), np.zeros(6), 1.0, 'm')).event == 'started'
    for k in range(2, 6):                     # four late samples: tracked on the last one
        r = sup.cycle(k * PERIOD, q, np.zeros(6))
        assert r.mode == 'tracking' and not r.event and np.allclose(r.q_desired, q + 0.001)
    r = sup.cycle(6 * PERIOD, q, np.zeros(6), ReferenceSample(6 * PERIOD, q + 0.002, np.zeros(6), np.zeros(6), 1.0, 'm'))
    assert r.mode == 'tracking' and sup.missed_samples == 0      # the stream caught up
    events = [sup.cycle(k * PERIOD, q, np.zeros(6)).event for k in range(7, 13)]
    assert [e for e in events if e] == ['aborted: reference stream late: no sample for 5 cycles (t = 0.0275 s)']
