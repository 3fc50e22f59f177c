"""A buggy or hostile client: malformed messages on the topics the graph subscribes to.

    python bench/hostile_publisher.py COUNT SEED OUT.json

Publishes COUNT messages (seeded), spread over the data topics whose content the nodes must
validate (reference stream, goals, board reports, encoder frames, statuses, diagnostics,
recorder progress), each malformed in one way (non-finite values, wrong lengths and names,
stamps far off or overflowing, bad Durations and quaternions, oversize strings, forged
levels). Writes what it sent (topic -> count) to OUT.json. The command topics (effort
command, drives) are not fuzzed here: any second publisher on them is refused wholesale
(the boards' fail-stop, tested separately), not judged message by message.
"""
import json
import math
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Transform
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import (JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory,
                                 MultiDOFJointTrajectoryPoint)

from umis_msgs_py import topics

NAMES = [f'joint_{i}' for i in range(1, 7)]
BAD_FLOATS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 3.0, -50.0, 1e6]


def _floats(rng, n):
    out = rng.normal(size=n).tolist()
    k = int(rng.integers(0, n)) if n else 0
    if n:
        out[k] = BAD_FLOATS[int(rng.integers(len(BAD_FLOATS)))]
    return out


def _stamp(stamp, rng, now_ns):
    choice = int(rng.integers(4))
    if choice == 0:
        stamp.sec, stamp.nanosec = 2 ** 31 - 1, 999_999_999
    elif choice == 1:
        stamp.sec, stamp.nanosec = 0, 0
    else:
        t = max(0, now_ns + int(rng.integers(-10, 1000)) * 2_500_000)
        stamp.sec, stamp.nanosec = divmod(t, 1_000_000_000)


def reference(rng, now_ns):
    msg = JointTrajectory(joint_names=list(NAMES) if rng.random() < 0.8 else NAMES[:5])
    _stamp(msg.header.stamp, rng, now_ns)
    n = int(rng.integers(0, 4))
    for _ in range(n):
        p = JointTrajectoryPoint(positions=_floats(rng, 6 if rng.random() < 0.8 else 5),
                                 velocities=_floats(rng, 6), accelerations=_floats(rng, 6))
        p.time_from_start.sec = int(rng.integers(0, 2 ** 31 - 1))
        msg.points.append(p)
    return msg


def joint_goal(rng, now_ns):
    msg = JointTrajectory(joint_names=list(NAMES) if rng.random() < 0.7 else ['joint_1', 'x'])
    for _ in range(int(rng.integers(0, 3))):
        p = JointTrajectoryPoint(positions=_floats(rng, 6))
        p.time_from_start.sec = int(rng.choice([0, 1, 2 ** 31 - 1]))
        p.time_from_start.nanosec = int(rng.choice([0, 999_999_999, 4_000_000_000]))
        msg.points.append(p)
    return msg


def pose_goal(rng, now_ns):
    msg = PoseStamped()
    msg.header.frame_id = str(rng.choice(['base_link', 'world', '']))
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = _floats(rng, 3)
    q = _floats(rng, 4)
    msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w = q
    return msg


def cartesian_goal(rng, now_ns):
    msg = MultiDOFJointTrajectory(joint_names=['tool'])
    msg.header.frame_id = 'base_link'
    for _ in range(int(rng.integers(0, 3))):
        p = MultiDOFJointTrajectoryPoint()
        for _ in range(int(rng.integers(0, 3))):
            t = Transform()
            t.translation.x, t.translation.y, t.translation.z = _floats(rng, 3)
            t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w = _floats(rng, 4)
            p.transforms.append(t)
        p.time_from_start.sec = int(rng.integers(0, 2 ** 31 - 1))
        msg.points.append(p)
    return msg


def named_goal(rng, now_ns):
    return String(data=str(rng.choice(['reference\u00a0', 'nope', '', 'x' * 100000,
                                        'reference; rm -rf /', '\0'])))


def goal_request(rng, now_ns):
    """The goal protocol's JSON, malformed: not JSON, nested past the parser's stack, wrong
    types, unknown keys, two kinds at once, non-finite numbers, oversize."""
    return String(data=str(rng.choice([
        '{', '[' * 5000, '{"goal_id": "f1", "move": ' + '[' * 3000 + ']' * 3000 + '}',
        '{"goal_id": 7, "move": "reference"}', '{"goal_id": "f2"}',
        '{"goal_id": "f3", "move": "reference", "joints": [0, 0, 0, 0, 0, 0]}',
        '{"goal_id": "f4", "joints": [NaN, 0, 0, 0, 0, 0], "duration": 1}',
        '{"goal_id": "f5", "joints": [0, 0], "duration": 1}',
        '{"goal_id": "f6", "joints": [0, 0, 0, 0, 0, 0], "duration": -1}',
        '{"goal_id": "f7", "pose": [1e308, 0, 0, 0, 0, 0]}',
        '{"goal_id": "f8", "move": "reference", "move": "reference"}',
        '{"goal_id": "' + 'x' * 200 + '", "stop": true}', 'x' * 70000])))


def board_report(rng, now_ns):
    msg = JointState(name=list(NAMES) if rng.random() < 0.7 else ['joint_9'])
    _stamp(msg.header.stamp, rng, now_ns)
    msg.position = _floats(rng, 6 if rng.random() < 0.7 else 30)
    msg.velocity = _floats(rng, 6)
    msg.effort = _floats(rng, 6)
    return msg


def encoder_frame(rng, now_ns):
    msg = JointState()
    _stamp(msg.header.stamp, rng, now_ns)
    msg.header.frame_id = str(rng.choice(['0', '-1', str(2 ** 40), 'abc', str(now_ns // 2_500_000 + 1)]))
    n = int(rng.choice([30, 29, 0, 31]))
    msg.position, msg.velocity, msg.effort = _floats(rng, n), _floats(rng, n), _floats(rng, n)
    return msg


def status(rng, now_ns):
    arr = DiagnosticArray()
    _stamp(arr.header.stamp, rng, now_ns)
    level = int(rng.choice([0, 1, 2, 3]))
    st = DiagnosticStatus(level=bytes([level]), name=str(rng.choice(
        ['umis/controller', 'umis/trajectory', 'umis/joint_board_3', 'umis/plant', 'x'])),
        message=str(rng.choice(['OK', 'fault: watchdog', 'stopped', ''])))
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in (
        ('mode', rng.choice(['stopped', 'holding', 'tracking', '???'])),
        ('hold_position', rng.choice(['[1e308, 0, 0, 0, 0, 0]', '[nan]', 'garbage', '[0,0,0,0,0,0]'])),
        ('event_kind', rng.choice(['finished', 'aborted', 'stopped', ''])),
        ('move_id', rng.choice(['0', '123', ''])), ('state', 'fault'))]
    arr.status = [st]
    return arr


def recorder_progress(rng, now_ns):
    msg = Clock()
    _stamp(msg.clock, rng, now_ns)
    return msg


SURFACES = [
    (JointTrajectory, topics.REFERENCE, topics.REFERENCE_QOS, reference),
    (JointTrajectory, topics.JOINT_GOAL, 10, joint_goal),
    (PoseStamped, topics.POSE_GOAL, 10, pose_goal),
    (MultiDOFJointTrajectory, topics.CARTESIAN_GOAL, 10, cartesian_goal),
    (String, topics.NAMED_GOAL, 10, named_goal),
    (String, topics.GOAL_REQUEST, topics.GOAL_QOS, goal_request),
    (JointState, topics.BOARDS_STATE, topics.CONTROL_QOS, board_report),
    (JointState, topics.PLANT_FRAME, topics.CONTROL_QOS, encoder_frame),
    (DiagnosticArray, topics.CONTROLLER_STATUS, topics.STATUS_QOS, status),
    (DiagnosticArray, topics.TRAJECTORY_STATUS, topics.STATUS_QOS, status),
    (DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS, status),
    (DiagnosticArray, topics.board_status_topic(3), topics.STATUS_QOS, status),
    (Clock, topics.RECORDER_PROGRESS, topics.CONTROL_QOS, recorder_progress),
]


def main():
    count, seed, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    rng = np.random.default_rng(seed)
    rclpy.init()
    node = rclpy.create_node('hostile_client', namespace='/fuzz')
    now = {'ns': 0}
    node.create_subscription(Clock, topics.CLOCK, lambda m: now.update(ns=topics.stamp_to_ns(m.clock)),
                             topics.CLOCK_QOS)
    pubs = [(node.create_publisher(t, name, qos), name, make) for t, name, qos, make in SURFACES]
    deadline = time.monotonic() + 10.0             # discovery: every publisher matched
    while time.monotonic() < deadline and not all(p.get_subscription_count() > 0 for p, _, _ in pubs):
        rclpy.spin_once(node, timeout_sec=0.05)
    sent = {name: 0 for _, name, _ in pubs}
    for i in range(count):
        pub, name, make = pubs[i % len(pubs)]
        pub.publish(make(rng, now['ns']))
        sent[name] += 1
        rclpy.spin_once(node, timeout_sec=0.005)
    end = time.monotonic() + 1.0                   # let the reliable writers deliver
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    with open(out, 'w') as f:
        json.dump({'sent': sent, 'unmatched': [n for p, n, _ in pubs if p.get_subscription_count() == 0]}, f)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
