"""The launcher's own node: it waits for the graph, sends goals, follows what the graph says.

:class:`Monitor` subscribes to the statuses (trajectory, controller, /diagnostics) and, unless
a recorder holds them, to the signals the summary needs; it publishes goals only once the
trajectory node's subscription has matched (a volatile goal sent earlier would be lost).
:class:`MoveRecord` is what it saw of one goal.
"""
from __future__ import annotations

import collections
import os
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Optional

import numpy as np

from umis_msgs_py.runner import spin_once_interruptible

if TYPE_CHECKING:                    # the launcher imports this module
    from .launcher import Graph

__all__ = ['Monitor', 'MoveRecord', 'GraphError']


# the start-up waits: a process still starting that uses this share of a core over each
# window is working (a loaded machine: a graph's nodes once took over 100 s to import, with
# both cores busy and another graph running); the waits go on while one does, up to the limit
STARTUP_BUSY_SHARE = 0.05
STARTUP_RUNNABLE_SHARE = 0.1     # ... or found runnable in this share of the looks (waiting for
STARTUP_LOOK = 0.25              # a core: a sleeping node, up and waiting, is not), one per look
STARTUP_WINDOW = 10.0
STARTUP_LIMIT = 600.0
# ... and has used less CPU time than a start-up takes, ten times over (a node's start-up is
# 1-3 s of CPU): one past it runs but is not seen (a discovery problem), it is not slow
STARTUP_CPU_BUDGET = 30.0


class _StartupWatch:
    """One window of looks at the processes still starting (Monitor.spin_until): is one of
    them working (STARTUP_BUSY_SHARE of a core, or runnable in STARTUP_RUNNABLE_SHARE of the
    looks) and still within a start-up's CPU time (STARTUP_CPU_BUDGET)?"""

    def __init__(self, now: float):
        self.start, self.next_look = now, now
        self.first_cpu, self.last = {}, {}     # name -> CPU s at its first look / (CPU s, runnable)
        self.looks, self.runnable = 0, collections.Counter()

    def due(self, now: float) -> bool:
        return now >= self.next_look

    def look(self, now: float, states: dict):
        """``states``: name -> (CPU s used so far, runnable now)."""
        self.next_look = now + STARTUP_LOOK
        self.looks += 1
        for name, (cpu, runnable) in states.items():
            self.first_cpu.setdefault(name, cpu)
            self.runnable[name] += int(runnable)
        self.last = states

    def working(self, now: float) -> bool:
        span = max(now - self.start, STARTUP_LOOK)
        return any(cpu < STARTUP_CPU_BUDGET
                   and (cpu - self.first_cpu[name] >= STARTUP_BUSY_SHARE * span
                        or self.runnable[name] >= STARTUP_RUNNABLE_SHARE * self.looks)
                   for name, (cpu, _) in self.last.items())


class GraphError(RuntimeError):
    """The graph could not be started or did not answer; the message says which node."""

PRE_GOAL_SAMPLES = 40      # the monitor keeps this many samples of each signal before a goal


@dataclass
class MoveRecord:
    """What the graph published around one goal (arrays by controller cycle, sim time)."""
    goal: str
    state: str                      # succeeded, aborted, rejected, timeout
    reason: str
    statuses: list                  # (sim time, state, reason, values) of the trajectory node
    controller_events: list         # (sim time, event, reason)
    start_time: float = float('nan')
    duration: float = float('nan')
    times: np.ndarray = None        # controller cycles
    q_measured: np.ndarray = None
    error: np.ndarray = None        # q_d - q (board data)
    effort: np.ndarray = None
    q_true: np.ndarray = None       # plant, at the same instants
    ref_times: np.ndarray = None
    tool_desired: np.ndarray = None  # (K, 4, 4) reference stream
    info: dict = field(default_factory=dict)


class Monitor:
    """The launcher's node: waits for the graph, sends goals, records the topics."""

    def __init__(self, node_name: str = 'launcher', record_signals: bool = True,
                 env: Optional[dict] = None):
        """``record_signals`` False: follow only /clock and the statuses (a recorder holds the rest).

        ``env``: the graph's environment; when this monitor creates the rclpy context, it joins
        that environment's domain and discovery range."""
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from rclpy.experimental.events_executor import EventsExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
        from umis_msgs_py import topics
        self.topics = topics
        if not rclpy.ok():
            domain = None
            if env is not None:
                for key in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY',
                            'FASTRTPS_DEFAULT_PROFILES_FILE'):
                    if key in env:          # read by the middleware at init
                        os.environ[key] = env[key]
                    else:
                        os.environ.pop(key, None)
                domain = int(env['ROS_DOMAIN_ID']) if env.get('ROS_DOMAIN_ID') else None
            from umis_msgs_py.liveness import use_liveness_profile
            from umis_msgs_py.runner import interrupt_on_signals
            from rclpy.signals import SignalHandlerOptions
            use_liveness_profile()
            # rclpy's handlers shut the context down from their own thread, racing the
            # launcher's main thread (a spin or a node's teardown on a context gone under it):
            # Ctrl-C and SIGTERM are a KeyboardInterrupt in the main thread instead, and the
            # launcher stops its graph, then the context, in order
            rclpy.init(args=[], domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
            interrupt_on_signals()
            self._owns_context = True
        else:
            self._owns_context = False
        self.node = rclpy.create_node(node_name, namespace='/umis')
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)
        self.recording = False
        self.data = {'measured': {}, 'error': {}, 'true': {}, 'tool': {}}
        self._recent = {k: collections.deque(maxlen=PRE_GOAL_SAMPLES) for k in self.data}
        self.statuses, self.controller_events = [], []
        n = self.node
        qos = topics.OBSERVED_QOS
        if record_signals:
            n.create_subscription(JointState, topics.CONTROLLER_JOINT_STATES,
                                  lambda m: self._rec('measured', m, (m.position, m.effort)), qos)
            n.create_subscription(JointState, topics.CONTROLLER_TRACKING_ERROR,
                                  lambda m: self._rec('error', m, (m.position,)), qos)
            n.create_subscription(JointState, topics.PLANT_JOINT_STATES,
                                  lambda m: self._rec('true', m, (m.position,)), qos)
            n.create_subscription(PoseStamped, topics.REFERENCE_TOOL_POSE,
                                  lambda m: self._rec('tool', m, (m.pose,)), qos)
        else:
            from rosgraph_msgs.msg import Clock
            n.create_subscription(Clock, topics.CLOCK, self._on_clock, topics.CLOCK_QOS)
        n.create_subscription(DiagnosticArray, topics.TRAJECTORY_STATUS, self._on_status, topics.STATUS_QOS)
        n.create_subscription(DiagnosticArray, topics.CONTROLLER_STATUS, self._on_controller, topics.STATUS_QOS)
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, topics.DIAGNOSTICS_QOS)
        self.pub_named = n.create_publisher(String, topics.NAMED_GOAL, 10)
        self.pub_joint = n.create_publisher(JointTrajectory, topics.JOINT_GOAL, 10)
        self.pub_pose = n.create_publisher(PoseStamped, topics.POSE_GOAL, 10)
        self.pub_cartesian = n.create_publisher(MultiDOFJointTrajectory, topics.CARTESIAN_GOAL, 10)
        self.last_measured_time = -1.0
        self.last_true = None
        self.controller_status = {}     # the controller's last status values
        self.node_status = {}           # /diagnostics: status name -> last values (plant, boards)
        self._matched = set()           # goal publishers known to reach the trajectory node

    def _rec(self, kind, msg, fields):
        t = self.topics.stamp_to_ns(msg.header.stamp)
        if kind == 'measured':
            self.last_measured_time = t * 1e-9
        if kind == 'true':
            self.last_true = (t * 1e-9, np.array(msg.position))
        if self.recording:
            self.data[kind][t] = self._value(kind, fields)
        else:                 # the last few, for a goal sent after they came (a gated start)
            self._recent[kind].append((t, fields))

    def _value(self, kind, fields):
        if kind == 'tool':
            p = fields[0]
            return self.topics.pose_to_matrix(p.position, p.orientation)
        return [np.array(f) for f in fields]

    def _on_clock(self, msg):
        self.last_measured_time = self.topics.stamp_to_ns(msg.clock) * 1e-9

    @staticmethod
    def _values(st):
        return {kv.key: kv.value for kv in st.values}

    def _on_status(self, msg):
        for st in msg.status:
            v = self._values(st)
            self.statuses.append((self.topics.stamp_to_ns(msg.header.stamp) * 1e-9,
                                  v.get('state', ''), v.get('reason', ''), v))

    def _on_controller(self, msg):
        for st in msg.status:
            v = self._values(st)
            self.controller_status = v
            if v.get('event'):
                self.controller_events.append((self.topics.stamp_to_ns(msg.header.stamp) * 1e-9,
                                               v['event'], v.get('reason', '')))

    def _on_diagnostics(self, msg):
        for st in msg.status:
            if st.name == 'umis/plant' or st.name.startswith('umis/joint_board_'):
                self.node_status[st.name] = dict(self._values(st), message=st.message)

    def realtime_figures(self) -> dict:
        """The plant's late cycles and worst lateness, and what the boards' watchdogs saw."""
        plant = self.node_status.get('umis/plant', {})
        boards = [v for k, v in self.node_status.items() if k.startswith('umis/joint_board_')]
        def num(v, k):
            try:
                return float(v.get(k, 'nan'))
            except ValueError:
                return float('nan')
        return {'cycles': int(num(plant, 'cycles')) if 'cycles' in plant else None,
                'late_cycles': int(num(plant, 'late_cycles')) if 'late_cycles' in plant else None,
                'worst_lateness_ms': num(plant, 'worst_lateness_ms'),
                'slipped_ms': num(plant, 'slipped_ms'),
                'stale_command_cycles': int(sum(num(b, 'stale_cycles') for b in boards)) if boards else None,
                'max_command_age_ms': max((num(b, 'max_command_age_ms') for b in boards), default=float('nan'))}

    def spin(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            spin_once_interruptible(self.executor, min(0.02, max(0.001, end - time.monotonic())))

    def spin_until(self, predicate, timeout: float, graph: Optional[Graph] = None, what: str = '',
                   starting=None):
        """Spin until ``predicate()``, at most ``timeout`` s of wall time, raising GraphError.
        ``starting``: a callable giving the names of the graph's processes still starting up:
        while one of them works over each STARTUP_WINDOW s (uses STARTUP_BUSY_SHARE of a core,
        or is found runnable in STARTUP_RUNNABLE_SHARE of the looks: it imports, builds its
        model, joins DDS, on a loaded machine waiting for a core) and has not yet used the CPU
        time a start-up takes (STARTUP_CPU_BUDGET), it is slow, not dead, and the wait goes on,
        up to STARTUP_LIMIT s in all; one that sleeps a whole window ends it."""
        began = time.monotonic()
        end = began + timeout
        watch, extended = None, False
        while True:
            now = time.monotonic()
            if starting is not None and now >= end - STARTUP_WINDOW:
                watch = watch or _StartupWatch(now)
                if watch.due(now) or now >= end:
                    watch.look(now, {n: graph.cpu_state(n) for n in starting()})
                if now >= end and now - began < STARTUP_LIMIT and watch.working(now):
                    end = now + STARTUP_WINDOW          # still working: slow, not dead
                    watch, extended = _StartupWatch(now), True
            if now >= end:
                break
            if predicate():
                return True
            spin_once_interruptible(self.executor, 0.02)
            if graph is not None:
                graph.check_alive()
        if predicate():
            return True
        waited = time.monotonic() - began
        raise GraphError(f'timed out after {waited if extended else timeout:.3g} s waiting for {what}'
                         + (f' (no process of it working for {STARTUP_WINDOW:g} s)'
                            if starting is not None and waited < STARTUP_LIMIT else ''))

    def wait_for_graph(self, graph: Graph, timeout: float = 90.0, hold: float = 0.5):
        """Every node on the graph, sim time running, the controller holding for ``hold`` s
        (at most until the trajectory node's gate: there sim time waits for the first goal)."""
        if graph.options.mode == 'lockstep' and graph.options.first_goal_at > 0:
            hold = min(hold, graph.options.first_goal_at)
        expected = set(graph.expected_nodes())
        def nodes_up():
            names = {n for n, ns in self.node.get_node_names_and_namespaces() if ns == '/umis'}
            self._missing = expected - names
            return not self._missing
        def starting():                 # the processes of the nodes not on the graph yet
            return sorted({graph.process_of(n) for n in self._missing} - {None})
        try:
            self.spin_until(nodes_up, timeout, graph, 'the nodes to appear', starting)
            # or the trajectory node waits at its gate (latched status): sim time has stopped
            # there, and a sample of the last cycles that reached this node late is not resent
            self.spin_until(lambda: self.last_measured_time >= hold or any(
                st[1] == 'waiting' for st in self.statuses), timeout, graph,
                f'the controller to hold for {hold} s of sim time', lambda: sorted(graph.procs))
        except GraphError as exc:
            raise GraphError(f'{exc} (missing: {sorted(getattr(self, "_missing", []))}; '
                             f'logs in {graph.log_dir})') from None

    # --- goals ---------------------------------------------------------------------------
    def _publish_goal(self, publisher, msg, timeout: float = 10.0):
        """Publish a goal once the trajectory node listens: a goal sent before its
        subscription has matched this publisher would be lost (volatile topic)."""
        if publisher not in self._matched:
            end = time.monotonic() + timeout
            while publisher.get_subscription_count() < 1 and time.monotonic() < end:
                spin_once_interruptible(self.executor, 0.02)
            self.spin(0.3)            # let the subscriber match back (it drops what comes before)
            if publisher.get_subscription_count() < 1:
                raise GraphError(f'nobody subscribes to {publisher.topic_name} within {timeout:g} s '
                                 f'(is the trajectory node up?)')
            self._matched.add(publisher)
        publisher.publish(msg)

    def send_named(self, name: str):
        from std_msgs.msg import String
        self._publish_goal(self.pub_named, String(data=name))

    def send_joint(self, joint_names, points, times):
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
        msg = JointTrajectory(joint_names=list(joint_names))
        for q, t in zip(points, times):
            p = JointTrajectoryPoint(positions=[float(x) for x in q])
            self.topics.set_duration(p.time_from_start, t)
            msg.points.append(p)
        self._publish_goal(self.pub_joint, msg)

    def send_cartesian(self, poses, times, frame_id: str = 'base_link'):
        """A Cartesian goal: tool transforms (4x4) reached at ``times`` (s from the start)."""
        from geometry_msgs.msg import Transform
        from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
        msg = MultiDOFJointTrajectory()
        msg.header.frame_id = frame_id
        for T, t in zip(poses, times):
            from geometry_msgs.msg import Pose
            pose = Pose()
            self.topics.set_pose(pose, np.asarray(T))
            tr = Transform()
            tr.translation.x, tr.translation.y, tr.translation.z = \
                pose.position.x, pose.position.y, pose.position.z
            tr.rotation = pose.orientation
            point = MultiDOFJointTrajectoryPoint(transforms=[tr])
            self.topics.set_duration(point.time_from_start, t)
            msg.points.append(point)
        self._publish_goal(self.pub_cartesian, msg)

    def send_pose(self, T, frame_id: str = 'base_link'):
        from geometry_msgs.msg import PoseStamped
        msg = PoseStamped()
        msg.header.frame_id = frame_id
        self.topics.set_pose(msg.pose, np.asarray(T))
        self._publish_goal(self.pub_pose, msg)

    def run_goal(self, send, label: str, graph: Optional[Graph] = None, settle: float = 0.5,
                 timeout: float = 120.0, during=None) -> MoveRecord:
        """Send a goal, record until it ends (+ ``settle`` s of sim time), return the record."""
        for k in self.data:                  # a gated move may start at an instant already seen
            self.data[k] = {t: self._value(k, f) for t, f in self._recent[k]}
            self._recent[k].clear()
        first_status = len(self.statuses)
        first_event = len(self.controller_events)
        self.recording = True
        send()
        final = {}
        def ended():
            if during is not None:
                during(self, self.statuses[first_status:])
            for _, state, reason, v in self.statuses[first_status:]:
                if state in ('succeeded', 'aborted', 'rejected'):
                    final.update(state=state, reason=reason)
                    return True
            return False
        try:
            self.spin_until(ended, timeout, graph, f'the end of goal {label}')
        except GraphError as exc:        # no result in time, or a node died: the message says which
            final.update(state='timeout', reason=str(exc))
        if final.get('state') in ('succeeded', 'aborted'):
            # the controller's own end of the move (finished / stopped) belongs to the record
            try:
                self.spin_until(lambda: any(e[1] == 'finished' or e[1].startswith('stopped')
                                            for e in self.controller_events[first_event:]),
                                5.0, graph, "the controller's end-of-move event")
            except GraphError:
                pass
        end_sim = self.last_measured_time
        self.spin_until(lambda: self.last_measured_time >= end_sim + settle, 60.0, graph,
                            'the settling time')
        self.recording = False
        statuses = self.statuses[first_status:]
        rec = MoveRecord(label, final['state'], final['reason'], statuses,
                         self.controller_events[first_event:])
        for _, state, _, v in statuses:
            if state == 'accepted':
                rec.start_time = float(v.get('start_time', 'nan'))
                rec.duration = float(v.get('duration', 'nan'))
                rec.info = v
        self._assemble(rec)
        return rec

    def _assemble(self, rec: MoveRecord):
        keys = set(self.data['measured']) & set(self.data['error'])
        lost = len(set(self.data['measured']) ^ set(self.data['error']))
        if self.data['true']:          # the plant's state of the same instants (the last may lag)
            keys &= set(self.data['true'])
        rec.info = dict(rec.info, lost_samples=lost)
        common = sorted(keys)
        if common:
            rec.times = np.array(common) * 1e-9
            rec.q_measured = np.array([self.data['measured'][t][0] for t in common])
            rec.effort = np.array([self.data['measured'][t][1] for t in common])
            rec.error = np.array([self.data['error'][t][0] for t in common])
            if self.data['true']:
                rec.q_true = np.array([self.data['true'][t][0] for t in common])
        if self.data['tool']:
            ts = sorted(self.data['tool'])
            rec.ref_times = np.array(ts) * 1e-9
            rec.tool_desired = np.array([self.data['tool'][t] for t in ts])

    def close(self):
        import rclpy
        self.node.destroy_node()
        if self._owns_context:
            rclpy.try_shutdown()
