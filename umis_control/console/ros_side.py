"""The console's ROS side: one node on its own thread, topics in, goals and resets out.

Every message becomes a call of the core (umis_control.console.core): the controller's three
per-cycle topics a row of the scope, the statuses the status board. The page (NiceGUI, on the
main thread) reads the core and calls :meth:`ConsoleRos.send_goal` and
:meth:`ConsoleRos.reset_boards`.
"""
from __future__ import annotations

import collections
import queue
import json
import threading
import time
from typing import Optional

import numpy as np

from umis_control.model.kinematics import euler_xyz_from_rotation
from umis_msgs_py.names import GOAL_REQUEST

from .core import CycleAssembler, GoalError, GoalTracker, ScopeBuffer, StatusBoard

__all__ = ['ConsoleRos', 'GOAL_TOPIC']

# the goal protocol (README, "The goal protocol"): std_msgs/String of a JSON object,
# reliable, transient local, keep-last 100 (umis_msgs_py.topics.GOAL_QOS)
GOAL_TOPIC = GOAL_REQUEST                # the goal protocol's request topic
# a request's trajectory status states that answer it (its publisher can go)
ANSWERED = ('accepted', 'rejected', 'executing', 'succeeded', 'aborted', 'stopped')
LEGACY_JOINT_DURATION = 4.0    # s: a joint goal without a duration on the older topic
SCOPE_BACKLOG_S = 20.0         # s of controller cycles a lagging console may fall behind
GRAPH_POLL_PERIOD = 0.5        # s of wall time between looks at the node graph (a liveness view)


class ConsoleRos:
    """The console's node (``/umis/console``) on a thread of its own, in a context of its own."""

    def __init__(self, description, buffer: ScopeBuffer, board: StatusBoard,
                 tracker: GoalTracker, node_name: str = 'console'):
        from umis_msgs_py.liveness import use_liveness_profile
        use_liveness_profile()
        import rclpy
        from rclpy.experimental.events_executor import EventsExecutor
        from rclpy.signals import SignalHandlerOptions
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory
        from umis_msgs_py import topics
        self.topics = topics
        self.description = description
        self.dof = description.dof
        self.buffer, self.board, self.tracker = buffer, board, tracker
        self.assembler = CycleAssembler(self.dof)
        self.events = collections.deque(maxlen=50)     # (number, wall time, text): the page's log
        self._event_count = 0
        self.measured_pose = None          # (t s, 4x4)
        self.desired_pose = None
        self.received = collections.Counter()
        self.context = rclpy.Context()
        # the page's server owns Ctrl-C; the node ends with it
        rclpy.init(args=[], context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(node_name, namespace='/umis', context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        # the per-cycle topics: a reader history of SCOPE_BACKLOG_S of cycles, so that a console
        # starved of CPU for a while falls behind and catches up, and loses nothing (the DDS
        # threads take and acknowledge the samples; Python takes them from the history later)
        n = self.node
        obs = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                         depth=max(topics.OBSERVED_QOS.depth,
                                   int(SCOPE_BACKLOG_S * float(description.control.rate))),
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        n.create_subscription(JointState, topics.CONTROLLER_JOINT_STATES, self._on_measured, obs)
        n.create_subscription(JointState, topics.CONTROLLER_TRACKING_ERROR, self._on_error, obs)
        n.create_subscription(PoseStamped, topics.CONTROLLER_TOOL_POSE, self._on_tool, obs)
        n.create_subscription(PoseStamped, topics.REFERENCE_TOOL_POSE, self._on_desired,
                              topics.OBSERVED_QOS)
        n.create_subscription(DiagnosticArray, topics.TRAJECTORY_STATUS, self._on_trajectory,
                              topics.STATUS_QOS)
        n.create_subscription(DiagnosticArray, topics.CONTROLLER_STATUS, self._on_controller,
                              topics.STATUS_QOS)
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                              topics.DIAGNOSTICS_QOS)
        # a board's state from its own status topic (its publisher the board), not from a
        # /diagnostics entry in its name, which anyone may publish
        self.board_names = {f'umis/joint_board_{a}' for a in range(1, self.dof + 1)}
        for axis in range(1, self.dof + 1):
            n.create_subscription(DiagnosticArray, topics.board_status_topic(axis),
                                  self._on_board_status, topics.STATUS_QOS)
        self.pub_goal = n.create_publisher(String, GOAL_TOPIC, topics.GOAL_QOS)   # never publishes:
        # it tells whether the trajectory node takes the protocol (its subscription matches)
        self._requests = {}                    # goal id -> the publisher of its request
        self.pub_named = n.create_publisher(String, topics.NAMED_GOAL, 10)
        self.pub_joint = n.create_publisher(JointTrajectory, topics.JOINT_GOAL, 10)
        self.pub_pose = n.create_publisher(PoseStamped, topics.POSE_GOAL, 10)
        self.reset_clients = {a: n.create_client(Trigger, topics.board_reset_service(a),
                                                 qos_profile=topics.SERVICE_QOS)
                              for a in range(1, self.dof + 1)}
        n.create_timer(GRAPH_POLL_PERIOD, self._poll_graph)
        self._calls = queue.SimpleQueue()      # work of the page's thread for the ROS thread
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, name='umis-console-ros', daemon=True)

    # --- the thread --------------------------------------------------------------------
    def start(self):
        self.thread.start()
        return self

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            try:
                while not self._calls.empty():
                    self._calls.get_nowait()()
                self.executor.spin_once(timeout_sec=0.05)   # never without a timeout
            except Exception:                               # the context ended under it
                if self.context.ok() and not self._stop.is_set():
                    raise
                break

    def close(self):
        if self._stop.is_set():
            return
        self._stop.set()
        if self.thread.is_alive():
            self.thread.join(timeout=5)
        try:
            self.node.destroy_node()
        finally:
            self.context.try_shutdown()

    def note(self, text: str):
        self._event_count += 1
        self.events.append((self._event_count, time.time(), text))

    # --- topics in -----------------------------------------------------------------------
    def _t(self, msg) -> int:
        return self.topics.stamp_to_ns(msg.header.stamp)

    def _row(self, make):
        try:
            row = make()
        except ValueError as exc:          # a message of the wrong shape: say so, keep going
            self.received['malformed'] += 1
            if self.received['malformed'] <= 3:
                self.note(f'ignored a malformed message: {exc}')
            return
        if row is not None:
            self.buffer.append(row)

    def _on_measured(self, msg):
        self.received['joint_states'] += 1
        self._row(lambda: self.assembler.take_measured(self._t(msg), msg.position, msg.velocity,
                                                       msg.effort))

    def _on_error(self, msg):
        self.received['tracking_error'] += 1
        self._row(lambda: self.assembler.take_error(self._t(msg), msg.position))

    def _pose(self, msg):
        try:
            return self._t(msg) * 1e-9, self.topics.pose_to_matrix(msg.pose.position,
                                                                   msg.pose.orientation)
        except ValueError:
            return None

    def _on_tool(self, msg):
        self.received['tool_pose'] += 1
        p = msg.pose.position
        self._row(lambda: self.assembler.take_tool(self._t(msg), (p.x, p.y, p.z)))
        self._last_tool_msg = msg            # converted when the page asks (cheap here)

    def _on_desired(self, msg):
        self._last_desired_msg = msg

    def tool_poses(self):
        """(measured, desired) tool poses as (t s, x, y, z, phi, theta psi), or None each."""
        out = []
        for attr in ('_last_tool_msg', '_last_desired_msg'):
            msg = getattr(self, attr, None)
            got = self._pose(msg) if msg is not None else None
            if got is None:
                out.append(None)
                continue
            t, T = got
            out.append((t, *T[:3, 3], *euler_xyz_from_rotation(T[:3, :3])))
        return tuple(out)

    @staticmethod
    def _values(st) -> dict:
        return {kv.key: kv.value for kv in st.values}

    def _on_trajectory(self, msg):
        for st in msg.status:
            v = self._values(st)
            self.board.take_diagnostic(st.name, self.topics.level_of(st), st.message, v)
            self.board.take_trajectory(v)
            self.tracker.take_status(v)
            self._release_answered(v)

    def _on_controller(self, msg):
        for st in msg.status:
            self.board.take_controller(self._values(st))

    def _on_diagnostics(self, msg):
        for st in msg.status:
            if st.name not in self.board_names:
                self.board.take_diagnostic(st.name, self.topics.level_of(st), st.message,
                                           self._values(st))

    def _on_board_status(self, msg):
        for st in msg.status:
            if st.name in self.board_names:
                self.board.take_diagnostic(st.name, self.topics.level_of(st), st.message,
                                           self._values(st))

    def _poll_graph(self):
        names = {n for n, ns in self.node.get_node_names_and_namespaces()
                 if ns == '/umis' and n != self.node.get_name()}
        self.board.take_nodes(names)

    # --- goals out ---------------------------------------------------------------------------
    def goal_protocol(self) -> str:
        """'json' when the trajectory node takes the goal protocol, 'legacy' when it only has
        the per-kind topics, '' when no trajectory node listens."""
        if self.pub_goal.get_subscription_count() > 0:
            return 'json'
        if self.pub_named.get_subscription_count() > 0:
            return 'legacy'
        return ''

    def send_goal(self, goal: dict) -> str:
        """Send a goal of the protocol (core.make_goal's object); returns how it went out.

        The one place that speaks to the trajectory node. On a graph whose trajectory node does
        not take /umis/trajectory/goal yet, the goal goes out on the older per-kind topics
        (:meth:`_send_legacy`). Raises GoalError when it cannot go out at all.
        """
        protocol = self.goal_protocol()
        if not protocol:
            raise GoalError(f'no trajectory node on the graph: nobody subscribes to {GOAL_TOPIC} '
                            f'or {self.topics.NAMED_GOAL} (is the graph up, on this ROS domain?)')
        if protocol == 'json':
            self.tracker.sent(goal, legacy=False)
            data = json.dumps(goal)
            self._calls.put(lambda: self._publish_request(goal['goal_id'], data))
        else:
            self._send_legacy(goal)
        self.note(f'goal {goal["goal_id"]} sent ({protocol}): '
                  + json.dumps({k: v for k, v in goal.items() if k != 'goal_id'}))
        return protocol

    def _publish_request(self, goal_id: str, data: str):
        """On the ROS thread: the request from a publisher of its own, released once the goal
        is answered (the protocol's rule: a trajectory node started later must not get an
        answered request again from this publisher's transient-local history)."""
        from std_msgs.msg import String
        publisher = self.node.create_publisher(String, self.topics.GOAL_REQUEST, self.topics.GOAL_QOS)
        self._requests[goal_id] = publisher
        publisher.publish(String(data=data))

    def _release_answered(self, values: dict):
        goal_id = values.get('goal_id', '')
        if goal_id in self._requests and values.get('state', '') in ANSWERED:
            self.node.destroy_publisher(self._requests.pop(goal_id))

    def _send_legacy(self, goal: dict):
        """The older topics: a named move (String), a joint goal (JointTrajectory, one point at
        the duration), a pose goal (PoseStamped: the node's pose_duration). No stop there."""
        from geometry_msgs.msg import PoseStamped
        from std_msgs.msg import String
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
        from umis_control.model import pose_from_xyz_euler
        if 'stop' in goal:
            raise GoalError(f'stop: this graph\'s trajectory node does not take the goal protocol '
                            f'({GOAL_TOPIC}); its older topics have no stop')
        if 'move' in goal:
            msg, pub = String(data=goal['move']), self.pub_named
        elif 'joints' in goal:
            msg = JointTrajectory(joint_names=list(self.description.joint_names))
            point = JointTrajectoryPoint(positions=[float(v) for v in goal['joints']])
            self.topics.set_duration(point.time_from_start,
                                     goal.get('duration', LEGACY_JOINT_DURATION))
            msg.points = [point]
            pub = self.pub_joint
        else:
            msg = PoseStamped()
            msg.header.frame_id = self.topics.BASE_FRAME
            self.topics.set_pose(msg.pose, pose_from_xyz_euler(*goal['pose']))
            pub = self.pub_pose
        self.tracker.sent(goal, legacy=True)
        pub.publish(msg)

    # --- services ------------------------------------------------------------------------------
    def reset_boards(self, axes=None):
        """Call every board's reset (std_srvs/Trigger); the answers land in the event log.
        The calls are made on the ROS thread (their answers come back on its executor)."""
        self._calls.put(lambda: self._reset_boards(axes))

    def _reset_boards(self, axes=None):
        from std_srvs.srv import Trigger
        for axis in axes or self.reset_clients:
            client = self.reset_clients[axis]
            if not client.service_is_ready():
                self.note(f'reset joint_board_{axis}: service {client.srv_name} not on the graph')
                continue
            future = client.call_async(Trigger.Request())

            def done(f, axis=axis):
                try:
                    r = f.result()
                    self.note(f'reset joint_board_{axis}: '
                              + ('ok' if r.success else 'refused') + (f' ({r.message})' if r.message else ''))
                except Exception as exc:          # noqa: BLE001  (the answer is reported, whatever it is)
                    self.note(f'reset joint_board_{axis}: failed ({exc})')
            future.add_done_callback(done)

    def last_joints(self) -> Optional[np.ndarray]:
        row = self.buffer.last()
        return None if row is None else row[1:1 + self.dof]
