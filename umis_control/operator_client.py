"""The operator's client node (ROS side of `umis move`, `stop`, `pose`, `status`, `reset`,
`fault`): it joins a running graph, sends goal requests, follows their statuses, reads the
arm's pose and the nodes' states, and calls the boards' services.

The graph is found on ``ROS_DOMAIN_ID`` (or ``--domain``) with the discovery range of
``ROS_AUTOMATIC_DISCOVERY_RANGE`` (unset: LOCALHOST, as ``umis up`` starts its graph; ``--network``:
SUBNET). The protocol is umis_control.trajectory.goal_request's; this module only moves
messages.
"""
from __future__ import annotations

import json
import os
import secrets
import time
from typing import Callable, Optional

__all__ = ['OperatorClient', 'fresh_goal_id', 'graph_environment', 'END_STATES']

END_STATES = ('succeeded', 'aborted', 'stopped', 'rejected')
CLIENT_PREFIX = 'umis_cli_'          # the client's node name: not a node of the graph
SERVICE_SETTLE_S = 1.0               # s between the services found ready and the calls (trigger)


def fresh_goal_id(prefix: str = 'umis') -> str:
    """A goal id no other client will choose: prefix, process id, 48 random bits."""
    return f'{prefix}-{os.getpid()}-{secrets.token_hex(6)}'


def graph_environment(domain: Optional[int] = None, network: Optional[bool] = None) -> dict:
    """The middleware's variables for the client (set in this process before rclpy.init):
    ``domain`` None: ROS_DOMAIN_ID (unset: 0); ``network`` None: ROS_AUTOMATIC_DISCOVERY_RANGE
    (unset: LOCALHOST, the range of ``umis up``'s graphs)."""
    env = {}
    if domain is not None:
        env['ROS_DOMAIN_ID'] = str(domain)
    if network is not None:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET' if network else 'LOCALHOST'
    elif not os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').strip():
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


class OperatorClient:
    """One node on the graph; ``spin(s)`` lets its subscriptions take what has come."""

    def __init__(self, domain: Optional[int] = None, network: Optional[bool] = None,
                 follow_signals: bool = False, board_axes=()):
        """``board_axes``: the boards whose state is read from their own status topic (its
        publisher the board: a /diagnostics entry in a board's name, which anyone may
        publish, is then not taken for it)."""
        for key, value in graph_environment(domain, network).items():
            os.environ[key] = value
        from umis_msgs_py.liveness import use_liveness_profile
        use_liveness_profile()
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock
        from umis_msgs_py import topics
        self.topics = topics
        text = os.environ.get('ROS_DOMAIN_ID', '').strip()
        try:
            self.domain = int(text) if text else 0
        except ValueError:
            raise ValueError(f'ROS_DOMAIN_ID={text!r}: not an integer') from None
        self.discovery = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        os.environ.pop('ROS_LOCALHOST_ONLY', None)     # deprecated in Jazzy (a warning)
        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context, domain_id=self.domain)
        self.node = rclpy.create_node(f'{CLIENT_PREFIX}{os.getpid()}', namespace='/umis',
                                      context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.statuses = []               # (wall time, values) of every trajectory status entry
        self.controller_status = {}
        self.controller_events = []      # the controller's statuses that carry an event (last 100)
        self.board_status = {}           # status name -> (level, message, values)
        self.board_status_stamps = {}    # a board's status name -> the stamp of the one kept
        self.status_arrival = 0.0        # monotonic time of the last controller or board status
        self.clock = []                  # (wall s, sim s), the last ones
        self.signals = {}                # topic -> the last messages (newest last)
        n = self.node
        n.create_subscription(DiagnosticArray, topics.TRAJECTORY_STATUS, self._on_status, topics.STATUS_QOS)
        n.create_subscription(DiagnosticArray, topics.CONTROLLER_STATUS, self._on_controller, topics.STATUS_QOS)
        n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics, topics.DIAGNOSTICS_QOS)
        self.board_names = {f'umis/joint_board_{a}' for a in board_axes}
        for axis in board_axes:
            n.create_subscription(DiagnosticArray, topics.board_status_topic(axis),
                                  lambda m, a=axis: self._on_board_status(a, m), topics.STATUS_QOS)
        n.create_subscription(Clock, topics.CLOCK, self._on_clock, topics.CLOCK_QOS)
        if follow_signals:
            from geometry_msgs.msg import PoseStamped
            from sensor_msgs.msg import JointState
            for msg_type, topic in ((PoseStamped, topics.CONTROLLER_TOOL_POSE),
                                    (PoseStamped, topics.REFERENCE_TOOL_POSE),
                                    (JointState, topics.CONTROLLER_JOINT_STATES),
                                    (JointState, topics.CONTROLLER_TRACKING_ERROR)):
                n.create_subscription(msg_type, topic, lambda m, t=topic: self._on_signal(t, m),
                                      topics.OBSERVED_QOS)
        self._publishers = {}            # goal id -> the publisher of its request

    # --- the graph ---------------------------------------------------------------------
    def describe(self) -> str:
        return f'ROS domain {self.domain}, discovery {self.discovery}'

    def node_names(self) -> set:
        """The graph's nodes in /umis (this client and other clients left out)."""
        return {name for name, ns in self.node.get_node_names_and_namespaces()
                if ns == '/umis' and not name.startswith(CLIENT_PREFIX)}

    def trajectory_listens(self) -> bool:
        return self.node.count_subscribers(self.topics.GOAL_REQUEST) > 0

    def spin(self, seconds: float):
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                break
            self.executor.spin_once(timeout_sec=min(0.05, left))

    def spin_until(self, predicate: Callable[[], bool], timeout: Optional[float]) -> bool:
        end = None if timeout is None else time.monotonic() + timeout
        while not predicate():
            if end is not None and time.monotonic() >= end:
                return predicate()
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def wait_for_trajectory(self, timeout: float) -> bool:
        """The trajectory node is on the graph and subscribes to the goal requests."""
        return self.spin_until(self.trajectory_listens, timeout)

    # --- goals -------------------------------------------------------------------------
    def send(self, request: dict):
        """Publish one request from a publisher of its own (reliable, transient local: a
        trajectory node that comes up or matches later still gets it while this publisher
        lives). :meth:`release` it once the goal is answered: a trajectory node started later
        must not get an answered request again (it would act on it: its table is new)."""
        from std_msgs.msg import String
        publisher = self.node.create_publisher(String, self.topics.GOAL_REQUEST, self.topics.GOAL_QOS)
        self._publishers[request['goal_id']] = publisher
        publisher.publish(String(data=json.dumps(request)))

    def release(self, goal_id: str):
        """The goal is answered (accepted or rejected): its request leaves the graph."""
        publisher = self._publishers.pop(goal_id, None)
        if publisher is not None:
            self.node.destroy_publisher(publisher)

    def goal_statuses(self, goal_id: str) -> list:
        return [v for _, v in self.statuses if v.get('goal_id') == goal_id]

    def goal_state(self, goal_id: str, states) -> Optional[dict]:
        """The goal's first status entry in ``states``, or None."""
        for v in self.goal_statuses(goal_id):
            if v.get('state') in states:
                return v
        return None

    def status_times(self, goal_id: str, state: str) -> Optional[float]:
        """Wall time (monotonic) at which the goal's ``state`` entry arrived."""
        for t, v in self.statuses:
            if v.get('goal_id') == goal_id and v.get('state') == state:
                return t
        return None

    # --- services ----------------------------------------------------------------------
    def trigger(self, services, timeout: float) -> dict:
        """std_srvs/Trigger calls, one per service, made together: for each service (success,
        message); None if no such service in ``timeout``; (None, why) if it was found but no
        reply came in ``timeout`` (the request may have been carried out: a reply the server
        could not send is lost, not refused)."""
        from std_srvs.srv import Trigger
        clients = {s: self.node.create_client(Trigger, s, qos_profile=self.topics.SERVICE_QOS)
                   for s in services}
        try:
            self.spin_until(lambda: all(c.service_is_ready() for c in clients.values()), timeout)
            ready = {s: c for s, c in clients.items() if c.service_is_ready()}
            if ready:
                # ready on this side is not yet matched on the server's: its reply writer waits
                # 100 ms for this client's reply reader and then drops the reply (rmw_fastrtps,
                # ros2/ros2#1253; CI lost some so): the servers' side gets time to match first
                self.spin(SERVICE_SETTLE_S)
            futures = {s: c.call_async(Trigger.Request()) for s, c in ready.items()}
            self.spin_until(lambda: all(f.done() for f in futures.values()), timeout)
            answers = {}
            for s in clients:
                if s not in futures:
                    answers[s] = None
                elif not futures[s].done():
                    answers[s] = (None, f'no reply within {timeout:g} s (the request may have been carried out)')
                else:
                    response = futures[s].result()
                    answers[s] = (bool(response.success), response.message)
            return answers
        finally:
            for c in clients.values():
                self.node.destroy_client(c)

    # --- subscriptions -----------------------------------------------------------------
    @staticmethod
    def _values(st) -> dict:
        return {kv.key: kv.value for kv in st.values}

    def _on_status(self, msg):
        for st in msg.status:
            self.statuses.append((time.monotonic(), self._values(st)))

    def _on_controller(self, msg):
        self.status_arrival = time.monotonic()
        for st in msg.status:
            self.controller_status = dict(self._values(st), message=st.message)
            if self.controller_status.get('event_kind'):
                self.controller_events.append(self.controller_status)
                del self.controller_events[:-100]

    def _on_diagnostics(self, msg):
        for st in msg.status:
            if st.name.startswith('umis/') and st.name not in self.board_names:
                self.board_status[st.name] = (self.topics.level_of(st), st.message, self._values(st))

    def _on_board_status(self, axis: int, msg):
        """A board's own status topic (latched: a client that comes up gets its recent history,
        oldest first, then the live ones): the newest by stamp is the board's state."""
        name = f'umis/joint_board_{axis}'
        self.status_arrival = time.monotonic()
        stamp = self.topics.stamp_to_ns(msg.header.stamp)
        if stamp < self.board_status_stamps.get(name, -1):
            return
        for st in msg.status:
            if st.name == name:
                self.board_status_stamps[name] = stamp
                self.board_status[name] = (self.topics.level_of(st), st.message, self._values(st))

    def _on_signal(self, topic: str, msg):
        import collections
        self.signals.setdefault(topic, collections.deque(maxlen=50)).append(msg)

    def _on_clock(self, msg):
        self.clock.append((time.monotonic(), self.topics.stamp_to_ns(msg.clock) * 1e-9))
        if len(self.clock) > 4000:
            del self.clock[:2000]

    def close(self):
        import rclpy
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)
