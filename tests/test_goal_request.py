"""The goal-request protocol without ROS: parsing and checking a request
(umis_control.trajectory.goal_request), the once-per-id table, the trajectory core acting on
requests (client ids on every status, re-delivery ignored, a conflicting id rejected, a stop),
and the controller's side of a stop (halted, holding where measured, its own outcome)."""
import json

import numpy as np
import pytest

from conftest import JOINTS_3_91
from umis_control.control import ReferenceSample, build_law
from umis_control.control.controller_setup import status_report
from umis_control.control.cycle import ControllerCycle
from umis_control.model import pose_to_xyz_euler, tool_pose
from umis_control.trajectory.goal_request import GoalTable, RequestError, parse_request
from umis_control.trajectory.stream import (TRAJECTORY_PARAMETERS, GoalState, Idle, Level, Log,
                                            ReferenceStream, Sample, Status)

P = 2_500_000
LEAD = 4


def _req(**kw):
    return json.dumps(kw)


# --- parsing -------------------------------------------------------------------------------
def test_each_kind_of_request_parses():
    r = parse_request(_req(goal_id='a-1', move='reference'), 6)
    assert (r.goal_id, r.kind, r.move) == ('a-1', 'move', 'reference')
    r = parse_request(_req(goal_id='b.2:x_Y', joints=[1, 2, 3, 4, 5, 6], duration=2), 6)
    assert r.kind == 'joints' and r.positions == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0) and r.duration == 2.0
    r = parse_request(_req(goal_id='c', pose=[-0.5, 0, 0.6, 0.1, 0.2, 0.3]), 6)
    assert r.kind == 'pose' and r.duration is None and len(r.positions) == 6
    r = parse_request(_req(goal_id='d', via=[{'joints': [0] * 6, 'time': 1},
                                             {'joints': [0.1] * 6, 'time': 2.5}]), 6)
    assert r.kind == 'via' and r.via_kind == 'joints' and r.via_times == (1.0, 2.5)
    r = parse_request(_req(goal_id='e', stop=True), 6)
    assert r.kind == 'stop'


def test_one_and_one_point_zero_are_the_same_request():
    a = parse_request(_req(goal_id='x', joints=[1, 2, 3, 4, 5, 6]), 6)
    b = parse_request('{"joints": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], "goal_id": "x"}', 6)
    assert a.canonical == b.canonical


@pytest.mark.parametrize('text, goal_id, words', [
    ('not json', '', 'not one JSON object'),
    ('[1, 2]', '', 'expected a JSON object'),
    (_req(move='reference'), '', 'goal_id: expected 1-64 characters'),
    (_req(goal_id='has space', move='reference'), '', 'got "has space"'),
    (_req(goal_id='x' * 65, move='reference'), '', 'goal_id'),
    (_req(goal_id=7, move='reference'), '', 'got 7'),
    (_req(goal_id='g'), 'g', 'exactly one of move, joints, pose, via, stop, got none'),
    (_req(goal_id='g', move='reference', stop=True), 'g', 'got move, stop'),
    (_req(goal_id='g', move='reference', speed=2), 'g', "unknown key 'speed'"),
    (_req(goal_id='g', joints=[1, 2, 3]), 'g', 'joints: expected 6 numbers, got 3'),
    (_req(goal_id='g', joints=[1, 2, 3, 4, 5, 'x']), 'g', 'joints[5]: expected a number, got "x"'),
    ('{"goal_id": "g", "joints": [1, 2, 3, 4, 5, NaN]}', '', 'NaN is not a JSON number'),
    (_req(goal_id='g', pose=[1, 2, 3, 4, 5, 6], duration=-1), 'g', 'duration: must be > 0 s, got -1'),
    (_req(goal_id='g', pose=[1, 2, 3, 4, 5, 6], duration=True), 'g', 'duration: expected a number, got true'),
    (_req(goal_id='g', move='reference', duration=3), 'g', 'duration: only with joints or pose'),
    (_req(goal_id='g', stop=1), 'g', 'stop: expected true, got 1'),
    (_req(goal_id='g', move=''), 'g', 'move: expected the name of a move'),
    (_req(goal_id='g', via=[]), 'g', 'via: expected a non-empty list'),
    (_req(goal_id='g', via=[{'joints': [0] * 6}]), 'g', 'via[0]: no time'),
    (_req(goal_id='g', via=[{'joints': [0] * 6, 'time': 2}, {'pose': [0] * 6, 'time': 3}]), 'g',
     'via[1]: pose after joints points'),
    (_req(goal_id='g', via=[{'joints': [0] * 6, 'time': 2}, {'joints': [0] * 6, 'time': 2}]), 'g',
     'via[1].time: 2 s, times must increase'),
    (_req(goal_id='g', via=[{'joints': [0] * 6, 'time': 1, 'speed': 1}]), 'g', "via[0]: unknown key 'speed'"),
    ('{"goal_id": "g", "move": "a", "move": "b"}', '', "key 'move' given twice"),
])
def test_a_malformed_request_names_the_key_and_value(text, goal_id, words):
    with pytest.raises(RequestError) as info:
        parse_request(text, 6)
    assert words in str(info.value) and info.value.goal_id == goal_id


def test_the_table_acts_on_an_id_once():
    t = GoalTable()
    assert t.admit('a', 'x') == GoalTable.NEW
    assert t.admit('a', 'x') == GoalTable.REPEAT
    assert t.admit('a', 'y') == GoalTable.CONFLICT
    assert t.first('a') == 'x' and len(t) == 1


# --- the trajectory core ---------------------------------------------------------------------
def _stream(model, **parameters):
    s = ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate(parameters))
    s.take_controller_status({'mode': 'holding', 'hold_position': json.dumps(list(JOINTS_3_91))})
    _ticks(s, 0, 8)                     # requests are acted on a few clocks after the first status
    return s


def _statuses(records):
    return [r for r in records if isinstance(r, Status)]


def _ticks(s, first, last):
    out = []
    for k in range(first, last + 1):
        out += s.take_clock(k * P)
    return out


def _small_joints(**kw):
    return _req(goal_id='j1', joints=list(JOINTS_3_91 + [0, 0, 0, 0.01, 0, 0]), duration=0.1, **kw)


def test_every_status_of_a_request_carries_the_client_id(model):
    s = _stream(model)
    out = s.take_request(_small_joints())
    out += _ticks(s, 9, 60)
    assert [(r.state, r.values['goal_id']) for r in _statuses(out)] == [
        (GoalState.ACCEPTED, 'j1'), (GoalState.EXECUTING, 'j1')]
    samples = [r for r in out if isinstance(r, Sample)]
    assert len(samples) == 41 and samples[-1].trajectory.positions[-1][3] == pytest.approx(JOINTS_3_91[3] + 0.01)
    accepted = _statuses(out)[0]
    start = int(accepted.values['start_ns'])
    assert start == samples[0].t_ns
    out = s.take_controller_status({'mode': 'holding', 'event_kind': 'finished', 'move_id': str(start),
                                    'move_max_joint_error': '[0.001, 0, 0, 0, 0, 0]',
                                    'move_max_tool_deviation': '0.0002'})
    st = _statuses(out)[0]
    assert st.state == GoalState.SUCCEEDED and st.values['goal_id'] == 'j1'
    assert st.values['max_joint_error'] == '[0.001, 0, 0, 0, 0, 0]' and st.values['max_tool_deviation'] == '0.0002'


def test_a_request_delivered_again_is_ignored_and_a_reused_id_is_rejected(model):
    s = _stream(model)
    s.take_request(_small_joints())
    out = s.take_request(_small_joints())                       # transient local, again
    assert _statuses(out) == [] and 'ignored' in [r for r in out if isinstance(r, Log)][0].text
    out = s.take_request(_req(goal_id='j1', move='reference'))  # the id, other content
    st = _statuses(out)[0]
    assert st.state == GoalState.REJECTED and st.values['goal_id'] == 'j1'
    assert 'goal_id j1: used already for another request' in st.reason and '"joints"' in st.reason
    assert s.move.goal_id == 'j1'                               # the first goes on, unchanged


def test_a_malformed_request_is_rejected_once_with_its_id_or_without(model):
    s = _stream(model)
    out = s.take_request(_req(goal_id='m1', joints=[1, 2]))
    st = _statuses(out)[0]
    assert (st.state, st.values['goal_id'], st.level) == (GoalState.REJECTED, 'm1', Level.ERROR)
    assert 'joints: expected 6 numbers, got 2' in st.reason
    assert s.take_request(_req(goal_id='m1', joints=[1, 2])) == []    # re-delivered: once
    out = s.take_request('{"move": "reference"}')
    st = _statuses(out)[0]
    assert st.values['goal_id'] == '' and 'goal_id: expected' in st.reason
    assert any('(no goal_id) rejected' in r.text for r in out if isinstance(r, Log))
    out = s.take_request(_req(goal_id='m2', move='nonexistent'))
    assert _statuses(out)[0].state == GoalState.REJECTED and 'nonexistent' in _statuses(out)[0].reason
    assert s.move is None


def test_a_pose_request_reaches_the_pose_in_the_seeds_euler_angles(model):
    s = _stream(model)
    start = pose_to_xyz_euler(tool_pose(model, JOINTS_3_91))
    target = [start.x - 0.02, start.y, start.z, start.phi, start.theta, start.psi]
    out = s.take_request(_req(goal_id='p1', pose=target, duration=0.5))
    out += _ticks(s, 9, 250)
    samples = [r for r in out if isinstance(r, Sample)]
    end = pose_to_xyz_euler(samples[-1].trajectory.tool_poses[-1])
    assert np.allclose(list(end), target, atol=1e-9)
    assert samples[-1].trajectory.duration == pytest.approx(0.5)


def test_a_via_request_passes_its_points(model):
    s = _stream(model)
    mid = list(JOINTS_3_91 + [0, 0, 0, 0.02, 0, 0])
    out = s.take_request(_req(goal_id='v1', via=[{'joints': mid, 'time': 0.2},
                                                 {'joints': list(JOINTS_3_91), 'time': 0.4}]))
    out += _ticks(s, 9, 200)
    traj = [r for r in out if isinstance(r, Sample)][-1].trajectory
    assert np.allclose(traj.positions[80], mid) and np.allclose(traj.positions[-1], JOINTS_3_91)


def test_a_stop_ends_the_stream_at_the_next_uncovered_instant(model):
    s = _stream(model)
    s.take_request(_small_joints())
    out = _ticks(s, 9, 20)
    covered = s.covered_ns
    out = s.take_request(_req(goal_id='s1', stop=True))
    st = _statuses(out)[0]
    assert (st.state, st.values['goal_id'], st.values['stopped_goal']) == (GoalState.SUCCEEDED, 's1', 'j1')
    assert st.values['stop_time'] == f'{(covered + P) * 1e-9:.4f}'
    out = _ticks(s, 21, 28)
    assert all(isinstance(r, Idle) for r in out if isinstance(r, (Idle, Sample)))   # no more samples
    assert [r.t_ns for r in out if isinstance(r, Idle)][0] == covered + P
    move_id = str(s.move.start_ns)
    out = s.take_controller_status({'mode': 'holding', 'event_kind': 'halted', 'move_id': move_id,
                                    'event_reason': 'the stream ended the move'})
    st = _statuses(out)[0]
    assert (st.state, st.values['goal_id'], st.values['stop_id']) == (GoalState.STOPPED, 'j1', 's1')
    assert st.level is Level.INFO and s.move is None
    out = s.take_request(_req(goal_id='s2', stop=True))            # nothing to stop: fine
    assert _statuses(out)[0].reason == 'no active move: nothing to stop'


def test_a_stop_before_the_first_sample_ends_the_goal_at_once(model):
    s = _stream(model)
    s.take_request(_small_joints())
    out = s.take_request(_req(goal_id='s1', stop=True))            # not scheduled yet
    assert [(r.state, r.values['goal_id']) for r in _statuses(out)] == [
        (GoalState.STOPPED, 'j1'), (GoalState.SUCCEEDED, 's1')]
    out = _ticks(s, 9, 28)
    assert not any(isinstance(r, Sample) for r in out)


# --- the controller's side -------------------------------------------------------------------
@pytest.fixture
def core(model):
    return ControllerCycle(model, lambda q0: build_law(model, 'computed_torque', 'hand_tuned', 0.0025,
                                                       'none', q_start=q0),
                           period=0.0025, max_data_age=0.0075, lockstep=True,
                           tool_position=lambda q: tool_pose(model, q)[:3, 3])


def _reports(q):
    return [(a + 1, q[a], 0.0) for a in range(6)]


def test_the_controller_halts_a_move_its_stream_ends_and_holds_where_measured(core):
    Q = JOINTS_3_91
    core.take_reference(0, None)
    core.take_reports(0, _reports(Q))
    core.note_goal('2500000', 'j1')
    events = []
    for k in range(1, 20):
        # the stream: samples for 1..9 of a move ending at 50, then "no move" (a stop)
        ref = (ReferenceSample(k * P * 1e-9, Q + 1e-4 * k, np.zeros(6), np.zeros(6), 50 * P * 1e-9, str(P))
               if k < 10 else None)
        core.take_reference(k * P, ref)
        measured = Q + 0.9e-4 * k
        for o in core.take_reports(k * P, _reports(measured)):
            if o.result.event:
                events.append((o.t_ns, o.result))
    assert [e[1].event_kind for e in events] == ['started', 'halted']   # not waited for, not a fault
    t, result = events[1]
    assert t == 10 * P and result.mode == 'holding'
    assert np.allclose(core.supervisor.hold_position, Q + 0.9e-4 * 10)    # where it was measured
    assert np.allclose(result.q_desired, Q + 0.9e-4 * 10)
    level, _, values, _ = status_report(core, result, 'computed_torque', 'hand_tuned')
    values = dict(values)
    assert level == 'ok' and values['goal_id'] == 'j1' and values['event_kind'] == 'halted'
    assert json.loads(values['move_max_joint_error']) == pytest.approx([0.1e-4 * 9] * 6, rel=1e-6)
    assert float(values['move_max_tool_deviation']) > 0


def test_no_move_after_the_end_of_a_move_is_not_a_stop(core):
    Q = JOINTS_3_91
    core.take_reference(0, None)
    core.take_reports(0, _reports(Q))
    kinds = []
    for k in range(1, 12):
        ref = (ReferenceSample(k * P * 1e-9, Q, np.zeros(6), np.zeros(6), 5 * P * 1e-9, str(P))
               if k <= 5 else None)
        core.take_reference(k * P, ref)
        kinds += [o.result.event_kind for o in core.take_reports(k * P, _reports(Q)) if o.result.event]
    assert kinds == ['started', 'finished']


def test_a_request_before_the_graph_runs_waits_for_it(model):
    s = ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate({}))
    out = s.take_request(_small_joints())                      # the node has just come up
    assert _statuses(out) == [] and 'acted on once it does' in out[0].text
    assert _statuses(s.take_clock(0)) == []                    # a clock, no controller state yet
    # the latched history, newest last; then an older one (out of order): the newest counts
    out = s.take_controller_status({'mode': 'holding', 'hold_position': json.dumps([0.0] * 6)}, 0)
    out += s.take_controller_status({'mode': 'holding', 'hold_position': json.dumps(list(JOINTS_3_91))}, P)
    out += s.take_controller_status({'mode': 'holding', 'hold_position': json.dumps([0.0] * 6)}, 0)
    assert _statuses(out + _ticks(s, 1, 7)) == []              # not yet: the burst may go on
    out = _ticks(s, 8, 12)
    assert [(r.state, r.values['goal_id']) for r in _statuses(out)] == [
        (GoalState.ACCEPTED, 'j1'), (GoalState.EXECUTING, 'j1')]
    samples = [r for r in out + _ticks(s, 13, 60) if isinstance(r, Sample)]
    assert np.allclose(samples[0].trajectory.positions[0], JOINTS_3_91)     # from the newest hold


def test_a_request_waits_while_a_predecessors_stream_is_still_listed(model):
    """Come up at once after its predecessor, the node can find that one's publisher still on
    the reference topic (the controller would refuse the shared stream): a request waits until
    this node's publisher is the only one; for a second node that really runs, for
    SHARED_STREAM_WAIT_CHECKS peer checks only, then it is acted on (and named in the log)."""
    from umis_control.trajectory.stream import SHARED_STREAM_WAIT_CHECKS
    for leaves in (True, False):
        s = ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate({}))
        s.note_reference_publishers(2)                             # its own and the predecessor's
        s.take_controller_status({'mode': 'holding', 'hold_position': json.dumps(list(JOINTS_3_91))}, 0)
        _ticks(s, 0, 9)
        assert not s.ready
        out = s.take_request(_small_joints())
        assert _statuses(out) == [] and 'predecessor' in out[0].text
        for check in range(SHARED_STREAM_WAIT_CHECKS - 1):
            assert _statuses(s.note_reference_publishers(2, checked=True) + _ticks(s, 10 + check, 10 + check)) == []
        out = s.note_reference_publishers(1 if leaves else 2, checked=True)
        assert any('refuses a shared stream' in r.text for r in out if isinstance(r, Log)) is not leaves
        out = _ticks(s, 40, 42)
        assert [(r.state, r.values['goal_id']) for r in _statuses(out)][:1] == [(GoalState.ACCEPTED, 'j1')]


def test_requests_that_waited_are_each_answered_once(model):
    """Several requests deferred at start-up: each is answered once, in order (the records
    of one were once added to the stream's output twice per request: 2^n records, the node
    stuck logging)."""
    s = ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate({}))
    for i in range(12):
        s.take_request(_req(goal_id=f'bad{i}', joints=[1, 2]))
    s.take_controller_status({'mode': 'holding', 'hold_position': json.dumps(list(JOINTS_3_91))}, 0)
    out = _ticks(s, 0, 12)
    rejected = [r.values['goal_id'] for r in _statuses(out) if r.state == GoalState.REJECTED]
    assert rejected == [f'bad{i}' for i in range(12)]
    assert len([r for r in out if isinstance(r, Log) and 'rejected' in r.text]) == 12


def test_a_move_whose_first_sample_is_refused_is_aborted_before_it_starts(core):
    Q = JOINTS_3_91
    core.take_reference(0, None)
    core.take_reports(0, _reports(Q))
    far = Q + [0, 0, 0, 0.02, 0, 0]          # planned from a stale hold: a jump from the real one
    events = []
    for k in range(1, 6):
        core.take_reference(k * P, ReferenceSample(k * P * 1e-9, far, np.zeros(6), np.zeros(6),
                                                   50 * P * 1e-9, str(P)))
        events += [o.result for o in core.take_reports(k * P, _reports(Q)) if o.result.event]
    assert [(e.event_kind, e.move_id, e.mode) for e in events] == [('aborted', str(P), 'holding')]
    assert 'reference refused' in events[0].event_reason and 'jumps' in events[0].event_reason
    assert np.allclose(core.supervisor.hold_position, Q)


def test_a_goal_accepted_while_the_controller_stopped_is_aborted(model):
    s = _stream(model)
    s.take_request(_small_joints())                           # planned before the stop was heard
    out = s.take_controller_status({'mode': 'stopped', 'reason': 'joint_board_1 in fault: watchdog',
                                    'hold_position': json.dumps(list(JOINTS_3_91))})
    st = _statuses(out)[0]
    assert (st.state, st.values['goal_id']) == (GoalState.ABORTED, 'j1') and 'watchdog' in st.reason
    assert s.move is None


@pytest.mark.parametrize('text', ['[' * 5000, '{"goal_id": "deep", "move": ' + '[' * 5000 + ']' * 5000 + '}'])
def test_json_nested_deeper_than_the_parser_is_refused_not_a_crash(text):
    """Within the 64 KiB bound, nesting can exhaust Python's parser stack (RecursionError)."""
    from umis_control.trajectory.goal_request import raw_canonical
    with pytest.raises(RequestError, match='nested too deep'):
        parse_request(text, 6)
    assert raw_canonical(text) == text


def _hold(q):
    return {'mode': 'holding', 'hold_position': json.dumps(list(q))}


def test_a_node_come_up_in_a_running_graph_plans_from_the_newest_hold_not_a_paused_burst(model):
    """A node restarted into a graph that ran for a while: the latched statuses come in a
    burst that can pause mid-way (a lost sample awaits its repair), so a few quiet clocks are
    no proof that the newest hold has come. The node waits for a status published after it came
    up (stamped at or after its first clock); one older than its first clock by the status
    period is history. Before, it planned from the hold two goals back and the controller refused
    the move as a jump."""
    older, newest = JOINTS_3_91 + [0, 0, 0, 0.02, 0, 0], JOINTS_3_91
    first = 4000                                              # the node's first clock: t = 10 s
    s = ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate({}))
    s.take_request(_small_joints())
    s.take_controller_status(_hold(older), 1000 * P)          # the burst's first part
    out = _ticks(s, first, first + 40)                        # paused: 40 clocks, nothing acted on
    assert _statuses(out) == [] and not s.ready
    s.take_controller_status(_hold(newest), 3800 * P)         # the rest, repaired: still history
    assert _statuses(_ticks(s, first + 41, first + 100)) == []
    s.take_controller_status(_hold(newest), 4200 * P)         # the controller's periodic status
    out = _ticks(s, first + 101, first + 160)
    assert [r.state for r in _statuses(out)][:1] == [GoalState.ACCEPTED]
    samples = [r for r in out if isinstance(r, Sample)]
    assert np.allclose(samples[0].trajectory.positions[0], newest)


def test_a_node_come_up_in_a_running_graph_goes_on_if_the_controller_no_longer_reports(model):
    from umis_control.trajectory.stream import LIVE_STATUS_WAIT_NS
    first = 4000
    s = ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate({}))
    s.take_request(_small_joints())
    s.take_controller_status(_hold(JOINTS_3_91), 1000 * P)
    wait = LIVE_STATUS_WAIT_NS // P
    assert _statuses(_ticks(s, first, first + wait - 1)) == []
    out = _ticks(s, first + wait, first + wait + 2)
    assert [r.state for r in _statuses(out)][:1] == [GoalState.ACCEPTED]
    assert any('no controller status since this node came up' in r.text for r in out if isinstance(r, Log))


def test_a_graph_that_has_just_started_has_no_history_to_wait_for(model):
    # the controller's first status (its first cycle) and the node's first clock a few cycles
    # apart: acted on after the settle clocks, as before (the lockstep gate needs no more)
    s = ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate({}))
    s.take_request(_small_joints())
    s.take_controller_status(_hold(JOINTS_3_91), 1 * P)
    from umis_control.trajectory.stream import DEFERRED_SETTLE_CLOCKS
    out = _ticks(s, 5, 5 + DEFERRED_SETTLE_CLOCKS)
    assert [r.state for r in _statuses(out)][:1] == [GoalState.ACCEPTED]


def test_a_move_the_controller_never_takes_ends_aborted_naming_that(model):
    """CI: a restarted trajectory node's goal was accepted and streamed, and the controller's
    reader never got a sample of it (a discovery match missing on one side): the goal had no
    end for 60 s while the controller's periodic statuses said it held. Now the first status
    stamped half a second after the start that does not name the move ends it aborted."""
    from umis_control.trajectory.stream import STREAM_TAKEN_GRACE_NS
    def five_second_goal():
        return _req(goal_id='j1', joints=list(JOINTS_3_91 + [0, 0, 0, 0.01, 0, 0]), duration=5.0)

    s = _stream(model)
    out = s.take_request(five_second_goal())
    out += _ticks(s, 9, 40)
    start = int(_statuses(out)[0].values['start_ns'])
    hold = dict(_hold(JOINTS_3_91), move_id='')
    # statuses up to the grace after the start do not end it (real time may skip late instants)
    assert _statuses(s.take_controller_status(hold, start)) == []
    assert _statuses(s.take_controller_status(hold, start + STREAM_TAKEN_GRACE_NS - P)) == []
    # the controller tracking it: its statuses name the move, nothing ends
    s2 = _stream(model)
    out2 = s2.take_request(five_second_goal()) + _ticks(s2, 9, 40)
    start2 = int(_statuses(out2)[0].values['start_ns'])
    tracking = dict(_hold(JOINTS_3_91), mode='tracking', move_id=str(start2))
    assert _statuses(s2.take_controller_status(tracking, start2 + 2 * STREAM_TAKEN_GRACE_NS)) == []
    assert s2.move is not None
    # the periodic status a second after the start, holding another move: aborted, named
    out = s.take_controller_status(dict(hold, move_id='12345'), start + 2 * STREAM_TAKEN_GRACE_NS)
    st = _statuses(out)
    assert [(r.state, r.values['goal_id']) for r in st] == [(GoalState.ABORTED, 'j1')]
    assert "the controller did not take this goal's stream" in st[0].reason and 'move 12345' in st[0].reason
    assert s.move is None
    after = _ticks(s, 41, 60)                                 # the stream goes on with "no move"
    assert not any(isinstance(r, Sample) for r in after) and any(isinstance(r, Idle) for r in after)


def test_requests_wait_until_the_reference_publisher_has_matched_every_listed_reader(model):
    """CI: a restarted node's goal went out before its publisher had matched the controller's
    reader; the controller got the move from its 92nd sample on (a jump: refused, aborted)."""
    from umis_control.trajectory.stream import SHARED_STREAM_WAIT_CHECKS
    s = ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate({}))
    s.note_reference_match(0, 2)                              # controller and recorder listed
    s.take_controller_status(_hold(JOINTS_3_91), 1 * P)
    s.take_request(_small_joints())
    assert _statuses(_ticks(s, 2, 40)) == [] and not s.ready
    s.note_reference_match(1, 2)                              # one of two: still waiting
    assert _statuses(_ticks(s, 41, 60)) == []
    s.note_reference_match(2, 2)
    assert [r.state for r in _statuses(_ticks(s, 61, 62))][:1] == [GoalState.ACCEPTED]
    # never matched: after the peer checks' bound it goes on, logged
    s = ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate({}))
    s.take_controller_status(_hold(JOINTS_3_91), 1 * P)
    s.take_request(_small_joints())
    out = []
    for k in range(SHARED_STREAM_WAIT_CHECKS):
        assert not s.ready
        out += s.note_reference_match(0, 0, checked=True) + _ticks(s, 2 + 10 * k, 11 + 10 * k)
    out += _ticks(s, 300, 302)
    assert any('matched 0 of the 0' in r.text for r in out if isinstance(r, Log))
    assert GoalState.ACCEPTED in [r.state for r in _statuses(out)]
