"""The recorder's decisions, without ROS: which topics, which QoS, what was lost.

The node shell (:mod:`umis_sim.recorder_node`) asks the graph for topics and publishers and
hands the answers here; writing goes through :class:`umis_msgs_py.bag.writer.RecordingWriter`.
"""
from __future__ import annotations

import re
import struct
from dataclasses import dataclass

from umis_msgs_py import names as N
from umis_msgs_py.bag import RecordingError

__all__ = ['TopicSelection', 'subscription_policy', 'TopicCounter', 'StreamGaps', 'Progress',
           'stamp_kind', 'stamp_ns', 'cycle_index', 'default_periodic', 'DEFAULT_PERIOD']


@dataclass
class TopicSelection:
    """All topics, or a list and/or a regular expression; minus an exclusion expression."""
    topics: tuple = ()
    pattern: str = ''
    exclude: str = ''

    def __post_init__(self):
        self.topics = tuple(t for t in self.topics if t)
        for t in self.topics:
            if not t.startswith('/'):
                raise RecordingError(f'topics: {t!r} is not an absolute topic name (start it with /)')
        try:
            self._pattern = re.compile(self.pattern) if self.pattern else None
            self._exclude = re.compile(self.exclude) if self.exclude else None
        except re.error as exc:
            raise RecordingError(f'topic pattern: {exc}') from None

    @property
    def everything(self) -> bool:
        return not self.topics and self._pattern is None

    def wants(self, topic: str) -> bool:
        if self._exclude is not None and self._exclude.search(topic):
            return False
        if self.everything:
            return True
        return topic in self.topics or (self._pattern is not None and bool(self._pattern.search(topic)))


def subscription_policy(offered: list) -> dict:
    """The recorder's request against the publishers' offers (as rosbag2 adapts it).

    Reliable only if every publisher is reliable (a reliable reader does not match a
    best-effort writer); transient local only if every publisher offers it (then late
    joiners' latched messages are recorded too).
    """
    if not offered:
        return {'reliability': 'reliable', 'durability': 'volatile'}
    reliable = all(p['reliability'] == 'reliable' for p in offered)
    latched = all(p['durability'] == 'transient_local' for p in offered)
    return {'reliability': 'reliable' if reliable else 'best_effort',
            'durability': 'transient_local' if latched else 'volatile'}


@dataclass
class TopicCounter:
    """Per topic: messages received and written."""
    received: int = 0
    written: int = 0


# --- gaps in the periodic streams ------------------------------------------------------------
#
# In lockstep every hot topic carries one message per controller cycle, stamped with the
# cycle's sim instant (header.stamp, or the Time itself for /clock); the drive topics
# (std_msgs/*MultiArray) carry the plant's cycle index in layout.data_offset instead. A jump
# of more than one cycle between consecutive stamps is a gap: messages that were published
# and never reached the recorder (its subscription queue overflowed) or were never published.

DEFAULT_PERIOD = 0.0025
WINDOW_REPORT_LIMIT = 100       # gap windows listed per topic in the report (all are counted)
WINDOW_KEEP_LIMIT = 10000       # windows held per topic (for late messages to fill them)
RESTART_CYCLES = 400            # a stamp this many cycles back: the stream started again

_STAMPED_FIRST_FIELDS = frozenset({'std_msgs/msg/Header', 'builtin_interfaces/msg/Time'})
_LAYOUT_FIRST_FIELD = 'std_msgs/msg/MultiArrayLayout'
_STAMP_LE = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')
_U32_LE = struct.Struct('<I')
_U32_BE = struct.Struct('>I')


DEFAULT_PERIODIC_TOPICS = frozenset({
    N.CLOCK, N.PLANT_FRAME, N.PLANT_JOINT_STATES, N.BOARDS_STATE, N.BOARDS_DRIVE,
    N.EFFORT_COMMAND, N.CONTROLLER_JOINT_STATES, N.CONTROLLER_TRACKING_ERROR,
    N.CONTROLLER_TOOL_POSE, N.REFERENCE})
_BOARD_TOPIC = re.compile(r'^/umis/joint_board_\d+/(state|drive)$')


def default_periodic(topic: str) -> bool:
    """The topics that carry one message per controller cycle (in the graph's lockstep)."""
    return topic in DEFAULT_PERIODIC_TOPICS or bool(_BOARD_TOPIC.match(topic))


def stamp_kind(type_name: str, definition: str):
    """'stamp' (first field a Header or a Time), 'cycle' (a MultiArray: layout.data_offset is
    the cycle index) or None (the type carries no instant: its gaps cannot be seen)."""
    from umis_msgs_py.bag.msgdef import parse_definitions
    try:
        fields = parse_definitions(type_name, definition).get(type_name) or []
    except RecordingError:
        return None
    if not fields or fields[0][2] is not None:
        return None
    if fields[0][1] in _STAMPED_FIRST_FIELDS:
        return 'stamp'
    if fields[0][1] == _LAYOUT_FIRST_FIELD:
        return 'cycle'
    return None


def stamp_ns(data) -> int | None:
    """The instant of a message whose first field is a std_msgs/Header or a Time, from its
    raw CDR bytes (encapsulation header, then sec int32 and nanosec uint32); None if the
    bytes are too short or not plain CDR."""
    if len(data) < 12 or data[0] != 0 or data[1] > 1:
        return None
    sec, nsec = (_STAMP_LE if data[1] else _STAMP_BE).unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


def cycle_index(data) -> int | None:
    """layout.data_offset of a std_msgs/*MultiArray from its raw CDR bytes (None: unreadable).

    The layout is dim (a sequence of {string label, uint32 size, uint32 stride}), then the
    uint32 data_offset; CDR aligns each uint32 to 4 bytes counted from the end of the 4-byte
    encapsulation header (so also in the whole buffer).
    """
    n = len(data)
    if n < 12 or data[0] != 0 or data[1] > 1:
        return None
    u32 = _U32_LE if data[1] else _U32_BE
    try:
        count = u32.unpack_from(data, 4)[0]
        if count > (n - 8) // 12:                  # a dimension takes 12 bytes at least
            return None
        pos = 8
        for _ in range(count):
            pos = ((pos + 4 + u32.unpack_from(data, pos)[0] + 3) & ~3) + 8   # label, size, stride
        return u32.unpack_from(data, pos)[0]
    except struct.error:
        return None


class StreamGaps:
    """The instants one periodic topic's messages carry, against the cycle grid.

    :meth:`add` takes each received message's instant (ns) and returns how many instants it
    found missing (0 normally). Consecutive instants are consecutive cycles (a stream that
    runs ahead of the clock is fine); the same instant again is a duplicate; an earlier one is
    out of order (if it lies in a gap, the gap shrinks: it was late, not lost); one more than
    ``RESTART_CYCLES`` back is a new start (a restarted publisher), not a gap.
    """

    __slots__ = ('period_ns', 'half', 'last', 'first', 'missing', 'duplicates', 'out_of_order',
                 'restarts', 'unreadable', 'windows', 'window_count', 'checked', 'last_gap')

    def __init__(self, period_ns: int):
        if period_ns <= 0:
            raise RecordingError(f'cycle period: expected > 0 ns, got {period_ns}')
        self.period_ns = int(period_ns)
        self.half = self.period_ns // 2
        self.last = None            # the latest cycle index seen
        self.first = None
        self.missing = 0
        self.duplicates = 0
        self.out_of_order = 0
        self.restarts = 0
        self.unreadable = 0         # messages whose instant could not be read
        self.windows = []           # [first missing index, last missing index], in order
        self.window_count = 0       # windows found (more than the list holds past its limit)
        self.checked = 0            # messages whose instant was read
        self.last_gap = None        # (first, last) missing index of the latest gap found

    def add(self, stamp: int) -> int:
        self.checked += 1
        i = (stamp + self.half) // self.period_ns
        last = self.last
        if last is not None and i == last + 1:
            self.last = i
            return 0
        return self._irregular(i)

    def add_index(self, index: int) -> int:
        """A message that carries its cycle index (k), not its instant."""
        return self.add(index * self.period_ns)

    def _irregular(self, i: int) -> int:
        last = self.last
        if last is None:
            self.first = self.last = i
            return 0
        if i == last:
            self.duplicates += 1
            return 0
        if i > last:
            n = i - last - 1
            self.missing += n
            self.window_count += 1
            self.last_gap = (last + 1, i - 1)
            if len(self.windows) < WINDOW_KEEP_LIMIT:
                self.windows.append([last + 1, i - 1])
            self.last = i
            return n
        if last - i > RESTART_CYCLES:
            self.restarts += 1
            self.last = i
            return 0
        self.out_of_order += 1
        self._fill(i)
        return 0

    def _fill(self, i: int):
        """A late message at index i: if a gap held it, the gap loses that instant."""
        w = self.windows
        for j in range(len(w) - 1, -1, -1):
            a, b = w[j]
            if b < i:
                return
            if a <= i:
                self.missing -= 1
                if a == b:
                    del w[j]
                    self.window_count -= 1
                elif i == a:
                    w[j][0] = a + 1
                elif i == b:
                    w[j][1] = b - 1
                else:
                    w[j:j + 1] = [[a, i - 1], [i + 1, b]]
                    self.window_count += 1
                return

    def window_times(self, limit: int = WINDOW_REPORT_LIMIT) -> list:
        """The first ``limit`` gaps: sim times (s) of their first and last missing instants."""
        p = self.period_ns
        return [{'start': a * p / 1e9, 'end': b * p / 1e9, 'missing': b - a + 1}
                for a, b in self.windows[:limit]]

    def summary(self) -> dict:
        return {'missing': self.missing, 'gaps': self.window_count, 'windows': self.window_times(),
                'duplicates': self.duplicates, 'out_of_order': self.out_of_order,
                'restarts': self.restarts, 'unreadable': self.unreadable,
                'first': None if self.first is None else self.first * self.period_ns / 1e9,
                'last': None if self.last is None else self.last * self.period_ns / 1e9}


class Progress:
    """The instant up to which every progress topic has been received: the least, over the
    topics that are present, of the latest instant received on each.

    :meth:`update` (per message, plain int arithmetic) returns the new value when it
    advances past the last one returned, else None; nothing before every present topic has
    been received once. The value never goes back (a topic that joins late and lags holds it
    until it catches up).
    """

    def __init__(self):
        self.slots = {}             # topic -> index in latest
        self.latest = []            # per slot: latest instant (ns) or None
        self.present = []           # per slot: the topic has a publisher
        self.current = None         # the least latest over the present slots (None: not all seen)
        self.value = None           # the last value returned (monotonic)

    def add_topic(self, topic: str) -> int:
        if topic not in self.slots:
            self.slots[topic] = len(self.latest)
            self.latest.append(None)
            self.present.append(True)
            self.current = None
            self._recompute()
        return self.slots[topic]

    def set_present(self, topic: str, present: bool):
        """A topic whose publishers are all gone stops holding the value (and comes back with them)."""
        i = self.slots.get(topic)
        if i is not None and self.present[i] != present:
            self.present[i] = present
            return self._recompute()
        return None

    def update(self, slot: int, stamp: int):
        latest = self.latest
        old = latest[slot]
        if old is not None and stamp <= old:
            return None
        latest[slot] = stamp
        current = self.current
        if current is not None and old is not None and old > current:
            return None             # not the laggard: the least is unchanged
        return self._recompute()

    def _recompute(self):
        low = None
        for s, p in zip(self.latest, self.present):
            if p:
                if s is None:
                    self.current = None
                    return None
                if low is None or s < low:
                    low = s
        self.current = low
        if low is not None and (self.value is None or low > self.value):
            self.value = low
            return low
        return None
