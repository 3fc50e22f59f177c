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


# --- the node's start-up, services and diagnostics, in the core ---------------------------
from umis_control.model import load_description          # noqa: E402
from umis_msgs_py.parameters import ParameterError       # noqa: E402
from umis_sim.board_bus import BusSegment                # noqa: E402
from umis_sim.board_cycle import BOARD_PARAMETERS, build_board_cycle   # noqa: E402


def _built(**values):
    return build_board_cycle(BOARD_PARAMETERS.validate(values), load_description())


def test_built_from_parameters_with_the_description_limits():
    d = load_description()
    bc = _built(axis=2, reject_factor=1.5, command_latency_cycles=0)
    j = d.joints[1]
    cfg = bc.board.config
    assert (cfg.joint_name, cfg.effort_limit, cfg.has_brake) == (j.name, j.limits.effort, j.drive.brake)
    assert cfg.reject_above == pytest.approx(1.5 * j.limits.effort_peak)
    assert bc.latency == 0 and bc.lockstep


def test_bad_parameters_are_refused_naming_them():
    with pytest.raises(ValueError, match='parameter axis: must be 1..6, got 7'):
        _built(axis=7)
    for values, words in (({'command_latency_cycles': 2}, 'command_latency_cycles: must be <= 1'),
                          ({'inject_drop_rate': 1.5}, 'inject_drop_rate: must be <= 1.0'),
                          ({'mode': 'fast'}, 'mode: expected one of lockstep, realtime'),
                          ({'watchdog_timeout': 0.0}, 'watchdog_timeout: must be > 0')):
        with pytest.raises(ParameterError, match=words):
            BOARD_PARAMETERS.validate(dict(values, axis=1))


def test_injection_applies_only_to_the_listed_axes():
    assert _built(axis=3, inject_drop_rate=0.5, inject_axes=[3]).link.faults.drop_rate == 0.5
    assert _built(axis=2, inject_drop_rate=0.5, inject_axes=[3]).link.faults.drop_rate == 0.0
    assert _built(axis=2, inject_drop_rate=0.5).link.faults.drop_rate == 0.5     # [0]: all


def test_a_command_without_this_joint_is_rejected_by_name_but_answers():
    bc = _cycle()
    _frame(bc, 0)
    drive = bc.command_for(0.0, ['joint_1', 'joint_2'], [1.0, 2.0])
    assert drive is not None and drive.cycle == 0            # the instant is answered
    assert bc.rejections and "no effort for this joint" in bc.rejections[0]
    assert bc.board.rejected_commands == 1
    bc.rejections.clear()
    _, drive, _ = _frame(bc, 1)
    drive = bc.command_for(0.0, ['joint_3', 'joint_4'], [9.0, 4.0]) or drive
    assert not bc.rejections


def test_status_on_a_change_once_a_second_and_after_the_services():
    bc = _cycle()
    _frame(bc, 0)
    drive = bc.command(0.0, 5.0)
    assert bc.status_after(drive) == 'enabled'               # disabled -> enabled
    assert bc.status_after(drive) == 'enabled'               # cycle 0: the once-a-second line
    _, drive, _ = _frame(bc, 1)
    assert bc.status_after(drive) is None
    reason = bc.inject_fault()
    assert 'injected fault' in reason and bc.board.state is BoardState.FAULT
    assert bc.status_after(drive) is None                     # the service already said it
    assert dict(bc.diagnostic_values())['fault_reason'] == reason
    assert bc.reset() == (True, 'joint_4: fault cleared')
    assert bc.reset()[0] is False


def test_bus_segment_merges_reports_and_drives_of_one_cycle():
    seg = BusSegment(2)
    seg.begin_frame()
    seg.report(2, 0.2, 0.0, 1.0)
    assert seg.drive(2, 5, [0.0, 2.0]) is None               # inside the frame: waits
    seg.report(1, 0.1, 0.0, 0.5)
    assert seg.drive(1, 4, [1.0, 1.0]) is None
    reports, drive = seg.end_frame()
    assert reports == [(0.1, 0.0, 0.5), (0.2, 0.0, 1.0)]
    assert drive is None                                      # cycles 4 and 5: not one cycle
    assert seg.drive(1, 5, [0.0, 1.5]) == (5, [0.0, 1.5, 0.0, 2.0])   # axis order
    seg.begin_frame()
    seg.report(1, 0.1, 0.0, 0.5)
    assert seg.end_frame() == (None, None)                    # a board missing: nothing out


# --- hostile or malformed frames and commands: refused with the reason, nothing changes ----
@pytest.mark.parametrize('args, words', [
    ((1, T, [0.1] * 5, [0.0] * 5), None),                                     # the next one: taken
    ((1, T, [0.1] * 4, [0.0] * 4), 'expected 5 samples, got 4'),
    ((1, T, [float('nan')] * 5, [0.0] * 5), 'not finite'),
    ((1, T, [1e308] * 5, [0.0] * 5), 'not finite or beyond'),
    ((1, 7.0, [0.1] * 5, [0.0] * 5), "not its cycle's instant"),
    ((1000, 1000 * T, [0.1] * 5, [0.0] * 5), '1000 cycles ahead of cycle 0'),
    ((2 ** 32, 2 ** 32 * T, [0.1] * 5, [0.0] * 5), 'cycle index out of'),
])
def test_a_bad_frame_is_refused_and_the_board_goes_on(args, words):
    bc = _cycle()
    _frame(bc, 0)
    bc.command(0.0, 5.0)
    before = (bc.cycle, bc.board._history.copy(), bc.report)
    report, drive, _ = bc.frame(*args)
    if words is None:
        assert report is not None and bc.cycle == 1
        return
    assert (report, drive) == (None, None) and bc.rejected_frames == 1
    assert words in bc.rejections[0] and bc.rejections[0].startswith('joint_4: frame')
    assert (bc.cycle, bc.board._history, bc.report) == before           # nothing changed
    report, drive, _ = _frame(bc, 1)                                     # the real frame: taken
    assert report is not None and drive is not None


def test_a_command_from_the_future_or_not_finite_is_refused():
    bc = _cycle()
    assert bc.command(0.0, 1.0) is None and 'answers no report' in bc.rejections[-1]   # no frame yet
    _frame(bc, 0)
    assert bc.pending
    for stamp in (2 ** 31 - 1.0, float('inf'), float('nan'), -1.0, T):
        assert bc.command(stamp, 1.0) is None
        assert 'answers no report made' in bc.rejections[-1]
    assert bc.pending and bc.board.rejected_commands == 6                # still waiting, counted
    assert bc.command(0.0, 1.0).cycle == 0                               # the real one releases it


def test_untrusted_commands_are_all_refused_and_the_unbraked_axis_holds_its_torque_until_reset():
    bc = _cycle()
    _frame(bc, 0)
    bc.command(0.0, 5.0)
    _frame(bc, 1)
    _frame(bc, 2)
    assert bc.pending                                     # waits for the answer to report 1
    reason = '/umis/effort_command: 2 publishers (/umis/controller, /rogue): ...'
    drive = bc.distrust_commands(reason)
    assert drive is not None and drive.cycle == 2         # the waiting cycle goes out: no deadlock
    assert drive.efforts == (5.0,) * 5 and not drive.brake     # the torque it was driving
    assert bc.board.state is BoardState.FAULT and '/rogue' in bc.board.fault_reason
    assert 'holding 5 N*m until reset' in bc.board.fault_reason
    assert bc.command(2 * T, 50.0) is None and '/rogue' in bc.rejections[-1]
    for k in range(3, 400):                               # no wait, no watchdog trip: it holds
        report, drive, _ = _frame(bc, k)
        assert drive is not None and drive.efforts == (5.0,) * 5 and not drive.brake
    assert dict(bc.diagnostic_values())['untrusted'] == reason
    assert dict(bc.diagnostic_values())['hold'] == '5 N*m'
    assert not bc.reset()[0] and '/rogue' in bc.reset()[1]     # not while still untrusted
    bc.trust_again(commands=True)
    assert _frame(bc, 400)[1].efforts == (5.0,) * 5       # trusted again: still holds ...
    assert bc.reset()[0] and bc.hold is None              # ... until the operator's reset
    _frame(bc, 401)
    bc.command(401 * T, 7.0)
    assert bc.board.state is BoardState.ENABLED


def test_a_braked_axis_also_brakes_on_untrusted_commands_its_motor_still_holding():
    board = JointBoard(BoardConfig(joint_name='joint_2', effort_limit=100.0, reject_above=200.0,
                                   counts_per_rev=131072, has_brake=True))
    bc = BoardCycle(board, 2, wait_for_controller=True)
    _frame(bc, 0)
    bc.command(0.0, 30.0)
    _frame(bc, 1)
    _frame(bc, 2)
    drive = bc.distrust_commands('rogue')
    assert drive.brake and drive.efforts == (30.0,) * 5
    assert 'holding 30 N*m, braked until reset' in board.fault_reason


def test_untrusted_frames_take_no_sample_and_answer_each_frame_with_the_hold():
    bc = _cycle()
    _frame(bc, 0)
    bc.command(0.0, 4.0)
    _frame(bc, 1)
    bc.command(T, 4.0)
    bc.distrust_frames('/umis/plant/encoder_frame: 2 publishers (/umis/plant, /rogue): ...')
    for k in (2, 3, 10_000, 3):                           # the plant's and a rogue's cycle numbers
        report, drive, again = bc.frame(k, k * T, [9.0] * 5, [0.0] * 5)
        assert report is None and drive.cycle == k and drive.efforts == (4.0,) * 5
    bc.trust_again(commands=False)
    report, drive, _ = bc.frame(50, 50 * T, [0.2] * 5, [0.0] * 5)    # any cycle starts again
    assert report is not None and drive.efforts == (4.0,) * 5
