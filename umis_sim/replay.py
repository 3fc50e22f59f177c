"""What a replay publishes and when, without ROS: topics, window, pacing, QoS choice.

Times: ``start`` and ``end`` are seconds from the recording's first message. ``rate`` 1 is
real speed, 2 twice as fast, 0 as fast as possible. The recorded /clock is not replayed:
the replay publishes its own /clock from the log times (the recording's sim time).
:class:`ReplayPacer` says when each message and /clock tick is due; the caller passes the
wall clock in (``now``, seconds of any monotonic clock) and does the sleeping.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from umis_msgs_py.bag import RecordingError
from umis_msgs_py.bag.reader import Recording
from umis_msgs_py.parameters import Parameter, ParameterSchema

__all__ = ['ReplayPlan', 'plan_replay', 'publisher_policy', 'ReplayPacer', 'Step',
           'REPLAY_PARAMETERS']

# the replay node's parameters (umis_sim.replay_node), validated once at start-up
REPLAY_PARAMETERS = ParameterSchema(
    Parameter('file', '', 'the MCAP recording to replay',
              check=lambda v: None if v else 'a recording is needed (-p file:=PATH.mcap)'),
    Parameter('topics', [''], "topics to replay ([''] : all)"),
    Parameter('start', 0.0, 'seconds from the first message where replay starts', low=0.0),
    Parameter('end', -1.0, 'seconds from the first message where it ends (<0: the end)'),
    Parameter('rate', 1.0, 'speed: 1 real time, 2 twice as fast, 0 as fast as possible', low=0.0),
    Parameter('clock', True, 'publish /clock from the log times'),
    Parameter('delay', 1.0, 'wall seconds to let subscribers match before the first message', low=0.0),
    Parameter('wait_for_subscribers', False, 'before the delay, wait until every replayed topic '
              'has a subscriber'),
    Parameter('wait_timeout', 30.0, 'wall seconds to wait for the subscribers', low=0.0),
    Parameter('clock_rate', 100.0, 'Hz of /clock between messages when replaying sparse topics '
              '(0: at message times only)', low=0.0),
)

CLOCK = '/clock'


@dataclass
class ReplayPlan:
    topics: list               # TopicInfo to publish
    start_ns: int
    end_ns: int
    rate: float

    def wall_offset(self, log_time: int) -> float:
        """Wall seconds after the replay's start at which ``log_time`` is due (0 rate: now)."""
        return 0.0 if self.rate == 0 else (log_time - self.start_ns) * 1e-9 / self.rate

    def pacer(self, *, clock: bool = True, clock_rate: float = 0.0) -> ReplayPacer:
        """The pacer of this window (see :class:`ReplayPacer`)."""
        return ReplayPacer(self, clock=clock, clock_rate=clock_rate)


class Step(NamedTuple):
    """One thing to publish at ``time_ns`` (log time): a /clock of that time if ``clock``,
    then the message if ``message``."""
    time_ns: int
    clock: bool
    message: bool


class ReplayPacer:
    """When to publish: the steps of each message, and how long to wait for each.

    ``clock``: /clock is published (at each new log time); ``clock_rate`` Hz of extra /clock
    ticks across the gaps between messages, so sim time keeps moving on sparse topics (0:
    none; none either at rate 0). Use: :meth:`start` once with the wall time of the first
    message, then for each message in log-time order, for each step of :meth:`steps`, wait
    :meth:`wait` seconds and publish what the step says.
    """

    def __init__(self, plan: ReplayPlan, *, clock: bool = True, clock_rate: float = 0.0):
        if not clock_rate >= 0:
            raise RecordingError(f'clock rate: expected >= 0 Hz (0: at message times only), got {clock_rate}')
        self.plan = plan
        self.clock = bool(clock)
        self.tick_ns = int(1e9 / clock_rate) if clock and clock_rate > 0 and plan.rate > 0 else 0
        self.wall0 = None              # wall seconds of the replay's start
        self.last_clock = None         # log time of the last /clock step (None: none yet)

    def start(self, now: float):
        """The replay starts at wall time ``now`` (s): ``plan.start_ns`` is due then."""
        self.wall0 = float(now)
        self.last_clock = None

    def due(self, time_ns: int) -> float:
        """The wall time (s, the clock of :meth:`start`) at which ``time_ns`` is due."""
        if self.wall0 is None:
            raise RuntimeError('replay pacer: not started; call start(now) first')
        return self.wall0 + self.plan.wall_offset(time_ns)

    def wait(self, time_ns: int, now: float) -> float:
        """Seconds to wait from ``now`` until ``time_ns`` is due (0 if it is already)."""
        return max(0.0, self.due(time_ns) - now)

    def steps(self, log_time: int):
        """The steps for a message at ``log_time``: the /clock ticks of the gap since the last
        /clock, then the message (with its /clock if the time is new). A generator: the
        caller may stop between steps (a shutdown)."""
        if self.tick_ns and self.last_clock is not None:
            tick = self.last_clock + self.tick_ns
            while tick < log_time:
                self.last_clock = tick
                yield Step(tick, True, False)
                tick += self.tick_ns
        new_clock = self.clock and log_time != self.last_clock
        if new_clock:
            self.last_clock = log_time
        yield Step(log_time, new_clock, True)


def plan_replay(recording: Recording, topics=(), start: float = None, end: float = None,
                rate: float = 1.0, publish_clock: bool = True) -> ReplayPlan:
    if not (rate >= 0) or rate != rate:
        raise RecordingError(f'rate: expected >= 0 (0: as fast as possible), got {rate}')
    topics = [t for t in topics if t]
    unknown = [t for t in topics if t not in recording.topics]
    if unknown:
        raise RecordingError(f'{recording.path}: no topic {", ".join(unknown)} in the recording '
                             f'(it has: {", ".join(sorted(recording.topics))})')
    chosen = [recording.topics[t] for t in (topics or sorted(recording.topics))]
    if publish_clock:
        chosen = [i for i in chosen if i.topic != CLOCK]
    if not chosen:
        raise RecordingError(f'{recording.path}: nothing to replay')
    span = recording.end_ns - recording.start_ns

    def offset(s):        # ns from the first message; past either end by 1 ns at most (1e308 s)
        return int(round(max(-span - 1, min(span + 1, s * 1e9))))
    t0 = recording.start_ns + offset(start or 0.0)
    t1 = recording.end_ns if end is None else recording.start_ns + offset(end)
    if start is not None and t0 > recording.end_ns:
        raise RecordingError(f'window: start {start} s is after the end of the recording '
                             f'({recording.duration:.3f} s)')
    if t1 < t0:
        raise RecordingError(f'window: end {end} s is before start {start} s')
    return ReplayPlan(chosen, t0, t1, float(rate))


def publisher_policy(offered: list) -> dict:
    """The replay publisher's QoS: the recorded publishers' (the first if several).

    Reliability and durability as recorded (latched topics stay latched, with the recorded
    depth or 10: discovery does not carry the depth). Volatile topics get a deep history
    (1000): a replay faster than real time must be able to resend what a busy reader missed,
    which a reliable writer keeping only the last 10 cannot.
    """
    if not offered:
        return {'history': 'keep_last', 'depth': 1000, 'reliability': 'reliable', 'durability': 'volatile'}
    p = offered[0]
    latched = p.get('durability') == 'transient_local'
    depth = int(p.get('depth') or 0)
    return {'history': 'keep_all' if p.get('history') == 'keep_all' else 'keep_last',
            'depth': (depth or 10) if latched else max(depth, 1000),
            'reliability': 'best_effort' if p.get('reliability') == 'best_effort' else 'reliable',
            'durability': 'transient_local' if latched else 'volatile'}
