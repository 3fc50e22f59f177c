"""The console's core without ROS: rows of a cycle, the buffer, CSV, goals, statuses."""
import json

import numpy as np
import pytest

from umis_control.console.core import (CycleAssembler, GoalError, GoalTracker, ScopeBuffer,
                                       StatusBoard, arm_points, default_selection, display_rows,
                                       make_goal, parse_vector, signal_catalogue)
from umis_control.model import forward_kinematics, tool_pose


def _row(assembler, k, rng, order=('m', 'e', 't')):
    q, qd, tau, e, xyz = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6), \
        rng.normal(size=6) * 1e-3, rng.normal(size=3)
    t_ns = 2_500_000 * k
    out = None
    for part in order:
        got = {'m': lambda: assembler.take_measured(t_ns, q, qd, tau),
               'e': lambda: assembler.take_error(t_ns, e),
               't': lambda: assembler.take_tool(t_ns, xyz)}[part]()
        out = got if got is not None else out
    return out, (t_ns, q, qd, tau, e, xyz)


def test_a_row_joins_the_three_messages_of_a_cycle_in_any_order(rng):
    a = CycleAssembler(6)
    buf = ScopeBuffer(6, capacity=100)
    for k, order in enumerate([('m', 'e', 't'), ('t', 'm', 'e'), ('e', 't', 'm')]):
        row, (t_ns, q, qd, tau, e, xyz) = _row(a, k, rng, order)
        assert row is not None
        sig = {s.key: row[s.column] for s in buf.signals}
        assert row[0] == t_ns * 1e-9
        assert [sig[f'q{i}'] for i in range(1, 7)] == list(q)
        assert [sig[f'e{i}'] for i in range(1, 7)] == list(e)
        assert [sig[f'q_d{i}'] for i in range(1, 7)] == list(q + e)       # e = q_d - q
        assert [sig[f'tau{i}'] for i in range(1, 7)] == list(tau)
        assert [sig[f'qdot{i}'] for i in range(1, 7)] == list(qd)
        assert [sig[k] for k in 'xyz'] == list(xyz)
    # a part that never completes is dropped once the horizon has passed, and counted
    a = CycleAssembler(6, horizon=5)
    a.take_error(1, np.zeros(6))
    for k in range(2, 10):
        _row(a, k, rng)
    assert a.incomplete_dropped == 1


def test_a_message_of_the_wrong_size_is_refused_by_name():
    a = CycleAssembler(6)
    with pytest.raises(ValueError, match='joint_states.velocity: expected 6 values, got 5'):
        a.take_measured(0, np.zeros(6), np.zeros(5), np.zeros(6))
    with pytest.raises(ValueError, match='tool_pose.position'):
        a.take_tool(0, [1.0, 2.0])


def test_the_buffer_keeps_every_row_up_to_its_capacity_and_restarts_when_time_goes_back():
    buf = ScopeBuffer(6, capacity=50)
    width = len(buf.signals) + 1
    for k in range(120):
        buf.append(np.r_[k * 0.0025, np.full(width - 1, float(k))])
    rows = buf.rows()
    assert len(rows) == 50 and buf.appended == 120
    assert np.array_equal(rows[:, 1], np.arange(70, 120))                # the newest 50, in order
    w = buf.window(0.01)                                                 # 10 ms: 5 rows (ends included)
    assert list(w[:, 1]) == [115, 116, 117, 118, 119]
    buf.append(np.r_[0.0, np.zeros(width - 1)])                          # a new graph: t back to 0
    assert len(buf) == 1 and buf.restarts == 1


def test_csv_holds_the_exact_doubles_of_the_buffer(rng):
    buf = ScopeBuffer(6, capacity=1000)
    data = rng.normal(size=(300, len(buf.signals))) * 10.0 ** rng.integers(-12, 3, size=(300, 1))
    for k, r in enumerate(data):
        buf.append(np.r_[k * 0.0025, r])
    text = buf.csv()
    lines = text.splitlines()
    assert lines[0].split(',') == ['t_s'] + [s.key for s in buf.signals]
    back = np.array([[float(v) for v in line.split(',')] for line in lines[1:]])
    assert np.array_equal(back[:, 1:], data)                             # bit for bit
    sub = buf.csv(['e3', 'x']).splitlines()
    assert sub[0] == 't_s,e3,x'
    assert float(sub[5].split(',')[1]) == data[4, buf.signal('e3').column - 1]
    with pytest.raises(KeyError, match="scope signal 'e9'"):
        buf.csv(['e9'])


def test_display_rows_are_published_rows_never_averages():
    rows = np.arange(2000.0)[:, None] * np.ones((1, 3))
    shown = display_rows(rows, 500)
    assert len(shown) <= 500 and shown[-1, 0] == 1999.0                  # the last is always drawn
    assert set(np.diff(shown[:, 0])) == {4.0}                            # every 4th, exactly
    assert display_rows(rows[:100], 500) is not None and len(display_rows(rows[:100], 500)) == 100


def test_the_catalogue_offers_the_seeds_signals():
    keys = [s.key for s in signal_catalogue(6)]
    for prefix in ('q', 'q_d', 'e', 'tau', 'qdot'):
        assert [f'{prefix}{a}' for a in range(1, 7)] == [k for k in keys if k.rstrip('0123456789') == prefix]
    assert keys[-3:] == ['x', 'y', 'z'] and len(keys) == 33
    assert default_selection(6) == ['e1', 'e2', 'e3', 'e4', 'e5', 'e6']


def test_goals_of_the_protocol_and_their_errors():
    g = make_goal('move', 'reference', moves=['reference'], goal_id='op-1')
    assert g == {'goal_id': 'op-1', 'move': 'reference'}
    g = make_goal('joints', '1, 2 3 4 5 6', duration='2.5')
    assert g['joints'] == [1, 2, 3, 4, 5, 6] and g['duration'] == 2.5
    assert set(g) == {'goal_id', 'joints', 'duration'}
    assert json.loads(json.dumps(g)) == g
    assert make_goal('pose', [-0.6, 0, 0.6, 0, 0, 0])['pose'][0] == -0.6
    assert make_goal('stop')['stop'] is True
    with pytest.raises(GoalError, match=r'joint goal \(q1..q6, rad\): expected 6 numbers, got 3'):
        make_goal('joints', '1 2 3')
    with pytest.raises(GoalError, match="value 2 is not a number: 'a'"):
        parse_vector('1 a 3', 3, 'v')
    with pytest.raises(GoalError, match='not finite'):
        parse_vector('1 inf 3', 3, 'v')
    with pytest.raises(GoalError, match=r"no move named 'nope' \(known: reference\)"):
        make_goal('move', 'nope', moves=['reference'])
    with pytest.raises(GoalError, match='duration: expected a finite number of seconds > 0'):
        make_goal('joints', '1 2 3 4 5 6', duration='-1')
    with pytest.raises(GoalError, match='only for a joint or a pose goal'):
        make_goal('move', 'reference', duration=2)
    with pytest.raises(GoalError, match='goal_id'):
        make_goal('stop', goal_id='bad id!')
    with pytest.raises(GoalError, match='goal_id'):
        make_goal('stop', goal_id='x' * 65)
    a, b = make_goal('stop'), make_goal('stop')
    assert a['goal_id'] != b['goal_id']


def test_the_tracker_follows_a_goal_by_its_id_or_on_the_older_topics_by_the_node_s_id():
    t = GoalTracker()
    g = make_goal('move', 'reference', goal_id='op-7')
    t.sent(g, legacy=False)
    t.take_status({'goal_id': 'other', 'state': 'accepted'})          # someone else's goal
    for state in ('accepted', 'executing', 'succeeded'):
        t.take_status({'goal_id': 'op-7', 'state': state, 'reason': ''})
    assert t.goals['op-7'].state == 'succeeded'
    assert t.goals['op-7'].history == ['accepted', 'executing', 'succeeded']
    legacy = make_goal('joints', '9 9 9 9 9 9', goal_id='op-8')
    t.sent(legacy, legacy=True)
    t.take_status({'goal_id': 'other', 'state': 'succeeded'})         # an id seen before: not ours
    t.take_status({'goal_id': 'joint-2', 'state': 'rejected', 'reason': 'outside the limits'})
    rec = t.goals['op-8']
    assert (rec.state, rec.reason, rec.graph_goal_id) == ('rejected', 'outside the limits', 'joint-2')
    assert [r.goal_id for r in t.recent()] == ['op-8', 'op-7']


def test_the_status_board_lists_every_expected_node_present_or_not():
    b = StatusBoard(['plant', 'controller', 'trajectory', 'joint_board_1'])
    b.take_nodes({'plant', 'trajectory', 'joint_board_1', 'recorder'})
    b.take_diagnostic('umis/joint_board_1', 2, 'fault: drive', {})
    b.take_trajectory({'state': 'rejected', 'reason': 'outside the limits', 'goal_id': 'op-1'})
    rows = {r['node']: r for r in b.rows()}
    assert rows['controller']['present'] is False and rows['plant']['present'] is True
    assert rows['joint_board_1']['level'] == 'ERROR' and rows['joint_board_1']['message'] == 'fault: drive'
    assert rows['trajectory']['message'] == 'rejected: outside the limits (goal op-1)'
    assert 'recorder' in rows                                          # present, not expected


def test_the_arm_is_the_origins_of_the_model_s_frames(model):
    q = np.array(model.description.pose('reference_start'))
    pts = arm_points(forward_kinematics(model, q))
    assert pts.shape == (model.dof + 2, 3)
    assert np.array_equal(pts[0], [0, 0, 0]) and np.array_equal(pts[-1], tool_pose(model, q)[:3, 3])
    assert pts[-1] == pytest.approx([-0.589, 0.028, 0.639], abs=1e-3)  # pose (3.90)
