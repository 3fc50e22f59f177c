"""QoS profiles as rosbag2 (Jazzy, bag format 9) stores them in ``offered_qos_profiles``.

A profile is a plain dict with the nine keys rosbag2 writes; policies are the lower-case
names of the rmw enums, durations ``{sec, nsec}`` with rmw's infinity
``{sec: 9223372036, nsec: 854775807}``.
"""
from __future__ import annotations

import yaml

from .errors import ReaderError

__all__ = ['INFINITE_NS', 'profile', 'dump_profiles', 'load_profiles', 'HISTORY', 'RELIABILITY',
           'DURABILITY', 'LIVELINESS']

INFINITE_NS = 9223372036854775807
# rmw enum values -> the names rosbag2 writes
HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown', 4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown', 4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'}
_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
         'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


def _duration(ns) -> dict:
    ns = INFINITE_NS if ns is None or ns < 0 or ns >= INFINITE_NS else int(ns)
    sec, nsec = divmod(ns, 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def profile(history: int, depth: int, reliability: int, durability: int, deadline_ns=None,
            lifespan_ns=None, liveliness: int = 1, liveliness_lease_ns=None,
            avoid_ros_namespace_conventions: bool = False) -> dict:
    """A profile dict from rmw enum values and durations in ns (None or 0: infinite)."""
    def dur(ns):
        return _duration(None if not ns else ns)
    return {'history': HISTORY.get(int(history), 'unknown'), 'depth': int(depth),
            'reliability': RELIABILITY.get(int(reliability), 'unknown'),
            'durability': DURABILITY.get(int(durability), 'unknown'),
            'deadline': dur(deadline_ns), 'lifespan': dur(lifespan_ns),
            'liveliness': LIVELINESS.get(int(liveliness), 'unknown'),
            'liveliness_lease_duration': dur(liveliness_lease_ns),
            'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}


def dump_profiles(profiles: list) -> str:
    return yaml.safe_dump([{k: p[k] for k in _KEYS} for p in profiles], sort_keys=False).strip()


def load_profiles(text: str, where: str = '') -> list:
    """Profiles from ``offered_qos_profiles`` YAML (enum names or rmw integers)."""
    if not text:
        return []
    try:
        items = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ReaderError(f'{where}: offered_qos_profiles is not YAML: {exc}') from None
    if not isinstance(items, list):
        raise ReaderError(f'{where}: offered_qos_profiles is not a list')
    out = []
    for item in items:
        if not isinstance(item, dict) or not all(k in item for k in ('history', 'reliability', 'durability')):
            raise ReaderError(f'{where}: a QoS profile lacks history/reliability/durability')
        p = dict(item)
        for key, names in (('history', HISTORY), ('reliability', RELIABILITY),
                           ('durability', DURABILITY), ('liveliness', LIVELINESS)):
            if isinstance(p.get(key), int):
                p[key] = names.get(p[key], 'unknown')
        out.append(p)
    return out
