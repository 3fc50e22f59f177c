"""The plant's side of the lockstep handshake (umis_sim.lockstep), without ROS."""
import numpy as np

from umis_sim.lockstep import DriveCollector, recorder_due


def test_a_cycle_waits_for_every_board_not_lost():
    c = DriveCollector(dof=3, periods_per_cycle=2)
    assert c.missing(0) == [1, 2, 3]
    c.take(1, 0, False, [1.0, 2.0])
    c.take(3, 0, False, [5.0, 6.0])
    assert c.missing(0) == [2]
    c.take(2, 1, False, [9.0, 9.0])            # a drive of another cycle does not count
    assert c.missing(0) == [2]
    c.lose(2, 0, 'left the graph')
    assert c.missing(0) == [] and not c.all_lost
    efforts, brakes = c.inputs(0)
    assert np.array_equal(efforts, [[1.0, 0.0, 5.0], [2.0, 0.0, 6.0]])
    assert np.array_equal(brakes, [[False, True, False]] * 2)     # the lost board: braked


def test_a_lost_board_that_comes_back_is_waited_for_again():
    c = DriveCollector(dof=2, periods_per_cycle=1)
    c.lose(1, 4, 'left the graph')
    c.lose(2, 4, 'left the graph')
    assert c.all_lost and c.missing(5) == []
    assert c.regain(1) and not c.regain(1)
    assert c.missing(5) == [1]
    c.take(1, 5, True, [0.0])
    assert c.missing(5) == []
    efforts, brakes = c.inputs(5)
    assert brakes.tolist() == [[True, True]]


def test_stale_drives_are_not_applied():
    c = DriveCollector(dof=1, periods_per_cycle=1)
    c.take(1, 3, False, [7.0])
    efforts, brakes = c.inputs(4)               # the drive of cycle 3 is not the drive of 4
    assert efforts.tolist() == [[0.0]] and brakes.tolist() == [[True]]


def test_recorder_due_keeps_the_backlog_within_the_lag():
    p = 2_500_000
    assert recorder_due(10 * p, -1, 0, p)          # lag 0: never waits
    assert recorder_due(2 * p, -1, 3, p)           # the first cycles: nothing to wait for
    assert not recorder_due(10 * p, 6 * p, 3, p)
    assert recorder_due(10 * p, 7 * p, 3, p)
