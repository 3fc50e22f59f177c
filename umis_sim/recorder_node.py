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

Gaps: on the ``periodic_topics`` (one message per ``cycle_period`` of sim time, stamped with
its instant; the drive topics carry the cycle index) every received message's instant is
checked against the previous one (:class:`umis_sim.recorder.StreamGaps`): instants skipped
are counted as missing, with their windows, and logged as errors when found (at most one
line a second); duplicates and out-of-order instants are counted apart. The figures go into
the counts, the metadata record and the exit line: a gap is never silent.

Progress (lockstep back-pressure): on ``/umis/recorder/progress`` (rosgraph_msgs/Clock) the
sim time up to which every present ``progress_topics`` topic has been received, i.e. the
least over those topics of the latest instant received on each; published each time it
advances, nothing before each of them has been received once.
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
from rosgraph_msgs.msg import Clock as ClockMessage

from umis_msgs_py import topics as T
from umis_msgs_py.bag import RecordingError, qos as bag_qos
from umis_msgs_py.bag.schema import message_definition, type_hash
from umis_msgs_py.bag.writer import CHUNK_SIZE, RecordingWriter
from umis_msgs_py.message_types import message_class
from umis_msgs_py.params import StartupError, declare
from umis_msgs_py.runner import spin_node
from umis_sim.recorder import (DEFAULT_PERIOD, Progress, StreamGaps, TopicCounter, TopicSelection,
                                cycle_index, default_periodic, stamp_kind, stamp_ns,
                                subscription_policy)

__all__ = ['RecorderNode', 'main', 'default_output']


EARLY_LIMIT = 20000         # messages held back waiting for the first /clock
GAP_LOG_PERIOD = 1.0        # wall seconds between two log lines about gaps
PROGRESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


def default_output() -> str:
    return time.strftime('umis_%Y%m%d_%H%M%S.mcap')


def _topic_set(values, name: str):
    """A list parameter of topic names: None for the default ([''] ), () for ['none']."""
    values = [v for v in values if v]
    if not values:
        return None
    if values == ['none']:
        return frozenset()
    for t in values:
        if not t.startswith('/'):
            raise StartupError(f'parameter {name}: {t!r} is not an absolute topic name (start it with /)')
    return frozenset(values)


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
        periodic = declare(self, 'periodic_topics', [''],
                           "topics with one message per cycle_period, checked for gaps in their stamps "
                           "(['']: the graph's hot topics: /clock, plant, boards, controller, reference; "
                           "['none']: none)")
        period = declare(self, 'cycle_period', DEFAULT_PERIOD,
                         'sim seconds between two messages of a periodic topic (the controller cycle)')
        progress = declare(self, 'progress_topics', [''],
                           f"topics whose least latest stamp is published on {T.RECORDER_PROGRESS} "
                           "(['']: the periodic topics with a header stamp; ['none']: no progress)")
        if self.report_path and os.path.exists(self.report_path):
            raise StartupError(f'parameter report: {self.report_path} exists already (nothing was overwritten)')
        self.sim_time = self.get_parameter('use_sim_time').value
        if not 0.0 < self.flush_period <= 1.0:
            raise StartupError(f'parameter flush_period: expected 0 < value <= 1 s, got {self.flush_period}')
        if discovery <= 0 or depth < 1 or chunk_size < 1024:
            raise StartupError('parameters discovery_period > 0, queue_depth >= 1, chunk_size >= 1024 expected')
        if not period > 0.0:
            raise StartupError(f'parameter cycle_period: expected > 0 s, got {period}')
        self.period_ns = int(round(period * 1e9))
        self.periodic = _topic_set(periodic, 'periodic_topics')
        self.progress_topics = _topic_set(progress, 'progress_topics')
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
        self.gaps = {}                 # periodic topic -> StreamGaps
        self.unchecked = {}            # periodic topic -> why its gaps cannot be seen
        self.gap_log = {}              # topic -> [missing, first ns, last ns] not yet logged
        self.gap_logged_at = None      # wall time of the last log line about gaps
        self.progress = Progress()
        self.progress_msg = ClockMessage()
        self.pub_progress = None       # made with the first progress topic's subscription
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
            if topic == T.RECORDER_PROGRESS and topic not in self.selection.topics:
                continue                # the recorders' back-pressure signal: not part of the run
            if not self.selection.wants(topic):
                if topic == T.CLOCK and self.sim_time:      # the log time, not recorded
                    self._subscribe(topic, types[0], record=False)
                continue
            if len(types) != 1:
                self._skip(topic, f'published with several types {types}')
                continue
            self._subscribe(topic, types[0])
        for topic in self.progress.slots:        # a topic without publishers holds nobody back
            value = self.progress.set_present(topic, self.count_publishers(topic) > 0)
            if value is not None:
                self._publish_progress(value)
        self._log_gaps()

    def _is_periodic(self, topic: str) -> bool:
        return default_periodic(topic) if self.periodic is None else topic in self.periodic

    def _is_progress(self, topic: str, kind: str) -> bool:
        if self.progress_topics is None:
            return kind == 'stamp' and self._is_periodic(topic)
        return topic in self.progress_topics     # (['none']: the empty set)

    def _instant_reader(self, type_name: str, definition: str):
        """(read(data) -> instant ns or None, kind) for the gap check and progress of a topic."""
        kind = stamp_kind(type_name, definition)
        if kind == 'stamp':
            return stamp_ns, kind
        if kind == 'cycle':
            period = self.period_ns

            def read_cycle(data):
                k = cycle_index(data)
                return None if k is None else k * period
            return read_cycle, kind
        return None, None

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
        read, kind = self._instant_reader(type_name, definition)
        gaps = slot = None
        if self._is_periodic(topic):
            if read is None:
                self.unchecked[topic] = f'{type_name} carries no stamp nor cycle index'
                self.get_logger().warn(f'{topic}: listed as periodic, but its gaps cannot be seen: '
                                       f'{self.unchecked[topic]}')
            else:
                gaps = self.gaps.setdefault(topic, StreamGaps(self.period_ns))
        if self._is_progress(topic, kind):
            if read is None:
                self.get_logger().warn(f'{topic}: listed as a progress topic, but {type_name} '
                                       'carries no stamp: left out of the progress')
            else:
                if self.pub_progress is None:   # a recorder of no progress topic holds nobody back
                    self.pub_progress = self.create_publisher(ClockMessage, T.RECORDER_PROGRESS,
                                                              PROGRESS_QOS)
                slot = self.progress.add_topic(topic)
        track = read is not None and (gaps is not None or slot is not None)
        progress = self.progress

        # rclpy 7.1.6's EventsExecutor fails on callbacks that take the message info
        # ("null argument to internal routine"), and the other executors cost 4x the CPU per
        # message: so no source timestamps; publish time = log time, as rosbag2 did up to Iron.
        def on_message(data):
            if is_clock and len(data) >= 12:
                self._take_clock(data)
            counter.received += 1
            if track:
                instant = read(data)
                if instant is None:
                    if gaps is not None:
                        gaps.unreadable += 1
                else:
                    if gaps is not None and gaps.add(instant):
                        self._gap_found(topic, gaps)
                    if slot is not None:
                        value = progress.update(slot, instant)
                        if value is not None:
                            self._publish_progress(value)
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
        checks = [w for w, on in (('gaps checked', gaps is not None), ('progress', slot is not None)) if on]
        self.get_logger().info(f'recording {topic} [{type_name}]'
                               + (f' ({", ".join(checks)})' if checks else ''))

    # --- gaps and progress -----------------------------------------------------------------
    def _publish_progress(self, value: int):
        msg = self.progress_msg
        msg.clock.sec, msg.clock.nanosec = divmod(value, 1_000_000_000)
        self.pub_progress.publish(msg)

    def _gap_found(self, topic: str, gaps: StreamGaps):
        """Messages are missing on a periodic topic: lost data, to the log at once (at most a
        line a second; what comes in between goes in the next line)."""
        a, b = gaps.last_gap
        entry = self.gap_log.get(topic)
        if entry is None:
            self.gap_log[topic] = [b - a + 1, a, b]
        else:
            entry[0] += b - a + 1
            entry[2] = b
        now = time.monotonic()
        if self.gap_logged_at is None or now - self.gap_logged_at >= GAP_LOG_PERIOD:
            self._log_gaps(now)

    def _log_gaps(self, now=None):
        if not self.gap_log:
            return
        now = time.monotonic() if now is None else now
        if self.gap_logged_at is not None and now - self.gap_logged_at < GAP_LOG_PERIOD:
            return
        p = self.period_ns * 1e-9
        parts = [f'{topic}: {n} (sim {a * p:.4f}..{b * p:.4f} s)'
                 for topic, (n, a, b) in sorted(self.gap_log.items())]
        total = sum(self.gaps[t].missing for t in self.gaps)
        self.get_logger().error(f'messages missing (gaps in the cycle stamps: lost data) on '
                                f'{"; ".join(parts)}; {total} missing so far (queue_depth '
                                f'{self.depth}: the recorder may be falling behind)')
        self.gap_log = {}
        self.gap_logged_at = now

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
        """The counts, per topic and in all; on the periodic topics also their gaps (missing
        messages, their windows in sim seconds, duplicates, out-of-order instants)."""
        per_topic = {}
        for t, c in sorted(self.counters.items()):
            per_topic[t] = {'received': c.received, 'written': c.written}
            if t in self.gaps:
                per_topic[t].update(self.gaps[t].summary())
        missing = {t: g.missing for t, g in sorted(self.gaps.items()) if g.missing}
        value = self.progress.value
        return {'received': sum(c.received for c in self.counters.values()),
                'written': sum(c.written for c in self.counters.values()),
                'missing': sum(missing.values()), 'missing_by_topic': missing,
                'topics': per_topic, 'skipped': dict(self.skipped),
                'periodic': sorted(self.gaps), 'unchecked': dict(self.unchecked),
                'cycle_period': self.period_ns / 1e9,
                'progress': {'topics': sorted(self.progress.slots),
                             'last': None if value is None else value / 1e9},
                'wall_seconds': round(time.monotonic() - self.started, 3)}

    def finish(self):
        if self.early and not self.writer.closed:
            print(f'recorder: no /clock ever came; {len(self.early)} messages written at log time 0 '
                  f'(record with --wall-time for a graph without sim time)', file=sys.stderr)
            self._write_early(0)
        counts = self.counts()
        files = self.writer.close({'umis_recorder': {
            'received': counts['received'], 'written': counts['written'],
            'missing': counts['missing'], 'missing_by_topic': json.dumps(counts['missing_by_topic']),
            'periodic': json.dumps(counts['periodic']), 'cycle_period': counts['cycle_period'],
            'topics': json.dumps(counts['topics'])}})
        counts['files'] = files
        if self.failed:
            counts['failed'] = self.failed
        line = (f'recorder: received {counts["received"]}, written {counts["written"]}, '
                f'on {len(self.counters)} topics into {", ".join(files)}')
        if counts['missing']:
            line += (f'; MISSING {counts["missing"]} messages (gaps in the cycle stamps: lost data) on '
                     + ', '.join(f'{t} ({n} in {self.gaps[t].window_count} gaps)'
                                 for t, n in counts['missing_by_topic'].items()))
        elif self.gaps:
            line += f'; no gaps on the {len(self.gaps)} periodic topics'
        print(line, file=sys.stderr, flush=True)
        if self.report_path:
            with open(self.report_path, 'x') as f:
                json.dump(counts, f, indent=1)
        return counts


def main(args=None):
    return spin_node(RecorderNode, 'recorder', on_exit=lambda node: node.finish(), args=args)


if __name__ == '__main__':
    sys.exit(main())
