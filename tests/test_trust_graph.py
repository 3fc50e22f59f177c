"""Only the graph's own nodes may command the arm: a rogue node on each command and data topic,
and forged statuses on /diagnostics, against a live graph holding the arm.

Each case starts its own graph (a run-private ROS domain, localhost-only discovery, lockstep)
holding the arm at the reference move's start, then a rogue node (tests/rogue_publisher.py,
/rogue/forger) publishes plausible forgeries once per cycle. Checked: an ERROR on /diagnostics
naming the rogue and the topic, stamped no later than the rogue's first messages can reach
the subscriber (DELIVERY_CYCLES); the arm (the plant's joint states) moves less
than 5e-3 rad over the next 2 s of sim time; sim time goes on.
"""
import contextlib
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.graph       # starts ROS processes

HERE = os.path.dirname(os.path.abspath(__file__))
CYCLE_NS = 2_500_000
HOLD_WINDOW_S = 2.0
MAX_MOTION = 5e-3
DELIVERY_CYCLES = 100       # the rogue's first messages reach the subscriber within this (load)

# case -> the topic it forges (the ERROR must name it)
ROGUE_TOPICS = {
    'effort_command': '/umis/effort_command',
    'boards_drive': '/umis/joint_boards/drive',
    'board_4_drive': '/umis/joint_board_4/drive',
    'boards_state': '/umis/joint_boards/state',
    'reference': '/umis/trajectory/reference',
    'encoder_frame': '/umis/plant/encoder_frame',
}


@contextlib.contextmanager
def holding_graph(tmp_path):
    """(graph, monitor, env, watch): the graph holding the arm; ``watch`` collects the ERROR
    statuses on /diagnostics and the plant's joint states."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from umis_control.launcher import GraphOptions, started_graph
    from umis_control.model import load_description
    from umis_msgs_py import topics
    start = load_description().move('reference').start
    options = GraphOptions(initial_positions=tuple(start), log_dir=str(tmp_path / 'logs'),
                           first_goal_at=0.0)
    with started_graph(options, node_name='trust_test') as (graph, monitor, env):
        watch = {'errors': [], 'states': [], 'board_status': {}}

        def on_diag(msg):
            for st in msg.status:
                if topics.level_of(st) >= topics.LEVEL_ERROR:
                    watch['errors'].append((topics.stamp_to_ns(msg.header.stamp), st.name, st.message))
        monitor.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, topics.DIAGNOSTICS_QOS)
        monitor.node.create_subscription(
            JointState, topics.PLANT_JOINT_STATES,
            lambda m: watch['states'].append((topics.stamp_to_ns(m.header.stamp), np.array(m.position))),
            topics.OBSERVED_QOS)
        for a in range(1, 7):
            monitor.node.create_subscription(
                DiagnosticArray, topics.board_status_topic(a),
                lambda m, a=a: watch['board_status'].update({a: (topics.level_of(m.status[0]), m.status[0].message)}),
                topics.STATUS_QOS)
        monitor.wait_for_graph(graph, hold=0.5)
        monitor.spin_until(lambda: len(watch['states']) > 10, 60.0, graph, 'the plant state')
        yield graph, monitor, env, watch


def run_rogue(case, seconds, env, monitor, graph, tmp_path, until=None):
    """Run the rogue for ``seconds`` of sim time from its first message; its JSON summary."""
    out = str(tmp_path / f'rogue_{case}.json')
    rogue = subprocess.Popen([sys.executable, os.path.join(HERE, 'rogue_publisher.py'), case,
                              str(seconds), out], env=env)
    try:
        monitor.spin_until(lambda: rogue.poll() is not None or (until is not None and until()),
                           150.0, graph, f'the rogue ({case})')
        if rogue.poll() is None:
            rogue.wait(timeout=150.0)
    finally:
        if rogue.poll() is None:
            rogue.kill()
            rogue.wait(timeout=10)
    with open(out) as f:
        return json.load(f)


def _motion(states, t0, t1):
    """Largest |q(t) - q(t0)| over t0 <= t <= t1 (rad), and the last sample's time."""
    before = [q for t, q in states if t <= t0]
    q0 = before[-1] if before else states[0][1]
    window = [q for t, q in states if t0 <= t <= t1]
    return max(float(np.abs(q - q0).max()) for q in window), max(t for t, _ in states)


@pytest.mark.parametrize('case', list(ROGUE_TOPICS))
def test_a_rogue_publisher_is_detected_at_once_and_does_not_move_the_arm(case, tmp_path):
    topic = ROGUE_TOPICS[case]
    with holding_graph(tmp_path) as (graph, monitor, env, watch):
        rogue = run_rogue(case, HOLD_WINDOW_S + 0.1, env, monitor, graph, tmp_path)
        assert rogue['first_ns'] is not None and rogue['sent'] > 100, rogue
        end = rogue['first_ns'] + int(HOLD_WINDOW_S * 1e9)
        monitor.spin_until(lambda: watch['states'][-1][0] >= end, 60.0, graph, 'sim time going on')
        # the first ERROR naming the topic (discovery may not have named the rogue's node yet:
        # an unnamed publisher is a stranger too), then one naming the rogue
        on_topic = [(t, name, m) for t, name, m in watch['errors'] if topic in m and 'publishers' in m]
        named = [e for e in on_topic if '/rogue/forger' in e[2]]
        assert named, (f'no ERROR naming /rogue/forger and {topic}: '
                       f'{[e for e in watch["errors"]][:5]}')
        detected_ns = on_topic[0][0]
        motion, last = _motion(watch['states'], rogue['first_ns'], end)
        figures = {'case': case, 'created_ns': rogue['created_ns'], 'first_message_ns': rogue['first_ns'],
                   'detected_ns': detected_ns, 'detector': on_topic[0][1],
                   'detection_cycles_after_publisher': (detected_ns - rogue['created_ns']) / CYCLE_NS,
                   'motion_rad': motion, 'sent': rogue['sent']}
        print(json.dumps(figures))
        # detected no later than its first message could act: each message is checked before
        # it is used, so the bound is its delivery, which begins once the subscriber's side of
        # discovery has matched the rogue; the rogue's side can match first and send, by up to
        # 34 cycles (CI, both cores loaded). The bound here: 100 cycles (0.25 s of sim time)
        # after its first message; the arm not moving (below) is what must hold in any case
        assert detected_ns <= rogue['first_ns'] + DELIVERY_CYCLES * CYCLE_NS, figures
        assert motion < MAX_MOTION, figures


def test_forged_diagnostics_neither_stop_a_move_nor_clear_a_real_board_fault(tmp_path):
    from umis_msgs_py import topics
    with holding_graph(tmp_path) as (graph, monitor, env, watch):
        # a forged ERROR of every board on /diagnostics, every cycle, all through a move
        out = str(tmp_path / 'forged_error.json')
        rogue = subprocess.Popen([sys.executable, os.path.join(HERE, 'rogue_publisher.py'),
                                  'diagnostics_error', '30.0', out], env=env)
        try:
            monitor.spin_until(lambda: os.path.exists(out + '.started'), 60.0, graph, 'the forger')
            monitor.spin(0.5)
            rec = monitor.run_goal(lambda: monitor.send_named('reference'), 'reference', graph)
        finally:
            rogue.kill()
            rogue.wait(timeout=10)
        forged = [t for t, name, m in watch['errors'] if m == 'forged: drive fault'
                  and rec.start_time * 1e9 <= t <= (rec.start_time + rec.duration) * 1e9]
        assert len(forged) > 100, f'{len(forged)} forged ERRORs seen during the move'
        assert rec.state == 'succeeded', (rec.state, rec.reason)
        assert not any(e[1].startswith('stopped') for e in rec.controller_events), rec.controller_events

        # a real board fault (the drill service, called as an operator calls it): the
        # controller stops naming the board; then forged OKs of every board: it stays stopped
        r = subprocess.run([sys.executable, '-m', 'umis_control.cli', 'fault', '5', '--json'],
                           env=env, capture_output=True, text=True, timeout=180)
        assert r.returncode == 0, r.stdout + r.stderr
        monitor.spin_until(lambda: monitor.controller_status.get('mode') == 'stopped', 60.0, graph,
                           'the controller stopped on the fault of board 5')
        assert 'joint_board_5' in monitor.controller_status.get('reason', ''), monitor.controller_status
        rogue = run_rogue('diagnostics_ok', 1.5, env, monitor, graph, tmp_path)
        assert rogue['sent'] > 100, rogue
        t_end = watch['states'][-1][0]
        monitor.spin_until(lambda: watch['states'][-1][0] > t_end + 1.1e9, 60.0, graph,
                           'a controller status after the forgeries')
        assert monitor.controller_status.get('mode') == 'stopped', monitor.controller_status
        assert 'joint_board_5' in monitor.controller_status.get('reason', ''), monitor.controller_status
        assert watch['board_status'][5][0] >= topics.LEVEL_ERROR, watch['board_status'][5]

        # what the operator reads: `umis status` takes each board's state from its own status
        # topic, so forged OKs on /diagnostics (running again) do not show board 5 cleared
        out = str(tmp_path / 'forged_ok_status.json')
        forger = subprocess.Popen([sys.executable, os.path.join(HERE, 'rogue_publisher.py'),
                                   'diagnostics_ok', '30.0', out], env=env)
        try:
            monitor.spin_until(lambda: os.path.exists(out + '.started'), 60.0, graph, 'the forger')
            r = subprocess.run([sys.executable, '-m', 'umis_control.cli', 'status', '--json'],
                               env=env, capture_output=True, text=True, timeout=180)
            shown = json.loads(r.stdout)
        finally:
            forger.kill()
            forger.wait(timeout=10)
        assert shown['boards']['joint_board_5']['level'] == 'error', shown['boards']
        assert shown['boards']['joint_board_1']['level'] != 'error' or 'forged' not in \
            shown['boards']['joint_board_1']['message'], shown['boards']


def test_a_goal_whose_stream_is_refused_ends_aborted_with_the_reason(tmp_path):
    """A second publisher on the reference topic (here the rogue; in CI once a restarted
    trajectory node whose predecessor was still listed): the controller refuses every sample
    of the goal's move. The goal must end, "aborted", naming the refused stream (it once
    streamed to its end and waited for an end that never came); the arm holds; once the
    second publisher has left, a goal runs again."""
    from diagnostic_msgs.msg import DiagnosticArray
    from umis_msgs_py import topics
    with holding_graph(tmp_path) as (graph, monitor, env, watch):
        cleared = []                # the controller's own word that the stream is trusted again
        monitor.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS,
            lambda m: cleared.extend(st.message for st in m.status
                                     if 'only /umis/trajectory publishes again' in st.message),
            topics.DIAGNOSTICS_QOS)
        out = str(tmp_path / 'second_stream.json')
        rogue = subprocess.Popen([sys.executable, os.path.join(HERE, 'rogue_publisher.py'),
                                  'reference', '30.0', out], env=env)
        try:
            monitor.spin_until(lambda: os.path.exists(out + '.started'), 60.0, graph, 'the forger')
            monitor.spin_until(lambda: any('/umis/trajectory/reference' in m and '/rogue/forger' in m
                                           for _, _, m in watch['errors']), 60.0, graph,
                               "the controller's ERROR on the second publisher")
            t0 = watch['states'][-1][0]
            rec = monitor.run_goal(lambda: monitor.send_named('reference'), 'reference', graph,
                                   timeout=90.0)
        finally:
            # ended cleanly (SIGINT), not killed: the rogue is a reliable subscriber of the
            # stream it forges, and a SIGKILLed subscriber on Fast DDS's shared-memory transport
            # once stalled the trajectory node until it left the graph (eProsima/Fast-DDS#5469
            # reports the like); killed nodes are the fault catalogue's subject, not this test's
            rogue.send_signal(signal.SIGINT)
            try:
                rogue.wait(timeout=20)
            except subprocess.TimeoutExpired:
                rogue.kill()
                rogue.wait(timeout=10)
        assert rec.state == 'aborted', (rec.state, rec.reason)
        assert 'reference refused' in rec.reason and '/umis/trajectory/reference' in rec.reason, rec.reason
        motion, _ = _motion(watch['states'], t0, watch['states'][-1][0])
        assert motion < MAX_MOTION, motion
        # the rogue gone (killed: its participant's lease at most), the stream is trusted again
        monitor.spin_until(lambda: cleared, 60.0, graph, 'the controller trusting the stream again')
        rec = monitor.run_goal(lambda: monitor.send_named('reference'), 'reference', graph, timeout=120.0)
        assert rec.state == 'succeeded', (rec.state, rec.reason)
