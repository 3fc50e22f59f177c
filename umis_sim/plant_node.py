"""The plant node: the arm in pybullet, owner of sim time (ROS shell of umis_sim.plant).

Lockstep (default): publish the encoder samples of cycle k, wait until every board has sent
its drive for cycle k, integrate the cycle's servo periods, repeat (umis_sim.lockstep). The
wait lasts as long as the board is alive; a board whose process has left the graph is
reported on /diagnostics, its joint is braked (or left unpowered), and time goes on for the
others; when every board is gone, sim time stops (reported) until one comes back.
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
from umis_msgs_py.liveness import CHECK_PERIOD, freeze_startup_objects, use_liveness_profile
from umis_msgs_py.params import StartupError, declare
from umis_sim.lockstep import DriveCollector, integrate_cycle, recorder_due
from umis_sim.plant import Plant, PlantOptions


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
        self.recorder_lag = declare(self, 'recorder_lag_cycles', 0,
                                    'lockstep: cycle k waits until the recorder has received every '
                                    'periodic topic up to cycle k - lag (0: does not wait for it)')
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
        self.worst_lateness = 0.0
        self.collector = DriveCollector(self.dof, self.periods_per_cycle)
        self.recorder_progress_ns = -1
        self.recorder_gone = False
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
        if self.recorder_lag > 0:
            self.create_subscription(Clock, topics.RECORDER_PROGRESS, self._on_recorder_progress,
                                     topics.CONTROL_QOS)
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
        self.collector.take(axis, msg.layout.data_offset, bool(data[0]), data[1:])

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
            self.collector.take(axis, cycle, bool(row[0]), row[1:])

    def _on_recorder_progress(self, msg: Clock):
        self.recorder_progress_ns = max(self.recorder_progress_ns, topics.stamp_to_ns(msg.clock))

    # --- liveness (the middleware's graph; never a timeout on data) ---------------------
    def board_alive(self, axis: int) -> bool:
        return (self.count_publishers(topics.board_drive_topic(axis)) > 0
                or self.count_publishers(topics.BOARDS_DRIVE) > 0)

    def recorder_alive(self) -> bool:
        return self.count_publishers(topics.RECORDER_PROGRESS) > 0

    def lose_boards(self, axes, k: int):
        t = k * self.cycle_period_ns * 1e-9
        for a in axes:
            self.collector.lose(a, k, 'left the graph')
        names = ', '.join(f'joint_board_{a}' for a in axes)
        self.get_logger().error(f'cycle {k} (t = {t:.4f} s): {names} left the graph (process ended): '
                                'braked or unpowered from this cycle on')
        self.diagnostics(DiagnosticStatus.ERROR, f'{names} lost: left the graph', cycle=k,
                         lost=','.join(map(str, sorted(self.collector.lost))))

    def regain_boards(self):
        back = [a for a in list(self.collector.lost) if self.board_alive(a)]
        for a in back:
            self.collector.regain(a)
        if back:
            names = ', '.join(f'joint_board_{a}' for a in back)
            self.get_logger().warn(f'cycle {self.cycle}: {names} back on the graph')
            self.diagnostics(DiagnosticStatus.WARN, f'{names} back', cycle=self.cycle)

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

    def integrate_cycle(self):
        efforts, brakes = self.collector.inputs(self.cycle, latest=self.mode == 'realtime')
        self.samples = integrate_cycle(self.plant, efforts, brakes)
        self.cycle += 1

    def realtime_figures(self) -> dict:
        return {'sim_time': round(self.plant.time, 4), 'cycles': self.cycle,
                'late_cycles': self.late_cycles, 'worst_lateness_ms': round(self.worst_lateness * 1e3, 3)}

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


def _wait_for_recorder(node: PlantNode, executor) -> bool:
    """Lockstep with a recorder: cycle k starts once it holds everything up to k - lag."""
    if node.recorder_lag <= 0 or node.recorder_gone:
        return True
    t = node.cycle * node.cycle_period_ns
    last_check = time.monotonic()
    while rclpy.ok():
        if recorder_due(t, node.recorder_progress_ns, node.recorder_lag, node.cycle_period_ns):
            return True
        now = time.monotonic()
        if now - last_check > CHECK_PERIOD:
            last_check = now
            if not node.recorder_alive():
                node.recorder_gone = True
                node.get_logger().error(f't = {t * 1e-9:.4f} s: the recorder left the graph; '
                                        'sim time goes on without it (its file: umis recover)')
                node.diagnostics(DiagnosticStatus.ERROR, 'recorder lost: left the graph',
                                 sim_time=t * 1e-9)
                return True
        _spin_for(executor, 0.001)
    return False


def _wait_for_a_board(node: PlantNode, executor) -> bool:
    """Every board has left the graph: sim time stops (reported) until one comes back."""
    node.get_logger().error(f'cycle {node.cycle}: every joint board has left the graph: '
                            'sim time stops here until a board comes back')
    last_report = time.monotonic()
    while rclpy.ok():
        node.regain_boards()
        if not node.collector.all_lost:
            return True
        if time.monotonic() - last_report > 1.0:
            last_report = time.monotonic()
            node.diagnostics(DiagnosticStatus.ERROR, 'stopped: every joint board lost',
                             cycle=node.cycle, sim_time=node.plant.time)
        _spin_for(executor, CHECK_PERIOD)
    return False


def run_lockstep(node: PlantNode, executor):
    while rclpy.ok() and not node.graph_ready():
        _spin_for(executor, 0.05)
    settle_end = time.monotonic() + node.startup_settle   # let every peer match every peer
    while rclpy.ok() and time.monotonic() < settle_end:
        _spin_for(executor, 0.05)
    node.get_logger().info('all boards present: sim time starts (lockstep)')
    while rclpy.ok() and not node.finished():
        if node.collector.lost:
            node.regain_boards()
            if node.collector.all_lost and not _wait_for_a_board(node, executor):
                return
        if not _wait_for_recorder(node, executor):
            return
        node.publish_cycle()
        last_send = last_check = time.monotonic()
        k = node.cycle
        while rclpy.ok():
            missing = node.collector.missing(k)
            if not missing:
                break
            now = time.monotonic()
            if now - last_check > CHECK_PERIOD:     # a liveness check, not a timeout
                last_check = now
                gone = [a for a in missing if not node.board_alive(a)]
                if gone:
                    node.lose_boards(gone, k)
                    continue
            if now - last_send > 0.25:      # a frame lost to discovery: send it again
                node.publish_cycle(resend=True)
                last_send = now
            _spin_for(executor, 0.001)
        else:
            return
        node.integrate_cycle()


def run_realtime(node: PlantNode, executor):
    """Paced by the wall clock from the moment the graph is complete (as lockstep starts):
    a cycle whose integration ends more than a period after its deadline is late."""
    while rclpy.ok() and not node.graph_ready():
        _spin_for(executor, 0.05)
    settle_end = time.monotonic() + node.startup_settle
    while rclpy.ok() and time.monotonic() < settle_end:
        _spin_for(executor, 0.05)
    node.get_logger().info('graph complete: sim time starts (real time)')
    period = node.cycle_period_ns * 1e-9
    t0 = last_report = time.monotonic()
    while rclpy.ok() and not node.finished():
        node.publish_cycle()
        node.integrate_cycle()
        deadline = t0 + node.cycle * period
        now = time.monotonic()
        lateness = now - deadline
        node.worst_lateness = max(node.worst_lateness, lateness)
        if lateness > period:
            node.late_cycles += 1
        if now - last_report > 1.0:           # the figures survive a SIGINT stop
            last_report = now
            node.diagnostics(DiagnosticStatus.OK if not node.late_cycles else DiagnosticStatus.WARN,
                             'real time', **node.realtime_figures())
        while now < deadline:
            _spin_for(executor, deadline - now)
            now = time.monotonic()
        _spin_for(executor, 0.0)


def main(args=None):
    use_liveness_profile()            # before the participant exists
    rclpy.init(args=args)
    node = None
    try:
        node = PlantNode()
        executor = EventsExecutor()
        executor.add_node(node)
        freeze_startup_objects()
        try:
            (run_lockstep if node.mode == 'lockstep' else run_realtime)(node, executor)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        lost = ','.join(map(str, sorted(node.collector.lost)))
        if rclpy.ok():                   # a normal end (duration): the last cycle and figures
            node.publish_cycle()
            node.diagnostics(DiagnosticStatus.OK if not lost else DiagnosticStatus.WARN,
                             'finished', lost_boards=lost, **node.realtime_figures())
            _spin_for(executor, 0.1)
        figures = ', '.join(f'{k} {v}' for k, v in node.realtime_figures().items())
        print(f'plant: stopped ({node.mode}): {figures}, lost boards: {lost or "none"}',
              file=sys.stderr, flush=True)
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
