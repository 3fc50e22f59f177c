"""`umis bridge` on a live graph: a Foxglove WebSocket protocol client subscribed through the
bridge receives, decoded, the same samples (stamps and values) as a plain rclpy subscriber of
the same topics; log times are sim time; --topics limits the channels; bad start-ups exit 2."""
import os
import queue
import signal
import subprocess
import sys
import threading
import time

import pytest
from rclpy.serialization import deserialize_message

from conftest import ros_test_env
from foxglove_ws_client import ClientThread
from umis_control.launcher import Graph, GraphOptions, Monitor
from umis_control.model import load_description
from umis_msgs_py import names as N
from umis_msgs_py.bag.schema import message_definition

pytestmark = pytest.mark.graph       # starts ROS processes

START = load_description().move('reference').start
BIN = os.path.dirname(sys.executable)
PERIOD_NS = 2_500_000                # the controller cycle of config/umis.yaml: one /clock each
URL_TIMEOUT = 120.0                 # a loaded machine: the process's start-up


@pytest.fixture(scope='module')
def ros_env():
    env = ros_test_env()
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    yield env
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


class Bridge:
    """`umis bridge --port 0 ...` as a process; its URL read from its first line."""

    def __init__(self, env, *args):
        self.proc = subprocess.Popen([os.path.join(BIN, 'umis'), 'bridge', '--port', '0', *args],
                                     env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        self.lines = queue.Queue()
        self.log = []
        threading.Thread(target=self._read, daemon=True).start()
        self.url = None

    def wait_url(self) -> str:
        deadline = time.monotonic() + URL_TIMEOUT
        while self.url is None and time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                assert self.proc.poll() is None, ''.join(self.log)
                continue
            if 'Foxglove WebSocket server on ' in line:
                self.url = line.split(' server on ')[1].split()[0]
        assert self.url, f'no URL printed: {"".join(self.log)}'
        return self.url

    def wait_matched(self, topics, timeout: float = 60.0):
        """Until the bridge logs a DDS match with a publisher of each of ``topics``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            text = ''.join(self.log)
            if all(f'{t}: 1 publisher(s) matched' in text for t in topics):
                return
            assert self.proc.poll() is None, text
            time.sleep(0.1)
        raise AssertionError(f'the bridge did not match {topics} within {timeout} s: '
                             f'{"".join(self.log)[-3000:]}')

    def _read(self):
        for line in self.proc.stdout:
            self.log.append(line)
            self.lines.put(line)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=10)
            return -9


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@pytest.fixture(scope='module')
def bridged_run(ros_env):
    """The reference move, seen by a plain rclpy subscriber and by a Foxglove client through
    `umis bridge` (all topics), and by a second bridge limited to one topic."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from umis_msgs_py import topics
    graph = Graph(GraphOptions(initial_positions=START), ros_env)
    graph.start()
    bridges, monitor, clients = [], None, []
    direct = {N.CONTROLLER_JOINT_STATES: [], N.CONTROLLER_TOOL_POSE: [], N.CLOCK: []}
    try:
        bridges.append(Bridge(ros_env))
        bridges.append(Bridge(ros_env, '--topics', N.CONTROLLER_TOOL_POSE))
        urls = [b.wait_url() for b in bridges]
        monitor = Monitor('test_bridge_monitor')
        n = monitor.node
        n.create_subscription(JointState, N.CONTROLLER_JOINT_STATES,
                              direct[N.CONTROLLER_JOINT_STATES].append, topics.OBSERVED_QOS)
        n.create_subscription(PoseStamped, N.CONTROLLER_TOOL_POSE,
                              direct[N.CONTROLLER_TOOL_POSE].append, topics.OBSERVED_QOS)
        deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        n.create_subscription(Clock, N.CLOCK, direct[N.CLOCK].append, deep)
        monitor.wait_for_graph(graph, timeout=90)
        wanted = [N.CONTROLLER_JOINT_STATES, N.CONTROLLER_TOOL_POSE, N.BOARDS_DRIVE, N.CLOCK]
        clients.append(ClientThread(urls[0], wanted, advertise_timeout=30.0))
        clients.append(ClientThread(urls[1], [N.CONTROLLER_TOOL_POSE], advertise_timeout=30.0))
        for c in clients:
            c.wait_subscribed(40.0)
        bridges[0].wait_matched(wanted)
        bridges[1].wait_matched([N.CONTROLLER_TOOL_POSE])
        monitor.spin(1.0)          # the bridge's server matches the subscriptions
        rec = monitor.run_goal(lambda: monitor.send_named('reference'), 'reference', graph, settle=0.3)
        monitor.spin(1.0)          # the last samples through the bridge
        sessions = [c.stop() for c in clients]
        clients = []
    finally:
        for c in clients:
            try:
                c.stop()
            except Exception:
                pass
        codes = [b.stop() for b in bridges]
        if monitor is not None:
            monitor.close()
        graph.stop()
    assert rec.state == 'succeeded', rec.reason
    return {'direct': direct, 'all': sessions[0], 'one': sessions[1], 'codes': codes,
            'logs': [''.join(b.log) for b in bridges]}


def test_channels_are_cdr_with_the_full_ros2msg_definition(bridged_run):
    s = bridged_run['all']
    assert s.subprotocol == 'foxglove.sdk.v1'
    assert s.server_info['name'] == 'umis' and 'time' in s.server_info['capabilities']
    expected = {N.CONTROLLER_JOINT_STATES: 'sensor_msgs/msg/JointState',
                N.CONTROLLER_TOOL_POSE: 'geometry_msgs/msg/PoseStamped',
                N.BOARDS_DRIVE: 'std_msgs/msg/Float64MultiArray', N.CLOCK: 'rosgraph_msgs/msg/Clock',
                N.PLANT_JOINT_STATES: 'sensor_msgs/msg/JointState',
                N.REFERENCE: 'trajectory_msgs/msg/JointTrajectory',
                N.CONTROLLER_STATUS: 'diagnostic_msgs/msg/DiagnosticArray'}
    for topic, type_name in expected.items():      # every topic of the graph, discovered
        ch = s.channels[topic]
        assert (ch['encoding'], ch['schemaName'], ch['schemaEncoding']) == (
            'cdr', type_name, 'ros2msg'), topic
        assert ch['schema'] == message_definition(type_name), topic
    # --topics: that topic only (no /clock channel, though the bridge follows /clock)
    assert set(bridged_run['one'].channels) == {N.CONTROLLER_TOOL_POSE}
    assert bridged_run['codes'] == [0, 0], bridged_run['logs']


def _ranges(session, ref) -> str:
    out = [f'plain subscriber: {len(ref)} samples, {min(ref, default=0) * 1e-9:.4f}..'
           f'{max(ref, default=0) * 1e-9:.4f} s']
    for topic, v in session.samples.items():
        out.append(f'{topic}: {len(v)} samples' + (f', {v[0][0] * 1e-9:.4f}..{v[-1][0] * 1e-9:.4f} s'
                                                   if v else ''))
    return '; '.join(out)


def _until(samples, last_ns):
    """The samples up to the plain subscriber's last one (the graph holds on after the move,
    the client went on receiving while the test's subscriber no longer spun)."""
    return [(t, p) for t, p in samples if t <= last_ns]


def test_samples_equal_what_a_plain_subscriber_receives(bridged_run):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState
    direct = bridged_run['direct']
    for session, log in zip((bridged_run['all'], bridged_run['one']), bridged_run['logs']):
        ref = {_ns(m.header.stamp): m for m in direct[N.CONTROLLER_TOOL_POSE]}
        got = _until(session.samples[N.CONTROLLER_TOOL_POSE], max(ref))
        assert len(got) > 300, _ranges(session, ref) + '\n' + log[-3000:]
        for log_time, payload in got:
            m = deserialize_message(payload, PoseStamped)
            assert log_time == _ns(m.header.stamp)          # log time = header stamp (sim)
            r = ref[log_time]
            assert m.header.frame_id == r.header.frame_id
            assert (m.pose.position.x, m.pose.position.y, m.pose.position.z,
                    m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                    m.pose.orientation.w) == (
                r.pose.position.x, r.pose.position.y, r.pose.position.z,
                r.pose.orientation.x, r.pose.orientation.y, r.pose.orientation.z,
                r.pose.orientation.w)
    ref = {_ns(m.header.stamp): m for m in direct[N.CONTROLLER_JOINT_STATES]}
    got = _until(bridged_run['all'].samples[N.CONTROLLER_JOINT_STATES], max(ref))
    assert len(got) > 300
    stamps = [t for t, _ in got]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    moved = 0
    for log_time, payload in got:
        m = deserialize_message(payload, JointState)
        r = ref[log_time]
        assert log_time == _ns(m.header.stamp)
        assert list(m.name) == list(r.name) and len(m.name) == 6
        assert list(m.position) == list(r.position)
        assert list(m.velocity) == list(r.velocity)
        assert list(m.effort) == list(r.effort)
        moved += any(abs(v) > 1e-3 for v in m.velocity)
    assert moved > 100                                       # the arm moved during the window
    # the client's share of the run: most of the samples the plain subscriber had then
    window = [t for t in ref if stamps[0] <= t <= stamps[-1]]
    assert len(got) >= 0.9 * len(window)


def test_unstamped_topics_are_logged_at_sim_time(bridged_run):
    from std_msgs.msg import Float64MultiArray
    clocks = sorted(_ns(m.clock) for m in bridged_run['direct'][N.CLOCK])
    s = bridged_run['all']
    clock_samples = s.samples[N.CLOCK]                  # /clock through the bridge: its time
    assert len(clock_samples) > 300
    assert all(t % PERIOD_NS == 0 for t, _ in clock_samples)
    forwarded = {t for t, _ in clock_samples}
    # the same instants as the test's own /clock subscriber (which may miss one: its writer
    # keeps the last message only)
    common = forwarded & set(clocks)
    assert len(common) > 0.9 * len([t for t in clocks if min(forwarded) <= t <= max(forwarded)])
    drives = s.samples[N.BOARDS_DRIVE]
    assert len(drives) > 300
    for log_time, payload in drives:         # sim time: the bridge's latest /clock
        assert log_time % PERIOD_NS == 0 and min(forwarded) - 0.05e9 <= log_time <= max(forwarded) + PERIOD_NS
        assert len(deserialize_message(payload, Float64MultiArray).data) > 0
    assert sum(t in forwarded for t, _ in drives) >= 0.99 * len(drives)
    # the server's time: /clock's as the bridge received it, at most every 10 ms of sim time
    # (time messages go to every client; those before its /clock subscription matched have no
    # forwarded sample to compare with)
    assert len(s.times) > 100 and {t for t in s.times[:-1] if t >= min(forwarded)} <= forwarded
    assert all(b - a >= 10_000_000 for a, b in zip(s.times, s.times[1:]))


def test_unknown_topic_and_busy_port_exit_2(ros_env):
    r = subprocess.run([os.path.join(BIN, 'umis'), 'bridge', '--port', '0', '--topic-wait', '0.5',
                        '--topics', '/umis/controller/joint_state'],
                       env=ros_env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert ('topic /umis/controller/joint_state: unknown' in r.stderr
            and 'did you mean /umis/controller/joint_states' in r.stderr), r.stderr
    import socket
    s = socket.socket()
    s.bind(('127.0.0.1', 0))
    s.listen()
    try:
        port = s.getsockname()[1]
        r = subprocess.run([os.path.join(BIN, 'umis'), 'bridge', '--port', str(port)],
                           env=ros_env, capture_output=True, text=True, timeout=60)
    finally:
        s.close()
    assert r.returncode == 2, r.stdout + r.stderr
    assert f'port {port} on 127.0.0.1: already in use' in r.stderr, r.stderr
