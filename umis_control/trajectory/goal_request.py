"""The goal-request protocol of ``/umis/trajectory/goal``, without ROS: parsing, checking,
and acting on each goal id once.

A request is a ``std_msgs/String`` whose ``data`` is one JSON object:

* ``goal_id``: chosen by the client, 1-64 characters of ``[A-Za-z0-9_.:-]``; every status
  entry of the goal carries it;
* exactly one of

  - ``"move": NAME``: a named move of the description (``moves:``);
  - ``"joints": [q1, ..., q6]`` (DH angles, rad), optional ``"duration": S`` (s, > 0);
  - ``"pose": [x, y, z, phi, theta, psi]`` (m; the seed's Euler X-Y-Z angles (3.13)-(3.18),
    as ``umis fk`` prints them, rad), optional ``"duration": S``;
  - ``"via": [POINT, ...]``: via points, each ``{"joints": [...], "time": T}`` or
    ``{"pose": [x, y, z, phi, theta, psi], "time": T}`` (all of one kind; ``time``: s from the
    move's start, increasing): joint points are chained quintics, pose points straight tool
    segments (the planner of the typed goal topics);
  - ``"stop": true``: stop the active move (the arm holds where it is measured).

The topic is reliable and transient local (keep last 100): a request published before the
trajectory node is up is delivered when it comes up. The node acts on a goal id once
(:class:`GoalTable`): the same request delivered again is ignored; the same id with other
content is rejected, naming the first.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Optional, Tuple

__all__ = ['GoalRequest', 'RequestError', 'parse_request', 'GoalTable', 'GOAL_ID_PATTERN',
           'MAX_REQUEST_BYTES', 'KINDS']

GOAL_ID_PATTERN = re.compile(r'[A-Za-z0-9_.:-]{1,64}')
MAX_REQUEST_BYTES = 65536            # a request is a few hundred bytes; 100 via points ~10 KiB
KINDS = ('move', 'joints', 'pose', 'via', 'stop')
POSE_LENGTH = 6                      # x, y, z, phi, theta, psi


class RequestError(ValueError):
    """A request that cannot be acted on; ``goal_id`` is its id if one could be read ('')."""

    def __init__(self, message: str, goal_id: str = ''):
        super().__init__(message)
        self.goal_id = goal_id


@dataclass(frozen=True)
class GoalRequest:
    goal_id: str
    kind: str                        # one of KINDS
    move: str = ''
    positions: Optional[tuple] = None     # joints (dof) or a pose (6)
    duration: Optional[float] = None      # s; None: the trajectory node's default
    via_kind: str = ''                    # 'joints' or 'pose'
    via_points: tuple = ()                # one tuple per via point
    via_times: tuple = ()                 # s from the start, one per via point
    canonical: str = ''                   # the request's content, normalised (GoalTable)


def _no_constant(name):
    raise ValueError(f'{name} is not a JSON number (use a finite value)')


def _unique_keys(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f'key {k!r} given twice')
        out[k] = v
    return out


def _normalised(value):
    """Numbers as floats (1 and 1.0 are one request), recursively."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, list):
        return [_normalised(v) for v in value]
    if isinstance(value, dict):
        return {k: _normalised(v) for k, v in value.items()}
    return value


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{where}: expected a number, got {json.dumps(value)}')
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{where}: expected a finite number, got {value!r}')
    return value


def _vector(value, length: int, where: str) -> tuple:
    if not isinstance(value, list):
        raise ValueError(f'{where}: expected a list of {length} numbers, got {json.dumps(value)}')
    if len(value) != length:
        raise ValueError(f'{where}: expected {length} numbers, got {len(value)}')
    return tuple(_number(v, f'{where}[{i}]') for i, v in enumerate(value))


def _duration(value) -> float:
    d = _number(value, 'duration')
    if d <= 0:
        raise ValueError(f'duration: must be > 0 s, got {d:g}')
    return d


def parse_request(text: str, dof: int) -> GoalRequest:
    """The request of ``text`` (a ``String``'s data), checked; :class:`RequestError` names the
    key and value that are wrong (with the goal id when one could be read)."""
    if len(text.encode('utf-8', 'surrogatepass')) > MAX_REQUEST_BYTES:
        raise RequestError(f'request: {len(text)} characters, at most {MAX_REQUEST_BYTES} bytes')
    try:
        obj = json.loads(text, parse_constant=_no_constant, object_pairs_hook=_unique_keys)
    except ValueError as exc:
        raise RequestError(f'request: not one JSON object ({exc}): {text[:80]!r}') from None
    except RecursionError:             # nested deeper than the parser's stack (within 64 KiB)
        raise RequestError(f'request: JSON nested too deep to be a goal: {text[:80]!r}') from None
    if not isinstance(obj, dict):
        raise RequestError(f'request: expected a JSON object, got {json.dumps(obj)[:80]}')
    goal_id = obj.get('goal_id')
    if not (isinstance(goal_id, str) and GOAL_ID_PATTERN.fullmatch(goal_id)):
        shown = json.dumps(goal_id)[:80] if 'goal_id' in obj else 'nothing'
        raise RequestError(f'request: goal_id: expected 1-64 characters of [A-Za-z0-9_.:-], '
                           f'got {shown}')
    try:
        return _parse_goal(obj, goal_id, dof)
    except ValueError as exc:
        raise RequestError(f'request {goal_id}: {exc}', goal_id) from None


def _parse_goal(obj: dict, goal_id: str, dof: int) -> GoalRequest:
    allowed = set(KINDS) | {'goal_id', 'duration'}
    unknown = sorted(set(obj) - allowed)
    if unknown:
        raise ValueError(f'unknown key {unknown[0]!r} (expected goal_id, one of '
                         f'{", ".join(KINDS)}, and duration with joints or pose)')
    kinds = [k for k in KINDS if k in obj]
    if len(kinds) != 1:
        raise ValueError(f'expected exactly one of {", ".join(KINDS)}, got '
                         f'{", ".join(kinds) if kinds else "none"}')
    kind = kinds[0]
    value = obj[kind]
    if 'duration' in obj and kind not in ('joints', 'pose'):
        raise ValueError(f'duration: only with joints or pose, not with {kind}')
    duration = _duration(obj['duration']) if 'duration' in obj else None
    canonical = json.dumps(_normalised(obj), sort_keys=True, separators=(',', ':'))
    if kind == 'move':
        if not (isinstance(value, str) and value.strip()):
            raise ValueError(f'move: expected the name of a move, got {json.dumps(value)[:80]}')
        return GoalRequest(goal_id, kind, move=value, canonical=canonical)
    if kind == 'joints':
        return GoalRequest(goal_id, kind, positions=_vector(value, dof, 'joints'),
                           duration=duration, canonical=canonical)
    if kind == 'pose':
        return GoalRequest(goal_id, kind, positions=_vector(value, POSE_LENGTH, 'pose'),
                           duration=duration, canonical=canonical)
    if kind == 'stop':
        if value is not True:
            raise ValueError(f'stop: expected true, got {json.dumps(value)}')
        return GoalRequest(goal_id, kind, canonical=canonical)
    via_kind, points, times = parse_via(value, dof)
    return GoalRequest(goal_id, kind, via_kind=via_kind, via_points=points, via_times=times,
                       canonical=canonical)


def parse_via(value, dof: int, where: str = 'via') -> Tuple[str, tuple, tuple]:
    """(kind 'joints' or 'pose', points, times) of a via-point list (a request's ``via``, or a
    via-points file's content); ValueError names the point and key."""
    if not isinstance(value, list) or not value:
        raise ValueError(f'{where}: expected a non-empty list of points, got {json.dumps(value)[:80]}')
    kind, points, times = '', [], []
    for i, point in enumerate(value):
        at = f'{where}[{i}]'
        if not isinstance(point, dict):
            raise ValueError(f'{at}: expected {{"joints": [...], "time": T}} or '
                             f'{{"pose": [...], "time": T}}, got {json.dumps(point)[:80]}')
        extra = sorted(set(point) - {'joints', 'pose', 'time'})
        if extra:
            raise ValueError(f'{at}: unknown key {extra[0]!r} (expected joints or pose, and time)')
        here = [k for k in ('joints', 'pose') if k in point]
        if len(here) != 1:
            raise ValueError(f'{at}: expected exactly one of joints, pose')
        if kind and here[0] != kind:
            raise ValueError(f'{at}: {here[0]} after {kind} points: all via points are of one kind')
        kind = here[0]
        if 'time' not in point:
            raise ValueError(f'{at}: no time (s from the start of the move)')
        length = dof if kind == 'joints' else POSE_LENGTH
        points.append(_vector(point[kind], length, f'{at}.{kind}'))
        t = _number(point['time'], f'{at}.time')
        previous = times[-1] if times else 0.0
        if not t > previous:
            raise ValueError(f'{at}.time: {t:g} s, times must increase from 0 '
                             f'(the previous: {previous:g} s)')
        times.append(t)
    return kind, tuple(points), tuple(times)


class GoalTable:
    """The goal ids acted on, with their content: each id is acted on once."""

    NEW, REPEAT, CONFLICT = 'new', 'repeat', 'conflict'

    def __init__(self):
        self._content = {}

    def __len__(self):
        return len(self._content)

    def __contains__(self, goal_id):
        return goal_id in self._content

    def admit(self, goal_id: str, canonical: str) -> str:
        """NEW (recorded now: act on it), REPEAT (the same request again: ignore it) or
        CONFLICT (the id was used for other content: reject, the first stays)."""
        first = self._content.get(goal_id)
        if first is None:
            self._content[goal_id] = canonical
            return self.NEW
        return self.REPEAT if first == canonical else self.CONFLICT

    def first(self, goal_id: str) -> str:
        return self._content.get(goal_id, '')


def raw_canonical(text: str) -> str:
    """The content of a request that did not parse as a goal (the once-per-id table keeps it)."""
    try:
        obj = json.loads(text, parse_constant=_no_constant, object_pairs_hook=_unique_keys)
        return json.dumps(_normalised(obj), sort_keys=True, separators=(',', ':'))
    except (ValueError, RecursionError):
        return text
