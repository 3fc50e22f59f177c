"""Who may publish on the graph's command and data topics, and the check of a topic's
publishers against it (no ROS imports: the node shells ask the middleware, this decides).

rclpy gives no publisher identity per message (its MessageInfo has timestamps and sequence
numbers only), so a subscriber cannot tell one publisher's message from another's. What it
can know is the topic's publisher list (``get_publishers_info_by_topic``: node name and
namespace). A topic's data is trusted while every publisher on it is a node the graph names
for it and there is at most one: otherwise every message on it is refused (the subscriber
cannot tell the good ones apart) until that is true again.

Cost: the shell takes its subscription's matched-publisher count per message (about 2 us:
``bench/bench_trust.py``; the graph's ``count_publishers`` costs 10x that); the full list is
asked for only when the count changes (and on the shells' liveness timer,
so that a rogue replacing a publisher between two messages is still seen within a check
period).

Not covered: a rogue that takes the exact node name of the expected publisher *after* that
publisher has left (the list then looks right). DDS Security (signed participants) is what
closes that; see the README's trust section.
"""
from __future__ import annotations

from typing import Callable, Iterable, Optional

from . import names as N

__all__ = ['PublisherCheck', 'expected_publishers', 'node_name', 'UNNAMED']

UNNAMED = '(unnamed node)'      # a publisher discovery has matched or listed but not named yet


def node_name(namespace: str, name: str) -> str:
    """A node's full name, as the graph spec names it: '/umis/controller' (a node discovery has
    not named yet: '(unnamed node)', a stranger as well)."""
    if 'UNKNOWN' in name or 'UNKNOWN' in namespace:
        return UNNAMED
    return f'{namespace.rstrip("/")}/{name}'


def expected_publishers(topic: str, dof: int) -> tuple:
    """The nodes the graph (umis_control.graph_spec) lets publish on ``topic``, by full name:
    the controller's commands, the trajectory node's reference, the plant's frame, the
    boards' reports, drives and statuses. A topic not listed: () (no check)."""
    fixed = {N.EFFORT_COMMAND: ('/umis/controller',), N.REFERENCE: ('/umis/trajectory',),
             N.PLANT_FRAME: ('/umis/plant',), N.BOARDS_STATE: ('/umis/joint_boards',),
             N.BOARDS_DRIVE: ('/umis/joint_boards',)}
    if topic in fixed:
        return fixed[topic]
    for axis in range(1, dof + 1):
        if topic in (N.board_state_topic(axis), N.board_drive_topic(axis),
                     N.board_status_topic(axis)):
            return (f'/umis/joint_board_{axis}',)
    return ()


class PublisherCheck:
    """One subscribed topic's publishers against the ones the graph names for it.

    :meth:`update` with the publisher count (per message) and a way to list the publishers'
    full node names (called only when the count changed, or with ``force``). :attr:`refused`
    says why the topic's data is refused ('' while trusted); :meth:`update` returns a note
    when that changes (detection: the publishers by name; clearance)."""

    def __init__(self, topic: str, allowed: Iterable[str], what: str = ''):
        self.topic = topic
        self.allowed = tuple(allowed)
        self.what = what or 'data'
        self.count = -1                 # the count the verdict is for (-1: none yet)
        self.publishers: tuple = ()
        self.refused = ''
        self.detections = 0

    def verdict(self, publishers) -> str:
        """Why ``publishers`` (full node names) cannot be trusted ('' if they can)."""
        strangers = [p for p in publishers if p not in self.allowed]
        if not strangers and len(publishers) <= 1:
            return ''
        listed = ', '.join(publishers)
        only = ' or '.join(self.allowed) or 'nobody'
        why = (f'{", ".join(strangers)} not a publisher the graph names' if strangers
               else 'more than one publisher')
        return (f'{self.topic}: {len(publishers)} publishers ({listed}): {why}; only {only} '
                f'may publish {self.what}: all of it refused')

    def update(self, count: int, list_publishers: Callable[[], list],
               force: bool = False) -> Optional[str]:
        """The verdict for ``count`` publishers (the subscription's matched publishers: 0, none
        yet, the last verdict stands); a note if it changed, else None. One publisher that
        discovery has not named yet: no verdict (asked again at the next message: at start-up
        the graph's own publisher is often matched before it is named); more matched than
        listed: the missing ones are strangers (unnamed)."""
        if count == self.count and not force:
            return None
        if count <= 0:
            self.count = count
            return None
        publishers = tuple(list_publishers())
        if count == 1 and (not publishers or publishers == (UNNAMED,)):
            self.count = -1
            return None
        self.count = count
        self.publishers = publishers + (UNNAMED,) * (count - len(publishers))
        # one matched publisher and no stranger listed: trusted, whatever else the graph's
        # listing holds for a moment (under load it can list an endpoint twice or late)
        named_strangers = [p for p in publishers if p not in self.allowed and p != UNNAMED]
        reason = '' if count == 1 and not named_strangers else self.verdict(self.publishers)
        if reason == self.refused:
            return None
        self.refused = reason
        if reason:
            self.detections += 1
            return reason
        return (f'{self.topic}: only {", ".join(self.publishers)} publishes again: '
                f'{self.what} taken again')
