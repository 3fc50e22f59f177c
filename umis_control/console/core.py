"""The console's core, without ROS: the scope's signals and buffer, goals, the status board.

The seed's console (001 §8) showed six signals on an oscilloscope, the tool pose, and let the
operator run a trajectory. Here:

- :class:`CycleAssembler` joins what the controller publishes for one cycle (measured joints,
  tracking error, tool pose: three topics, one stamp) into one row of the scope;
- :class:`ScopeBuffer` keeps every row (a ring of ``capacity`` controller cycles; the page may
  refresh slower than 400 Hz, the buffer never skips a cycle), gives a time window of it and
  its CSV;
- :func:`make_goal` builds the goal protocol's JSON object (``goal_id`` and exactly one of
  ``move``, ``joints``, ``pose``, ``stop``) from the page's fields, with a clear error naming
  the field; :class:`GoalTracker` follows a goal's states from the trajectory status;
- :class:`StatusBoard` holds every node's and board's last status.
"""
from __future__ import annotations

import itertools
import math
import os
import re
import threading
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np

__all__ = ['Signal', 'signal_catalogue', 'default_selection', 'CycleAssembler', 'ScopeBuffer',
           'GoalError', 'make_goal', 'parse_vector', 'new_goal_id', 'GOAL_ID_PATTERN',
           'GoalTracker', 'StatusBoard', 'display_rows', 'arm_points', 'TERMINAL_STATES']

SCOPE_CHANNELS = 6                 # the seed's oscilloscope: six signals at once (001 §8)
DEFAULT_CAPACITY = 48_000          # rows: 120 s of the 400 Hz controller
GOAL_ID_PATTERN = re.compile(r'^[A-Za-z0-9_.:-]{1,64}$')
TERMINAL_STATES = ('succeeded', 'aborted', 'rejected')


@dataclass(frozen=True)
class Signal:
    key: str          # 'q1', 'q_d1', 'e1', 'tau1', 'qdot1', 'x', 'y', 'z'
    label: str        # for the page's selector
    unit: str
    column: int       # in a ScopeBuffer row (column 0 is the time)


# the kinds of per-joint signals, in the row's order: (key prefix, label, unit)
JOINT_KINDS = (('q', 'joint position', 'rad'), ('q_d', 'desired position', 'rad'),
               ('e', 'tracking error q_d - q', 'rad'), ('tau', 'commanded torque', 'N m'),
               ('qdot', 'joint velocity', 'rad/s'))
TOOL_KEYS = ('x', 'y', 'z')


def signal_catalogue(dof: int) -> List[Signal]:
    """Every signal the scope can show, with its column in a row of :class:`ScopeBuffer`."""
    out, col = [], 1
    for prefix, label, unit in JOINT_KINDS:
        for axis in range(1, dof + 1):
            out.append(Signal(f'{prefix}{axis}', f'{label} {axis}', unit, col))
            col += 1
    for k in TOOL_KEYS:
        out.append(Signal(k, f'tool {k.upper()} (measured)', 'm', col))
        col += 1
    return out


def default_selection(dof: int) -> List[str]:
    """The six signals shown at start: the tracking errors of every joint (table 10.3)."""
    return [f'e{a}' for a in range(1, dof + 1)][:SCOPE_CHANNELS] + \
        list(TOOL_KEYS)[:max(0, SCOPE_CHANNELS - dof)]


def row_width(dof: int) -> int:
    return 1 + len(JOINT_KINDS) * dof + len(TOOL_KEYS)


class CycleAssembler:
    """One row per controller cycle from its three messages (any order, one stamp).

    ``take_measured(t_ns, q, qdot, tau)``, ``take_error(t_ns, e)``, ``take_tool(t_ns, xyz)``
    each return the row (numpy, time in s) once the three parts of ``t_ns`` are in, else None.
    The desired position is q + e: the controller's error is q_d - q (its tracking_error topic).
    A part of a cycle older than a completed one is dropped and counted (each topic comes in
    order, so the rest of that cycle was lost), and at most ``horizon`` cycles wait.
    """

    def __init__(self, dof: int, horizon: int = 400):
        self.dof = dof
        self.horizon = horizon
        self._parts: Dict[int, dict] = {}
        self.incomplete_dropped = 0

    def _take(self, t_ns: int, key: str, value):
        parts = self._parts.setdefault(int(t_ns), {})
        parts[key] = value
        if len(parts) < 3:
            return None
        del self._parts[int(t_ns)]
        # each topic arrives in order: a part of an earlier cycle still waiting now lost the
        # rest of its cycle (a message dropped); the count cap covers a time that went back
        stale = [old for old in self._parts if old < t_ns]
        if len(self._parts) - len(stale) > self.horizon:
            stale = sorted(self._parts)[:len(self._parts) - self.horizon]
        for old in stale:
            del self._parts[old]
            self.incomplete_dropped += 1
        q, qdot, tau = parts['measured']
        e = parts['error']
        row = np.empty(row_width(self.dof))
        row[0] = t_ns * 1e-9
        n = self.dof
        row[1:1 + n] = q
        row[1 + n:1 + 2 * n] = q + e
        row[1 + 2 * n:1 + 3 * n] = e
        row[1 + 3 * n:1 + 4 * n] = tau
        row[1 + 4 * n:1 + 5 * n] = qdot
        row[1 + 5 * n:] = parts['tool']
        return row

    def _vector(self, values, what: str) -> np.ndarray:
        v = np.asarray(values, dtype=float)
        if v.shape != (self.dof,):
            raise ValueError(f'{what}: expected {self.dof} values, got {v.size}')
        return v

    def take_measured(self, t_ns: int, q, qdot, tau):
        return self._take(t_ns, 'measured', (self._vector(q, 'joint_states.position'),
                                             self._vector(qdot, 'joint_states.velocity'),
                                             self._vector(tau, 'joint_states.effort')))

    def take_error(self, t_ns: int, e):
        return self._take(t_ns, 'error', self._vector(e, 'tracking_error.position'))

    def take_tool(self, t_ns: int, xyz):
        v = np.asarray(xyz, dtype=float)
        if v.shape != (3,):
            raise ValueError(f'tool_pose.position: expected 3 values, got {v.size}')
        return self._take(t_ns, 'tool', v)


class ScopeBuffer:
    """Every row of the last ``capacity`` controller cycles (thread-safe: the ROS thread
    appends, the page reads). Time goes back (a new graph, a replay from the start): the
    buffer starts over."""

    def __init__(self, dof: int, capacity: int = DEFAULT_CAPACITY):
        if capacity < 2:
            raise ValueError(f'scope buffer capacity: expected at least 2 rows, got {capacity}')
        self.dof = dof
        self.signals = signal_catalogue(dof)
        self._by_key = {s.key: s for s in self.signals}
        self.capacity = int(capacity)
        self._rows = np.zeros((self.capacity, row_width(dof)))
        self._start = 0           # index of the oldest row
        self._count = 0
        self.appended = 0         # rows appended since start (dropped = appended - kept)
        self.restarts = 0
        self._lock = threading.Lock()

    def signal(self, key: str) -> Signal:
        try:
            return self._by_key[key]
        except KeyError:
            raise KeyError(f'scope signal {key!r}: not one of '
                           f'{", ".join(self._by_key)}') from None

    def append(self, row):
        with self._lock:
            if self._count and row[0] < self._last_time_unlocked():
                self._start, self._count = 0, 0
                self.restarts += 1
            i = (self._start + self._count) % self.capacity
            self._rows[i] = row
            if self._count < self.capacity:
                self._count += 1
            else:
                self._start = (self._start + 1) % self.capacity
            self.appended += 1

    def _last_time_unlocked(self) -> float:
        return float(self._rows[(self._start + self._count - 1) % self.capacity, 0])

    def __len__(self):
        return self._count

    def rows(self) -> np.ndarray:
        """A copy of every row kept, oldest first."""
        with self._lock:
            idx = (self._start + np.arange(self._count)) % self.capacity
            return self._rows[idx].copy()

    def last(self) -> Optional[np.ndarray]:
        with self._lock:
            if not self._count:
                return None
            return self._rows[(self._start + self._count - 1) % self.capacity].copy()

    def window(self, seconds: float, end: Optional[float] = None) -> np.ndarray:
        """The rows of the ``seconds`` before ``end`` (default: the last row), oldest first."""
        rows = self.rows()
        if not len(rows):
            return rows
        end = rows[-1, 0] if end is None else end
        lo = np.searchsorted(rows[:, 0], end - seconds, side='left')
        hi = np.searchsorted(rows[:, 0], end, side='right')
        return rows[lo:hi]

    def columns(self, keys: Sequence[str]) -> List[int]:
        return [self.signal(k).column for k in keys]

    def csv(self, keys: Optional[Sequence[str]] = None, rows: Optional[np.ndarray] = None) -> str:
        """CSV of the buffer (or of ``rows``): t_s and the signals ``keys`` (default: all), at
        full double precision (repr), so a value read back equals the one published."""
        keys = list(keys) if keys else [s.key for s in self.signals]
        cols = self.columns(keys)
        rows = self.rows() if rows is None else rows
        table = rows[:, [0] + cols].tolist()          # Python floats: repr is the shortest exact text
        return ','.join(['t_s'] + keys) + '\n' + ''.join(','.join(map(repr, r)) + '\n' for r in table)


def display_rows(rows: np.ndarray, max_points: int) -> np.ndarray:
    """At most ``max_points`` of ``rows`` for the plot: every k-th row counted back from the
    last (kept as published, never averaged), the last row always among them."""
    n = len(rows)
    if n <= max_points:
        return rows
    stride = math.ceil(n / max_points)
    return rows[n - 1::-stride][::-1]


# --- goals -------------------------------------------------------------------------------
class GoalError(ValueError):
    """A goal field that cannot be sent; the message names the field and the value."""


_goal_counter = itertools.count(1)


def new_goal_id(prefix: str = 'console') -> str:
    """A goal id unique on this host for this process: console-PID-N."""
    return f'{prefix}-{os.getpid()}-{next(_goal_counter)}'


def parse_vector(text, n: int, what: str) -> List[float]:
    """``n`` finite numbers from a field (spaces and/or commas between them)."""
    if isinstance(text, (list, tuple)):
        items = list(text)
    else:
        items = [s for s in re.split(r'[\s,;]+', str(text or '').strip()) if s]
    if len(items) != n:
        raise GoalError(f'{what}: expected {n} numbers, got {len(items)}'
                        + (f' ({text!r})' if not isinstance(text, (list, tuple)) else ''))
    out = []
    for i, s in enumerate(items, start=1):
        try:
            v = float(s)
        except (TypeError, ValueError):
            raise GoalError(f'{what}: value {i} is not a number: {s!r}') from None
        if not math.isfinite(v):
            raise GoalError(f'{what}: value {i} is not finite: {s!r}')
        out.append(v)
    return out


def _duration(duration) -> Optional[float]:
    if duration in (None, ''):
        return None
    try:
        d = float(duration)
    except (TypeError, ValueError):
        raise GoalError(f'duration: not a number: {duration!r}') from None
    if not (math.isfinite(d) and d > 0):
        raise GoalError(f'duration: expected a finite number of seconds > 0, got {duration!r}')
    return d


def make_goal(kind: str, value=None, *, dof: int = 6, duration=None, goal_id: str = '',
              moves: Sequence[str] = ()) -> dict:
    """The goal protocol's object: ``goal_id`` and exactly one of ``move`` (a name of
    ``moves``), ``joints`` (``dof`` values, rad), ``pose`` (x y z m, phi theta psi rad, the
    seed's Euler X-Y-Z), ``stop``; ``duration`` (s) for joints and pose only."""
    goal_id = goal_id or new_goal_id()
    if not GOAL_ID_PATTERN.match(goal_id):
        raise GoalError(f'goal_id: expected 1-64 characters of A-Z a-z 0-9 _ . : -, got {goal_id!r}')
    goal = {'goal_id': goal_id}
    d = _duration(duration)
    if kind == 'move':
        name = str(value or '').strip()
        if not name:
            raise GoalError('move: no move chosen')
        if moves and name not in moves:
            raise GoalError(f'move: no move named {name!r} (known: {", ".join(moves)})')
        goal['move'] = name
    elif kind == 'joints':
        goal['joints'] = parse_vector(value, dof, f'joint goal (q1..q{dof}, rad)')
    elif kind == 'pose':
        goal['pose'] = parse_vector(value, 6, 'pose goal (x y z in m, phi theta psi in rad)')
    elif kind == 'stop':
        goal['stop'] = True
    else:
        raise GoalError(f'goal kind: expected move, joints, pose or stop, got {kind!r}')
    if d is not None:
        if kind not in ('joints', 'pose'):
            raise GoalError(f'duration: only for a joint or a pose goal, not for {kind}')
        goal['duration'] = d
    return goal


def goal_label(goal: dict) -> str:
    for k in ('move', 'joints', 'pose'):
        if k in goal:
            v = goal[k]
            return f'{k} {v}' if k == 'move' else f'{k} [' + ' '.join(f'{x:.4g}' for x in v) + ']'
    return 'stop'


@dataclass
class GoalRecord:
    goal_id: str
    label: str
    state: str = 'sent'
    reason: str = ''
    graph_goal_id: str = ''     # the id the trajectory node gave it (legacy topics)
    history: list = field(default_factory=list)


class GoalTracker:
    """The console's goals and their states, from the trajectory status's entries.

    An entry names its goal by ``goal_id``. On the goal protocol that is the console's own id;
    on the older per-kind topics (``legacy``) the node names goals itself, and the first new
    id seen after a send is taken as that goal's.
    """

    def __init__(self):
        self.goals: Dict[str, GoalRecord] = {}
        self.order: List[str] = []
        self._legacy_pending: Optional[str] = None
        self._by_graph_id: Dict[str, str] = {}
        self._seen_graph_ids = set()
        self._lock = threading.Lock()

    def sent(self, goal: dict, legacy: bool):
        with self._lock:
            rec = GoalRecord(goal['goal_id'], goal_label(goal))
            self.goals[rec.goal_id] = rec
            self.order.append(rec.goal_id)
            if legacy:
                self._legacy_pending = rec.goal_id

    def refused(self, goal_id: str, reason: str):
        """Not sent at all (no trajectory node, or a goal the older topics cannot carry)."""
        with self._lock:
            rec = self.goals.get(goal_id)
            if rec is not None:
                rec.state, rec.reason = 'not sent', reason

    def take_status(self, values: dict):
        gid = values.get('goal_id', '')
        state = values.get('state', '')
        if not gid or not state:
            return
        with self._lock:
            if gid in self.goals:
                rec = self.goals[gid]
            elif gid in self._by_graph_id:
                rec = self.goals[self._by_graph_id[gid]]
            elif self._legacy_pending is not None and gid not in self._seen_graph_ids:
                rec = self.goals[self._legacy_pending]
                rec.graph_goal_id = gid
                self._by_graph_id[gid] = rec.goal_id
                self._legacy_pending = None
            else:
                self._seen_graph_ids.add(gid)
                return
            self._seen_graph_ids.add(gid)
            rec.state, rec.reason = state, values.get('reason', '')
            rec.history.append(state)

    def recent(self, n: int = 8) -> List[GoalRecord]:
        with self._lock:
            return [self.goals[g] for g in self.order[-n:]][::-1]


class StatusBoard:
    """The last status of every node and board: present or missing on the graph, the
    /diagnostics entries (plant, boards, controller), the controller's and the trajectory
    node's own status values."""

    def __init__(self, expected_nodes: Sequence[str]):
        self.expected = list(expected_nodes)
        self.present: set = set()
        self.diagnostics: Dict[str, dict] = {}     # name -> {level, message, values}
        self.controller: dict = {}
        self.trajectory: dict = {}
        self.sim_time = float('nan')
        self._lock = threading.Lock()

    def take_nodes(self, names):
        with self._lock:
            self.present = set(names)

    def take_diagnostic(self, name: str, level: int, message: str, values: dict):
        with self._lock:
            self.diagnostics[name] = {'level': level, 'message': message, 'values': dict(values)}

    def take_controller(self, values: dict):
        with self._lock:
            self.controller = dict(values)

    def take_trajectory(self, values: dict):
        with self._lock:
            self.trajectory = dict(values)

    def rows(self) -> List[dict]:
        """One row per node: name, present, level (OK, WARN, ERROR, STALE, or '-'), message."""
        levels = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
        with self._lock:
            out = []
            names = self.expected + sorted(n for n in self.present if n not in self.expected)
            for n in names:
                d = self.diagnostics.get(f'umis/{n}')
                msg = d['message'] if d else ''
                if n == 'trajectory' and self.trajectory:
                    t = self.trajectory
                    msg = t.get('state', '') + (f': {t["reason"]}' if t.get('reason') else '') + \
                        (f' (goal {t["goal_id"]})' if t.get('goal_id') else '')
                out.append({'node': n, 'present': n in self.present,
                            'level': levels.get(d['level'], str(d['level'])) if d else '-',
                            'message': msg})
            return out


def arm_points(frames: np.ndarray) -> np.ndarray:
    """The arm's polyline: the origin of each frame of forward_kinematics (base, links,
    flange, tool), shape (dof + 2, 3), in m."""
    return np.asarray(frames)[:, :3, 3].copy()
