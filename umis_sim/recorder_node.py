"""The recorder node: every topic of the graph (or a list / pattern) into MCAP, raw bytes.

Subscriptions are raw (the CDR bytes as DDS delivers them), one per topic, made as topics
appear (checked every ``discovery_period`` wall seconds). Log time is the graph's sim time
(the last /clock) when ``use_sim_time`` is true, else the wall clock; publish time is the
log time (as rosbag2 up to Iron: the callbacks get no message info). Chunks are closed and
flushed every ``flush_period`` wall seconds (at most 1 s: what a SIGKILL can lose).
SIGINT/SIGTERM finish the file. At exit the counts (received and written, per topic) go to
the log, into the file as the metadata record ``umis_recorder``, and to ``report`` (JSON) if
given. A message the
recorder's subscription queue had to drop shows as received < published: compare the counts
with the publishers' (the tests and ``bench/bench_recorder.py`` do).

What is recorded, counted and published (gaps, progress) is decided by
:class:`umis_sim.recording_session.RecordingSession`; this node declares its parameters
(:data:`~umis_sim.recording_session.RECORDER_PARAMETERS`), makes the subscriptions and
publishes and logs what the session returns.
"""
from __future__ import annotations

import sys

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMessage

from umis_msgs_py import topics as T
from umis_msgs_py.bag import RecordingError, qos as bag_qos
from umis_msgs_py.message_types import message_class
from umis_msgs_py.params import StartupError, declare_schema
from umis_msgs_py.runner import spin_node
from umis_sim.recording_session import (CLOCK_ONLY, RECORDER_PARAMETERS, RecordingSession,
                                        default_output)

__all__ = ['RecorderNode', 'main', 'default_output']


PROGRESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


def _offered(info) -> dict:
    q = info.qos_profile
    return bag_qos.profile(q.history.value, q.depth, q.reliability.value, q.durability.value,
                           q.deadline.nanoseconds, q.lifespan.nanoseconds, q.liveliness.value,
                           q.liveliness_lease_duration.nanoseconds,
                           q.avoid_ros_namespace_conventions)


class RecorderNode(Node):
    """The shell of a :class:`RecordingSession`: topics and publishers in, raw subscriptions
    made, progress published, the session's lines logged."""

    def __init__(self, **kwargs):
        super().__init__('recorder', namespace='/umis', **kwargs)
        params = declare_schema(self, RECORDER_PARAMETERS)
        try:
            self.session = RecordingSession(params, self.get_parameter('use_sim_time').value,
                                            on_progress=self._publish_progress, log=self._log,
                                            stop=rclpy.try_shutdown)
        except RecordingError as exc:
            raise StartupError(str(exc)) from None
        self.writer = self.session.writer
        self.depth = params.queue_depth
        self.subscriptions_by_topic = {}
        self.progress_msg = ClockMessage()
        self.pub_progress = None       # made with the first progress topic's subscription
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(params.flush_period, self.writer.flush, clock=wall)
        self.create_timer(params.discovery_period, self.discover, clock=wall)
        self.discover()
        self.get_logger().info(self.session.opening_line())

    def _log(self, level: str, text: str):
        if level == 'error':        # one call site per severity (rclpy's logger insists)
            self.get_logger().error(text)
        elif level == 'warn':
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def discover(self):
        for topic, types in self.get_topic_names_and_types():
            what = self.session.consider(topic, types)
            if what is not None:
                self._subscribe(topic, types[0], what == CLOCK_ONLY)
        self.session.poll({t: self.count_publishers(t) > 0 for t in self.session.progress.slots})

    def _subscribe(self, topic: str, type_name: str, clock_only: bool):
        pubs = self.get_publishers_info_by_topic(topic)
        if not pubs:
            return                      # a subscriber-only topic: wait for a publisher
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            self.session.type_unavailable(topic, type_name, exc)
            return
        offered = [_offered(p) for p in pubs]
        if clock_only:
            taken = self.session.add_clock(offered)
        else:
            taken = self.session.add_topic(topic, type_name, offered,
                                           [str(getattr(p, 'topic_type_hash', '')) for p in pubs])
        if taken is None:
            return
        if taken.progress and self.pub_progress is None:   # no progress topic: nobody held back
            self.pub_progress = self.create_publisher(ClockMessage, T.RECORDER_PROGRESS, PROGRESS_QOS)
        policy = taken.policy
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                         reliability=ReliabilityPolicy.RELIABLE if policy['reliability'] == 'reliable'
                         else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if policy['durability'] == 'transient_local'
                         else DurabilityPolicy.VOLATILE)
        self.subscriptions_by_topic[topic] = self.create_subscription(cls, topic, taken.receive, qos, raw=True)

    def _publish_progress(self, value: int):
        msg = self.progress_msg
        msg.clock.sec, msg.clock.nanosec = divmod(value, 1_000_000_000)
        self.pub_progress.publish(msg)

    def finish(self) -> dict:
        counts, lines = self.session.finish()
        for line in lines:
            print(line, file=sys.stderr, flush=True)
        return counts


def main(args=None):
    return spin_node(RecorderNode, 'recorder', on_exit=lambda node: node.finish(), args=args)


if __name__ == '__main__':
    sys.exit(main())
