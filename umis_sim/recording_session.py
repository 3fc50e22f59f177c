"""One recording, without ROS: the recorder node's parameters, topics and per-message path.

The node shell (:mod:`umis_sim.recorder_node`) declares :data:`RECORDER_PARAMETERS`, asks the
graph for topics and publishers, and hands the answers to a :class:`RecordingSession`:

- :meth:`RecordingSession.consider` says what to do with a topic seen for the first time
  (record it, take the log time from it, or nothing); :meth:`RecordingSession.add_topic` and
  :meth:`RecordingSession.add_clock` return the QoS to ask for and the callable that takes each
  message's raw CDR bytes (the subscription's callback as it is: nothing in between).
- :meth:`RecordingSession.poll` (each discovery period) tells which progress topics have
  publishers, and writes the gap lines held back by the throttle.
- :meth:`RecordingSession.finish` closes the file and returns the counts and the exit lines.

The session reports through three hooks: ``on_progress(ns)`` (the value to publish on
/umis/recorder/progress), ``log(level, text)`` (level 'info', 'warn' or 'error') and ``stop()``
(the file takes no more: the node shuts down). Log times are ns: the last /clock
(sim time) or the wall clock (``time.time_ns``).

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

import json
import os
import re
import time
from typing import Callable, NamedTuple, Optional

from umis_msgs_py import names as N
from umis_msgs_py.bag import RecordingError, qos as bag_qos
from umis_msgs_py.bag.schema import message_definition, type_hash
from umis_msgs_py.bag.writer import CHUNK_SIZE, RecordingWriter
from umis_msgs_py.parameters import Parameter, ParameterSchema
from umis_sim.recorder import (DEFAULT_PERIOD, Progress, StreamGaps, TopicCounter, TopicSelection,
                               cycle_index, default_periodic, stamp_kind, stamp_ns,
                               subscription_policy)

__all__ = ['RecordingSession', 'Subscribed', 'RECORDER_PARAMETERS', 'EARLY_LIMIT', 'GAP_LOG_PERIOD',
           'RECORD', 'CLOCK_ONLY', 'default_output', 'topic_set']

EARLY_LIMIT = 20000         # messages held back waiting for the first /clock
GAP_LOG_PERIOD = 1.0        # wall seconds between two log lines about gaps
RECORD, CLOCK_ONLY = 'record', 'clock'      # what :meth:`RecordingSession.consider` answers
_WRITE_ERRORS = (RecordingError, OSError, ValueError)


def default_output() -> str:
    return time.strftime('umis_%Y%m%d_%H%M%S.mcap')


def _absolute(none_allowed: bool):
    """A check of a list parameter of topic names ('' entries ignored; ['none'] if allowed)."""
    def check(values) -> Optional[str]:
        values = [v for v in values if v]
        if none_allowed and values == ['none']:
            return None
        bad = [t for t in values if not t.startswith('/')]
        return f'{bad[0]!r} is not an absolute topic name (start it with /)' if bad else None
    return check


def _regex(value: str) -> Optional[str]:
    try:
        re.compile(value)
    except re.error as exc:
        return f'not a regular expression ({exc})'
    return None


def _above_zero(value) -> Optional[str]:
    return None if value > 0 else f'expected > 0 s, got {value}'


def _flush_period(value) -> Optional[str]:
    return None if 0.0 < value <= 1.0 else f'expected 0 < value <= 1 s, got {value}'


def _new_file(path: str) -> Optional[str]:
    return f'{path} exists already (nothing was overwritten)' if path and os.path.exists(path) else None


RECORDER_PARAMETERS = ParameterSchema(
    Parameter('output', '', 'MCAP file to write (empty: umis_<date>_<time>.mcap here)'),
    Parameter('topics', [''], "topics to record ([''] with no pattern: all)", check=_absolute(False)),
    Parameter('pattern', '', 'regular expression of topics to record (with or without topics)', check=_regex),
    Parameter('exclude', '', 'regular expression of topics never to record', check=_regex),
    Parameter('compression', 'zstd', "chunk compression: 'zstd', 'lz4' or 'none'",
              choices=('zstd', 'lz4', 'none')),
    Parameter('chunk_size', CHUNK_SIZE, 'bytes of messages per chunk before it is closed', low=1024),
    Parameter('flush_period', 0.5, 'wall seconds between chunk flushes (at most 1: what a crash can lose)',
              low=0.0, high=1.0, check=_flush_period),
    Parameter('split_size_mb', 0.0, 'start a new file past this many MB (0: never)', low=0.0),
    Parameter('split_duration', 0.0, 'start a new file every this many seconds of log time (0: never)',
              low=0.0),
    Parameter('discovery_period', 0.5, 'wall seconds between looks for new topics', check=_above_zero),
    Parameter('queue_depth', 2000, 'history depth of each recording subscription', low=1),
    Parameter('report', '', 'JSON file for the counts at exit (empty: none; must not exist)', check=_new_file),
    Parameter('periodic_topics', [''],
              "topics with one message per cycle_period, checked for gaps in their stamps "
              "(['']: the graph's hot topics: /clock, plant, boards, controller, reference; "
              "['none']: none)", check=_absolute(True)),
    Parameter('cycle_period', DEFAULT_PERIOD,
              'sim seconds between two messages of a periodic topic (the controller cycle)',
              check=_above_zero),
    Parameter('progress_topics', [''],
              f"topics whose least latest stamp is published on {N.RECORDER_PROGRESS} "
              "(['']: the periodic topics with a header stamp; ['none']: no progress)",
              check=_absolute(True)))


def topic_set(values):
    """A list parameter of topic names: None for the default (['']), () for ['none']."""
    values = [v for v in values if v]
    if not values:
        return None
    return frozenset() if values == ['none'] else frozenset(values)


class Subscribed(NamedTuple):
    """A topic taken: the QoS to ask for, the per-message callable, whether it feeds progress."""
    policy: dict                 # {'reliability': ..., 'durability': ...}
    receive: Callable            # receive(data): one message's raw CDR bytes
    progress: bool


def _take_time(data) -> int:
    return int.from_bytes(data[4:8], 'little', signed=True) * 1_000_000_000 \
        + int.from_bytes(data[8:12], 'little')


class RecordingSession:
    """What one recorder run decides and counts; ``params``: :data:`RECORDER_PARAMETERS`
    validated. ``writer`` defaults to a :class:`RecordingWriter` on ``params.output``."""

    def __init__(self, params, sim_time: bool, on_progress: Callable = lambda ns: None,
                 log: Callable = lambda level, text: None, stop: Callable = lambda: None,
                 writer=None, early_limit: int = EARLY_LIMIT,
                 wall_ns: Callable = time.time_ns, monotonic: Callable = time.monotonic):
        self.params, self.sim_time, self.log, self.stop = params, bool(sim_time), log, stop
        self.on_progress = on_progress
        self.early_limit, self.wall_ns, self.monotonic = early_limit, wall_ns, monotonic
        self.period_ns = int(round(params.cycle_period * 1e9))
        self.periodic = topic_set(params.periodic_topics)
        self.progress_topics = topic_set(params.progress_topics)
        self.selection = TopicSelection(tuple(params.topics), params.pattern, params.exclude)
        self.writer = writer if writer is not None else RecordingWriter(
            params.output or default_output(), params.compression, params.chunk_size,
            int(params.split_size_mb * 1e6), params.split_duration)
        self.counters = {}             # topic -> TopicCounter
        self.skipped = {}              # topic -> reason
        self.taken = set()             # topics subscribed (recorded, or the log time's /clock)
        self.now_ns = None             # sim time: the last /clock (None: none yet)
        self.early = []                # (channel, counter, data) received before the first /clock
        self.failed = None             # why writing stopped early, if it did
        self.gaps = {}                 # periodic topic -> StreamGaps
        self.unchecked = {}            # periodic topic -> why its gaps cannot be seen
        self.gap_log = {}              # topic -> [missing, first ns, last ns] not yet logged
        self.gap_logged_at = None      # wall time of the last log line about gaps
        self.progress = Progress()
        self.started = monotonic()

    def opening_line(self) -> str:
        return (f'recording to {self.writer.files[0]} '
                f'({"all topics" if self.selection.everything else "selected topics"}, '
                f'log time: {"sim" if self.sim_time else "wall"})')

    # --- discovery -----------------------------------------------------------------------
    def consider(self, topic: str, types) -> Optional[str]:
        """A topic of the graph: RECORD, CLOCK_ONLY (the log time, not recorded) or None
        (taken already, skipped, or not wanted)."""
        if topic in self.taken or topic in self.skipped:
            return None
        if topic == N.RECORDER_PROGRESS and topic not in self.selection.topics:
            return None                 # the recorders' back-pressure signal: not part of the run
        if not self.selection.wants(topic):
            return CLOCK_ONLY if topic == N.CLOCK and self.sim_time else None
        if len(types) != 1:
            self.skip(topic, f'published with several types {types}')
            return None
        return RECORD

    def skip(self, topic: str, reason: str):
        self.skipped[topic] = reason
        self.log('error', f'not recording {topic}: {reason}')

    def type_unavailable(self, topic: str, type_name: str, exc: Exception):
        self.skip(topic, f'type {type_name} unavailable ({exc})')

    def add_clock(self, offered: list) -> Subscribed:
        """The /clock of the log time, not recorded."""
        self.taken.add(N.CLOCK)
        return Subscribed(subscription_policy(offered), self.take_clock, False)

    def add_topic(self, topic: str, type_name: str, offered: list, hashes=()) -> Optional[Subscribed]:
        """A topic to record, with its publishers' QoS offers (``bag.qos.profile`` dicts) and
        type hashes (RIHS01 ones count); None if it cannot be (logged, in :attr:`skipped`)."""
        try:
            definition = message_definition(type_name)
        except (ImportError, AttributeError, ValueError, RecordingError) as exc:
            self.type_unavailable(topic, type_name, exc)
            return None
        rihs = {h for h in hashes if str(h).startswith('RIHS01_')}
        try:
            info = self.writer.add_channel(topic, type_name, definition, bag_qos.dump_profiles(offered),
                                           rihs.pop() if len(rihs) == 1 else type_hash(type_name))
        except RecordingError as exc:
            self.skip(topic, str(exc))
            return None
        self.taken.add(topic)
        read, kind = self._instant_reader(type_name, definition)
        gaps = slot = None
        if self._is_periodic(topic):
            if read is None:
                self.unchecked[topic] = f'{type_name} carries no stamp nor cycle index'
                self.log('warn', f'{topic}: listed as periodic, but its gaps cannot be seen: '
                                 f'{self.unchecked[topic]}')
            else:
                gaps = self.gaps.setdefault(topic, StreamGaps(self.period_ns))
        if self._is_progress(topic, kind):
            if read is None:
                self.log('warn', f'{topic}: listed as a progress topic, but {type_name} '
                                 'carries no stamp: left out of the progress')
            else:
                slot = self.progress.add_topic(topic)
        receive = self._receiver(topic, info, read, gaps, slot)
        checks = [w for w, on in (('gaps checked', gaps is not None), ('progress', slot is not None)) if on]
        self.log('info', f'recording {topic} [{type_name}]' + (f' ({", ".join(checks)})' if checks else ''))
        return Subscribed(subscription_policy(offered), receive, slot is not None)

    def poll(self, present: dict):
        """Each discovery period: ``present`` {progress topic: has publishers}; the progress is
        published if that moves it (a topic without publishers holds nobody back)."""
        for topic in self.progress.slots:
            value = self.progress.set_present(topic, present.get(topic, True))
            if value is not None:
                self.on_progress(value)
        self.log_gaps()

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

    # --- each message ----------------------------------------------------------------------
    def _receiver(self, topic, info, read, gaps, slot):
        counter = self.counters.setdefault(topic, TopicCounter())
        writer, sim, wall_ns, progress = self.writer, self.sim_time, self.wall_ns, self.progress
        publish = self.on_progress
        is_clock = topic == N.CLOCK and sim
        track = read is not None and (gaps is not None or slot is not None)

        # rclpy 7.1.6's EventsExecutor fails on callbacks that take the message info
        # ("null argument to internal routine"), and the other executors cost 4x the CPU per
        # message: so no source timestamps; publish time = log time, as rosbag2 did up to Iron.
        def receive(data):
            if is_clock:
                self.take_clock(data)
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
                            publish(value)
            if sim:
                log_time = self.now_ns
                if log_time is None:               # before the first /clock: kept until it comes
                    self._early(info, counter, data)
                    return
            else:
                log_time = wall_ns()
            if self.failed is not None:            # the file takes no more: counted, not written
                return
            try:
                writer.write(info, log_time, log_time, data)
            except _WRITE_ERRORS as exc:
                self._fail(exc)
                return
            counter.written += 1
        return receive

    def take_clock(self, data):
        """A /clock message's raw bytes: the log time from now on (the held messages at it)."""
        if len(data) >= 12:
            self.now_ns = _take_time(data)
            if self.early:
                self._write_early(self.now_ns)

    def _early(self, info, counter, data):
        self.early.append((info, counter, data))
        if len(self.early) >= self.early_limit:
            self.log('warn', f'{self.early_limit} messages and no /clock yet: writing them at log time 0')
            self._write_early(0)

    def _write_early(self, log_time: int):
        """Messages that came before the first /clock: at that clock's time, in arrival order."""
        early, self.early = self.early, []
        if self.failed is not None:
            return
        for info, counter, data in early:
            try:
                self.writer.write(info, log_time, log_time, data)
            except _WRITE_ERRORS as exc:
                self._fail(exc)
                return
            counter.written += 1

    def _fail(self, exc):
        """The file cannot take more (a split part, a full disk): stop, keep what is written."""
        if self.failed is None:
            self.failed = str(exc)
            self.log('error', f'recording stopped: {exc}')
            self.stop()

    # --- gaps --------------------------------------------------------------------------------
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
        self.log_gaps()

    def log_gaps(self):
        """The gaps found since the last line, in one error line (none within GAP_LOG_PERIOD)."""
        if not self.gap_log:
            return
        now = self.monotonic()
        if self.gap_logged_at is not None and now - self.gap_logged_at < GAP_LOG_PERIOD:
            return
        p = self.period_ns * 1e-9
        parts = [f'{topic}: {n} (sim {a * p:.4f}..{b * p:.4f} s)'
                 for topic, (n, a, b) in sorted(self.gap_log.items())]
        total = sum(self.gaps[t].missing for t in self.gaps)
        self.log('error', f'messages missing (gaps in the cycle stamps: lost data) on '
                          f'{"; ".join(parts)}; {total} missing so far (queue_depth '
                          f'{self.params.queue_depth}: the recorder may be falling behind)')
        self.gap_log = {}
        self.gap_logged_at = now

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
                'wall_seconds': round(self.monotonic() - self.started, 3)}

    def finish(self):
        """Close the file (with the metadata record ``umis_recorder``), write the report if
        asked; returns (counts, the lines for stderr: a note on held messages, the exit line)."""
        lines = []
        if self.early and not self.writer.closed:
            lines.append(f'recorder: no /clock ever came; {len(self.early)} messages written at log '
                         f'time 0 (record with --wall-time for a graph without sim time)')
            self._write_early(0)
        counts = self.counts()
        try:
            files = self.writer.close({'umis_recorder': {
                'received': counts['received'], 'written': counts['written'],
                'missing': counts['missing'], 'missing_by_topic': json.dumps(counts['missing_by_topic']),
                'periodic': json.dumps(counts['periodic']), 'cycle_period': counts['cycle_period'],
                'topics': json.dumps(counts['topics'])}})
        except _WRITE_ERRORS as exc:          # the file had failed already: its summary is lost
            self._fail(exc)
            files = list(self.writer.files)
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
        lines.append(line)
        if self.params.report:
            with open(self.params.report, 'x') as f:
                json.dump(counts, f, indent=1)
        return counts, lines
