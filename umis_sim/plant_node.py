"""The plant node: the arm in pybullet, owner of sim time (ROS shell of umis_sim.plant).

Lockstep (default): publish the encoder samples of cycle k, wait until every board has sent
its drive for cycle k, integrate the cycle's servo periods, repeat. A board that does not
answer within ``board_timeout`` (wall clock) is reported on /diagnostics and its joint is
braked (or left unpowered) for that cycle: a fault, not a hang.
Real time: the plant is paced by the wall clock and applies the latest drives; late cycles
are counted and reported.
"""
from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from umis_control.model import load_description, DescriptionError
from umis_msgs_py import topics
from umis_msgs_py.params import StartupError, declare
from umis_sim.plant import Plant, PlantOptions


FIRST_CYCLE_WAIT = 20.0       # wall s: lockstep, the first cycle (the boards' first command wait)


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__('plant', namespace='/umis', **kwargs)
        config = declare(self, 'config', '', 'robot description YAML (empty: the shipped UMIS file)')
        self.mode = declare(self, 'mode', 'lockstep', "'lockstep' (sim time waits for the boards) or 'realtime'")
        payload = declare(self, 'payload_mass', 0.0, 'payload at the tool point (kg)')
        percent = declare(self, 'perturbation_percent', 0.0, 'random change of link masses and inertias (+-%)')
        seed = declare(self, 'perturbation_seed', 0, 'seed of the perturbation')
        q0 = declare(self, 'initial_positions', [0.0], 'initial joint angles (rad); [0.0] alone: middle of the limits')
        qd0 = declare(self, 'initial_velocities', [0.0], 'initial joint velocities (rad/s); [0.0] alone: at rest')
        gravity = declare(self, 'gravity', True, 'gravity on')
        friction = declare(self, 'friction', True, 'joint friction of the description on')
        self.periods_per_cycle = declare(self, 'periods_per_cycle', 5, 'servo periods (2 kHz) per controller cycle')
        self.board_timeout = declare(self, 'board_timeout', 2.0, 'lockstep: wall seconds to wait for a board')
        self.startup_settle = declare(self, 'startup_settle', 1.0,
                                      'lockstep: wall seconds to let discovery settle once the graph is complete')
        self.duration = declare(self, 'duration', 0.0, 'sim seconds to run; 0: until shut down')
        self.required_publishers = declare(self, 'required_publishers', [''],
                                           'lockstep: topics that must have a publisher before time starts')
        self.required_subscriber = declare(self, 'required_subscriber_node', '',
                                           'lockstep: a node in /umis (the recorder) that must subscribe '
                                           'to required_subscriber_topics before time starts')
        self.required_subscriber_topics = declare(self, 'required_subscriber_topics', [''],
                                                  'lockstep: the topics required_subscriber_node must subscribe to')
        if self.mode not in ('lockstep', 'realtime'):
            raise StartupError(f"parameter mode: expected 'lockstep' or 'realtime', got {self.mode!r}")
        try:
            description = load_description(config or None)
            initial = None if list(q0) == [0.0] else tuple(q0)
            initial_rates = None if list(qd0) == [0.0] else tuple(qd0)
            self.plant = Plant(description, PlantOptions(
                gravity=gravity, friction=friction, payload_mass=payload,
                perturbation_percent=percent, perturbation_seed=seed, initial_positions=initial,
                initial_velocities=initial_rates))
        except (DescriptionError, ValueError) as exc:
            raise StartupError(str(exc)) from None
        self.dof = self.plant.dof
        self.joint_names = description.joint_names
        self.cycle = 0
        self.late_cycles = 0
        self.board_timeouts = 0
        self.drives = {}            # axis -> (cycle, brake, efforts)
        self.frame = JointState()
        self.frame.name = []
        self.joint_states = JointState()
        self.joint_states.name = list(self.joint_names)
        self.clock = Clock()
        self.pub_frame = self.create_publisher(JointState, topics.PLANT_FRAME, topics.CONTROL_QOS)
        self.pub_states = self.create_publisher(JointState, topics.PLANT_JOINT_STATES, topics.OBSERVED_QOS)
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, topics.CLOCK_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
        for axis in range(1, self.dof + 1):
            self.create_subscription(Float64MultiArray, topics.board_drive_topic(axis),
                                     lambda msg, a=axis: self._on_drive(a, msg), topics.CONTROL_QOS)
        self.create_subscription(Float64MultiArray, topics.BOARDS_DRIVE, self._on_bus_drive, topics.CONTROL_QOS)
        state = self.plant.read()
        self.samples = (np.tile(state.positions, (self.periods_per_cycle, 1)),
                        np.tile(state.velocities, (self.periods_per_cycle, 1)),
                        np.zeros((self.periods_per_cycle, self.dof)))

    @property
    def cycle_period_ns(self) -> int:
        return int(round(self.plant.options.time_step * self.periods_per_cycle * 1e9))

    def _on_drive(self, axis: int, msg: Float64MultiArray):
        n = self.periods_per_cycle
        data = msg.data
        if len(data) != n + 1 or not np.isfinite(data).all():
            self.get_logger().warn(f'joint_board_{axis}/drive: expected {n + 1} finite values, '
                                   f'got {len(data)}; ignored', throttle_duration_sec=1.0)
            return
        self.drives[axis] = (int(msg.layout.data_offset), bool(data[0]), np.asarray(data[1:]))

    def _on_bus_drive(self, msg: Float64MultiArray):
        n = self.periods_per_cycle + 1
        data = np.asarray(msg.data)
        if data.size != n * self.dof or not np.isfinite(data).all():
            self.get_logger().warn(f'joint_boards/drive: expected {n * self.dof} finite values '
                                   f'({self.dof} axes x [brake, {n - 1} efforts]), got {data.size}; ignored',
                                   throttle_duration_sec=1.0)
            return
        cycle = int(msg.layout.data_offset)
        rows = data.reshape(self.dof, n)
        for axis in range(1, self.dof + 1):
            row = rows[axis - 1]
            self.drives[axis] = (cycle, bool(row[0]), row[1:])

    def publish_cycle(self, resend: bool = False):
        """/clock, the encoder frame and the true joint states at t_k (``resend``: the frame only,
        for boards that missed it: everything else was delivered and must not repeat)."""
        t_ns = self.cycle * self.cycle_period_ns
        pos, vel, eff = self.samples
        if resend:
            self.pub_frame.publish(self.frame)
            return
        topics.set_stamp(self.clock.clock, t_ns)
        self.pub_clock.publish(self.clock)
        topics.set_stamp(self.frame.header.stamp, t_ns)
        self.frame.header.frame_id = str(self.cycle)
        self.frame.position = pos.ravel().tolist()
        self.frame.velocity = vel.ravel().tolist()
        self.frame.effort = eff.ravel().tolist()
        self.pub_frame.publish(self.frame)
        topics.set_stamp(self.joint_states.header.stamp, t_ns)
        self.joint_states.position = pos[-1].tolist()
        self.joint_states.velocity = vel[-1].tolist()
        self.joint_states.effort = eff[-1].tolist()
        self.pub_states.publish(self.joint_states)

    def integrate_cycle(self, missing=()):
        n = self.periods_per_cycle
        efforts = np.zeros((n, self.dof))
        brakes = np.ones((n, self.dof), dtype=bool)
        for axis in range(1, self.dof + 1):
            if axis in self.drives and axis not in missing:
                _, brake, e = self.drives[axis]
                efforts[:, axis - 1] = e
                brakes[:, axis - 1] = brake
        pos, vel, eff = (np.empty((n, self.dof)) for _ in range(3))
        for p in range(n):
            s = self.plant.step(efforts[p], brakes[p])
            pos[p], vel[p], eff[p] = s.positions, s.velocities, s.efforts
        self.samples = (pos, vel, eff)
        self.cycle += 1

    def diagnostics(self, level, message: str, **values):
        arr = DiagnosticArray()
        arr.header.stamp = self.clock.clock
        st = DiagnosticStatus(level=level, name='umis/plant', hardware_id='pybullet', message=message)
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self.pub_diag.publish(arr)

    def graph_ready(self) -> bool:
        if self.count_subscribers(topics.PLANT_FRAME) < 1:
            return False
        if self.count_publishers(topics.BOARDS_DRIVE) < 1 and any(
                self.count_publishers(topics.board_drive_topic(a)) < 1 for a in range(1, self.dof + 1)):
            return False
        if not all(self.count_publishers(t) >= 1 for t in self.required_publishers if t):
            return False
        if self.required_subscriber:
            try:
                subscribed = {t for t, _ in self.get_subscriber_names_and_types_by_node(
                    self.required_subscriber, '/umis')}
            except Exception:          # the node is not on the graph yet
                return False
            return all(t in subscribed for t in self.required_subscriber_topics if t)
        return True

    def finished(self) -> bool:
        return self.duration > 0 and self.plant.time >= self.duration - 1e-12


def _spin_for(executor, seconds: float):
    executor.spin_once(timeout_sec=max(seconds, 0.0))


def run_lockstep(node: PlantNode, executor):
    while rclpy.ok() and not node.graph_ready():
        _spin_for(executor, 0.05)
    settle_end = time.monotonic() + node.startup_settle   # let every peer match every peer
    while rclpy.ok() and time.monotonic() < settle_end:
        _spin_for(executor, 0.05)
    node.get_logger().info('all boards present: sim time starts (lockstep)')
    while rclpy.ok() and not node.finished():
        node.publish_cycle()
        start = last_send = time.monotonic()
        k = node.cycle
        while rclpy.ok():
            missing = [a for a in range(1, node.dof + 1)
                       if node.drives.get(a, (-1,))[0] != k]
            if not missing:
                break
            now = time.monotonic()
            # the boards wait longer for a controller's first command: so does the first cycle
            if now - start > (node.board_timeout if k > 0 else max(node.board_timeout, FIRST_CYCLE_WAIT)):
                node.board_timeouts += 1
                node.get_logger().error(f'cycle {k}: no answer from joint_board_'
                                        f'{missing} within {node.board_timeout} s')
                node.diagnostics(DiagnosticStatus.ERROR, 'board timeout', cycle=k,
                                 boards=','.join(map(str, missing)))
                break
            if now - last_send > 0.25:      # a frame lost to discovery: send it again
                node.publish_cycle(resend=True)
                last_send = now
            _spin_for(executor, 0.001)
        else:
            return
        node.integrate_cycle(missing)


def run_realtime(node: PlantNode, executor):
    period = node.cycle_period_ns * 1e-9
    t0 = time.monotonic()
    while rclpy.ok() and not node.finished():
        node.publish_cycle()
        node.integrate_cycle()
        deadline = t0 + node.cycle * period
        now = time.monotonic()
        if now > deadline + period:
            node.late_cycles += 1
        while now < deadline:
            _spin_for(executor, deadline - now)
            now = time.monotonic()
        _spin_for(executor, 0.0)


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = PlantNode()
        executor = EventsExecutor()
        executor.add_node(node)
        (run_lockstep if node.mode == 'lockstep' else run_realtime)(node, executor)
        node.publish_cycle()
        node.diagnostics(DiagnosticStatus.OK if not node.board_timeouts else DiagnosticStatus.WARN,
                         'finished', sim_time=node.plant.time, cycles=node.cycle,
                         late_cycles=node.late_cycles, board_timeouts=node.board_timeouts)
        node.get_logger().info(f'stopped at sim time {node.plant.time:.4f} s: {node.cycle} cycles, '
                               f'{node.late_cycles} late, {node.board_timeouts} board timeouts')
        _spin_for(executor, 0.1)
    except StartupError as exc:
        print(f'plant: cannot start: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.plant.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
