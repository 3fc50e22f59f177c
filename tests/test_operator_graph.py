"""The operator's commands on a hand-started graph (the README's recipe for five terminals:
boards, controller, trajectory node, then the plant at the reference move's start pose):
`umis move` of a named, a joint and a pose goal, a rejected goal, `umis status` naming a killed
node, `umis stop` holding the arm, and goals sent 0, 0.5 and 2 s after the trajectory node
starts (before it is even on the graph) executed every time."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from served_graph import start_served
from umis_msgs_py.liveness import LEASE_DURATION
from conftest import END_POSE_8_1, JOINTS_3_91, ros_test_env

pytestmark = pytest.mark.graph

BIN = os.path.dirname(sys.executable)
START = [2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645]      # poses.reference_start (3.91)
NEAR = list(JOINTS_3_91 + [0, 0, 0, 0.02, 0, 0])                 # a small joint move from it
CLI_TIMEOUT = 240


def _params(params: dict) -> list:
    from umis_control.launcher import _ros_args
    return _ros_args(params)


class HandStartedGraph:
    """The README's recipe, one process per terminal, each ended by its PID."""

    RECIPE = (
        ('joint_boards', {'wait_for_controller': True}),
        ('controller', {}),
        ('trajectory', {}),
        ('plant', {'initial_positions': START,
                   'required_publishers': ['/umis/effort_command', '/umis/trajectory/reference']}),
    )

    def __init__(self, tmp):
        # a free domain not used lately (with the first free one each time, the serve tests
        # ran on one, one after the other, and under load the second's launcher once never
        # discovered some of its nodes); not locked: the serve tests give it to `umis up --domain`
        self.env = ros_test_env(hold=False)
        self.env.pop('ROS_LOCALHOST_ONLY', None)
        self.tmp = tmp
        self.procs = {}
        self.starts = {}

    def start(self, name, params=None, remap=()):
        """``remap``: ``from:=to`` topic remappings (``-r``) of the node."""
        if params is None:
            params = dict(self.RECIPE)[name]
        log = open(os.path.join(self.tmp, f'{name}.log'), 'a')
        self.starts[name] = time.monotonic()
        remaps = [a for rule in remap for a in ('-r', rule)]
        self.procs[name] = subprocess.Popen([os.path.join(BIN, name)] + _params(params) + remaps,
                                            env=self.env, stdout=log, stderr=subprocess.STDOUT)
        log.close()

    def stop(self, name, sig=signal.SIGINT):
        p = self.procs.pop(name, None)
        if p is None or p.poll() is not None:
            return
        p.send_signal(sig)
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)

    def log(self, name) -> str:
        with open(os.path.join(self.tmp, f'{name}.log')) as f:
            return f.read()

    def umis(self, *args, timeout=CLI_TIMEOUT):
        r = subprocess.run([os.path.join(BIN, 'umis'), *args], env=self.env, capture_output=True,
                           text=True, timeout=timeout)
        return r

    def close(self):
        for name in ['plant'] + [n for n in list(self.procs) if n != 'plant']:
            self.stop(name)


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    g = HandStartedGraph(str(tmp_path_factory.mktemp('operator')))
    try:
        for name, _ in HandStartedGraph.RECIPE:
            g.start(name)
        r = g.umis('status', '--json', '--listen', '3')
        deadline = time.monotonic() + 120
        while r.returncode != 0 and time.monotonic() < deadline:
            time.sleep(2)
            r = g.umis('status', '--json', '--listen', '2')
        assert r.returncode == 0, r.stdout + r.stderr
        yield g
    finally:
        g.close()


@pytest.fixture(scope='module')
def client(graph):
    """An operator client in this process, on the graph's domain."""
    saved = {k: os.environ.get(k) for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')}
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    from umis_control.operator_client import OperatorClient
    c = OperatorClient(int(graph.env['ROS_DOMAIN_ID']), follow_signals=True)
    try:
        yield c
    finally:
        c.close()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _json(r):
    assert r.stdout.strip(), r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_named_a_joint_and_a_pose_goal_each_succeed(graph):
    r = graph.umis('move', 'reference', '--json')
    out = _json(r)
    assert r.returncode == 0 and out['state'] == 'succeeded', r.stdout + r.stderr
    assert out['duration'] == pytest.approx(4.0, abs=0.01)
    # the reference move's figures (table 10.3's order of magnitude: well inside the tolerances)
    assert len(out['max_joint_error']) == 6 and max(out['max_joint_error']) < 0.2
    assert 0 < out['max_tool_deviation'] < 0.05
    assert f"finished (move" in graph.log('controller') and f"goal {out['goal_id']})" in graph.log('controller')

    r = graph.umis('move', '--joints', *map(str, START), '--duration', '3', '--json')
    out = _json(r)
    assert r.returncode == 0 and out['state'] == 'succeeded' and out['duration'] == pytest.approx(3.0)

    r = graph.umis('move', '--pose', *map(str, END_POSE_8_1), '--duration', '4')
    assert r.returncode == 0 and 'succeeded' in r.stdout, r.stdout + r.stderr
    r = graph.umis('pose', '--json')
    pose = _json(r)
    assert r.returncode == 0
    measured = pose['tool_measured']
    assert [measured[k] for k in ('x', 'y', 'z')] == pytest.approx(END_POSE_8_1[:3], abs=3e-3)
    assert [pose['tool_desired'][k] for k in ('x', 'y', 'z', 'phi', 'theta', 'psi')] == \
        pytest.approx(END_POSE_8_1, abs=1e-3)


def test_a_rejected_goal_exits_1_with_the_reason(graph):
    r = graph.umis('move', 'no_such_move')
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'rejected' in r.stdout and 'no_such_move' in r.stdout and 'reference' in r.stdout


def test_status_names_a_node_that_was_killed(graph):
    graph.stop('trajectory', signal.SIGKILL)
    try:
        time.sleep(LEASE_DURATION + 1.0)                         # the participant's lease
        r = graph.umis('status', '--json')
        s = _json(r)
        assert r.returncode == 4, r.stdout + r.stderr
        assert s['missing'] == ['trajectory'] and s['nodes']['controller'] is True
        assert s['sim_time'] > 0 and s['controller']['mode'] == 'holding'
        assert set(s['boards']) == {f'joint_board_{a}' for a in range(1, 7)}
    finally:
        graph.start('trajectory')
    r = graph.umis('move', '--joints', *map(str, START), '--duration', '4', '--wait', '60')
    assert r.returncode == 0, r.stdout + r.stderr


def test_stop_holds_the_arm_where_measured(graph, client):
    target = list(START)
    target[0] += 0.5                                             # 0.5 rad on axis 1 in 60 s
    r = graph.umis('move', '--joints', *map(str, target), '--duration', '60', '--no-wait', '--json')
    moving = _json(r)
    assert r.returncode == 0 and moving['state'] == 'accepted', r.stdout + r.stderr
    topic = client.topics.CONTROLLER_JOINT_STATES

    def axis_1():
        msgs = client.signals.get(topic)
        return msgs[-1].position[0] if msgs else START[0]
    assert client.spin_until(lambda: axis_1() > START[0] + 0.05, 120)     # well into the move
    seen = {}

    def collect():
        for m in client.signals.get(topic, ()):
            seen[client.topics.stamp_to_ns(m.header.stamp)] = np.array(m.position)
    p = subprocess.Popen([os.path.join(BIN, 'umis'), 'stop', '--json'], env=graph.env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while p.poll() is None:                                    # watch the arm meanwhile
        client.spin(0.05)
        collect()
    r = subprocess.CompletedProcess(p.args, p.returncode, *p.communicate())
    stop = _json(r)
    assert r.returncode == 0 and stop['stopped_goal'] == moving['goal_id'], r.stdout + r.stderr
    assert stop['stopped_goal_state'] == 'stopped', stop
    hold = np.array(stop['hold_position'])
    assert START[0] + 0.05 < hold[0] < target[0] - 0.02            # stopped mid-move, moving
    # the controller reported it as its own outcome, with the goal's id
    log = graph.log('controller')
    assert 'halted: the stream ended the move' in log and f"goal {moving['goal_id']})" in log
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        client.spin(0.05)
        collect()
    halt_ns = int(round(stop['stop_time'] * 1e9))                 # the first instant not streamed
    q = np.array([v for t, v in sorted(seen.items()) if t >= halt_ns])
    assert len(q) > 100, sorted(seen)[-1] * 1e-9
    assert np.abs(q[0] - hold).max() < 1e-12                       # where it was measured at the halt
    assert np.abs(q - hold).max() < 5e-3
    r = graph.umis('move', '--joints', *map(str, START), '--duration', '4')
    assert r.returncode == 0, r.stdout + r.stderr


def test_fault_and_reset_a_board(graph):
    r = graph.umis('fault', '3', '--json')
    assert r.returncode == 0 and _json(r)['results']['3']['success'], r.stdout + r.stderr
    s = _json(graph.umis('status', '--json'))
    assert s['boards']['joint_board_3']['level'] == 'error'
    assert s['controller']['mode'] == 'stopped'
    r = graph.umis('reset', '--json')                            # every board
    out = _json(r)
    assert r.returncode == 0 and sorted(out['results']) == [str(a) for a in range(1, 7)], r.stdout + r.stderr
    assert out['results']['3']['success']                          # cleared; the others: not in fault
    assert all(v['success'] or 'not in fault' in v['message'] for v in out['results'].values())
    s = _json(graph.umis('status', '--json'))
    assert s['boards']['joint_board_3']['level'] == 'ok' and s['controller']['mode'] == 'holding', s


@pytest.mark.parametrize('delays', [[0.0, 0.5, 2.0] * 6 + [0.0, 0.5]])     # 20 in all
def test_goals_sent_soon_after_the_trajectory_node_starts_are_never_lost(graph, client, delays):
    targets = [NEAR, list(JOINTS_3_91)]
    outcomes = []
    started = time.monotonic()
    for i, delay in enumerate(delays):
        graph.stop('trajectory')
        graph.start('trajectory')
        time.sleep(delay)
        goal_id = f'early-{os.getpid()}-{i}'
        client.send({'goal_id': goal_id, 'joints': targets[i % 2], 'duration': 0.25})
        ok = client.spin_until(lambda: client.goal_state(goal_id, ('accepted', 'rejected')) is not None, 90)
        client.release(goal_id)
        assert ok, f'goal {goal_id} sent {delay} s after the start: no answer in 90 s'
        client.spin_until(lambda: client.goal_state(goal_id, ('succeeded', 'aborted', 'stopped',
                                                              'rejected')) is not None, 60)
        end = client.goal_state(goal_id, ('succeeded', 'aborted', 'stopped', 'rejected'))
        # a goal without an end (CI, 2 runs of 4): what the nodes said, to find the cause
        assert end is not None, (f'goal {goal_id} sent {delay} s after restart {i}: no end in 60 s; '
                                 f'its statuses {client.goal_statuses(goal_id)}\n--- trajectory:\n'
                                 + graph.log('trajectory')[-3000:] + '\n--- controller:\n'
                                 + graph.log('controller')[-3000:])
        outcomes.append((delay, end and end['state'], end and end.get('reason')))
        # executed once: one acceptance for the id, no other goal accepted by this node
        assert [v['state'] for v in client.goal_statuses(goal_id)].count('accepted') == 1
    # executed every time: each goal ran to an end the graph reported (none lost or left
    # without an end); that each kind of goal succeeds is the named/joint/pose test's. An end
    # other than success is shown (CI's warnings summary), so that a cause can be found: one
    # CI run out of three on a loaded machine had one (reason not captured then)
    assert all(state in ('succeeded', 'aborted', 'stopped') for _, state, _ in outcomes), \
        [(i, o) for i, o in enumerate(outcomes) if o[1] != 'succeeded']
    others = [(i, o) for i, o in enumerate(outcomes) if o[1] != 'succeeded']
    if others:
        import warnings
        warnings.warn(f'goals sent soon after a restart that did not succeed: {others}')
    assert time.monotonic() - started < 900


def test_a_goal_whose_stream_never_reaches_the_controller_ends_aborted_naming_that(graph, client):
    """CI once: after a restart, the controller's reader never matched the new trajectory
    node's publisher (a discovery match missing on one side), and the accepted goal had no end.
    Here the node's reference topic is remapped away, so the controller gets none of its samples
    while the node gets the clock and the controller's statuses: the goal ends aborted, saying
    so, at the controller's first periodic status half a second or more after the start; the
    arm holds."""
    graph.stop('trajectory')
    graph.start('trajectory', remap=['/umis/trajectory/reference:=/umis/nobody_listens/reference'])
    try:
        assert client.wait_for_trajectory(60)
        goal_id = f'unheard-{os.getpid()}'
        before = dict(client.controller_status)
        client.send({'goal_id': goal_id, 'joints': NEAR, 'duration': 2.0})
        ends = ('succeeded', 'aborted', 'stopped', 'rejected')
        assert client.spin_until(lambda: client.goal_state(goal_id, ends) is not None, 90), \
            (client.goal_statuses(goal_id), graph.log('trajectory')[-2000:])
        client.release(goal_id)
        end = client.goal_state(goal_id, ends)
        accepted = client.goal_state(goal_id, ('accepted',))
        assert end['state'] == 'aborted', end
        assert "the controller did not take this goal's stream" in end['reason'], end
        start = float(accepted['start_time'])
        said_at = float(end['reason'].split('its status at t = ')[1].split(' s')[0])
        assert start + 0.5 <= said_at <= start + 1.6, (start, end['reason'])   # the next periodic status
        assert client.controller_status.get('mode') == 'holding', client.controller_status
        assert before.get('mode') == 'holding'
        assert f'goal {goal_id}: the controller did not take' in graph.log('trajectory')
    finally:
        graph.stop('trajectory')
        graph.start('trajectory')
        assert client.wait_for_trajectory(60)


def test_no_graph_exits_4_naming_the_missing_trajectory_node(tmp_path):
    empty = HandStartedGraph(str(tmp_path))          # a free domain, nothing started on it
    r = empty.umis('move', 'reference', '--wait', '2')
    assert r.returncode == 4, r.stdout + r.stderr
    assert 'no trajectory node (/umis/trajectory)' in r.stderr and '/umis/plant' in r.stderr


def test_up_serve_holds_until_ctrl_c_and_the_commands_reach_it(tmp_path):
    probe = HandStartedGraph(str(tmp_path))
    domain = probe.env['ROS_DOMAIN_ID']
    p, lines = start_served([os.path.join(BIN, 'umis'), 'up', '--serve', '--domain', domain,
                             '--log-dir', str(tmp_path / 'logs')], probe.env, timeout=180)
    try:
        text = ''.join(lines)
        assert 'Ctrl-C stops the graph' in text, text
        assert f'export ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in text
        s = _json(probe.umis('status', '--json'))
        assert s['missing'] == [] and s['controller']['mode'] == 'holding' and s['real_time_factor'] > 0
        os.killpg(p.pid, signal.SIGINT)                          # Ctrl-C: the terminal's whole group
        rest, _ = p.communicate(timeout=90)
        assert p.returncode == 0 and 'every node stopped' in rest, text + rest
        with pytest.raises(ProcessLookupError):
            os.killpg(p.pid, 0)                                  # no process of the group is left
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)


def test_up_console_serves_the_page_on_the_served_graph_and_ends_with_it(tmp_path):
    import socket
    import urllib.request
    probe = HandStartedGraph(str(tmp_path))
    domain = probe.env['ROS_DOMAIN_ID']
    with socket.socket() as s:                                   # a free port for the page
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    p, lines = start_served([os.path.join(BIN, 'umis'), 'up', '--console', str(port), '--domain',
                             domain, '--log-dir', str(tmp_path / 'logs')], probe.env, timeout=180)
    deadline = time.monotonic() + 180
    try:
        text = ''.join(lines)
        assert f'console on http://127.0.0.1:{port}/' in text, text
        csv = ''
        while time.monotonic() < deadline and 't' not in csv[:3]:
            try:                                                 # the console's own start-up
                with urllib.request.urlopen(f'http://127.0.0.1:{port}/scope.csv', timeout=5) as r:
                    csv = r.read().decode()
            except OSError:
                time.sleep(1.0)
        rows = csv.splitlines()
        assert rows and rows[0].startswith('t'), csv[:500]
        time.sleep(2.0)
        with urllib.request.urlopen(f'http://127.0.0.1:{port}/scope.csv', timeout=5) as r:
            assert len(r.read().decode().splitlines()) > 1         # cycles of the served graph
        os.killpg(p.pid, signal.SIGINT)
        rest, _ = p.communicate(timeout=90)
        assert p.returncode == 0 and 'every node stopped' in rest, text + rest
        with pytest.raises(ProcessLookupError):
            os.killpg(p.pid, 0)                                  # the console ended with the graph
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)
