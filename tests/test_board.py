"""Joint-board logic without ROS: quantisation, the ten-period velocity, watchdog, reset."""
import math

import pytest

from umis_sim.board import BoardConfig, BoardState, JointBoard


def _board(**kw):
    cfg = dict(joint_name='joint_3', effort_limit=424.0, reject_above=918.0,
               counts_per_rev=131072, has_brake=True)
    cfg.update(kw)
    return JointBoard(BoardConfig(**cfg))


def test_encoder_quantisation():
    b = _board()
    res = 2 * math.pi / 131072
    assert b.quantise(0.3) == pytest.approx(round(0.3 / res) * res)
    assert abs(b.quantise(0.3) - 0.3) <= res / 2


def test_velocity_is_the_difference_over_ten_periods():
    b = _board()
    T, v = 0.0005, 0.2
    positions = [v * T * k for k in range(15)]
    b.process_samples(positions[:5], [v] * 5)
    r = b.process_samples(positions[5:10], [v] * 5)
    r = b.process_samples(positions[10:15], [v] * 5)
    expected = (b.quantise(positions[14]) - b.quantise(positions[4])) / (10 * T)
    assert r.velocity == pytest.approx(expected, rel=1e-12)
    assert r.velocity == pytest.approx(v, abs=b.config.resolution / (10 * T))


def test_ideal_sensing_passes_the_truth():
    b = _board(ideal_sensing=True)
    r = b.process_samples([0.1, 0.2, 0.3, 0.4, 0.5], [1, 2, 3, 4, 5])
    assert (r.position, r.velocity) == (0.5, 5)


def test_saturation_and_invalid_commands():
    b = _board()
    assert b.command(1000.0 - 100.0, 0.0)            # 900 <= reject_above: saturated
    out = b.efforts_for_next_cycle(0.0)
    assert out.efforts == (424.0,) * 5 and out.brake == (False,) * 5
    assert not b.command(float('nan'), 0.0025)
    assert not b.command(2000.0, 0.0025)
    assert b.rejected_commands == 2 and 'out of range' in b.last_rejection


def test_watchdog_trips_at_its_timeout_and_only_reset_clears_it():
    b = _board(watchdog_timeout=0.010)
    b.command(5.0, 0.0)
    states = []
    for k in range(8):
        out = b.efforts_for_next_cycle(k * 0.0025)
        states.append((out.efforts, out.brake))
    # driving until 10 ms after the command, braked from the period after
    assert states[3][0] == (5.0,) * 5
    assert states[4][0] == (5.0, 0.0, 0.0, 0.0, 0.0) and states[4][1] == (False, True, True, True, True)
    assert b.state is BoardState.FAULT and 'watchdog' in b.fault_reason
    assert not b.command(5.0, 0.03)                   # a fault clears only on reset
    assert b.reset() and b.state is BoardState.DISABLED
    assert b.command(5.0, 0.03) and b.efforts_for_next_cycle(0.03).efforts == (5.0,) * 5


def test_axes_without_brake_get_zero_torque():
    b = _board(has_brake=False)
    out = b.efforts_for_next_cycle(0.0)
    assert out.efforts == (0.0,) * 5 and out.brake == (False,) * 5


def test_phase_offset_latches_later_and_reports_older_samples():
    b = _board(phase_offset=2, ideal_sensing=True)
    b.command(1.0, 0.0)
    b.efforts_for_next_cycle(0.0)
    b.command(2.0, 0.0025)
    assert b.efforts_for_next_cycle(0.0025).efforts == (1.0, 1.0, 2.0, 2.0, 2.0)
    assert b.process_samples([0.1, 0.2, 0.3, 0.4, 0.5], [0] * 5).position == 0.3


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match='phase_offset'):
        _board(phase_offset=5)
    with pytest.raises(ValueError, match='effort_limit'):
        _board(reject_above=1.0)
