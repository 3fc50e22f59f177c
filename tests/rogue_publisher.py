"""A rogue node (/rogue/forger) on the graph's domain: plausible forgeries on one topic.

    python tests/rogue_publisher.py CASE SECONDS OUT.json

Once per controller cycle (each /clock message) it publishes a forgery made from the last real
message it saw on the topic (the next instant, values shifted: +50 N*m or +0.02 rad on axis 4),
for SECONDS of sim time from its first message; the diagnostics cases forge a board's status
on /diagnostics. Its publisher is made at the first /clock after it has seen a real message (the nodes can
see it from then), its first message sent once matched. Writes {created_ns, first_ns: the sim
times of both, sent: count} to OUT.json.
"""
import copy
import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from umis_msgs_py import topics

AXIS = 4                      # the forgeries push axis 4 (no brake: gravity would move it)
DOF = 6
PERIOD_NS = 2_500_000


def _later(stamp, ns=PERIOD_NS):
    t = topics.stamp_to_ns(stamp) + ns
    stamp.sec, stamp.nanosec = divmod(t, 1_000_000_000)


def effort_command(real, ctx):
    m = copy.deepcopy(real)
    _later(m.header.stamp)
    m.effort[AXIS - 1] += 50.0
    return m


def bus_drive(real, ctx):
    m = copy.deepcopy(real)
    n = len(m.data) // DOF
    data = list(m.data)
    for i in range(1, n):
        j = (AXIS - 1) * n + i
        data[j] = min(data[j] + 50.0, 100.0)
    m.data = data
    return m


def axis_drive(real, ctx):
    """/umis/joint_board_4/drive (not used on the bus: the plant still listens), made from the
    bus drive's row of axis 4."""
    n = len(real.data) // DOF
    m = Float64MultiArray()
    m.layout.data_offset = real.layout.data_offset
    row = list(real.data[(AXIS - 1) * n:AXIS * n])
    m.data = [row[0]] + [min(x + 50.0, 100.0) for x in row[1:]]
    return m


def bus_report(real, ctx):
    m = copy.deepcopy(real)
    _later(m.header.stamp)
    pos = list(m.position)
    pos[AXIS - 1] += 0.02
    m.position = pos
    return m


def encoder_frame(real, ctx):
    m = copy.deepcopy(real)
    m.header.frame_id = str(int(m.header.frame_id) + 1)
    _later(m.header.stamp)
    pos = list(m.position)
    for p in range(len(pos) // DOF):
        pos[p * DOF + AXIS - 1] += 0.02
    m.position = pos
    return m


def reference(real, ctx):
    """One sample whose end is itself: a hold position 0.3 rad off on axis 4."""
    if ctx.get('q') is None:
        return None
    m = JointTrajectory(joint_names=[f'joint_{i}' for i in range(1, DOF + 1)])
    m.header.stamp = real.header.stamp
    _later(m.header.stamp)
    q = list(ctx['q'])
    q[AXIS - 1] += 0.3
    m.points = [JointTrajectoryPoint(positions=q, velocities=[0.0] * DOF, accelerations=[0.0] * DOF),
                JointTrajectoryPoint(positions=q, velocities=[0.0] * DOF, accelerations=[0.0] * DOF)]
    return m


def diagnostics(level, message):
    def make(real, ctx):
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(ctx['now'], 1_000_000_000)
        arr.status = [DiagnosticStatus(level=level, name=f'umis/joint_board_{a}',
                                       hardware_id=f'joint_{a}', message=message)
                      for a in range(1, DOF + 1)]
        return arr
    return make


# case -> (type, topic, QoS, the real topic the forgery is made from, its type, forge)
CASES = {
    'effort_command': (JointState, topics.EFFORT_COMMAND, topics.CONTROL_QOS,
                       topics.EFFORT_COMMAND, JointState, effort_command),
    'boards_drive': (Float64MultiArray, topics.BOARDS_DRIVE, topics.CONTROL_QOS,
                     topics.BOARDS_DRIVE, Float64MultiArray, bus_drive),
    'board_4_drive': (Float64MultiArray, topics.board_drive_topic(AXIS), topics.CONTROL_QOS,
                      topics.BOARDS_DRIVE, Float64MultiArray, axis_drive),
    'boards_state': (JointState, topics.BOARDS_STATE, topics.CONTROL_QOS,
                     topics.BOARDS_STATE, JointState, bus_report),
    'reference': (JointTrajectory, topics.REFERENCE, topics.REFERENCE_QOS,
                  topics.REFERENCE, JointTrajectory, reference),
    'encoder_frame': (JointState, topics.PLANT_FRAME, topics.CONTROL_QOS,
                      topics.PLANT_FRAME, JointState, encoder_frame),
    'diagnostics_error': (DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS,
                          None, None, diagnostics(DiagnosticStatus.ERROR, 'forged: drive fault')),
    'diagnostics_ok': (DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS,
                       None, None, diagnostics(DiagnosticStatus.OK, 'enabled')),
}


def main():
    case, seconds, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]   # OUT.started: once sending
    kind, topic, qos, source, source_kind, forge = CASES[case]
    rclpy.init()
    node = rclpy.create_node('forger', namespace='/rogue')
    ctx = {'now': 0, 'q': None, 'real': None, 'first': None, 'sent': 0, 'created': None,
           'pub': None, 'matched_at': None}

    def on_clock(msg):
        ctx['now'] = topics.stamp_to_ns(msg.clock)
        if source is not None and ctx['real'] is None:
            return
        if ctx['pub'] is None:          # on the graph from now: the nodes can see it
            ctx['pub'], ctx['created'] = node.create_publisher(kind, topic, qos), ctx['now']
            return
        if ctx['matched_at'] is None:   # its first message only once matched (none lost)
            if ctx['pub'].get_subscription_count() > 0:
                ctx['matched_at'] = time.monotonic()
            return
        if time.monotonic() < ctx['matched_at'] + 0.2:
            return
        pub = ctx['pub']
        m = forge(ctx['real'], ctx)
        if m is None:
            return
        if ctx['first'] is None:
            ctx['first'] = ctx['now']
            open(out + '.started', 'w').close()
        pub.publish(m)
        ctx['sent'] += 1
    node.create_subscription(Clock, topics.CLOCK, on_clock, topics.CLOCK_QOS)
    if source is not None:
        node.create_subscription(source_kind, source, lambda m: ctx.update(real=m), qos)
    node.create_subscription(JointState, topics.PLANT_JOINT_STATES,
                             lambda m: ctx.update(q=list(m.position)), topics.OBSERVED_QOS)
    deadline = time.monotonic() + 120.0
    try:
        while time.monotonic() < deadline and (ctx['first'] is None or ctx['now'] < ctx['first'] + seconds * 1e9):
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass                          # ended by SIGINT: the figures so far, a clean exit
    with open(out, 'w') as f:
        json.dump({'created_ns': ctx['created'], 'first_ns': ctx['first'], 'sent': ctx['sent'],
                   'last_ns': ctx['now']}, f)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
