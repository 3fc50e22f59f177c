"""The recorder sees the messages it lacks: gaps in the cycle stamps of the periodic topics
(counted, with their windows, in the report, the file and the exit line), and it publishes
how far every progress topic has come (lockstep back-pressure)."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest
from rclpy.serialization import serialize_message

from conftest import ros_test_env
from umis_msgs_py import names as topics
from umis_msgs_py.bag.reader import Recording
from umis_msgs_py.bag.schema import message_definition
from umis_sim.recorder import (RESTART_CYCLES, WINDOW_REPORT_LIMIT, Progress, StreamGaps,
                               cycle_index, default_periodic, stamp_kind, stamp_ns)

P = 2_500_000                      # ns: the controller cycle
DOMAIN = '217'                     # the live test's own ROS domain


def feed(gaps, indexes, offset_ns=0):
    return [gaps.add(k * P + offset_ns) for k in indexes]


# --- the detector ------------------------------------------------------------------------------
def test_consecutive_instants_are_no_gap():
    g = StreamGaps(P)
    assert feed(g, range(1000)) == [0] * 1000
    s = g.summary()
    assert (s['missing'], s['gaps'], s['windows'], s['duplicates'], s['out_of_order']) == (0, 0, [], 0, 0)
    assert (s['first'], s['last']) == (0.0, 999 * 0.0025)


def test_one_missing_instant():
    g = StreamGaps(P)
    assert feed(g, [0, 1, 2, 4, 5]) == [0, 0, 0, 1, 0]
    s = g.summary()
    assert s['missing'] == 1 and s['gaps'] == 1
    assert s['windows'] == [{'start': 0.0075, 'end': 0.0075, 'missing': 1}]


def test_a_window_of_ten_missing():
    g = StreamGaps(P)
    feed(g, list(range(0, 400)) + list(range(410, 500)))
    s = g.summary()
    assert s['missing'] == 10 and s['gaps'] == 1
    assert s['windows'] == [{'start': 1.0, 'end': 1.0225, 'missing': 10}]
    assert g.last_gap == (400, 409)


def test_duplicates_are_counted_apart_and_are_no_gap():
    g = StreamGaps(P)
    feed(g, [0, 1, 1, 2, 3, 3, 3, 4])
    s = g.summary()
    assert (s['missing'], s['duplicates'], s['out_of_order']) == (0, 3, 0)


def test_out_of_order_instants_fill_their_gap():
    g = StreamGaps(P)
    feed(g, [0, 1, 3, 2, 4, 9, 6, 10])          # 2 late (fills), 5..8 lost but 6 came late
    s = g.summary()
    assert s['out_of_order'] == 2 and s['duplicates'] == 0
    assert s['missing'] == 3 and s['gaps'] == 2
    assert [(w['start'], w['end'], w['missing']) for w in s['windows']] == [
        (0.0125, 0.0125, 1), (0.0175, 0.02, 2)]
    feed(g, [1])                                 # backwards onto a received instant: no gap change
    assert g.summary()['out_of_order'] == 3 and g.missing == 3


def test_a_stream_ahead_of_the_clock_is_fine():
    g = StreamGaps(P)
    # the reference: 5 instants at the first clock (now .. now + 4 cycles), then one per cycle
    assert feed(g, range(0, 5)) == [0] * 5
    assert feed(g, range(5, 800)) == [0] * 795
    assert g.missing == 0


def test_stamps_off_the_grid_are_rounded_to_it():
    g = StreamGaps(P)
    for k, jitter in zip(range(6), (1, -1, 3, 0, -2, 1_000_000)):
        assert g.add(k * P + jitter) == 0
    assert g.add(7 * P - 999_999) == 1           # 7 (rounded): 6 is missing
    assert g.missing == 1


def test_a_stream_that_starts_again_is_no_gap():
    g = StreamGaps(P)
    feed(g, range(RESTART_CYCLES + 100))
    feed(g, range(0, 50))
    s = g.summary()
    assert (s['restarts'], s['missing'], s['out_of_order']) == (1, 0, 0)


def test_windows_are_listed_up_to_the_limit_and_all_counted():
    g = StreamGaps(P)
    feed(g, range(0, 3 * (WINDOW_REPORT_LIMIT + 20), 3))
    s = g.summary()
    assert s['gaps'] == WINDOW_REPORT_LIMIT + 19 and len(s['windows']) == WINDOW_REPORT_LIMIT
    assert s['missing'] == 2 * (WINDOW_REPORT_LIMIT + 19)


def test_the_drive_cycle_index_is_read_and_gapped():
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label='axes', size=6, stride=18),
                    MultiArrayDimension(label='brake_efforts', size=3, stride=3)]
    m.data = [0.0] * 18
    g = StreamGaps(P)
    for k in [7, 8, 9, 11, 12, 70000, 70001]:
        m.layout.data_offset = k
        assert cycle_index(serialize_message(m)) == k
        g.add_index(cycle_index(serialize_message(m)))
    assert g.missing == 1 + (70000 - 12 - 1)
    assert g.summary()['windows'][0] == {'start': 0.025, 'end': 0.025, 'missing': 1}
    for label in ('', 'a', 'ab', 'abc', 'abcd'):   # every alignment of the label
        m.layout.dim = [MultiArrayDimension(label=label, size=1, stride=1)]
        m.layout.data_offset = 4242
        assert cycle_index(serialize_message(m)) == 4242
    m.layout.dim = []
    assert cycle_index(serialize_message(m)) == 4242
    assert cycle_index(b'\x00\x01\x00\x00\xff\xff\xff\x7f\x00\x00\x00\x00') is None
    assert cycle_index(b'\x00\x01') is None


def test_stamps_from_the_raw_cdr_of_real_messages():
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    t = Time(sec=123, nanosec=457_500_000)
    want = 123 * 10**9 + 457_500_000
    js = JointState(name=['a', 'b'], position=[1.0, 2.0])
    js.header.stamp, js.header.frame_id = t, '17'
    ps = PoseStamped()
    ps.header.stamp, ps.header.frame_id = t, 'base_link'
    jt = JointTrajectory(joint_names=['a'], points=[JointTrajectoryPoint(positions=[1.0])])
    jt.header.stamp = t
    da = DiagnosticArray()
    da.header.stamp = t
    for msg, type_name in ((js, 'sensor_msgs/msg/JointState'), (ps, 'geometry_msgs/msg/PoseStamped'),
                           (jt, 'trajectory_msgs/msg/JointTrajectory'), (Clock(clock=t), 'rosgraph_msgs/msg/Clock'),
                           (da, 'diagnostic_msgs/msg/DiagnosticArray')):
        assert stamp_kind(type_name, message_definition(type_name)) == 'stamp', type_name
        assert stamp_ns(serialize_message(msg)) == want, type_name
    for type_name in ('std_msgs/msg/Float64MultiArray', 'std_msgs/msg/Int32MultiArray'):
        assert stamp_kind(type_name, message_definition(type_name)) == 'cycle'
    for type_name in ('std_msgs/msg/String', 'geometry_msgs/msg/Pose'):
        assert stamp_kind(type_name, message_definition(type_name)) is None
    assert stamp_ns(b'\x00\x01\x00\x00\x01') is None                 # too short
    assert stamp_ns(b'\x00\x03' + bytes(10)) is None                 # not plain CDR
    assert stamp_ns(b'\x00\x00\x00\x00' + (5).to_bytes(4, 'big') + (7).to_bytes(4, 'big')) == 5 * 10**9 + 7


def test_the_default_periodic_topics():
    for t in (topics.CLOCK, topics.PLANT_FRAME, topics.PLANT_JOINT_STATES, topics.BOARDS_STATE,
              topics.BOARDS_DRIVE, topics.EFFORT_COMMAND, topics.CONTROLLER_JOINT_STATES,
              topics.CONTROLLER_TRACKING_ERROR, topics.CONTROLLER_TOOL_POSE, topics.REFERENCE,
              topics.board_state_topic(3), topics.board_drive_topic(6)):
        assert default_periodic(t), t
    for t in (topics.CONTROLLER_STATUS, topics.TRAJECTORY_STATUS, topics.JOINT_GOAL, topics.DIAGNOSTICS,
              topics.RECORDER_PROGRESS, '/rosout', '/umis/joint_board_1/reset'):
        assert not default_periodic(t), t


# --- progress -------------------------------------------------------------------------------------
def test_progress_is_the_least_latest_and_only_advances():
    p = Progress()
    clock, js, ref = (p.add_topic(t) for t in ('/clock', '/js', '/ref'))
    assert p.update(clock, 0) is None and p.update(ref, 4 * P) is None   # /js not yet received
    assert p.update(js, 0) == 0
    assert p.update(clock, P) is None                 # /js holds it
    assert p.update(js, P) == P
    assert p.update(ref, 5 * P) is None               # ahead: not the laggard
    assert p.update(js, 3 * P) is None                # /clock holds it now (at P)
    assert p.update(clock, 3 * P) == 3 * P
    assert p.update(clock, 2 * P) is None             # backwards: ignored
    assert p.value == 3 * P


def test_progress_ignores_a_topic_without_publishers_and_waits_for_a_late_one():
    p = Progress()
    a, b = p.add_topic('/a'), p.add_topic('/b')
    p.update(a, 10 * P)
    assert p.set_present('/b', False) == 10 * P        # /b gone: /a alone
    assert p.update(a, 11 * P) == 11 * P
    assert p.set_present('/b', True) is None          # back, never received: holds it
    assert p.update(a, 12 * P) is None
    assert p.update(b, 20 * P) == 12 * P
    c = p.add_topic('/c')                             # a late topic, behind: never back in time
    assert p.update(c, 5 * P) is None and p.update(a, 13 * P) is None
    assert p.update(c, 13 * P) == 13 * P


# --- live: the recorder node on a small publisher ---------------------------------------------------
N_CYCLES = 800
JS_SKIPPED = [100] + list(range(300, 310)) + [400]     # 400 comes late (after 401): not lost
JS_DUPLICATED = 200
DRIVE_SKIPPED = [500]

PUBLISHER = r'''
import json, sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

n, js_skipped, duplicated, drive_skipped = json.loads(sys.argv[1])
P = 2_500_000
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
rclpy.init()
node = rclpy.create_node('gap_publisher')
pub_clock = node.create_publisher(Clock, '/clock', qos)
pub_js = node.create_publisher(JointState, '/umis/plant/joint_states', qos)
pub_drive = node.create_publisher(Float64MultiArray, '/umis/joint_boards/drive', qos)
progress = []
node.create_subscription(Clock, '/umis/recorder/progress',
                         lambda m: progress.append(m.clock.sec * 10**9 + m.clock.nanosec), qos)
deadline = time.monotonic() + 20
ready = lambda: (all(node.count_subscribers(t) >= 1 for t in
                     ('/clock', '/umis/plant/joint_states', '/umis/joint_boards/drive'))
                 and node.count_publishers('/umis/recorder/progress') >= 1)
while not ready() and time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.05)
end = time.monotonic() + 1.0                   # let every reader and writer match
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)

def stamped(msg, k):
    msg.sec, msg.nanosec = divmod(k * P, 10**9)

clock, js, drive = Clock(), JointState(name=['a', 'b']), Float64MultiArray()
drive.layout.dim = [MultiArrayDimension(label='axes', size=2, stride=4)]
late, waits, js_latest = None, 0, -1
started = time.monotonic()
for k in range(n):
    stamped(clock.clock, k)
    pub_clock.publish(clock)
    if k not in js_skipped:
        stamped(js.header.stamp, k)
        js.position = [float(k), 0.0]
        pub_js.publish(js)
        js_latest = k
        if k == duplicated:
            pub_js.publish(js)
    elif k == js_skipped[-1]:
        late = k
    if late is not None and k == late + 1:     # the skipped one, late
        stamped(js.header.stamp, late)
        pub_js.publish(js)
    if k not in drive_skipped:
        drive.layout.data_offset = k
        drive.data = [0.0, float(k), 0.0, 0.0]
        pub_drive.publish(drive)
    # lockstep: cycle k+1 waits until the recorder has everything up to k - 2 (of what was
    # published: the skipped instants of /umis/plant/joint_states hold the progress back)
    target = min(k - 2, js_latest) * P
    wait_end = time.monotonic() + 2.0
    while (k >= 3 and (not progress or progress[-1] < target)) and time.monotonic() < wait_end:
        rclpy.spin_once(node, timeout_sec=0.01)
    if k >= 3 and (not progress or progress[-1] < target):
        waits += 1
    rclpy.spin_once(node, timeout_sec=0)
wall = time.monotonic() - started
end = time.monotonic() + 1.0
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps({'progress': progress, 'timeouts': waits, 'wall': wall}), flush=True)
node.destroy_node()
rclpy.try_shutdown()
'''


def _live_env():
    env = ros_test_env()
    env['ROS_DOMAIN_ID'] = DOMAIN
    return env


def _stop(proc, timeout=20):
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('gaps')
    out, report, log = tmp / 'gaps.mcap', tmp / 'gaps.json', tmp / 'recorder.log'
    env = _live_env()
    with open(log, 'w') as logf:
        recorder = subprocess.Popen(
            [sys.executable, '-m', 'umis_sim.recorder_node', '--ros-args', '-p', f'output:={out}',
             '-p', 'use_sim_time:=true', '-p', f'report:={report}', '-p', 'discovery_period:=0.2'],
            env=env, stdout=logf, stderr=subprocess.STDOUT)
        publisher = None
        try:
            publisher = subprocess.Popen(
                [sys.executable, '-c', PUBLISHER,
                 json.dumps([N_CYCLES, JS_SKIPPED, JS_DUPLICATED, DRIVE_SKIPPED])],
                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            pub_out, pub_err = publisher.communicate(timeout=45)
            assert publisher.returncode == 0, pub_err
            time.sleep(0.3)
        finally:
            if publisher is not None and publisher.poll() is None:
                os.kill(publisher.pid, signal.SIGKILL)
                publisher.wait(timeout=10)
            _stop(recorder)
    with open(report) as f:
        counts = json.load(f)
    return {'counts': counts, 'published': json.loads(pub_out), 'path': str(out),
            'log': log.read_text(), 'returncode': recorder.returncode}


def _windows(entry):
    return [(round(w['start'] / 0.0025), round(w['end'] / 0.0025), w['missing']) for w in entry['windows']]


def test_live_report_names_exactly_the_skipped_instants(live_run):
    assert live_run['returncode'] == 0, live_run['log']
    c = live_run['counts']
    js, drive, clock = (c['topics'][t] for t in (topics.PLANT_JOINT_STATES, topics.BOARDS_DRIVE, topics.CLOCK))
    assert _windows(js) == [(100, 100, 1), (300, 309, 10)]
    assert (js['missing'], js['gaps'], js['duplicates'], js['out_of_order']) == (11, 2, 1, 1)
    assert js['received'] == N_CYCLES - len(JS_SKIPPED) + 2
    assert _windows(drive) == [(500, 500, 1)] and drive['missing'] == 1
    assert clock['missing'] == 0 and clock['received'] == N_CYCLES
    assert c['missing'] == 12
    assert c['missing_by_topic'] == {topics.PLANT_JOINT_STATES: 11, topics.BOARDS_DRIVE: 1}
    assert set(c['periodic']) == {topics.CLOCK, topics.PLANT_JOINT_STATES, topics.BOARDS_DRIVE}
    assert c['progress']['topics'] == [topics.CLOCK, topics.PLANT_JOINT_STATES]   # not the drive
    assert c['cycle_period'] == 0.0025
    # the exit line and the log say it
    assert 'MISSING 12 messages' in live_run['log'] and topics.PLANT_JOINT_STATES + ' (11 in 2 gaps)' in live_run['log']
    assert 'messages missing' in live_run['log']            # the error line at detection time


def test_live_file_metadata_has_the_gaps(live_run):
    with Recording(live_run['path']) as rec:
        meta = rec.metadata['umis_recorder']
        assert topics.RECORDER_PROGRESS not in rec.topics       # its own signal is not recorded
        assert rec.topics[topics.PLANT_JOINT_STATES].message_count == N_CYCLES - len(JS_SKIPPED) + 2
    assert meta['missing'] == '12'
    assert json.loads(meta['missing_by_topic']) == {topics.PLANT_JOINT_STATES: 11, topics.BOARDS_DRIVE: 1}
    per_topic = json.loads(meta['topics'])
    assert _windows(per_topic[topics.PLANT_JOINT_STATES]) == [(100, 100, 1), (300, 309, 10)]
    assert _windows(per_topic[topics.BOARDS_DRIVE]) == [(500, 500, 1)]
    assert per_topic[topics.PLANT_JOINT_STATES]['duplicates'] == 1
    assert json.loads(meta['periodic']) == live_run['counts']['periodic']


def test_live_progress_advances_to_the_last_instant(live_run):
    pub = live_run['published']
    progress = pub['progress']
    assert progress and progress == sorted(set(progress))      # strictly increasing
    assert progress[-1] == (N_CYCLES - 1) * P
    assert progress[0] <= 3 * P and len(progress) > N_CYCLES // 2
    # held at 299 while /umis/plant/joint_states lacked 300..309, then on at once
    assert 299 * P in progress and not any(299 * P < v < 310 * P for v in progress)
    assert pub['timeouts'] == 0                                  # the lockstep wait never gave up
    assert live_run['counts']['progress']['last'] == (N_CYCLES - 1) * 0.0025


@pytest.mark.parametrize('param, message', [
    ("periodic_topics:=['umis/plant/joint_states']", 'parameter periodic_topics'),
    ("progress_topics:=['clock']", 'parameter progress_topics'),
    ('cycle_period:=0.0', 'parameter cycle_period'),
])
def test_bad_gap_parameters_refuse_to_start(tmp_path, param, message):
    out = tmp_path / 'never.mcap'
    proc = subprocess.Popen([sys.executable, '-m', 'umis_sim.recorder_node', '--ros-args',
                             '-p', f'output:={out}', '-p', param],
                            env=_live_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert proc.returncode == 2 and 'cannot start' in err and message in err, err
    assert not out.exists()
