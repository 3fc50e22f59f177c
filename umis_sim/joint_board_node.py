"""Joint-board nodes (ROS shell of umis_sim.board): one rclpy node per axis.

    ros2 run umis joint_board --ros-args -p axis:=3     # one board, alone
    ros2 run umis joint_boards                          # all six in one process

Per controller cycle: take this axis's encoder samples from the plant's frame, report the
measured position and estimated velocity, latch the controller's torque command, send the
plant the torques of the next servo periods. In lockstep, when a controller publishes
commands, the board waits for the command answering
its report, as an EtherCAT slave's output waits for the master's frame, for as long as the
controller is alive (on the graph: umis_msgs_py.liveness); a controller that has left the
graph sends nothing more, and the watchdog brakes the joint in sim time.
"""
from __future__ import annotations

import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import Trigger

from umis_control.model import DescriptionError, load_description
from umis_msgs_py import topics
from umis_msgs_py.liveness import CHECK_PERIOD, freeze_startup_objects, use_liveness_profile
from umis_msgs_py.params import StartupError, declare
from umis_sim.board import BoardConfig, BoardState, JointBoard
from umis_sim.board_cycle import BoardCycle
from umis_sim.injection import FaultyLink, LinkFaults

_LEVEL = {BoardState.DISABLED: DiagnosticStatus.OK, BoardState.ENABLED: DiagnosticStatus.OK,
          BoardState.FAULT: DiagnosticStatus.ERROR}


class JointBoardNode(Node):
    """One board. With ``bus`` (a :class:`BoardBus`), its frame, command, report and drive go
    through the bus's combined topics; its services and diagnostics stay its own."""

    def __init__(self, axis=None, overrides=None, bus=None, **kwargs):
        name = f'joint_board_{axis}' if axis else 'joint_board'
        super().__init__(name, namespace='/umis', parameter_overrides=overrides or [], **kwargs)
        axis = declare(self, 'axis', axis or 0, 'axis number, 1..dof')
        config = declare(self, 'config', '', 'robot description YAML (empty: the shipped UMIS file)')
        self.mode = declare(self, 'mode', 'lockstep', "'lockstep' or 'realtime'")
        watchdog = declare(self, 'watchdog_timeout', 0.010, 'sim seconds without a valid command before the board stops driving')
        phase = declare(self, 'phase_offset', 0, 'servo periods this board lags the bus (0: synchronised)')
        ideal = declare(self, 'ideal_sensing', False, 'report the true position and velocity')
        reject = declare(self, 'reject_factor', 2.0, 'a command beyond reject_factor x the reducer peak torque is invalid')
        periods = declare(self, 'periods_per_cycle', 5, 'servo periods per controller cycle')
        self.command_latency = declare(
            self, 'command_latency_cycles', 1,
            'lockstep: the drive of cycle k uses the command answering the report of cycle '
            'k - latency (1: as an EtherCAT frame, the controller overlaps the plant; 0: none)')
        self.wait_for_controller = declare(
            self, 'wait_for_controller', False,
            'lockstep: wait for the command of every cycle even before a controller is discovered '
            '(a graph with a controller: its first cycles must not run unpowered and braked)')
        drop = declare(self, 'inject_drop_rate', 0.0, 'fault injection: probability that a command is lost on the bus')
        dup = declare(self, 'inject_duplicate_rate', 0.0, 'fault injection: probability that a command arrives twice')
        delay = declare(self, 'inject_delay_cycles', 0, 'fault injection: commands reach the board this many cycles late')
        seed = declare(self, 'inject_seed', 0, 'fault injection: seed of the drops and duplicates')
        glitch_t = declare(self, 'inject_glitch_time', -1.0, 'fault injection: sim s of one encoder glitch (< 0: none)')
        glitch_n = declare(self, 'inject_glitch_counts', 0, 'fault injection: the glitch, in encoder counts')
        inject_from = declare(self, 'inject_from', 0.0, 'fault injection: sim s from which commands are dropped, '
                              'repeated or delayed')
        inject_axes = declare(self, 'inject_axes', [0], 'fault injection: the axes it applies to ([0]: all)')
        if self.mode not in ('lockstep', 'realtime'):
            raise StartupError(f"parameter mode: expected 'lockstep' or 'realtime', got {self.mode!r}")
        if list(inject_axes) != [0] and axis not in inject_axes:
            drop = dup = 0.0
            delay = glitch_n = 0
        try:
            self.link = FaultyLink(LinkFaults(drop, dup, delay, seed, glitch_t, glitch_n, inject_from), axis)
        except ValueError as exc:
            raise StartupError(f'parameter inject_{exc}') from None
        if self.command_latency not in (0, 1):
            raise StartupError(f'parameter command_latency_cycles: expected 0 or 1, got {self.command_latency}')
        try:
            description = load_description(config or None)
        except DescriptionError as exc:
            raise StartupError(str(exc)) from None
        if not 1 <= axis <= description.dof:
            raise StartupError(f'parameter axis: must be 1..{description.dof}, got {axis}')
        joint = description.joints[axis - 1]
        try:
            self.board = JointBoard(BoardConfig(
                joint_name=joint.name, effort_limit=joint.limits.effort,
                reject_above=reject * joint.limits.effort_peak,
                counts_per_rev=joint.drive.encoder_counts_per_rev, has_brake=joint.drive.brake,
                periods_per_cycle=periods, watchdog_timeout=watchdog, phase_offset=phase,
                ideal_sensing=ideal))
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        self.axis, self.dof, self.joint_name = axis, description.dof, joint.name
        self.core = BoardCycle(self.board, axis, lockstep=self.mode == 'lockstep',
                               command_latency=self.command_latency,
                               wait_for_controller=self.wait_for_controller, link=self.link)
        self.status_every = int(round(1.0 / self.core.cycle_period))     # cycles: 1 s
        self.last_state = self.board.state
        self.state_msg = JointState(name=[joint.name])
        self.drive_msg = Float64MultiArray()
        self.drive_msg.layout.dim = [MultiArrayDimension(label=f'{joint.name}: brake, efforts',
                                                         size=periods + 1, stride=periods + 1)]
        self.bus = bus
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
        if bus is None:
            self.pub_state = self.create_publisher(JointState, topics.board_state_topic(axis), topics.CONTROL_QOS)
            self.pub_drive = self.create_publisher(Float64MultiArray, topics.board_drive_topic(axis), topics.CONTROL_QOS)
            self.create_subscription(JointState, topics.PLANT_FRAME, self.on_frame, topics.CONTROL_QOS)
            self.create_subscription(JointState, topics.EFFORT_COMMAND, self.on_command, topics.CONTROL_QOS)
        self.create_service(Trigger, topics.board_reset_service(axis), self.on_reset)
        self.create_service(Trigger, topics.board_fault_service(axis), self.on_inject_fault)
        self.create_timer(CHECK_PERIOD, self.check_controller)
        self.publish_diagnostics('started')

    # --- plant side: frames to core calls ----------------------------------------------
    def on_frame(self, msg: JointState):
        try:
            cycle = int(msg.header.frame_id)
        except ValueError:
            return
        i, n = self.axis - 1, self.dof
        report, drive, again = self.core.frame(cycle, topics.stamp_to_ns(msg.header.stamp) * 1e-9,
                                               msg.position[i::n], msg.velocity[i::n])
        if report is None:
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
        if not fresh:
            return
        if self.board.state is not self.last_state:
            self.last_state = self.board.state
            if self.board.state is BoardState.FAULT:
                self.get_logger().error(f'{self.joint_name}: {self.board.fault_reason}')
            self.publish_diagnostics(self.board.fault_reason or self.board.state.value)
        elif drive.cycle % self.status_every == 0:
            self.publish_diagnostics(self.board.state.value)

    def check_controller(self):
        """Liveness, not a timeout: a waiting cycle waits while the controller is on the graph."""
        present = self.count_publishers(topics.EFFORT_COMMAND) > 0
        if not present and self.core.controller_present:
            self.get_logger().error(f'{self.joint_name}: the controller left the graph '
                                    '(process ended): no more commands; the watchdog stops the drive')
        drive = self.core.controller_presence(present)
        if drive is not None:
            self._send_drive(drive)      # nobody will answer: the watchdog decides, in sim time

    # --- controller side: commands to core calls ----------------------------------------
    def on_command(self, msg: JointState):
        try:
            effort = msg.effort[msg.name.index(self.joint_name)]
        except (ValueError, IndexError):
            effort = None
            reason = (f'{self.joint_name}: command names {list(msg.name)} with '
                      f'{len(msg.effort)} efforts: no effort for this joint')
            self.board.reject(reason)
            self.get_logger().warn(f'rejected: {reason}', throttle_duration_sec=1.0)
        drive = self.core.command(topics.stamp_to_ns(msg.header.stamp) * 1e-9, effort)
        for reason in self.core.rejections:
            self.get_logger().warn(f'rejected: {reason}', throttle_duration_sec=1.0)
        self.core.rejections.clear()
        if drive is not None:
            self._send_drive(drive)

    def on_reset(self, request, response):
        response.success = self.board.reset()
        response.message = (f'{self.joint_name}: fault cleared' if response.success
                            else f'{self.joint_name}: not in fault ({self.board.state.value})')
        if response.success:
            self.last_state = self.board.state
            self.publish_diagnostics('reset')
        return response

    def on_inject_fault(self, request, response):
        """Fault injection for tests and drills: the board faults as a real drive would."""
        self.board.inject_fault(f'{self.joint_name}: injected fault (drive fault drill)')
        self.get_logger().error(self.board.fault_reason)
        self.last_state = self.board.state
        self.publish_diagnostics(self.board.fault_reason)
        response.success, response.message = True, self.board.fault_reason
        return response

    def publish_diagnostics(self, message: str):
        arr = DiagnosticArray()
        topics.set_stamp(arr.header.stamp, int(round(self.core.cycle_time * 1e9)))
        b = self.board
        st = DiagnosticStatus(level=_LEVEL[b.state], name=f'umis/joint_board_{self.axis}',
                              hardware_id=self.joint_name, message=message)
        st.values = [KeyValue(key='state', value=b.state.value),
                     KeyValue(key='fault_reason', value=b.fault_reason),
                     KeyValue(key='rejected_commands', value=str(b.rejected_commands)),
                     KeyValue(key='last_rejection', value=b.last_rejection),
                     KeyValue(key='ignored_repeats', value=str(self.core.ignored_repeats)),
                     KeyValue(key='stale_cycles', value=str(b.stale_cycles)),
                     KeyValue(key='max_command_age_ms', value=f'{b.max_command_age * 1e3:.3f}')]
        if self.link.faults.active:
            st.values += [KeyValue(key='injected_drops', value=str(self.link.dropped)),
                          KeyValue(key='injected_duplicates', value=str(self.link.duplicated)),
                          KeyValue(key='injected_glitches', value=str(self.link.glitches))]
        arr.status = [st]
        self.pub_diag.publish(arr)


class BoardBus(Node):
    """The boards of one process as one EtherCAT segment (node ``/umis/joint_boards``).

    One plant frame in, dispatched to every board; one combined report out
    (:data:`topics.BOARDS_STATE`); one combined drive out (:data:`topics.BOARDS_DRIVE`) once
    every board has answered the cycle; one command in, dispatched to every board. The boards
    compute exactly what they compute alone: only the messages are merged (12 fewer per cycle
    each way for six axes).
    """

    def __init__(self, joint_names, periods: int, **kwargs):
        super().__init__('joint_boards', namespace='/umis', **kwargs)
        self.boards = []
        self.dof = len(joint_names)
        self.periods = periods
        self.state_msg = JointState(name=list(joint_names))
        self.drive_msg = Float64MultiArray()
        self.drive_msg.layout.dim = [
            MultiArrayDimension(label='axes', size=self.dof, stride=self.dof * (periods + 1)),
            MultiArrayDimension(label='brake, efforts', size=periods + 1, stride=periods + 1)]
        self._reports = {}
        self._drives = {}
        self._in_frame = False
        self.pub_state = self.create_publisher(JointState, topics.BOARDS_STATE, topics.CONTROL_QOS)
        self.pub_drive = self.create_publisher(Float64MultiArray, topics.BOARDS_DRIVE, topics.CONTROL_QOS)
        self.create_subscription(JointState, topics.PLANT_FRAME, self.on_frame, topics.CONTROL_QOS)
        self.create_subscription(JointState, topics.EFFORT_COMMAND, self.on_command, topics.CONTROL_QOS)

    def on_frame(self, msg):
        self._reports = {}
        self._in_frame = True
        try:
            for b in self.boards:
                b.on_frame(msg)
        finally:
            self._in_frame = False
        if len(self._reports) == self.dof:
            r = [self._reports[a] for a in range(1, self.dof + 1)]
            self.state_msg.header.stamp = msg.header.stamp
            self.state_msg.position = [x[0] for x in r]
            self.state_msg.velocity = [x[1] for x in r]
            self.state_msg.effort = [x[2] for x in r]
            self.pub_state.publish(self.state_msg)
        self._publish_drive_if_complete()

    def on_command(self, msg):
        for b in self.boards:
            b.on_command(msg)

    def report(self, axis, position, velocity, effort):
        self._reports[axis] = (float(position), float(velocity), float(effort))

    def drive(self, axis, cycle, data):
        self._drives[axis] = (cycle, data)
        if not self._in_frame:
            self._publish_drive_if_complete()

    def _publish_drive_if_complete(self):
        if len(self._drives) < self.dof:
            return
        cycles = {c for c, _ in self._drives.values()}
        if len(cycles) != 1:
            newest = max(cycles)            # a board still answers an older cycle: wait for it
            self._drives = {a: v for a, v in self._drives.items() if v[0] == newest}
            return
        data = []
        for a in range(1, self.dof + 1):
            data.extend(self._drives[a][1])
        self.drive_msg.layout.data_offset = cycles.pop()
        self.drive_msg.data = data
        self.pub_drive.publish(self.drive_msg)
        self._drives = {}


def _spin(nodes):
    executor = EventsExecutor()
    for n in nodes:
        executor.add_node(n)
    freeze_startup_objects()
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def main(args=None):
    """One board; its axis from the `axis` parameter."""
    use_liveness_profile()            # before the participant exists
    rclpy.init(args=args)
    node = None
    try:
        # the node is named after its axis (joint_board_<axis>, as the launcher, the services
        # and the controller's diagnostics expect): read the parameter first
        probe = Node('joint_board', namespace='/umis', start_parameter_services=False)
        axis = declare(probe, 'axis', 0, 'axis number, 1..dof')
        probe.destroy_node()
        if axis < 1:
            raise StartupError(f'parameter axis: must be 1..dof, got {axis} '
                               '(start one board with --ros-args -p axis:=N)')
        node = JointBoardNode(axis)
        _spin([node])
    except StartupError as exc:
        print(f'joint_board: cannot start: {exc}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main_all(args=None):
    """All boards of the description in one process, one executor (each its own node)."""
    from rclpy.parameter import Parameter
    use_liveness_profile()            # before the participant exists
    rclpy.init(args=args)
    nodes = []
    try:
        probe = Node('joint_boards', namespace='/umis')
        config = declare(probe, 'config', '', 'robot description YAML (empty: shipped UMIS)')
        try:
            dof = load_description(config or None).dof
        except DescriptionError as exc:
            raise StartupError(str(exc)) from None
        use_bus = declare(probe, 'bus', True, 'one combined frame each way for all boards '
                          '(joint_boards/state, joint_boards/drive) instead of per-axis topics')
        periods = declare(probe, 'periods_per_cycle', 5, 'servo periods per controller cycle')
        probe.destroy_node()
        bus = None
        if use_bus:
            description = load_description(config or None)
            bus = BoardBus(description.joint_names, periods)
            nodes.append(bus)
        for axis in range(1, dof + 1):
            nodes.append(JointBoardNode(axis, [Parameter('axis', value=axis)], bus=bus))
        if bus is not None:
            bus.boards = nodes[1:]
        _spin(nodes)
    except StartupError as exc:
        print(f'joint_boards: cannot start: {exc}', file=sys.stderr)
        return 2
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main_all() if '--all' in sys.argv else main())
