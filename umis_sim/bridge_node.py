"""The Foxglove bridge node (`umis bridge`): the graph's topics, live, on a Foxglove WebSocket server.

A shell around :class:`umis_sim.foxglove_bridge.FoxgloveBridge`: it declares the parameters
(:data:`~umis_sim.foxglove_bridge.BRIDGE_PARAMETERS`), advertises every topic of the graph as
it appears (or the listed ones), subscribes to a topic (raw CDR bytes, QoS matched to the
publishers' offers as the recorder does) once a Foxglove client subscribes to its channel,
and forwards each message. /clock is always taken (the log time of the unstamped topics, and
the server's time). Bad start-up (port taken, unknown topic): the
process prints why and exits 2.
"""
from __future__ import annotations

import os
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from umis_msgs_py import names as N
from umis_msgs_py.message_types import message_class
from umis_msgs_py.params import StartupError, declare_schema
from umis_msgs_py.runner import spin_node
from umis_sim.foxglove_bridge import (BRIDGE_PARAMETERS, BridgeError, FoxgloveBridge,
                                      channel_spec, check_topic_names, is_graph_topic)
from umis_sim.recorder import subscription_policy
from umis_sim.recorder_node import _offered

__all__ = ['BridgeNode', 'main']


class BridgeNode(Node):

    def __init__(self, **kwargs):
        super().__init__('foxglove_bridge', namespace='/umis', **kwargs)
        params = declare_schema(self, BRIDGE_PARAMETERS)
        self.depth = params.queue_depth
        requested = [t for t in params.topics if t]
        try:
            self.topics = self._check(requested, params.topic_wait) if requested else None
            self.bridge = FoxgloveBridge(params.host, params.port, params.server_name,
                                         on_change=self._on_change)
        except BridgeError as exc:
            raise StartupError(str(exc)) from None
        self.subscribed = {}
        self.pending = {}            # topic -> (class, spec, QoS): advertised, no ROS subscription yet
        self.skipped = set()
        self.waiting_logged = False
        self.started = time.monotonic()
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(params.discovery_period, self.discover, clock=wall)
        # a topic's ROS subscription is made once a Foxglove client subscribes to its channel
        # (as foxglove_bridge does): an idle bridge costs the graph nothing but /clock
        self.create_timer(0.05, self.take_wanted, clock=wall)
        what = ', '.join(self.topics) if self.topics else 'every topic of the graph, as it appears'
        print(f'umis bridge: Foxglove WebSocket server on {self.bridge.url} '
              f'(ROS domain {os.environ.get("ROS_DOMAIN_ID", "0")}); bridging {what}. In Foxglove: '
              f'Open connection > Foxglove WebSocket > {self.bridge.url}. Ctrl-C stops it.',
              flush=True)
        self.discover()

    def _check(self, requested, wait_s: float) -> list:
        """The listed topics: graph names pass at once; any other must show up on the ROS graph
        within ``wait_s`` wall seconds."""
        deadline = time.monotonic() + wait_s
        while True:
            present = {t for t, _ in self.get_topic_names_and_types()}
            if all(is_graph_topic(t) or t in present for t in requested) or time.monotonic() >= deadline:
                return check_topic_names(requested, present)
            time.sleep(0.1)

    def _on_change(self, what: str, topic: str, n: int):
        self.get_logger().info(f'a Foxglove client {what} {topic} ({n} subscription(s) now)')

    def discover(self):
        names = self.get_topic_names_and_types()
        wanted = set(self.topics) if self.topics is not None else None
        for topic, types in names:
            if topic in self.subscribed or topic in self.pending or topic in self.skipped:
                continue
            if topic != N.CLOCK and wanted is not None and topic not in wanted:
                continue
            self._subscribe(topic, types)
        if (self.topics and not self.waiting_logged and time.monotonic() - self.started > 5.0):
            missing = [t for t in self.topics if t not in self.subscribed and t not in self.pending]
            if missing:
                self.waiting_logged = True
                self.get_logger().warning(f'no publisher yet of {", ".join(missing)}: waiting')

    def _subscribe(self, topic: str, types):
        pubs = self.get_publishers_info_by_topic(topic)
        if not pubs:
            return                      # a subscriber-only topic (a goal): wait for a publisher
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{topic}: several types {types}; bridging {type_name}')
        forward = topic == N.CLOCK and (self.topics is None or N.CLOCK in self.topics)
        try:
            cls = message_class(type_name)
            spec = channel_spec(topic, type_name) if topic != N.CLOCK or forward else None
        except (ImportError, AttributeError, ValueError, BridgeError) as exc:
            self.skipped.add(topic)
            self.get_logger().warning(f'{topic}: not bridged, type {type_name} unavailable ({exc})')
            return
        if spec is not None:
            self.bridge.add(spec)
        policy = subscription_policy([_offered(p) for p in pubs])
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                         reliability=ReliabilityPolicy.RELIABLE if policy['reliability'] == 'reliable'
                         else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL
                         if policy['durability'] == 'transient_local' else DurabilityPolicy.VOLATILE)
        if topic == N.CLOCK:
            self._create(topic, cls, spec, qos)
        else:
            self.pending[topic] = (cls, spec, qos)
            self.get_logger().info(f'advertised {topic} ({type_name}, log time: {spec.time_source})')

    def take_wanted(self):
        if not self.pending:
            return
        wanted = self.bridge.subscriptions()
        for topic in [t for t in self.pending if t in wanted]:
            self._create(topic, *self.pending.pop(topic))

    def _create(self, topic: str, cls, spec, qos):
        if topic == N.CLOCK:
            bridge, forward = self.bridge, spec is not None

            def receive(data):
                bridge.on_clock(data)
                if forward:
                    bridge.forward(topic, data)
        else:
            def receive(data, forward=self.bridge.forward):
                forward(topic, data)
        events = SubscriptionEventCallbacks(matched=lambda info: self._matched(topic, info))
        self.subscribed[topic] = self.create_subscription(cls, topic, receive, qos, raw=True,
                                                          event_callbacks=events)
        self.get_logger().info(f'bridging {topic} (log time: {spec.time_source if spec else "-"})')

    def _matched(self, topic: str, info):
        # the DDS match itself (the graph's topic list can show a publisher not yet matched)
        self.get_logger().info(f'{topic}: {info.current_count} publisher(s) matched')

    def finish(self):
        self.bridge.stop()


def main(args=None):
    return spin_node(BridgeNode, 'umis bridge', on_exit=lambda node: node.finish(), args=args)


if __name__ == '__main__':
    sys.exit(main())
