"""Fault injection on the bus and the controller's encoder plausibility check (no ROS)."""
import numpy as np
import pytest

from umis_control.control.plausibility import EncoderCheck
from umis_sim.injection import FaultyLink, LinkFaults


def test_no_faults_changes_nothing():
    link = FaultyLink(LinkFaults(), axis=1)
    assert [link.deliver(k * 0.0025, float(k)) for k in range(5)] == [[(k * 0.0025, float(k))] for k in range(5)]
    assert link.encoder(1.0, [0.1, 0.2], 1e-4) == [0.1, 0.2]


def test_drops_are_seeded_and_counted():
    def run(seed):
        link = FaultyLink(LinkFaults(drop_rate=0.3, seed=seed), axis=2)
        got = [len(link.deliver(k * 0.0025, k)) for k in range(1000)]
        return got, link.dropped
    a, dropped = run(7)
    assert a == run(7)[0] and a != run(8)[0]          # same seed, same cycles
    assert dropped == a.count(0) and 230 < dropped < 370


def test_delay_and_duplicates_keep_the_order():
    link = FaultyLink(LinkFaults(delay_cycles=2), axis=1)
    out = [link.deliver(k, k) for k in range(5)]
    assert out == [[], [], [(0, 0)], [(1, 1)], [(2, 2)]]
    link = FaultyLink(LinkFaults(duplicate_rate=1.0), axis=1)
    assert link.deliver(3, 'c') == [(3, 'c'), (3, 'c')] and link.duplicated == 1


def test_faults_start_at_from_time():
    link = FaultyLink(LinkFaults(drop_rate=1.0, from_time=1.0), axis=1)
    assert link.deliver(0.5, 1) == [(0.5, 1)] and link.deliver(1.0, 2) == []


def test_one_glitch_on_the_reported_sample():
    link = FaultyLink(LinkFaults(glitch_time=1.0, glitch_counts=10), axis=4)
    assert link.encoder(0.9975, [0.0, 0.0], 0.01) == [0.0, 0.0]
    assert link.encoder(1.0, [0.0, 0.0], 0.01) == [0.0, pytest.approx(0.1)]
    assert link.encoder(1.0025, [0.0, 0.0], 0.01) == [0.0, 0.0]     # once
    assert link.glitches == 1


def test_bad_rates_are_refused():
    with pytest.raises(ValueError, match='drop_rate'):
        LinkFaults(drop_rate=1.5)
    with pytest.raises(ValueError, match='delay_cycles'):
        LinkFaults(delay_cycles=-1)


def test_encoder_check_passes_real_motion_and_repairs_a_glitch():
    vmax = np.full(2, 0.7)
    check = EncoderCheck(vmax, 0.0025, [4.8e-5, 4.8e-5])
    q = np.zeros(2)
    for k in range(20):                      # at the velocity limit: all plausible
        q = q + vmax * 0.0025
        used, used_rate, bad = check.filter(q, vmax)
        assert bad == [] and np.array_equal(used, q)
    glitched = q + vmax * 0.0025 + np.array([0.0, 0.096])
    used, used_rate, bad = check.filter(glitched, vmax)
    assert bad == [2]
    assert used[1] == pytest.approx(q[1] + 0.7 * 0.0025)       # extrapolated
    assert used[0] == glitched[0]
    assert check.failing() == []
    for _ in range(3):                       # a failing encoder, not a glitch
        check.filter(glitched + 1.0, vmax)
    assert check.failing() == [1, 2] and check.rejected.tolist() == [3, 4]


def test_encoder_check_allows_the_motion_of_a_skipped_instant():
    """Real time can skip an instant: the step allowed grows with the time since the last sample."""
    vmax = np.full(1, 0.7)
    check = EncoderCheck(vmax, 0.0025, [4.8e-5])
    check.filter([0.0], [0.7])
    step = 3 * 0.7 * 0.0025 * 1.5                # more than one period allows, less than three
    assert check.filter([step], [0.7], dt=0.0075)[2] == []
    assert check.filter([2 * step], [0.7])[2] == [1]    # the same step in one period: implausible
