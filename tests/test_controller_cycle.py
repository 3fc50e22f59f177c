"""The controller's cycle core (umis_control.control.cycle) without ROS: the cases that only
the live graph used to cover (late reports, stale data, a lost board, the stream behind and
the catch-up in order, a lost stream, every board gone)."""
import numpy as np
import pytest

from conftest import JOINTS_3_91
from umis_control.control import ReferenceSample, build_law
from umis_control.control.cycle import ControllerCycle

P = 2_500_000            # ns, one cycle
Q = JOINTS_3_91


@pytest.fixture
def core(model):
    return ControllerCycle(model, lambda q0: build_law(model, 'computed_torque', 'hand_tuned', 0.0025,
                                                       'none', q_start=q0),
                           period=0.0025, max_data_age=0.0075, lockstep=True)


def _all(q=Q):
    return [(a + 1, q[a], 0.0) for a in range(6)]


def _sample(k, end_k, move='m', q=Q):
    return ReferenceSample(k * P * 1e-9, q, np.zeros(6), np.zeros(6), end_k * P * 1e-9, move)


def test_a_cycle_waits_for_every_board_of_its_instant(core):
    assert core.take_reports(0, _all()[:5]) == []                # board 6 late
    out = core.take_reports(0, _all()[5:])
    assert [o.t_ns for o in out] == [0] and out[0].result.mode == 'holding'
    assert core.take_reports(0, _all()) == []                    # answered: nothing again


def test_the_stream_behind_holds_the_cycle_and_the_catch_up_runs_in_order(core):
    core.take_reference(0, None)           # the stream has spoken: lockstep waits for it
    core.take_reports(0, _all())
    for k in (1, 2, 3):                    # reports come, the stream has not covered them
        assert core.take_reports(k * P, _all()) == []
    assert core.pending == P
    out = core.take_reference(2 * P, None) + core.take_reference(3 * P, None)
    assert [o.t_ns for o in out] == [P, 2 * P, 3 * P]            # in order, none skipped


def test_stale_data_stops_the_move_naming_the_silent_board(core):
    core.take_reference(0, None)
    core.take_reports(0, _all())
    core.take_reference(P, _sample(1, 100))
    assert core.take_reports(P, _all())[0].result.event == 'started'
    for k in range(2, 13):
        core.take_reference(k * P, _sample(k, 100))
    out = []
    for k in range(2, 13):                 # board 4 falls silent (alive: real time, or a stall)
        out += core.take_reports(k * P, [r for r in _all() if r[0] != 4])
    stops = [o.result.event for o in out if o.result.event]
    assert stops and stops[0].startswith('stopped: joint_board_4 data 0.0075 s old'), stops


def test_a_lost_board_is_named_and_not_waited_for(core):
    core.take_reference(0, None)
    core.take_reports(0, _all())
    core.take_reference(P, _sample(1, 100))
    core.take_reports(P, _all())
    core.take_reference(2 * P, _sample(2, 100))
    assert core.take_reports(2 * P, [r for r in _all() if r[0] != 2]) == []
    assert core.check_liveness(True, lambda a: True, True) == []    # slow, alive: it waits
    out = core.check_liveness(True, lambda a: a != 2, True)          # the middleware: it left
    assert [o.t_ns for o in out] == [2 * P]
    assert out[0].result.event == 'stopped: joint_board_2 lost: left the graph (process ended)'
    assert any('joint_board_2 left the graph' in text for _, text in core.notes)
    core.take_reference(3 * P, None)
    assert [o.t_ns for o in core.take_reports(3 * P, [r for r in _all() if r[0] != 2])] == [3 * P]


def test_a_lost_stream_mid_move_stops_it_and_holds(core):
    core.take_reference(0, None)
    core.take_reports(0, _all())
    core.take_reference(P, _sample(1, 100))
    core.take_reports(P, _all())
    assert core.take_reports(2 * P, _all()) == [] and core.pending == 2 * P
    assert core.check_liveness(True, lambda a: True, True) == []     # alive: keep waiting
    out = core.check_liveness(False, lambda a: True, True)
    assert out[0].t_ns == 2 * P
    assert out[0].result.event == 'stopped: reference stream lost: the trajectory node left the graph'


def test_every_board_gone_stops_without_a_command(core):
    core.take_reference(0, None)
    core.take_reports(0, _all())
    out = core.check_liveness(True, lambda a: False, False)
    assert len(out) == 1 and not out[0].commanded
    assert out[0].result.event.startswith('stopped: every joint board lost')
    assert core.check_liveness(True, lambda a: False, False) == []   # said once


def test_real_time_does_not_wait_for_the_stream(model):
    core = ControllerCycle(model, lambda q0: build_law(model, 'computed_torque', 'hand_tuned', 0.0025,
                                                       'none', q_start=q0),
                           period=0.0025, max_data_age=0.0075, lockstep=False)
    core.take_reference(0, None)
    core.take_reports(0, _all())
    assert [o.t_ns for o in core.take_reports(P, _all())] == [P]


# --- the node's start-up and status report, in the core --------------------------------
from umis_control.control.controller_setup import (CONTROLLER_PARAMETERS, build_controller,  # noqa: E402
                                                   status_report)
from umis_control.model import load_description                                          # noqa: E402
from umis_msgs_py.parameters import ParameterError                                       # noqa: E402


def test_controller_built_from_parameters_runs_and_reports():
    d = load_description()
    c = build_controller(CONTROLLER_PARAMETERS.validate({'gains': 'natural_frequency',
                                                         'payload_mass': 3.0}), d)
    assert c.status_every == 400 and 'natural_frequency gains' in c.summary
    assert c.model.description is not d                     # the payload is in the law's model
    out = c.cycle.take_reports(0, _all())
    level, message, values, log = status_report(c.cycle, out[0].result, 'computed_torque', 'natural_frequency')
    values = dict(values)
    assert (level, message, log) == ('ok', 'holding', None)
    assert values['mode'] == 'holding' and values['law'] == 'computed_torque'
    assert np.allclose(eval(values['hold_position']), Q)


def test_bad_controller_parameters_fail_at_start_naming_them():
    for values, words in (({'law': 'lqr'}, 'parameter law: expected one of computed_torque'),
                          ({'gains': 'fast'}, 'parameter gains: expected one of hand_tuned'),
                          ({'friction_compensation': 'viscous'}, 'parameter friction_compensation'),
                          ({'max_data_age': -1.0}, 'parameter max_data_age: must be >= 0.0')):
        with pytest.raises(ParameterError, match=words):
            CONTROLLER_PARAMETERS.validate(values)


def test_a_stop_is_reported_as_an_error_with_its_reason(core):
    core.take_reference(0, None)
    core.take_reports(0, _all())
    core.set_board_fault(3, 'joint_3: watchdog')
    core.take_reference(P, None)
    out = core.take_reports(P, _all())
    level, message, values, log = status_report(core, out[-1].result, 'computed_torque', 'hand_tuned')
    assert level == 'error' and log[0] == 'error' and 'joint_3: watchdog' in log[1]
    assert dict(values)['event_kind'] == 'stopped'


# --- hostile or malformed reports and references: refused, named, nothing moves --------------
@pytest.mark.parametrize('bad, words', [
    ((3, float('nan'), 0.0), 'joint_board_3: report q = nan'),
    ((3, float('inf'), 0.0), 'is not finite'),
    ((2, 40.0, 0.0), 'beyond the stops'),
    ((5, Q[4], 1e6), 'rad/s is beyond 10000 rad/s'),
    ((9, 0.0, 0.0), 'report for axis 9'),
])
def test_a_bad_report_is_refused_and_the_cycle_waits_for_a_good_one(core, bad, words):
    core.take_reference(0, None)
    reports = [r for r in _all() if r[0] != bad[0]] + [bad]
    assert core.take_reports(0, reports) == [] or bad[0] == 9
    assert core.rejected_reports == 1 and words in core.notes[-1][1]
    if bad[0] != 9:
        out = core.take_reports(0, [(bad[0], Q[bad[0] - 1], 0.0)])   # the board's real report
        assert [o.t_ns for o in out] == [0]
        assert np.isfinite(out[0].result.effort).all()


@pytest.mark.parametrize('change, words', [
    (lambda s: s.q.__setitem__(3, s.q[3] + 0.5), 'axis 4 jumps +0.5 rad'),
    (lambda s: s.q.__setitem__(0, 1e3), 'outside its stops'),
    (lambda s: s.qd.__setitem__(1, 1e3), 'beyond its velocity limit'),
    (lambda s: s.qdd.__setitem__(2, float('nan')), 'finite values'),
])
def test_a_forged_reference_is_refused_and_the_move_stops_holding(core, change, words):
    core.take_reference(0, None)
    core.take_reports(0, _all())
    hold = core.supervisor.hold_position.copy()
    core.take_reference(P, _sample(1, 100))
    core.take_reports(P, _all())
    forged = _sample(2, 100, q=Q.copy())
    change(forged)
    core.take_reference(2 * P, forged)
    assert core.rejected_references == 1 and words in core.notes[-1][1]
    out = core.take_reports(2 * P, _all())                             # runs: no deadlock
    assert [o.t_ns for o in out] == [2 * P]
    result = out[-1].result
    assert result.event_kind == 'aborted' and 'reference refused' in result.event_reason
    assert words in result.event_reason
    assert np.abs(result.q_desired - Q).max() < 1e-9                  # holds, not the forged point
    assert np.abs(core.supervisor.hold_position - hold).max() < 1e-9
    core.take_reference(3 * P, _sample(3, 100))                        # the rest of the move: ignored
    assert core.take_reports(3 * P, _all())[-1].result.mode == 'holding'


def test_a_move_with_instants_skipped_is_not_taken_for_a_jump(core):
    """Real time may skip a sample: the rate is judged over the gap, from the move's last one."""
    core.take_reference(0, None)
    core.take_reports(0, _all())
    v = core.velocity_limits[0] * 0.5
    for k, dq in ((1, 0.0), (9, 8 * 0.0025 * v)):            # 8 cycles later, moved at half speed
        q = Q.copy()
        q[0] += dq
        s = ReferenceSample(k * P * 1e-9, q, np.zeros(6), np.zeros(6), 100 * P * 1e-9, 'm')
        core.take_reference(k * P, s)
    assert core.rejected_references == 0


@pytest.fixture
def realtime_core(model):
    return ControllerCycle(model, lambda q0: build_law(model, 'computed_torque', 'hand_tuned', 0.0025,
                                                       'none', q_start=q0),
                           period=0.0025, max_data_age=0.0075, lockstep=False)


@pytest.mark.parametrize('lockstep', [True, False])
def test_a_moves_first_sample_seen_after_skipped_instants(model, lockstep):
    """Real time: the first sample the controller sees may come some instants after the move's
    start (its id): the rate from the hold is judged over that gap. Lockstep sees every instant,
    so there the gap is one period; a gap longer than MAX_SKIPPED_START cycles is not allowed."""
    from umis_control.control.cycle import MAX_SKIPPED_START
    core = ControllerCycle(model, lambda q0: build_law(model, 'computed_torque', 'hand_tuned', 0.0025,
                                                       'none', q_start=q0),
                           period=0.0025, max_data_age=0.0075, lockstep=lockstep)
    core.take_reference(0, None)
    core.take_reports(0, _all())
    start, seen = 1, 4                     # the move starts at instant 1, seen first at 4
    v = core.velocity_limits[1] * 0.9
    q = Q.copy()
    q[1] += (seen - start + 1) * 0.0025 * v          # moved at 0.9 of the limit since its start
    s = ReferenceSample(seen * P * 1e-9, q, np.zeros(6), np.zeros(6), 100 * P * 1e-9, str(start * P))
    core.take_reference(seen * P, s)
    assert core.rejected_references == (1 if lockstep else 0)
    if not lockstep:                       # a forged start long ago buys no more than the cap
        core2 = ControllerCycle(model, lambda q0: build_law(model, 'computed_torque', 'hand_tuned',
                                                            0.0025, 'none', q_start=q0),
                                period=0.0025, max_data_age=0.0075, lockstep=False)
        core2.take_reference(0, None)
        core2.take_reports(0, _all())
        far = Q.copy()
        far[1] += (MAX_SKIPPED_START + 5) * 1.5 * 0.0025 * core.velocity_limits[1]
        k = 10_000
        core2.take_reference(k * P, ReferenceSample(k * P * 1e-9, far, np.zeros(6), np.zeros(6),
                                                    (k + 100) * P * 1e-9, '0'))
        assert core2.rejected_references == 1
        assert 'jumps' in next(iter(core2.refused_references.values()))


def test_a_sample_is_checked_like_a_goal_for_the_torque_it_needs(core, model):
    """A sample within the stops and velocity limits whose acceleration needs more than twice a
    joint's torque limit (inverse dynamics plus friction, as the planner checks a goal) is
    refused; the same sample at a plausible acceleration is followed."""
    from umis_control.control.cycle import REFERENCE_TORQUE_FACTOR
    from umis_control.model.dynamics import friction_torque, inverse_dynamics
    core.take_reference(0, None)
    core.take_reports(0, _all())
    qdd = np.zeros(6)
    qdd[4] = 1e4                                            # rad/s^2 on the wrist
    tau = inverse_dynamics(model, Q, np.zeros(6), qdd) + friction_torque(model, np.zeros(6))
    assert abs(tau[4]) > REFERENCE_TORQUE_FACTOR * model.effort_limits[4]     # the premise
    s = ReferenceSample(P * 1e-9, Q, np.zeros(6), qdd, 100 * P * 1e-9, 'm')
    core.take_reference(P, s)
    assert core.rejected_references == 1
    reason = next(iter(core.refused_references.values()))
    assert 'needs' in reason and 'x its limit' in reason, reason     # the first joint beyond it
    ok = ReferenceSample(2 * P * 1e-9, Q, np.zeros(6), np.full(6, 0.5), 100 * P * 1e-9, 'm2')
    core.take_reference(2 * P, ok)
    assert core.rejected_references == 1
