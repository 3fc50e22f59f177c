"""The plant node: the arm in pybullet, owner of sim time (ROS shell of umis_sim.plant_loop).

    ros2 run umis plant --ros-args -p mode:=lockstep
    ros2 run umis plant --with-boards --ros-args -p mode:=lockstep     # the boards in it

It publishes /clock, the encoder frame of each cycle and the true joint states, takes the
boards' drives (per axis or on the bus) and the recorder's progress, and answers the loop's
questions about the graph (is a board, the recorder, still there?) from the middleware.

``--with-boards``: the joint boards run in the plant's process, wired to it as drive boards
are wired to their motors and encoders (the encoder frame and the drives are calls; both are
still published, for observers); the EtherCAT side (the boards' combined report, the
controller's commands, each board's services and diagnostics) stays on the graph. The same
cores compute the same values in the same order: a lockstep run is bit-identical to the
boards in their own process, with two fewer hand-offs per cycle on the plant's path.
"""
from __future__ import annotations

import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from umis_control.model import DescriptionError, load_description
from umis_msgs_py import topics
from umis_msgs_py.liveness import freeze_startup_objects, use_liveness_profile
from umis_msgs_py.params import StartupError, declare_schema
from umis_msgs_py.runner import StopRequest, init_ros, log
from umis_msgs_py.trust import PublisherCheck, expected_publishers, node_name
from umis_sim.plant import Plant
from umis_sim.plant_loop import PLANT_PARAMETERS, PlantLoop, plant_options

_LEVEL = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN, 'error': DiagnosticStatus.ERROR}


class PlantNode(Node):
    def __init__(self, with_boards: bool = False, **kwargs):
        super().__init__('plant', namespace='/umis', **kwargs)
        self.stop = StopRequest()         # main's (SIGINT, SIGTERM); never requested in-process
        self.with_boards = with_boards
        self.bus = None                   # with_boards: the boards' bus node (umis_sim.board_bus_node)
        p = declare_schema(self, PLANT_PARAMETERS)
        try:
            description = load_description(p.config or None)
            self.plant = Plant(description, plant_options(p))
        except (DescriptionError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self.mode, self.dof = p.mode, self.plant.dof
        self.required_publishers = [t for t in p.required_publishers if t]
        self.required_subscriber = p.required_subscriber_node
        self.required_subscriber_topics = [t for t in p.required_subscriber_topics if t]
        self.executor_ = None
        self.loop = PlantLoop(self.plant, self, periods_per_cycle=p.periods_per_cycle, mode=p.mode,
                              duration=p.duration, recorder_lag=p.recorder_lag_cycles,
                              startup_settle=p.startup_settle)
        self.frame = JointState()
        self.joint_states = JointState(name=list(description.joint_names))
        self.clock = Clock()
        self.pub_frame = self.create_publisher(JointState, topics.PLANT_FRAME, topics.CONTROL_QOS)
        self.pub_states = self.create_publisher(JointState, topics.PLANT_JOINT_STATES, topics.OBSERVED_QOS)
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, topics.CLOCK_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
        # the drives' publishers against the graph's (umis_msgs_py.trust): a drive topic with a
        # stranger or a second publisher is refused; its axes get the drive they last had
        self.trust = {t: PublisherCheck(t, expected_publishers(t, self.dof), 'drives')
                      for t in [topics.BOARDS_DRIVE] + [topics.board_drive_topic(a)
                                                         for a in range(1, self.dof + 1)]}
        self.held = {}                  # axis -> (brake, torque) while its drive is refused
        self.fed_axes = {topics.BOARDS_DRIVE: tuple(range(1, self.dof + 1)),
                         **{topics.board_drive_topic(a): (a,) for a in range(1, self.dof + 1)}}
        self.subs = {}                  # with_boards: the drives are calls, no topic to trust
        for axis in range(1, self.dof + 1) if not with_boards else ():
            self.subs[topics.board_drive_topic(axis)] = self.create_subscription(
                Float64MultiArray, topics.board_drive_topic(axis), lambda msg, a=axis: self.on_drive(a, msg),
                topics.CONTROL_QOS)
        if not with_boards:
            self.subs[topics.BOARDS_DRIVE] = self.create_subscription(
                Float64MultiArray, topics.BOARDS_DRIVE, lambda msg: self.on_drive(0, msg), topics.CONTROL_QOS)
        self.trust = {t: check for t, check in self.trust.items() if t in self.subs}
        if p.recorder_lag_cycles > 0:
            self.create_subscription(Clock, topics.RECORDER_PROGRESS, lambda msg: self.loop.take_recorder_progress(
                topics.stamp_to_ns(msg.clock)), topics.CONTROL_QOS)

    def on_drive(self, axis: int, msg):
        """A board's drive (``axis``) or the bus's (0), taken only while its topic is trusted."""
        topic = topics.board_drive_topic(axis) if axis else topics.BOARDS_DRIVE
        if self.check_trust(topic):
            return
        self._warn(self.loop.take_drive(axis, msg.layout.data_offset, msg.data) if axis else
                   self.loop.take_bus_drive(int(msg.layout.data_offset), msg.data))

    def check_trust(self, topic: str, force: bool = False) -> str:
        """Why ``topic``'s drives are refused ('' if trusted). On detection the axes it feeds
        (the bus: all; one board's topic: its axis, unless the bus carries the drives) hold
        the drive they last had (brake, last torque) each cycle, until it is trusted again."""
        check = self.trust[topic]
        note = check.update(self.subs[topic].get_publisher_count(), lambda: [
            node_name(i.node_namespace, i.node_name) for i in self.get_publishers_info_by_topic(topic)], force)
        if note is not None:
            self.log('error' if check.refused else 'warn', note)
            self.diagnostics('error' if check.refused else 'warn', note, untrusted=check.refused)
            bus_in_use = self.count_publishers(topics.BOARDS_DRIVE) > 0
            held = {}
            for t, c in self.trust.items():
                if c.refused and (t == topics.BOARDS_DRIVE or not bus_in_use):
                    for a in self.fed_axes[t]:
                        held[a] = self.held.get(a) or self._last_drive(a)
            self.held = held
            self._feed_held(self.loop.cycle)      # the cycle waiting now gets it too
        return check.refused

    def _feed_held(self, cycle: int):
        n = self.loop.periods_per_cycle
        for axis, (brake, torque) in self.held.items():      # refused drives: the held one
            self.loop.take_drive(axis, cycle, [float(brake)] + [torque] * n)

    def _last_drive(self, axis: int) -> tuple:
        """(brake, torque) of the axis's last drive taken (none yet: braked, unpowered)."""
        entry = self.loop.collector.drives.get(axis)
        return (True, 0.0) if entry is None else (entry[1], float(entry[2][-1]))

    def take_wired_drive(self, cycle: int, data):
        """The boards in this process: their combined drive, by a call."""
        self._warn(self.loop.take_bus_drive(int(cycle), data))

    def _warn(self, text: str):
        if text:
            self.get_logger().warn(text, throttle_duration_sec=1.0)

    # --- the loop's ports ---------------------------------------------------------------------
    def spin(self, seconds: float):
        self.executor_.spin_once(timeout_sec=max(seconds, 0.0))

    def ok(self) -> bool:
        return rclpy.ok() and not self.stop.requested

    def log(self, level: str, text: str):
        log(self.get_logger(), level, text)

    def board_alive(self, axis: int) -> bool:        # the middleware's graph, never a timeout
        if self.with_boards:
            return True                   # in this process: they end with it
        return (self.count_publishers(topics.board_drive_topic(axis)) > 0
                or self.count_publishers(topics.BOARDS_DRIVE) > 0)

    def recorder_alive(self) -> bool:
        return self.count_publishers(topics.RECORDER_PROGRESS) > 0

    def publish_frame(self, cycle: int, t_ns: int, samples):
        """/clock, the encoder frame (every servo period of the cycle) and the true joint
        states at t_k."""
        pos, vel, eff = samples
        topics.set_stamp(self.clock.clock, t_ns)
        self.pub_clock.publish(self.clock)
        topics.set_stamp(self.frame.header.stamp, t_ns)
        self.frame.header.frame_id = str(cycle)
        self.frame.position = pos.ravel().tolist()
        self.frame.velocity = vel.ravel().tolist()
        self.frame.effort = eff.ravel().tolist()
        self.pub_frame.publish(self.frame)
        if self.bus is not None:          # the boards wired to the plant: the frame by a call
            self.bus.on_frame(self.frame)
        topics.set_stamp(self.joint_states.header.stamp, t_ns)
        self.joint_states.position = pos[-1].tolist()
        self.joint_states.velocity = vel[-1].tolist()
        self.joint_states.effort = eff[-1].tolist()
        self.pub_states.publish(self.joint_states)
        if cycle % 400 == 0:         # once a sim second: a rogue that replaced a publisher
            for topic in self.trust:
                self.check_trust(topic, force=True)
        self._feed_held(cycle)

    def resend_frame(self):
        """The frame only, for boards that missed it: the rest was delivered, must not repeat."""
        self.pub_frame.publish(self.frame)

    def diagnostics(self, level: str, message: str, **values):
        arr = DiagnosticArray()
        arr.header.stamp = self.clock.clock
        st = DiagnosticStatus(level=_LEVEL[level], name='umis/plant', hardware_id='pybullet',
                              message=message)
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self.pub_diag.publish(arr)

    def graph_ready(self) -> bool:
        if self.bus is None and self.count_subscribers(topics.PLANT_FRAME) < 1:
            return False
        if self.count_publishers(topics.BOARDS_DRIVE) < 1 and any(
                self.count_publishers(topics.board_drive_topic(a)) < 1 for a in range(1, self.dof + 1)):
            return False
        if not all(self.count_publishers(t) >= 1 for t in self.required_publishers):
            return False
        if self.required_subscriber:
            try:
                subscribed = {t for t, _ in self.get_subscriber_names_and_types_by_node(
                    self.required_subscriber, '/umis')}
            except Exception:          # the node is not on the graph yet
                return False
            return all(t in subscribed for t in self.required_subscriber_topics)
        return True


def main_with_boards(args=None):
    """The plant with the joint boards in its process (``ros2 run umis plant_with_boards``)."""
    return main(args, with_boards=True)


def main(args=None, with_boards=None):
    if with_boards is None:
        with_boards = '--with-boards' in (sys.argv if args is None else args)
    use_liveness_profile()            # before the participant exists
    stop = init_ros(args)
    node = None
    boards = []
    try:
        node = PlantNode(with_boards=with_boards)
        node.stop = stop
        node.executor_ = EventsExecutor()
        node.executor_.add_node(node)
        if with_boards:
            from umis_sim.boards_process import all_boards
            boards = all_boards(drive_sink=node.take_wired_drive)
            node.bus = boards[0]
            for b in boards:
                node.executor_.add_node(b)
        freeze_startup_objects()
        try:
            node.loop.run()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception:
            if rclpy.ok():
                raise
            # shut down (SIGINT) while spinning or publishing: rclpy raises from inside
        try:
            if rclpy.ok() and not stop.requested:   # a normal end (duration): the last cycle, figures
                node.loop.finish()
                node.spin(0.1)
        except Exception:
            if rclpy.ok():
                raise
        figures = ', '.join(f'{k} {v}' for k, v in node.loop.figures().items())
        print(f'plant: stopped ({node.mode}): {figures}, lost boards: '
              f'{node.loop.lost_boards() or "none"}', file=sys.stderr, flush=True)
    except StartupError as exc:
        print(f'plant: cannot start: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for b in boards:
            b.destroy_node()
        if node is not None:
            node.plant.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
