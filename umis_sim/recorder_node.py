"""The recorder node: every topic of the graph (or a list / pattern) into MCAP, raw bytes.

Subscriptions are raw (the CDR bytes as DDS delivers them), one per topic, made as topics
appear (checked every ``discovery_period`` wall seconds). Log time is the graph's sim time
(the last /clock) when ``use_sim_time`` is true, else the wall clock; publish time is the
DDS source timestamp. Chunks are closed and flushed every ``flush_period`` wall seconds
(at most 1 s: what a SIGKILL can lose). SIGINT/SIGTERM finish the file. At exit the counts
(received and written, per topic) go to the log, into the file as
the metadata record ``umis_recorder``, and to ``report`` (JSON) if given. A message the
recorder's subscription queue had to drop shows as received < published: compare the counts
with the publishers' (the tests and ``bench/bench_recorder.py`` do).
"""
from __future__ import annotations

import importlib
import json
import os
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from umis_msgs_py import topics as T
from umis_msgs_py.bag import RecordingError, qos as bag_qos
from umis_msgs_py.bag.schema import message_definition, type_hash
from umis_msgs_py.bag.writer import CHUNK_SIZE, RecordingWriter
from umis_msgs_py.params import StartupError, declare
from umis_msgs_py.runner import spin_node
from umis_sim.recorder import TopicCounter, TopicSelection, subscription_policy

__all__ = ['RecorderNode', 'main', 'default_output']


EARLY_LIMIT = 20000         # messages held back waiting for the first /clock


def default_output() -> str:
    return time.strftime('umis_%Y%m%d_%H%M%S.mcap')


def message_class(type_name: str):
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _offered(info) -> dict:
    q = info.qos_profile
    return bag_qos.profile(q.history.value, q.depth, q.reliability.value, q.durability.value,
                           q.deadline.nanoseconds, q.lifespan.nanoseconds, q.liveliness.value,
                           q.liveliness_lease_duration.nanoseconds,
                           q.avoid_ros_namespace_conventions)


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__('recorder', namespace='/umis', **kwargs)
        output = declare(self, 'output', '', 'MCAP file to write (empty: umis_<date>_<time>.mcap here)')
        topics = declare(self, 'topics', [''], "topics to record ([''] with no pattern: all)")
        pattern = declare(self, 'pattern', '', 'regular expression of topics to record (with or without topics)')
        exclude = declare(self, 'exclude', '', 'regular expression of topics never to record')
        compression = declare(self, 'compression', 'zstd', "chunk compression: 'zstd', 'lz4' or 'none'")
        chunk_size = declare(self, 'chunk_size', CHUNK_SIZE, 'bytes of messages per chunk before it is closed')
        self.flush_period = declare(self, 'flush_period', 0.5,
                                    'wall seconds between chunk flushes (at most 1: what a crash can lose)')
        split_size = declare(self, 'split_size_mb', 0.0, 'start a new file past this many MB (0: never)')
        split_duration = declare(self, 'split_duration', 0.0, 'start a new file every this many seconds of log time (0: never)')
        discovery = declare(self, 'discovery_period', 0.5, 'wall seconds between looks for new topics')
        depth = declare(self, 'queue_depth', 2000, 'history depth of each recording subscription')
        self.report_path = declare(self, 'report', '', 'JSON file for the counts at exit (empty: none; must not exist)')
        if self.report_path and os.path.exists(self.report_path):
            raise StartupError(f'parameter report: {self.report_path} exists already (nothing was overwritten)')
        self.sim_time = self.get_parameter('use_sim_time').value
        if not 0.0 < self.flush_period <= 1.0:
            raise StartupError(f'parameter flush_period: expected 0 < value <= 1 s, got {self.flush_period}')
        if discovery <= 0 or depth < 1 or chunk_size < 1024:
            raise StartupError('parameters discovery_period > 0, queue_depth >= 1, chunk_size >= 1024 expected')
        try:
            self.selection = TopicSelection(tuple(topics), pattern, exclude)
            self.writer = RecordingWriter(output or default_output(), compression, chunk_size,
                                          int(split_size * 1e6), split_duration)
        except RecordingError as exc:
            raise StartupError(str(exc)) from None
        self.depth = int(depth)
        self.counters = {}             # topic -> TopicCounter
        self.skipped = {}              # topic -> reason
        self.subscriptions_by_topic = {}
        self.now_ns = None             # sim time: the last /clock (None: none yet)
        self.early = []                # (channel, counter, data) received before the first /clock
        self.failed = None             # why writing stopped early, if it did
        self.started = time.monotonic()
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.flush_period, self.writer.flush, clock=wall)
        self.create_timer(discovery, self.discover, clock=wall)
        self.discover()
        self.get_logger().info(f'recording to {self.writer.files[0]} '
                               f'({"all topics" if self.selection.everything else "selected topics"}, '
                               f'log time: {"sim" if self.sim_time else "wall"})')

    # --- discovery -----------------------------------------------------------------------
    def discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscriptions_by_topic or topic in self.skipped:
                continue
            if not self.selection.wants(topic):
                if topic == T.CLOCK and self.sim_time:      # the log time, not recorded
                    self._subscribe(topic, types[0], record=False)
                continue
            if len(types) != 1:
                self._skip(topic, f'published with several types {types}')
                continue
            self._subscribe(topic, types[0])

    def _skip(self, topic, reason):
        self.skipped[topic] = reason
        self.get_logger().error(f'not recording {topic}: {reason}')

    def _subscribe(self, topic: str, type_name: str, record: bool = True):
        if topic in self.subscriptions_by_topic:
            return
        pubs = self.get_publishers_info_by_topic(topic)
        if not pubs:
            return                      # a subscriber-only topic: wait for a publisher
        try:
            cls = message_class(type_name)
            definition = message_definition(type_name)
        except (ImportError, AttributeError, ValueError, RecordingError) as exc:
            self._skip(topic, f'type {type_name} unavailable ({exc})')
            return
        offered = [_offered(p) for p in pubs]
        hashes = {str(p.topic_type_hash) for p in pubs if str(getattr(p, 'topic_type_hash', ''))
                  .startswith('RIHS01_')}
        thash = hashes.pop() if len(hashes) == 1 else type_hash(type_name)
        policy = subscription_policy(offered)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                         reliability=ReliabilityPolicy.RELIABLE if policy['reliability'] == 'reliable'
                         else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if policy['durability'] == 'transient_local'
                         else DurabilityPolicy.VOLATILE)
        is_clock = topic == T.CLOCK and self.sim_time
        if not record:
            def on_clock(data):
                if len(data) >= 12:
                    self._take_clock(data)
            self.subscriptions_by_topic[topic] = self.create_subscription(cls, topic, on_clock, qos, raw=True)
            return
        try:
            info = self.writer.add_channel(topic, type_name, definition,
                                           bag_qos.dump_profiles(offered), thash)
        except RecordingError as exc:
            self._skip(topic, str(exc))
            return
        counter = self.counters.setdefault(topic, TopicCounter())
        writer, sim = self.writer, self.sim_time

        # rclpy 7.1.6's EventsExecutor fails on callbacks that take the message info
        # ("null argument to internal routine"), and the other executors cost 4x the CPU per
        # message: so no source timestamps; publish time = log time, as rosbag2 did up to Iron.
        def on_message(data):
            if is_clock and len(data) >= 12:
                self._take_clock(data)
            counter.received += 1
            if sim and self.now_ns is None:        # before the first /clock: kept until it comes
                self._early(info, counter, data)
                return
            log_time = self.now_ns if sim else time.time_ns()
            try:
                writer.write(info, log_time, log_time, data)
            except (RecordingError, OSError, ValueError) as exc:
                self._fail(exc)
                return
            counter.written += 1

        self.subscriptions_by_topic[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self.get_logger().info(f'recording {topic} [{type_name}]')

    def _take_clock(self, data):
        self.now_ns = int.from_bytes(data[4:8], 'little', signed=True) * 1_000_000_000 \
            + int.from_bytes(data[8:12], 'little')
        if self.early:
            self._write_early(self.now_ns)

    def _early(self, info, counter, data):
        self.early.append((info, counter, data))
        if len(self.early) >= EARLY_LIMIT:
            self.get_logger().warn(f'{EARLY_LIMIT} messages and no /clock yet: writing them at log time 0')
            self._write_early(0)

    def _fail(self, exc):
        """The file cannot take more (a split part, a full disk): stop, keep what is written."""
        if self.failed is None:
            self.failed = str(exc)
            self.get_logger().error(f'recording stopped: {exc}')
            rclpy.try_shutdown()

    def _write_early(self, log_time: int):
        """Messages that came before the first /clock: at that clock's time, in arrival order."""
        for info, counter, data in self.early:
            self.writer.write(info, log_time, log_time, data)
            counter.written += 1
        self.early = []

    # --- the end -------------------------------------------------------------------------
    def counts(self) -> dict:
        per_topic = {t: {'received': c.received, 'written': c.written}
                     for t, c in sorted(self.counters.items())}
        return {'received': sum(c.received for c in self.counters.values()),
                'written': sum(c.written for c in self.counters.values()),
                'topics': per_topic, 'skipped': dict(self.skipped),
                'wall_seconds': round(time.monotonic() - self.started, 3)}

    def finish(self):
        if self.early and not self.writer.closed:
            print(f'recorder: no /clock ever came; {len(self.early)} messages written at log time 0 '
                  f'(record with --wall-time for a graph without sim time)', file=sys.stderr)
            self._write_early(0)
        counts = self.counts()
        files = self.writer.close({'umis_recorder': {
            'received': counts['received'], 'written': counts['written'],
            'topics': json.dumps(counts['topics'])}})
        counts['files'] = files
        if self.failed:
            counts['failed'] = self.failed
        line = (f'recorder: received {counts["received"]}, written {counts["written"]}, '
                f'on {len(self.counters)} topics into {", ".join(files)}')
        print(line, file=sys.stderr, flush=True)
        if self.report_path:
            with open(self.report_path, 'x') as f:
                json.dump(counts, f, indent=1)
        return counts


def main(args=None):
    return spin_node(RecorderNode, 'recorder', on_exit=lambda node: node.finish(), args=args)


if __name__ == '__main__':
    sys.exit(main())
