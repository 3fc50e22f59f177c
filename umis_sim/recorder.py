"""The recorder's decisions, without ROS: which topics, which QoS, what was lost.

The node shell (:mod:`umis_sim.recorder_node`) asks the graph for topics and publishers and
hands the answers here; writing goes through :class:`umis_msgs_py.bag.writer.RecordingWriter`.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from umis_msgs_py.bag import RecordingError

__all__ = ['TopicSelection', 'subscription_policy', 'TopicCounter']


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
