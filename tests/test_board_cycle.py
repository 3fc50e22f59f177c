"""One board's side of the bus handshake (umis_sim.board_cycle) without ROS: the latency,
waiting for a live controller, invalid and repeated commands, a controller that leaves, a
frame sent again (the cases only the live graph used to cover)."""
import pytest

from umis_sim.board import BoardConfig, BoardState, JointBoard
from umis_sim.board_cycle import BoardCycle

T = 0.0025


def _cycle(**kw):
    board = JointBoard(BoardConfig(joint_name='joint_4', effort_limit=100.0, reject_above=200.0,
                                   counts_per_rev=131072, has_brake=False))
    return BoardCycle(board, 4, wait_for_controller=True, **kw)


def _frame(bc, k, q=0.1):
    return bc.frame(k, k * T, [q] * 5, [0.0] * 5)


def test_cycle_0_waits_for_its_answer_then_commands_lag_one_cycle():
    bc = _cycle()
    report, drive, again = _frame(bc, 0)
    assert report is not None and drive is None and bc.pending     # waits for the command of t0
    drive = bc.command(0.0, 5.0)
    assert drive.cycle == 0 and drive.efforts == (5.0,) * 5 and not drive.brake
    _, drive, _ = _frame(bc, 1)                  # the answer to report 0 is in: no wait
    assert drive.efforts == (5.0,) * 5
    assert bc.command(T, 7.0) is None            # latched for the next cycle
    _, drive, _ = _frame(bc, 2)
    assert drive.efforts == (7.0,) * 5


def test_a_late_command_releases_the_waiting_drive_and_repeats_are_ignored():
    bc = _cycle()
    _frame(bc, 0)
    bc.command(0.0, 1.0)
    _frame(bc, 1)                                # command of t1 not sent yet
    _, drive, _ = _frame(bc, 2)
    assert drive is None and bc.pending          # waits for the answer to report 1
    drive = bc.command(T, 3.0)
    assert drive.cycle == 2 and drive.efforts == (3.0,) * 5
    assert bc.command(T, 99.0) is None and bc.ignored_repeats == 1  # one command per instant


def test_an_invalid_command_answers_and_the_watchdog_counts_it_as_none():
    bc = _cycle()
    _frame(bc, 0)
    bc.command(0.0, 1.0)
    for k in range(1, 8):
        _, drive, _ = _frame(bc, k)
        drive = drive or bc.command((k - 1) * T, float('nan'))
        assert drive is not None                 # answered: the cycle goes on
        bc.command(k * T, float('nan'))
    assert bc.board.state is BoardState.FAULT and 'watchdog' in bc.board.fault_reason
    assert bc.rejections and 'not a finite number' in bc.rejections[0]


def test_a_controller_that_leaves_releases_the_drive_and_the_watchdog_names_it():
    bc = _cycle()
    bc.controller_presence(True)
    _frame(bc, 0)
    bc.command(0.0, 1.0)
    _, drive, _ = _frame(bc, 1)
    _, drive, _ = _frame(bc, 2)
    assert drive is None
    assert bc.controller_presence(True) is None          # slow, alive: it waits
    drive = bc.controller_presence(False)               # the middleware: it left
    assert drive.cycle == 2
    for k in range(3, 8):
        _, drive, _ = _frame(bc, k)
        assert drive is not None                        # nobody is waited for any more
    assert bc.board.state is BoardState.FAULT
    assert bc.board.fault_reason.endswith(': the controller left the graph')


def test_a_frame_sent_again_is_reported_and_answered_again():
    bc = _cycle()
    first, _, _ = _frame(bc, 0)
    again_report, again_drive, again = _frame(bc, 0)
    assert again and again_report == first and again_drive is None     # not answered yet
    drive = bc.command(0.0, 2.0)
    _, same, again = _frame(bc, 0)
    assert again and same == drive
    assert bc.frame(-5, 0.0, [0.0] * 5, [0.0] * 5) == (None, None, False)      # an old frame


def test_latency_zero_waits_for_the_answer_to_its_own_report():
    bc = _cycle(command_latency=0)
    _frame(bc, 0)
    bc.command(0.0, 1.0)
    _, drive, _ = _frame(bc, 1)
    assert drive is None
    assert bc.command(T, 4.0).efforts == (4.0,) * 5
    with pytest.raises(ValueError, match='command_latency_cycles'):
        _cycle(command_latency=2)
