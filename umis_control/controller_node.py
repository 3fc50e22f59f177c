"""The controller node: the control PC's 400 Hz law on board data (ROS shell of
umis_control.control.cycle).

    ros2 run umis controller --ros-args -p law:=computed_torque -p gains:=hand_tuned

A cycle starts when every board's report of one instant has arrived (the EtherCAT frame),
never from the plant's true state; it takes the reference sample of that instant from the
trajectory node's stream, computes the law, publishes the command first, then what it
measured, its tracking error and the measured tool pose. The waiting, the staleness, lost
peers and catch-up in order are the core's (``ControllerCycle``); this node translates.
"""
from __future__ import annotations

import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from umis_control.control import ReferenceSample
from umis_control.control.controller_setup import CONTROLLER_PARAMETERS, build_controller, status_report
from umis_control.model import DescriptionError, load_description
from umis_msgs_py import topics
from umis_msgs_py.liveness import CHECK_PERIOD
from umis_msgs_py.params import StartupError, declare_schema
from umis_msgs_py.runner import log, spin_node
from umis_msgs_py.trust import PublisherCheck, expected_publishers, node_name

_LEVEL = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN, 'error': DiagnosticStatus.ERROR}
# refused reference messages whose move is remembered (a stream lead of 1 s at 400 Hz, twice)
MAX_REFUSED_SAMPLES = 800


class ControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__('controller', namespace='/umis', **kwargs)
        p = declare_schema(self, CONTROLLER_PARAMETERS)
        self.law_name, self.gains_name = p.law, p.gains
        try:
            description = load_description(p.config or None)
            controller = build_controller(p, description)
        except (DescriptionError, ValueError, KeyError) as exc:
            raise StartupError(str(exc)) from None
        self.core, self.model = controller.cycle, controller.model
        self.tool_point = self.core.tool_position          # tool_pose of the model, compiled
        self.status_every = controller.status_every
        self.dof, self.joint_names = self.model.dof, description.joint_names
        names = list(self.joint_names)
        self.cmd, self.measured, self.error_msg = (JointState(name=names) for _ in range(3))
        self.tool_msg = PoseStamped()
        self.tool_msg.header.frame_id = topics.BASE_FRAME
        self.pub_cmd = self.create_publisher(JointState, topics.EFFORT_COMMAND, topics.CONTROL_QOS)
        self.pub_measured = self.create_publisher(JointState, topics.CONTROLLER_JOINT_STATES, topics.OBSERVED_QOS)
        self.pub_error = self.create_publisher(JointState, topics.CONTROLLER_TRACKING_ERROR, topics.OBSERVED_QOS)
        self.pub_tool = self.create_publisher(PoseStamped, topics.CONTROLLER_TOOL_POSE, topics.OBSERVED_QOS)
        self.pub_status = self.create_publisher(DiagnosticArray, topics.CONTROLLER_STATUS, topics.STATUS_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
        # each input's publishers against the graph's (umis_msgs_py.trust); board faults come
        # from each board's own status topic, never from /diagnostics (anyone may publish there)
        checked = [(topics.BOARDS_STATE, 'board reports'), (topics.REFERENCE, 'reference samples')]
        self.subs = {}
        for axis in range(1, self.dof + 1):
            checked += [(topics.board_state_topic(axis), 'board reports'),
                        (topics.board_status_topic(axis), 'board statuses')]
            self.subs[topics.board_state_topic(axis)] = self.create_subscription(
                JointState, topics.board_state_topic(axis), lambda m, a=axis: self.on_report(a, m),
                topics.CONTROL_QOS)
            self.subs[topics.board_status_topic(axis)] = self.create_subscription(
                DiagnosticArray, topics.board_status_topic(axis),
                lambda m, a=axis: self.on_board_status(a, m), topics.STATUS_QOS)
        self.trust = {t: PublisherCheck(t, expected_publishers(t, self.dof), what) for t, what in checked}
        self.board_faults = {}          # axis -> the board's own fault (its status topic)
        self.trust_faults = {}          # axis -> why its data is refused (untrusted publishers)
        self.reference_dropped_ns = -1  # the newest instant of a refused reference message
        self.reference_stop_noted = False
        self.refused_move_ids = {}      # stamp ns -> the move a refused reference message is of
        self.reference_refused_move = ''    # the last announced move aborted for refused samples
        self.subs[topics.BOARDS_STATE] = self.create_subscription(
            JointState, topics.BOARDS_STATE, self.on_bus_report, topics.CONTROL_QOS)
        self.subs[topics.REFERENCE] = self.create_subscription(
            JointTrajectory, topics.REFERENCE, self.on_reference, topics.REFERENCE_QOS)
        # the goal id of each move, from the trajectory node's acceptance (its start instant)
        self.create_subscription(DiagnosticArray, topics.TRAJECTORY_STATUS, self.on_trajectory_status,
                                 topics.STATUS_QOS)
        self.create_timer(CHECK_PERIOD, self.check_liveness)
        self.get_logger().info(controller.summary)

    def _warn(self, text: str):
        self.get_logger().warn(f'{text}; ignored', throttle_duration_sec=1.0)

    # --- inputs: messages to core calls ------------------------------------------------
    def on_report(self, axis: int, msg: JointState):
        if self._refused(topics.board_state_topic(axis)):
            # the bus carries the reports (this topic is not in use): dropping is enough
            return None if self.count_publishers(topics.BOARDS_STATE) > 0 else self._hold(msg)
        if len(msg.position) != 1 or len(msg.velocity) != 1:
            return self._warn(f'joint_board_{axis}/state: expected one position and one velocity, '
                              f'got {len(msg.position)}, {len(msg.velocity)}')
        t = topics.stamp_to_ns(msg.header.stamp)
        if not self._answered(t):
            self._cover_refused_reference(t)
            self.publish(self.core.take_reports(t, [(axis, msg.position[0], msg.velocity[0])]))

    def on_bus_report(self, msg: JointState):
        """All boards' reports in one frame (joint_boards/state), in the description's order."""
        if self._refused(topics.BOARDS_STATE):
            return self._hold(msg)
        if list(msg.name) != self.joint_names or len(msg.position) != self.dof or len(msg.velocity) != self.dof:
            return self._warn(f'joint_boards/state: expected positions and velocities of '
                              f'{self.joint_names}; got {list(msg.name)}')
        t = topics.stamp_to_ns(msg.header.stamp)
        if not self._answered(t):
            self._cover_refused_reference(t)
            self.publish(self.core.take_reports(t, [(axis, q, qd) for axis, (q, qd)
                                                    in enumerate(zip(msg.position, msg.velocity), start=1)]))

    def _answered(self, t: int) -> bool:
        """A report of an answered instant. The last one again (the plant resent its frame:
        a message was lost): the same command again; the boards take one per instant."""
        if t == self.core.last_cycle_ns:
            self.pub_cmd.publish(self.cmd)
        return t <= self.core.last_cycle_ns

    # --- trust: each input topic's publishers (umis_msgs_py.trust) ------------------------
    def _refused(self, topic: str, force: bool = False) -> str:
        """Why ``topic``'s data is refused now ('' if trusted): its publisher count per message,
        the full list when the count changed; a change is logged and marks the board data bad
        (a move stops, the arm holds where it was measured)."""
        check = self.trust[topic]
        note = check.update(self.subs[topic].get_publisher_count(), lambda: [
            node_name(i.node_namespace, i.node_name) for i in self.get_publishers_info_by_topic(topic)], force)
        if note is not None:
            log(self.get_logger(), 'error' if check.refused else 'warn', note)
            arr = DiagnosticArray()        # at once, on /diagnostics: the rogue and the topic named
            topics.set_stamp(arr.header.stamp, max(self.core.last_cycle_ns, 0))
            arr.status = [DiagnosticStatus(level=DiagnosticStatus.ERROR if check.refused else DiagnosticStatus.WARN,
                                           name='umis/controller', hardware_id='control_pc', message=note,
                                           values=[KeyValue(key='untrusted', value=check.refused)])]
            self.pub_diag.publish(arr)
            if check.refused and topic == topics.REFERENCE:
                self.reference_stop_noted = False       # the first refused instant stops a move
            reports = [t for t in self.trust if t != topics.REFERENCE and self.trust[t].refused]
            self.trust_faults = {a: self.trust[reports[0]].refused for a in range(1, self.dof + 1)} \
                if reports else {}
            for axis in range(1, self.dof + 1):
                self._set_fault(axis)
        return check.refused

    def _set_fault(self, axis: int):
        self.core.set_board_fault(axis, self.trust_faults.get(axis) or self.board_faults.get(axis))

    def _hold(self, msg: JointState):
        """Reports refused: each report is answered with the last command (the torque that held
        the arm), so the boards go on driving it and lockstep time goes on. A forged stamp
        ahead of the boards' report is refused by them; the real report is answered again."""
        t = topics.stamp_to_ns(msg.header.stamp)
        if t > self.core.last_cycle_ns and self.cmd.effort:
            topics.set_stamp(self.cmd.header.stamp, t)
            self.pub_cmd.publish(self.cmd)

    def _cover_refused_reference(self, t: int):
        """Instant ``t`` whose reference message was refused (untrusted stream) is covered
        without a sample: the first such instant aborts a move there (the arm holds where it
        was measured), the next ones are "no move"; once the stream is trusted again, the
        instants whose messages were dropped are covered the same way (no wait for them)."""
        ref = self.trust[topics.REFERENCE]
        core = self.core
        move_id = self.refused_move_ids.pop(t, '')
        if self.refused_move_ids and min(self.refused_move_ids) < t:
            self.refused_move_ids = {k: v for k, v in self.refused_move_ids.items() if k > t}
        if not (ref.refused or t <= self.reference_dropped_ns) or t in core.references \
                or t in core.refused_references or t in core.idle_instants:
            return
        # a move the trajectory node announced (its accepted status) whose samples are refused
        # is aborted, named, once: its goal ends "aborted" with the reason, never left waiting
        # for an end (CI: a restarted trajectory node, its predecessor's publisher still
        # listed, streamed a whole move the controller refused as "no move")
        announced = move_id if move_id in core.goal_ids and move_id != self.reference_refused_move else ''
        if not self.reference_stop_noted or announced:
            self.reference_stop_noted = True
            self.reference_refused_move = announced or self.reference_refused_move
            self.publish(core.refuse_reference(t, ref.refused or 'reference stream refused', announced))
        else:
            self.publish(core.take_reference(t, None))

    def on_reference(self, msg: JointTrajectory):
        t = topics.stamp_to_ns(msg.header.stamp)
        if self._refused(topics.REFERENCE):
            if t <= self.core.last_cycle_ns + 1_000_000_000:    # a stamp within the stream's lead
                self.reference_dropped_ns = max(self.reference_dropped_ns, t)
                if msg.points and len(self.refused_move_ids) < MAX_REFUSED_SAMPLES:
                    self.refused_move_ids[t] = str(t - int(round(
                        topics.duration_to_s(msg.points[0].time_from_start) * 1e9)))
            return
        if not msg.points:                     # "no move at t": the stream covers t
            return self.publish(self.core.take_reference(t, None))
        try:
            sample = self._sample(t, msg)
        except ValueError as exc:              # covered, refused: a move there is aborted
            return self.publish(self.core.refuse_reference(t, f'reference at t = {t * 1e-9:.4f} s: {exc}'))
        self.publish(self.core.take_reference(t, sample))

    def _sample(self, t: int, msg: JointTrajectory) -> ReferenceSample:
        if len(msg.points) != 2 or list(msg.joint_names) != self.joint_names:
            raise ValueError(f'expected 2 points (sample, end) for joints {self.joint_names}')
        p, end = msg.points
        if not (len(p.positions) == len(p.velocities) == len(p.accelerations) == self.dof):
            raise ValueError(f'positions, velocities, accelerations must have {self.dof} values each')
        start = t - int(round(topics.duration_to_s(p.time_from_start) * 1e9))
        end_ns = start + int(round(topics.duration_to_s(end.time_from_start) * 1e9))
        return ReferenceSample(t * 1e-9, np.array(p.positions), np.array(p.velocities),
                               np.array(p.accelerations), end_ns * 1e-9, str(start))

    def on_board_status(self, axis: int, msg: DiagnosticArray):
        """A board's own status (its topic, its publisher checked): its fault or its clearance."""
        if self._refused(topics.board_status_topic(axis)):
            return
        for st in msg.status:
            if st.name == f'umis/joint_board_{axis}':
                self.board_faults[axis] = ((st.message or 'fault')
                                           if topics.level_of(st) >= topics.LEVEL_ERROR else None)
                self._set_fault(axis)

    def on_trajectory_status(self, msg: DiagnosticArray):
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if values.get('state') == 'accepted' and values.get('start_ns') and values.get('goal_id'):
                self.core.note_goal(values['start_ns'], values['goal_id'])

    def check_liveness(self):
        """Is a waited-for peer still on the graph? (the middleware's answer, not a timeout)"""
        for topic in self.trust:          # a rogue that replaced a publisher between messages
            self._refused(topic, force=True)
        bus = self.count_publishers(topics.BOARDS_STATE) > 0
        per_axis = {a: self.count_publishers(topics.board_state_topic(a)) > 0 for a in range(1, self.dof + 1)}
        self.publish(self.core.check_liveness(self.count_publishers(topics.REFERENCE) > 0,
                                              lambda a: bus or per_axis[a], bus or any(per_axis.values())))

    # --- outputs: core results to messages ------------------------------------------------
    def publish(self, outputs):
        for level, text in self.core.notes:
            log(self.get_logger(), level, text, throttled='implausible' in text)
        self.core.notes.clear()
        for out in outputs:
            self._publish_cycle(out)

    def _publish_cycle(self, out):
        result = out.result
        stamp = self.cmd.header.stamp
        topics.set_stamp(stamp, out.t_ns)
        if out.commanded:
            self.cmd.effort = result.effort.tolist()
            self.pub_cmd.publish(self.cmd)
            self.measured.header.stamp = stamp
            self.measured.position = out.q.tolist()
            self.measured.velocity = out.qd.tolist()
            self.measured.effort = self.cmd.effort
            self.pub_measured.publish(self.measured)
            self.error_msg.header.stamp = stamp
            self.error_msg.position = result.error.tolist()
            self.error_msg.velocity = result.error_rate.tolist()
            self.pub_error.publish(self.error_msg)
            self.tool_msg.header.stamp = stamp
            topics.set_pose(self.tool_msg.pose, self.tool_point.pose(out.q))
            self.pub_tool.publish(self.tool_msg)
        if result.event or self.core.cycles % self.status_every == 1:
            self.report(result, out.t_ns)

    def report(self, result, t: int):
        level, message, values, note = status_report(self.core, result, self.law_name, self.gains_name)
        if note is not None:
            log(self.get_logger(), *note)
        arr = DiagnosticArray()
        topics.set_stamp(arr.header.stamp, t)
        st = DiagnosticStatus(level=_LEVEL[level], name='umis/controller', hardware_id='control_pc',
                              message=message)
        st.values = [KeyValue(key=k, value=v) for k, v in values]
        arr.status = [st]
        self.pub_status.publish(arr)
        self.pub_diag.publish(arr)


def _log_compute_times(node: ControllerNode):
    if node.core.compute_times:
        ct = np.array(node.core.compute_times) * 1e6
        cpu = np.array(node.core.compute_cpu_times) * 1e6    # without the time preempted
        node.get_logger().info(f'{node.core.cycles} cycles; control law {np.median(ct):.1f} us '
                               f'median, {np.percentile(ct, 99):.1f} us p99 (thread CPU '
                               f'{np.median(cpu):.1f} us median, {np.percentile(cpu, 99):.1f} us p99)')


def main(args=None):
    return spin_node(ControllerNode, 'controller', _log_compute_times, args)


if __name__ == '__main__':
    sys.exit(main())
