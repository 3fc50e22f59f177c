"""What a replay publishes and when, without ROS: topics, window, pacing, QoS choice.

Times: ``start`` and ``end`` are seconds from the recording's first message. ``rate`` 1 is
real speed, 2 twice as fast, 0 as fast as possible. The recorded /clock is not replayed:
the replay publishes its own /clock from the log times (the recording's sim time).
"""
from __future__ import annotations

from dataclasses import dataclass

from umis_msgs_py.bag import RecordingError
from umis_msgs_py.bag.reader import Recording

__all__ = ['ReplayPlan', 'plan_replay', 'publisher_policy']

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
    t0 = recording.start_ns + int(round((start or 0.0) * 1e9))
    t1 = recording.end_ns if end is None else recording.start_ns + int(round(end * 1e9))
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
