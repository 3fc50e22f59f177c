"""Run as a script by the graph tests and benchmarks: a test node playing the controller.

Answers each complete set of board reports with one effort command (stamped with the
reports' time): fixed efforts, or G(q) of the reported positions; can stop commanding validly after
some cycles and call the boards' reset services later. Records the plant's joint states,
the boards' reports and /diagnostics into a JSON file, until the plant reaches a sim time.
"""
import argparse
import json
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.experimental.events_executor import EventsExecutor
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from umis_control.model import gravity_torque, load_model
from umis_msgs_py import topics


def main():
    p = argparse.ArgumentParser()
    p.add_argument('--efforts', type=float, nargs='*', default=None)
    p.add_argument('--gravity-feedback', action='store_true')
    p.add_argument('--stop-after', type=int, default=-1, help='cycles, -1: never')
    p.add_argument('--reset-after', type=int, default=-1, help='cycles after stopping')
    p.add_argument('--until', type=float, required=True, help='plant sim time (s)')
    p.add_argument('--timeout', type=float, default=120.0, help='wall seconds')
    p.add_argument('--output', required=True)
    a = p.parse_args()
    model = load_model()
    n = model.dof
    rclpy.init()
    # in the controller's role, under its name: the boards take effort commands only from the
    # node the graph names (/umis/controller, umis_msgs_py.trust)
    node = rclpy.create_node('controller', namespace='/umis')
    pub = node.create_publisher(JointState, topics.EFFORT_COMMAND, topics.CONTROL_QOS)
    reports, plant, diags, commands = {}, [], [], []
    state = {'cycles': 0, 'stopped_at': None, 'reset_done': False, 'resets': []}
    clients = [node.create_client(Trigger, topics.board_reset_service(i)) for i in range(1, n + 1)]
    cmd = JointState(name=model.joint_names)

    def on_report(axis, msg):
        t = topics.stamp_to_ns(msg.header.stamp)
        reports.setdefault(t, {})[axis] = (msg.position[0], msg.velocity[0])
        if len(reports[t]) < n:
            return
        q = np.array([reports[t][i][0] for i in range(1, n + 1)])
        state['cycles'] += 1
        if a.stop_after >= 0 and state['cycles'] > a.stop_after:
            if state['stopped_at'] is None:
                state['stopped_at'] = t * 1e-9
            if (a.reset_after >= 0 and not state['reset_done']
                    and state['cycles'] > a.stop_after + a.reset_after):
                state['reset_done'] = True
                state['resets'] = [c.call_async(Trigger.Request()) for c in clients]
        silent = state['stopped_at'] is not None and not state['reset_done']
        efforts = gravity_torque(model, q) if a.gravity_feedback else np.array(a.efforts)
        cmd.header.stamp = msg.header.stamp
        # stopped: still answering every cycle (lockstep waits for a live controller), but with
        # invalid commands, which the boards reject: their watchdog trips in sim time
        cmd.effort = [float('nan')] * n if silent else efforts.tolist()
        pub.publish(cmd)
        if not silent:
            commands.append(t * 1e-9)

    for i in range(1, n + 1):
        node.create_subscription(JointState, topics.board_state_topic(i),
                                 lambda m, i=i: on_report(i, m), topics.CONTROL_QOS)
    def on_bus(msg):                     # the boards' combined frame (joint_boards/state)
        for i in range(1, n + 1):
            one = JointState()
            one.header.stamp = msg.header.stamp
            one.position, one.velocity = [msg.position[i - 1]], [msg.velocity[i - 1]]
            on_report(i, one)

    node.create_subscription(JointState, topics.BOARDS_STATE, on_bus, topics.CONTROL_QOS)
    node.create_subscription(
        JointState, topics.PLANT_JOINT_STATES,
        lambda m: plant.append([topics.stamp_to_ns(m.header.stamp) * 1e-9, list(m.position),
                                list(m.velocity), list(m.effort), time.monotonic()]),
        topics.CONTROL_QOS)
    node.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS,
        lambda m: diags.extend([topics.stamp_to_ns(m.header.stamp) * 1e-9, s.name, int.from_bytes(s.level, 'little') if isinstance(s.level, bytes) else int(s.level), s.message,
                                {kv.key: kv.value for kv in s.values}] for s in m.status),
        topics.DIAGNOSTICS_QOS)
    executor = EventsExecutor()
    executor.add_node(node)
    start = time.monotonic()
    while time.monotonic() - start < a.timeout:
        executor.spin_once(timeout_sec=0.02)
        if plant and plant[-1][0] >= a.until - 1e-9:
            break
    end = time.monotonic()
    for _ in range(10):
        executor.spin_once(timeout_sec=0.02)
    resets = [f.result().success if f.done() else None for f in state['resets']]
    with open(a.output, 'w') as f:
        json.dump({'plant': plant, 'diagnostics': diags, 'commands': commands,
                   'stopped_at': state['stopped_at'], 'resets': resets,
                   'wall': end - start}, f)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if plant and plant[-1][0] >= a.until - 1e-9 else 1


if __name__ == '__main__':
    sys.exit(main())
