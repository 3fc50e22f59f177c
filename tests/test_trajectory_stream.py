"""The trajectory node's core (umis_control.trajectory.stream) without ROS: the stream's
coverage, the lockstep gate, when a move starts, the controller's events, a lost peer."""
import json

import re

import numpy as np

import pytest

from conftest import JOINTS_3_91
from umis_control.trajectory.stream import (TRAJECTORY_PARAMETERS, GoalState, Idle, Level, Log,
                                            ReferenceStream, Sample, Status)
from umis_control.trajectory.plan import GoalRejected
from umis_msgs_py.parameters import ParameterError

P = 2_500_000            # ns, one cycle at 400 Hz
LEAD = 4
GATE = 20 * P            # first_goal_at = 0.05 s


def _stream(model, **parameters):
    return ReferenceStream(model.description, model, TRAJECTORY_PARAMETERS.validate(parameters))


def _holding(s, mode='holding', **event):
    return s.take_controller_status({'mode': mode, 'hold_position': json.dumps(list(JOINTS_3_91)),
                                     **event})


def _small_move(s):
    """A joint move of 0.1 s (41 samples), axis 4 by 0.01 rad."""
    target = JOINTS_3_91 + np.array([0, 0, 0, 0.01, 0, 0])
    return lambda q0: s.plan_joint(q0, s.joint_names, [list(target)], [0.1])


def _covered(records):
    return [r.t_ns for r in records if isinstance(r, (Idle, Sample))]


def _statuses(records):
    return [r for r in records if isinstance(r, Status)]


def _ticks(s, first, last):
    out = []
    for k in range(first, last + 1):
        out += s.take_clock(k * P)
    return out


def test_the_stream_covers_every_instant_once_up_to_the_lead(model):
    s = _stream(model)
    assert [r.state for r in _statuses(s.initial_status())] == [GoalState.IDLE]
    _holding(s)
    out = _ticks(s, 0, 3)
    assert s.take_goal('joint', _small_move(s)) == []         # scheduled at the next clock
    out += _ticks(s, 4, 9)
    out += s.take_clock(30 * P)                               # sim time skipped (real time)
    out += _ticks(s, 31, 60)
    assert _covered(out) == [k * P for k in range(0, 60 + LEAD + 1)]
    samples = [r for r in out if isinstance(r, Sample)]
    assert [r.index for r in samples] == list(range(41))
    assert samples[0].t_ns == (4 + LEAD + 1) * P               # lead + 1 cycles after the clock
    states = [r.state for r in _statuses(out)]
    assert states == [GoalState.ACCEPTED, GoalState.EXECUTING]
    executing = out.index(_statuses(out)[1])
    assert out[executing - 1] is samples[0]                   # executing: once its first sample is out


def test_the_gate_caps_the_stream_and_says_waiting_once(model):
    s = _stream(model, first_goal_at=0.05)
    _holding(s)
    out = _ticks(s, 0, 40)
    assert _covered(out) == [k * P for k in range(21)]        # up to the gate, not beyond
    waiting = [r for r in _statuses(out) if r.state == GoalState.WAITING]
    assert len(waiting) == 1 and waiting[0].reason == 'for the first goal: the stream waits at t = 0.0500 s'
    assert waiting[0].t_ns == (20 - LEAD) * P                 # said when the stream reached the gate


def test_the_first_goal_behind_the_gate_starts_on_the_cycle_after_it(model):
    s = _stream(model, first_goal_at=0.05)
    _holding(s)
    _ticks(s, 0, 40)
    out = s.take_goal('joint', _small_move(s))                # scheduled and streamed at once
    accepted = _statuses(out)[0]
    assert accepted.state == GoalState.ACCEPTED and accepted.values['start_time'] == '0.0525'
    assert accepted.values['goal_id'] == 'joint-1' and accepted.level is Level.INFO
    assert _covered(out) == [k * P for k in range(21, 40 + LEAD + 1)]     # samples only, contiguous
    assert all(isinstance(r, Sample) for r in out if not isinstance(r, (Status, Log)))
    out += _ticks(s, 41, 70)
    assert _covered(out) == [k * P for k in range(21, 70 + LEAD + 1)]


def test_the_instants_before_a_start_ahead_of_the_stream_are_covered_first(model):
    s = _stream(model, first_goal_at=0.05)
    _holding(s)
    out = _ticks(s, 0, 4)                                     # the stream has reached 8 of 20
    out += s.take_goal('joint', _small_move(s))               # starts at 21, after the gate
    out += s.take_clock(30 * P)                               # sim time skipped ahead
    assert _covered(out) == [k * P for k in range(0, 30 + LEAD + 1)]
    assert all(isinstance(r, Idle) == (r.t_ns <= GATE) for r in out if isinstance(r, (Idle, Sample)))


def test_a_rejected_first_goal_still_opens_the_gate(model):
    s = _stream(model, first_goal_at=0.05)
    _holding(s)
    _ticks(s, 0, 30)
    out = s.take_goal('joint', lambda q0: s.plan_joint(q0, ['joint_1'], [[0.0]], [1.0]))
    assert [r.state for r in _statuses(out)] == [GoalState.REJECTED]
    assert _covered(out) == [k * P for k in range(21, 30 + LEAD + 1)]    # idle past the gate
    assert [r for r in out if isinstance(r, Log)][0].text.startswith('goal joint-1 rejected: joint goal:')
    assert s.gate_ns is None
    s.take_clock(31 * P)
    out = s.take_goal('joint', _small_move(s))                # an ordinary goal now: next clock
    assert out == []
    out = s.take_clock(32 * P)
    assert _statuses(out)[0].values['start_time'] == f'{(32 + LEAD + 1) * P * 1e-9:.4f}'


def test_a_goal_before_the_graph_runs_is_rejected(model):
    s = _stream(model, first_goal_at=0.05)
    out = s.take_goal('named:reference', lambda q0: s.plan_named(q0, 'reference'))
    st = _statuses(out)[0]
    assert st.state == GoalState.REJECTED and st.level is Level.ERROR and st.t_ns is None
    assert 'the graph is not running yet' in st.reason and _covered(out) == []
    assert st.values == {'goal_id': 'named:reference-1'}


def test_a_goal_while_a_move_is_active_is_rejected_naming_it(model):
    s = _stream(model)
    _holding(s)
    s.take_clock(0)
    s.take_goal('joint', _small_move(s))
    s.take_clock(P)
    out = s.take_goal('pose', lambda q0: s.plan_pose(q0, np.eye(4)))
    st = _statuses(out)[0]
    assert st.state == GoalState.REJECTED and st.values['goal_id'] == 'pose-2'
    assert st.reason == 'a move is active (goal joint-1); wait for its end'
    assert s.move.goal_id == 'joint-1'


def test_a_stopped_controller_rejects_goals(model):
    s = _stream(model)
    _holding(s, mode='stopped')
    s.take_clock(0)
    st = _statuses(s.take_goal('joint', _small_move(s)))[0]
    assert st.state == GoalState.REJECTED and 'the controller has stopped after a fault' in st.reason
    assert s.move is None


@pytest.mark.parametrize('kind, ours, state', [
    ('finished', True, GoalState.SUCCEEDED),
    ('finished', False, None),
    ('aborted', True, GoalState.ABORTED),
    ('aborted', False, None),            # another move's event: not ours
    ('stopped', False, GoalState.ABORTED),
])
def test_the_controllers_events_end_our_move(model, kind, ours, state):
    s = _stream(model)
    _holding(s)
    s.take_clock(0)
    s.take_goal('joint', _small_move(s))
    assert _holding(s, event_kind=kind, event_reason='why') == []     # not yet scheduled: no move id
    s.take_clock(P)
    move_id = str(s.move.start_ns) if ours else '123'
    out = _holding(s, event_kind=kind, event_reason='why', move_id=move_id)
    if state is None:
        assert out == [] and s.move is not None
        return
    st, = _statuses(out)
    assert st.state == state and st.values == {'goal_id': 'joint-1'} and s.move is None
    assert (st.level, st.reason) == ((Level.INFO, '') if state == GoalState.SUCCEEDED else (Level.ERROR, 'why'))


def test_a_peer_that_leaves_aborts_the_active_move_naming_it(model):
    s = _stream(model)
    assert s.check_peers({'controller': False, 'plant': False}) == []     # never seen: nothing
    s.check_peers({'controller': True, 'plant': True})
    _holding(s)
    s.take_clock(0)
    s.take_goal('joint', _small_move(s))
    s.take_clock(P)
    out = s.check_peers({'controller': True, 'plant': False})
    log, st = out
    reason = 'the plant left the graph (process ended) at t = 0.0025 s; sim time stopped'
    assert log == Log(Level.ERROR, reason)
    assert (st.state, st.level, st.reason, st.values) == (GoalState.ABORTED, Level.ERROR, reason,
                                                          {'goal_id': 'joint-1'})
    assert s.move is None and s.check_peers({'controller': True, 'plant': False}) == []   # said once
    st, = _statuses(s.check_peers({'controller': False, 'plant': False}))
    assert st.state == GoalState.IDLE and 'the controller left the graph' in st.reason


def test_a_start_never_restamps_a_covered_instant(model):
    s = _stream(model)
    _holding(s)
    out = s.take_clock(10 * P)                 # covers 10..14
    s.take_goal('joint', _small_move(s))
    out += s.take_clock(5 * P)                 # an older clock again (a resent frame)
    samples = [r for r in out if isinstance(r, Sample)]
    assert _statuses(out)[0].values['start_time'] == f'{15 * P * 1e-9:.4f}'
    assert samples == [] and _covered(out) == [k * P for k in range(10, 15)]
    out += _ticks(s, 11, 20)
    assert _covered(out) == [k * P for k in range(10, 20 + LEAD + 1)]
    assert [r for r in out if isinstance(r, Sample)][0].t_ns == 15 * P


def test_goals_from_arrays_are_checked_in_the_order_of_the_message(model):
    s = _stream(model)
    names = list(reversed(s.joint_names))
    traj = s.plan_joint(JOINTS_3_91, names, [list(reversed(JOINTS_3_91 + 0.001))], [0.1])
    assert np.allclose(traj.positions[-1], JOINTS_3_91 + 0.001)        # reordered by name
    assert traj.duration == pytest.approx(0.1)
    with pytest.raises(Exception, match='joint goal: no points'):
        s.plan_joint(JOINTS_3_91, s.joint_names, [], [])
    with pytest.raises(Exception, match='joint goal: point 0 has 5 positions, expected 6'):
        s.plan_joint(JOINTS_3_91, s.joint_names, [[0.0] * 5], [1.0])
    with pytest.raises(Exception, match='Cartesian goal: no points'):
        s.plan_cartesian(JOINTS_3_91, [], [])
    assert s.on_grid([0.0025, 0.1001]) == pytest.approx([0.0025, 0.1025])
    for times, words in (([0.1001, 0.0025], 'times must be finite and increasing'),
                         ([float('nan')], 'times must be finite'), ([0.0], 'increasing from 0'),
                         ([2.0 ** 31 - 1], 'at most 120 s (parameter max_goal_duration); not planned'),
                         ([0.1 * (i + 1) for i in range(101)], '101 points, at most 100')):
        with pytest.raises(GoalRejected, match=re.escape(words)):
            s.on_grid(times)


@pytest.mark.parametrize('name, value, words', [
    ('cartesian_method', 'spline', 'parameter cartesian_method: expected one of ik, bounded_deviation'),
    ('pose_duration', 0.0, 'parameter pose_duration: must be > 0'),
    ('bounded_deviation_tolerance', -1e-4, 'parameter bounded_deviation_tolerance: must be > 0'),
    ('lead_cycles', 0, 'parameter lead_cycles: must be >= 1'),
    ('payload_mass', -1.0, 'parameter payload_mass: must be >= 0'),
])
def test_the_parameters_refuse_bad_values_naming_them(name, value, words):
    with pytest.raises(ParameterError, match=words):
        TRAJECTORY_PARAMETERS.validate({name: value})
    p = TRAJECTORY_PARAMETERS.validate({})
    assert (p.cartesian_method, p.lead_cycles, p.first_goal_at) == ('ik', 4, 0.0)


def test_goal_messages_durations_and_quaternions_are_checked():
    from types import SimpleNamespace as NS
    from umis_msgs_py import topics
    assert topics.duration_to_s(NS(sec=2, nanosec=500_000_000)) == 2.5
    for d in (NS(sec=1, nanosec=1_000_000_000), NS(sec=-1, nanosec=0)):
        with pytest.raises(ValueError, match='nanosec below 1e9'):
            topics.duration_to_s(d)
    p = NS(x=0.1, y=0.2, z=0.3)
    T = topics.pose_to_matrix(p, NS(x=0.0, y=0.0, z=0.0, w=1.0))
    assert np.array_equal(T[:3, :3], np.eye(3)) and np.array_equal(T[:3, 3], [0.1, 0.2, 0.3])
    for q in (NS(x=0.0, y=0.0, z=0.0, w=0.0), NS(x=1e308, y=1e308, z=0.0, w=1.0),
              NS(x=0.0, y=0.0, z=0.0, w=2.0)):
        with pytest.raises(ValueError, match='unit quaternion|finite'):
            topics.pose_to_matrix(p, q)
