"""The emulated hardware on the live DDS graph: plant + six boards + a test controller."""
import numpy as np
import pytest

from graph_harness import run_graph
from umis_control.model import forward_dynamics, gravity_torque, kinetic_energy, load_model

pytestmark = pytest.mark.graph       # starts ROS processes

MODEL = load_model()
CONFIGS = [np.array([1.0, 1.2, 0.3, 0.4, 1.2, 0.7]),
           np.array([2.9677, 2.0966, -0.9, -0.2599, 2.6127, 1.7645]),
           np.array([0.2, 0.4, 0.8, -1.0, 2.0, -0.5])]


def _plant(data):
    t = np.array([p[0] for p in data['plant']])
    q = np.array([p[1] for p in data['plant']])
    qd = np.array([p[2] for p in data['plant']])
    return t, q, qd


@pytest.mark.parametrize('q0', CONFIGS, ids=['a', 'b', 'c'])
def test_gravity_torque_holds_the_arm_for_two_seconds(q0):
    G = gravity_torque(MODEL, q0)
    data = run_graph(until=2.0, plant={'friction': False, 'initial_positions': list(q0)},
                     controller=['--efforts', *map(str, G)])
    t, q, _ = _plant(data)
    assert t[-1] >= 2.0
    assert np.max(np.abs(q - q0)) < 1e-3


def test_released_arm_falls_as_forward_dynamics_predicts():
    q0 = CONFIGS[0]
    data = run_graph(until=0.05, plant={'friction': False, 'initial_positions': list(q0)},
                     controller=['--efforts', *['0'] * 6])
    t, q, qd = _plant(data)
    # the model integrated as the plant does: semi-implicit Euler at 2 kHz (seed §9.2)
    qm, vm, dt = q0.copy(), np.zeros(6), 0.0005
    expected = {0.0: q0.copy()}
    for k in range(1, 101):
        vm = vm + dt * forward_dynamics(MODEL, qm, vm, np.zeros(6))
        qm = qm + dt * vm
        if k % 5 == 0:
            expected[round(k * dt, 6)] = qm.copy()
    compared = 0
    for ti, qi in zip(t, q):
        if ti > 0.05 + 1e-9:
            break
        ref = expected[round(ti, 6)]
        compared += 1
        fall = ref - q0
        if np.max(np.abs(fall)) > 1e-6:
            assert np.max(np.abs((qi - q0) - fall)) <= 0.01 * np.max(np.abs(fall))
    assert compared == 21


def test_free_swing_conserves_energy():
    q0, qd0 = CONFIGS[0], [0.2, -0.1, 0.15, 0.3, -0.2, 0.3]   # stays clear of the stops
    data = run_graph(until=2.0, plant={'friction': False, 'gravity': False,
                                       'initial_positions': list(q0),
                                       'initial_velocities': qd0},
                     controller=['--efforts', *['0'] * 6])
    _, q, qd = _plant(data)
    energy = np.array([kinetic_energy(MODEL, a, b) for a, b in zip(q, qd)])
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 0.005


def test_watchdog_trips_brakes_reports_and_resets():
    q0 = CONFIGS[0]
    G = gravity_torque(MODEL, q0)
    data = run_graph(until=0.6, plant={'initial_positions': list(q0)},
                     boards={'watchdog_timeout': 0.01},
                     controller=['--efforts', *map(str, G), '--stop-after', '40',
                                 '--reset-after', '60'])
    diags = data['diagnostics']
    faults = [d for d in diags if d[2] == 2 and 'watchdog' in d[3]]
    assert {d[1] for d in faults} == {f'umis/joint_board_{i}' for i in range(1, 7)}
    last_command = max(c for c in data['commands'] if c <= data['stopped_at'])
    for d in faults:   # reported within the timeout (plus the cycle that saw it)
        assert d[0] - last_command <= 0.01 + 0.0025 + 1e-9
    assert data['resets'] == [True] * 6
    assert {d[1] for d in diags if d[3] == 'reset'} == {f'umis/joint_board_{i}' for i in range(1, 7)}
    # axes 1-3 are braked between the trip and the reset: they do not move
    t, q, _ = _plant(data)
    trip = max(d[0] for d in faults)
    reset = min(d[0] for d in diags if d[3] == 'reset')
    held = (t > trip + 0.005) & (t < reset)
    assert held.sum() > 10
    assert np.ptp(q[held][:, :3], axis=0).max() < 1e-4
    # after the reset the boards drive again
    assert any(d[4].get('state') == 'enabled' for d in diags if d[0] > reset)


def test_two_lockstep_runs_with_the_same_seed_are_identical():
    runs = [run_graph(until=0.5, plant={'perturbation_percent': 10.0, 'perturbation_seed': 3,
                                        'initial_positions': list(CONFIGS[1])},
                      controller=['--gravity-feedback']) for _ in range(2)]
    a, b = (np.array([p[1] + p[2] + p[3] for p in r['plant'] if p[0] <= 0.5 + 1e-9])
            for r in runs)
    assert a.shape == b.shape == (201, 18)
    assert np.array_equal(a, b)


def test_boards_as_six_separate_processes():
    q0 = CONFIGS[0]
    G = gravity_torque(MODEL, q0)
    data = run_graph(until=0.3, plant={'friction': False, 'initial_positions': list(q0)},
                     controller=['--efforts', *map(str, G)], separate_boards=True)
    t, q, _ = _plant(data)
    # CI once: no plant state at all reached the test controller (cause not known): the log
    assert len(t) and t[-1] >= 0.3, data['log'][-3000:]
    assert np.max(np.abs(q - q0)) < 1e-4


def test_combined_board_frames_equal_per_axis_topics():
    """The bus only merges messages: the arm moves exactly as with one topic per board."""
    common = dict(until=0.4, plant={'perturbation_percent': 10.0, 'perturbation_seed': 2,
                                    'initial_positions': list(CONFIGS[1])},
                  controller=['--gravity-feedback'])
    bus = run_graph(**common)
    per_axis = run_graph(boards={'bus': False}, **common)
    a, b = (np.array([p[1] + p[2] + p[3] for p in r['plant'] if p[0] <= 0.4 + 1e-9])
            for r in (bus, per_axis))
    assert a.shape == b.shape == (161, 18)
    assert np.array_equal(a, b)
    assert np.ptp(a[:, :6], axis=0).max() > 2e-5        # it moved (5e-5 rad): the check means something
