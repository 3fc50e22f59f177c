"""Joint-board nodes, the ROS shell of umis_sim.board_cycle: one rclpy node per axis.

    ros2 run umis joint_board --ros-args -p axis:=3     # one board, alone
    ros2 run umis joint_boards                          # all six in one process

Per cycle: encoder samples in, the measured position and velocity out; the controller's
command in, the torques of the next servo periods out (the handshake: the core's).
"""
from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from umis_control.model import DescriptionError, load_description
from umis_msgs_py import topics
from umis_msgs_py.liveness import CHECK_PERIOD
from umis_msgs_py.params import StartupError, declare_schema
from umis_msgs_py.runner import log, spin_nodes
from umis_msgs_py.trust import PublisherCheck, expected_publishers, node_name
from umis_sim.board import BoardState
from umis_sim.board_cycle import BOARD_PARAMETERS, build_board_cycle

_LEVEL = {BoardState.DISABLED: DiagnosticStatus.OK, BoardState.ENABLED: DiagnosticStatus.OK,
          BoardState.FAULT: DiagnosticStatus.ERROR}


class JointBoardNode(Node):
    """One board; with ``bus`` (umis_sim.board_bus_node.BoardBus) its frame, command, report
    and drive go through the bus's combined topics, its services and diagnostics stay its own."""

    def __init__(self, axis=None, overrides=None, bus=None, **kwargs):
        name = f'joint_board_{axis}' if axis else 'joint_board'
        super().__init__(name, namespace='/umis', parameter_overrides=overrides or [], **kwargs)
        p = declare_schema(self, BOARD_PARAMETERS, axis=axis or 0)
        try:
            description = load_description(p.config or None)
            self.core = build_board_cycle(p, description)
        except (DescriptionError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self.board, self.link = self.core.board, self.core.link
        self.axis, self.dof = p.axis, description.dof
        self.joint_name = joint = self.board.config.joint_name
        self.state_msg = JointState(name=[joint])
        self.drive_msg = Float64MultiArray()
        self.drive_msg.layout.dim = [MultiArrayDimension(label=f'{joint}: brake, efforts',
                                                         size=p.periods_per_cycle + 1,
                                                         stride=p.periods_per_cycle + 1)]
        self.bus = bus
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
        # the same status on a topic of the board's own: the controller takes faults only there
        self.pub_status = self.create_publisher(DiagnosticArray, topics.board_status_topic(p.axis),
                                                topics.STATUS_QOS)
        self.trust = {t: PublisherCheck(t, expected_publishers(t, self.dof), what)
                      for t, what in ((topics.EFFORT_COMMAND, 'effort commands'),
                                      (topics.PLANT_FRAME, 'encoder frames'))}
        if bus is None:
            self.pub_state = self.create_publisher(JointState, topics.board_state_topic(p.axis), topics.CONTROL_QOS)
            self.pub_drive = self.create_publisher(Float64MultiArray, topics.board_drive_topic(p.axis), topics.CONTROL_QOS)
            self.subs = {t: self.create_subscription(JointState, t, cb, topics.CONTROL_QOS)
                         for t, cb in ((topics.PLANT_FRAME, self.on_frame),
                                       (topics.EFFORT_COMMAND, self.on_command))}
        for service, answer in ((topics.board_reset_service(p.axis), self.on_reset),
                                (topics.board_fault_service(p.axis), self.on_inject_fault)):
            self.create_service(Trigger, service, answer, qos_profile=topics.SERVICE_QOS)
        self.create_timer(CHECK_PERIOD, self.check_controller)
        self.publish_diagnostics('started')

    # --- plant side: frames to core calls ----------------------------------------------
    def on_frame(self, msg: JointState, publishers: int = 0):
        """A plant frame; ``publishers``: the frame topic's matched publishers (the bus counts
        once for every board; 0: count here)."""
        self.check_trust(topics.PLANT_FRAME, publishers or self.subs[topics.PLANT_FRAME].get_publisher_count())
        try:
            cycle = int(msg.header.frame_id)
        except ValueError:
            return self.core.refuse_frame(f'frame_id {msg.header.frame_id[:40]!r} is not a cycle index') \
                or self._log_rejections()
        i, n = self.axis - 1, self.dof
        report, drive, again = self.core.frame(cycle, topics.stamp_to_ns(msg.header.stamp) * 1e-9,
                                               msg.position[i::n], msg.velocity[i::n])
        if report is None:
            self._log_rejections()
            if drive is not None:        # frames untrusted: the hold drive, no measurement
                self._send_drive(drive)
            return
        if not again:
            self.state_msg.header.stamp = msg.header.stamp
            self.state_msg.position = [report.position]
            self.state_msg.velocity = [report.velocity]
            self.state_msg.effort = [report.effort]
        self._send_report()
        if drive is not None:
            self._send_drive(drive, fresh=not again)

    def _send_report(self):
        if self.bus is not None:
            m = self.state_msg
            self.bus.report(self.axis, m.position[0], m.velocity[0], m.effort[0])
        else:
            self.pub_state.publish(self.state_msg)

    def _send_drive(self, drive, fresh: bool = True):
        self.drive_msg.layout.data_offset = drive.cycle
        self.drive_msg.data = drive.as_data()
        if self.bus is not None:
            self.bus.drive(self.axis, drive.cycle, self.drive_msg.data)
        else:
            self.pub_drive.publish(self.drive_msg)
        message = self.core.status_after(drive) if fresh else None
        if message is not None:
            if self.board.state is BoardState.FAULT and message == self.board.fault_reason:
                self.get_logger().error(f'{self.joint_name}: {message}')
            self.publish_diagnostics(message)

    def check_controller(self):
        """Liveness, not a timeout: a waiting cycle waits while the controller is on the graph;
        the inputs' publishers are listed again (a rogue that replaced one between messages)."""
        count = self.count_publishers(topics.EFFORT_COMMAND)
        present = count > 0
        if not present and self.core.controller_present:
            self.get_logger().error(f'{self.joint_name}: the controller left the graph '
                                    '(process ended): no more commands; the watchdog stops the drive')
        drive = self.core.controller_presence(present)
        if drive is not None:
            self._send_drive(drive)      # nobody will answer: the watchdog decides, in sim time
        if self.bus is None:
            for topic, sub in self.subs.items():
                self.check_trust(topic, sub.get_publisher_count(), force=True)

    # --- controller side: commands to core calls ----------------------------------------
    def on_command(self, msg: JointState, publishers: int = 0):
        """A command; ``publishers``: the command topic's matched publishers (the bus counts
        once for every board; 0: count here). A publisher the graph does not name, or a second one:
        every command refused, the board holds (BoardCycle.distrust_commands)."""
        self.check_trust(topics.EFFORT_COMMAND,
                         publishers or self.subs[topics.EFFORT_COMMAND].get_publisher_count())
        drive = self.core.command_for(topics.stamp_to_ns(msg.header.stamp) * 1e-9, msg.name, msg.effort)
        self._log_rejections()
        if drive is not None:
            self._send_drive(drive)

    def check_trust(self, topic: str, count: int, force: bool = False, listing=None):
        """The topic's publishers against the graph's (umis_msgs_py.trust): the full list only
        when the count changed (or ``force``; ``listing``: the bus's, made once for all boards);
        a change is logged and reported."""
        check = self.trust[topic]
        note = check.update(count, listing or (lambda: [node_name(i.node_namespace, i.node_name)
                                                        for i in self.get_publishers_info_by_topic(topic)]), force)
        if note is None:
            return
        commands = topic == topics.EFFORT_COMMAND
        drive = None
        if check.refused:
            self.get_logger().error(f'{self.joint_name}: {note}')
            if commands:
                drive = self.core.distrust_commands(check.refused)
            else:
                self.core.distrust_frames(check.refused)
        else:
            self.get_logger().warn(f'{self.joint_name}: {note}; holding until reset')
            self.core.trust_again(commands)
            note = f'{self.board.fault_reason} [{note}: reset to drive again]'
        self.publish_diagnostics(self.board.fault_reason if check.refused else note)
        if drive is not None:
            self._send_drive(drive)

    def _log_rejections(self):
        """What the core refused and why: logged (once a second at most), counted in the
        diagnostics (rejected_commands, rejected_frames)."""
        for reason in self.core.rejections:
            self.get_logger().warn(f'rejected: {reason}', throttle_duration_sec=1.0)
        self.core.rejections.clear()

    def on_reset(self, request, response):
        response.success, response.message = self.core.reset()
        return self.publish_diagnostics('reset') or response if response.success else response

    def on_inject_fault(self, request, response):
        """Fault injection for tests and drills: the board faults as a real drive would."""
        response.success, response.message = True, self.core.inject_fault()
        self.get_logger().error(response.message)
        return self.publish_diagnostics(response.message) or response

    def publish_diagnostics(self, message: str):
        arr = DiagnosticArray()
        topics.set_stamp(arr.header.stamp, int(round(self.core.cycle_time * 1e9)))
        level = (DiagnosticStatus.ERROR if self.core.untrusted or self.core.frames_untrusted
                 else _LEVEL[self.board.state])
        st = DiagnosticStatus(level=level, name=f'umis/joint_board_{self.axis}',
                              hardware_id=self.joint_name, message=message)
        st.values = [KeyValue(key=k, value=v) for k, v in self.core.diagnostic_values()]
        arr.status = [st]
        self.pub_diag.publish(arr)
        self.pub_status.publish(arr)


def main(args=None):
    """One board; its axis from the `axis` parameter."""
    from umis_sim.boards_process import one_board
    return spin_nodes(one_board, 'joint_board', args=args)


def main_all(args=None):
    """All boards of the description in one process, one executor (each its own node)."""
    from umis_sim.boards_process import all_boards
    return spin_nodes(all_boards, 'joint_boards', args=args)


if __name__ == '__main__':
    sys.exit(main_all() if '--all' in sys.argv else main())
