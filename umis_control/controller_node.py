"""The controller node: the control PC's 400 Hz law on board data (ROS shell of umis_control.control).

    ros2 run umis controller --ros-args -p law:=computed_torque -p gains:=hand_tuned

A cycle starts when every board's report for the same instant has arrived (the EtherCAT
frame: all axes at once), never from the plant's true state. It takes the reference sample
of that instant from the trajectory node's stream (holding when there is none), computes
the law, publishes the command first, then what it measured, its tracking error and the
measured tool pose. Board data older than ``max_data_age`` or a board in fault
(/diagnostics) stops the move and holds; the status topic says why.
In lockstep the trajectory node is a participant of every cycle: it sends, for every
instant, a sample or an empty "no move" message (4 cycles ahead), and a cycle waits until
the stream has covered its instant, for as long as the trajectory node is alive (on the
graph: umis_msgs_py.liveness; it may plan a goal for seconds of wall time meanwhile). So a
move starts at the same cycle whatever the machine's load, and runs are repeatable. A board
whose process has left the graph is *lost*: the cycle runs without it and the move stops
naming it; a trajectory node that has left stops the move it was streaming.
"""
from __future__ import annotations

import json
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from umis_control.control import FRICTION_COMPENSATIONS, GAINS, LAWS, Event, Mode, ReferenceSample, build_law
from umis_control.control.cycle import ControllerCycle
from umis_control.control.supervisor import Tolerances
from umis_control.model import DescriptionError, forward_kinematics, gravity_torque, load_description
from umis_control.model.payload import with_payload
from umis_control.model.robot import RobotModel
from umis_msgs_py import topics
from umis_msgs_py.liveness import CHECK_PERIOD
from umis_msgs_py.params import StartupError, declare
from umis_msgs_py.runner import spin_node



class ControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__('controller', namespace='/umis', **kwargs)
        config = declare(self, 'config', '', 'robot description YAML (empty: the shipped UMIS file)')
        self.law_name = declare(self, 'law', 'computed_torque', f'control law: {", ".join(LAWS)}')
        self.gains_name = declare(self, 'gains', 'hand_tuned', f'PD gains: {", ".join(GAINS)} (config control section)')
        friction = declare(self, 'friction_compensation', 'coulomb',
                           f'friction term F of the law: {", ".join(FRICTION_COMPENSATIONS)}')
        friction_velocity = declare(self, 'friction_velocity', 'desired',
                                    "velocity whose sign F uses: 'desired' or 'measured'")
        mode = declare(self, 'mode', 'lockstep', "'lockstep' (wait for due reference samples) or 'realtime'")
        max_age = declare(self, 'max_data_age', 0.0, 'sim seconds; older board data stops a move (0: from the config)')
        payload = declare(self, 'payload_mass', 0.0, 'kg at the tool point, known to the model (the law)')
        if self.law_name not in LAWS:
            raise StartupError(f'parameter law: expected one of {LAWS}, got {self.law_name!r}')
        if self.gains_name not in GAINS:
            raise StartupError(f'parameter gains: expected one of {GAINS}, got {self.gains_name!r}')
        if mode not in ('lockstep', 'realtime'):
            raise StartupError(f"parameter mode: expected 'lockstep' or 'realtime', got {mode!r}")
        try:
            description = load_description(config or None)
            model = RobotModel.from_description(with_payload(description, payload))
        except (DescriptionError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self.model, self.dof, self.joint_names = model, model.dof, description.joint_names
        self.status_every = int(round(description.control.rate))       # cycles: 1 s
        period = 1.0 / description.control.rate

        def make_law(q_start):
            return build_law(model, self.law_name, self.gains_name, period, friction,
                             friction_velocity, q_start=q_start)
        q0 = np.array(description.pose(description.poses[0][0])) if description.poses \
            else 0.5 * (model.lower_limits + model.upper_limits)
        try:   # validate names now: bad parameters fail at start-up, not at the first cycle
            warm = make_law(q0)
        except (ValueError, KeyError) as exc:
            raise StartupError(str(exc)) from None
        # warm up (compiled kernels load on their first call): the first real cycle is on time,
        # which real-time mode's 10 ms watchdog needs
        zero = np.zeros(self.dof)
        warm.torque(q0, zero, q0, zero, zero)
        forward_kinematics(model, q0)
        gravity_torque(model, q0)
        self.core = ControllerCycle(
            model, make_law, period=period, max_data_age=max_age or description.control.max_data_age,
            lockstep=mode == 'lockstep', tolerances=Tolerances.from_settings(description.control),
            encoder_resolution=[2 * np.pi / j.drive.encoder_counts_per_rev for j in description.joints],
            tool_position=lambda x: forward_kinematics(model, x)[-1][:3, 3],
            gravity=lambda x: gravity_torque(model, x))

        self.cmd = JointState(name=list(self.joint_names))
        self.measured = JointState(name=list(self.joint_names))
        self.error_msg = JointState(name=list(self.joint_names))
        self.tool_msg = PoseStamped()
        self.tool_msg.header.frame_id = topics.BASE_FRAME
        self.pub_cmd = self.create_publisher(JointState, topics.EFFORT_COMMAND, topics.CONTROL_QOS)
        self.pub_measured = self.create_publisher(JointState, topics.CONTROLLER_JOINT_STATES, topics.OBSERVED_QOS)
        self.pub_error = self.create_publisher(JointState, topics.CONTROLLER_TRACKING_ERROR, topics.OBSERVED_QOS)
        self.pub_tool = self.create_publisher(PoseStamped, topics.CONTROLLER_TOOL_POSE, topics.OBSERVED_QOS)
        self.pub_status = self.create_publisher(DiagnosticArray, topics.CONTROLLER_STATUS, topics.STATUS_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
        self.board_names = {f'umis/joint_board_{a}': a for a in range(1, self.dof + 1)}
        for axis in range(1, self.dof + 1):
            self.create_subscription(JointState, topics.board_state_topic(axis),
                                     lambda m, a=axis: self.on_report(a, m), topics.CONTROL_QOS)
        self.create_subscription(JointState, topics.BOARDS_STATE, self.on_bus_report, topics.CONTROL_QOS)
        self.create_subscription(JointTrajectory, topics.REFERENCE, self.on_reference, topics.REFERENCE_QOS)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.on_diagnostics, topics.DIAGNOSTICS_QOS)
        self.create_timer(CHECK_PERIOD, self.check_liveness)
        self.get_logger().info(f'{self.law_name} ({self.gains_name} gains, friction '
                               f'compensation {friction}) at {description.control.rate:g} Hz')

    # --- inputs: messages to core calls ------------------------------------------------
    def on_report(self, axis: int, msg: JointState):
        if len(msg.position) != 1 or len(msg.velocity) != 1:
            self.get_logger().warn(f'joint_board_{axis}/state: expected one position and one '
                                   f'velocity, got {len(msg.position)}, {len(msg.velocity)}; ignored',
                                   throttle_duration_sec=1.0)
            return
        t = topics.stamp_to_ns(msg.header.stamp)
        if self._answered(t):
            return
        self.publish(self.core.take_reports(t, [(axis, msg.position[0], msg.velocity[0])]))

    def on_bus_report(self, msg: JointState):
        """All boards' reports in one frame (joint_boards/state), in the description's order."""
        if list(msg.name) != self.joint_names or len(msg.position) != self.dof or len(msg.velocity) != self.dof:
            self.get_logger().warn(f'joint_boards/state: expected positions and velocities of '
                                   f'{self.joint_names}; got {list(msg.name)}; ignored',
                                   throttle_duration_sec=1.0)
            return
        t = topics.stamp_to_ns(msg.header.stamp)
        if self._answered(t):
            return
        self.publish(self.core.take_reports(t, [(axis, q, qd) for axis, (q, qd)
                                                in enumerate(zip(msg.position, msg.velocity), start=1)]))

    def _answered(self, t: int) -> bool:
        """A report of an answered instant. The last one again (the plant resent its frame:
        a message was lost): the same command again; the boards take one per instant."""
        if t == self.core.last_cycle_ns:
            self.pub_cmd.publish(self.cmd)
        return t <= self.core.last_cycle_ns

    def on_reference(self, msg: JointTrajectory):
        t = topics.stamp_to_ns(msg.header.stamp)
        if not msg.points:                     # "no move at t": the stream covers t
            self.publish(self.core.take_reference(t, None))
            return
        if len(msg.points) != 2 or list(msg.joint_names) != self.joint_names:
            self.get_logger().warn('reference: expected 2 points (sample, end) for joints '
                                   f'{self.joint_names}; ignored', throttle_duration_sec=1.0)
            return
        p, end = msg.points
        if not (len(p.positions) == len(p.velocities) == len(p.accelerations) == self.dof):
            self.get_logger().warn('reference: positions, velocities, accelerations must have '
                                   f'{self.dof} values each; ignored', throttle_duration_sec=1.0)
            return
        start = t - int(round(topics.duration_to_s(p.time_from_start) * 1e9))
        end_ns = start + int(round(topics.duration_to_s(end.time_from_start) * 1e9))
        sample = ReferenceSample(t * 1e-9, np.array(p.positions), np.array(p.velocities),
                                 np.array(p.accelerations), end_ns * 1e-9, str(start))
        if not all(np.isfinite(x).all() for x in (sample.q, sample.qd, sample.qdd)):
            self.get_logger().warn('reference: non-finite values; ignored', throttle_duration_sec=1.0)
            return
        self.publish(self.core.take_reference(t, sample))

    def on_diagnostics(self, msg: DiagnosticArray):
        for st in msg.status:
            axis = self.board_names.get(st.name)
            if axis is not None:
                self.core.set_board_fault(axis, (st.message or 'fault')
                                          if topics.level_of(st) >= topics.LEVEL_ERROR else None)

    def check_liveness(self):
        """Is a waited-for peer still on the graph? (the middleware's answer, not a timeout)"""
        bus = self.count_publishers(topics.BOARDS_STATE) > 0
        per_axis = {a: self.count_publishers(topics.board_state_topic(a)) > 0 for a in range(1, self.dof + 1)}
        self.publish(self.core.check_liveness(self.count_publishers(topics.REFERENCE) > 0,
                                              lambda a: bus or per_axis[a], bus or any(per_axis.values())))

    # --- outputs: core results to messages ------------------------------------------------
    def publish(self, outputs):
        for level, text in self.core.notes:
            (self.get_logger().error if level == 'error' else self.get_logger().warn)(
                text, throttle_duration_sec=1.0 if 'implausible' in text else 0.0)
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
            topics.set_pose(self.tool_msg.pose, forward_kinematics(self.model, out.q)[-1])
            self.pub_tool.publish(self.tool_msg)
        if result.event or self.core.cycles % self.status_every == 1:
            self.report(result, out.t_ns)

    def report(self, result, t: int):
        kind = result.event_kind
        level = (DiagnosticStatus.ERROR if result.mode is Mode.STOPPED else
                 DiagnosticStatus.WARN if kind in (Event.ABORTED, Event.DRIFTING) else
                 DiagnosticStatus.OK)
        message = result.event or str(result.mode)
        if kind is Event.STOPPED:
            self.get_logger().error(f'move stopped, holding: {result.event_reason}')
        elif kind in (Event.ABORTED, Event.DRIFTING):
            self.get_logger().warn(f'{result.event} (move {result.move_id})')
        elif kind is not None:
            self.get_logger().info(f'{result.event} (move {result.move_id})')
        sup = self.core.supervisor
        arr = DiagnosticArray()
        topics.set_stamp(arr.header.stamp, t)
        st = DiagnosticStatus(level=level, name='umis/controller', hardware_id='control_pc',
                              message=message)
        st.values = [KeyValue(key='mode', value=str(result.mode)),
                     KeyValue(key='event', value=result.event),
                     KeyValue(key='event_kind', value=str(kind) if kind is not None else ''),
                     KeyValue(key='event_reason', value=result.event_reason),
                     KeyValue(key='move_id', value=result.move_id),
                     KeyValue(key='law', value=self.law_name),
                     KeyValue(key='gains', value=self.gains_name),
                     KeyValue(key='reason', value=sup.stop_reason),
                     KeyValue(key='implausible_samples', value=json.dumps(
                         self.core.encoder_check.rejected.tolist())),
                     KeyValue(key='hold_position', value=json.dumps(
                         [float(x) for x in sup.hold_position]))]
        arr.status = [st]
        self.pub_status.publish(arr)
        self.pub_diag.publish(arr)


def _log_compute_times(node: ControllerNode):
    if node.core.compute_times:
        ct = np.array(node.core.compute_times) * 1e6
        node.get_logger().info(f'{node.core.cycles} cycles; control law {np.median(ct):.1f} us '
                               f'median, {np.percentile(ct, 99):.1f} us p99')


def main(args=None):
    return spin_node(ControllerNode, 'controller', _log_compute_times, args)


if __name__ == '__main__':
    sys.exit(main())
