"""The trajectory node's goals and reference stream, without ROS: what is published when.

The node (umis_control.trajectory_node) only translates topics to the calls below and
publishes what they return, in order.

Inputs:

* :meth:`ReferenceStream.take_clock`: sim time (ns). The stream covers every instant up to
  ``lead_cycles`` ahead of it, contiguously: a sample of the active move, or an empty
  reference ("no move at t") where no sample is. The controller's lockstep cycle waits
  until the stream has covered its instant.
* :meth:`ReferenceStream.take_goal`: a goal as a plan callable (``plan(q_start) ->
  Trajectory``, raising :class:`GoalRejected`, ValueError or KeyError); the ``plan_*``
  methods plan the goals of the standard messages from arrays. A goal is planned and checked
  in full; a rejected one changes nothing. An accepted move starts on the first cycle the
  stream has not covered yet, at least ``lead_cycles + 1`` cycles after the clock.
* :meth:`ReferenceStream.take_request`: a request of the goal-request protocol (JSON text,
  :mod:`umis_control.trajectory.goal_request`): a goal with the client's ``goal_id``, acted on
  once per id, or a stop: the active move's stream ends at the next instant it has not
  covered, the controller halts it there (the arm holds where measured) and the goal ends
  ``stopped``. A request that comes before the graph runs (no clock or no controller state
  yet, or a predecessor's publisher still listed on the reference topic: the node has just
  come up) waits, and is acted on once it does.
* :meth:`ReferenceStream.take_controller_status`: one controller status (its key/values):
  its mode and hold position (where a new move starts), its events about our move.
* :meth:`ReferenceStream.check_peers`: which peers are on the graph; a peer seen once that
  has left ends the active move ("aborted", naming it).
  :meth:`ReferenceStream.note_reference_publishers`: how many publishers the reference topic
  has (more than this node's own at start-up: requests wait, see the method).

``first_goal_at`` (lockstep): the stream stops at that instant (the gate) and announces
"waiting" once; the first goal, accepted or not, opens the gate, and an accepted one starts
on the cycle after it: a scripted run starts its move at the same sim instant whatever the
load.

Each input returns the records to publish, oldest first: :class:`Idle` (an empty reference
for an instant), :class:`Sample` (sample ``index`` of a move for an instant), :class:`Status`
(the trajectory status: state, level, reason, values) and :class:`Log` (a line for the log).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from enum import Enum
from typing import Callable, Dict, Mapping, Optional

import numpy as np

from umis_control.control.supervisor import Event, Mode
from umis_control.model import pose_from_xyz_euler
from umis_msgs_py.names import BASE_FRAME
from umis_msgs_py.parameters import Parameter, ParameterSchema

from .goal_request import GoalRequest, GoalTable, RequestError, parse_request, raw_canonical
from .plan import (GoalRejected, Trajectory, check_trajectory, plan_cartesian_move,
                   plan_joint_move, plan_named_move)

__all__ = ['ReferenceStream', 'TRAJECTORY_PARAMETERS', 'CARTESIAN_METHODS', 'PEER_CONSEQUENCES',
           'GoalState', 'Level', 'Idle', 'Sample', 'Status', 'Log', 'check_frame']

CARTESIAN_METHODS = ('ik', 'bounded_deviation')


def _positive(value) -> Optional[str]:
    return None if value > 0 else f'must be > 0, got {value!r}'


TRAJECTORY_PARAMETERS = ParameterSchema(
    Parameter('config', '', 'robot description YAML (empty: the shipped UMIS file)'),
    Parameter('cartesian_method', 'ik', "pose goals: 'ik' (every sample) or 'bounded_deviation'",
              choices=CARTESIAN_METHODS),
    Parameter('bounded_deviation_tolerance', 1e-4, 'm, bounded-deviation epsilon', check=_positive),
    Parameter('pose_duration', 4.0, 's, duration of a PoseStamped goal', check=_positive),
    Parameter('lead_cycles', 4, 'controller cycles a sample is published ahead of its time', low=1),
    Parameter('check_singularities', True, 'reject moves that come within the singularity margins'),
    Parameter('payload_mass', 0.0, 'kg at the tool point: the torque checks of a goal carry it',
              low=0.0),
    Parameter('first_goal_at', 0.0, 'lockstep: the stream stops at this sim time (s) until the first '
                                     'goal has come, which then starts on the next cycle (0: off)'),
    Parameter('max_goal_duration', 120.0, 's: a longer goal is rejected before it is planned '
              '(planning costs time and memory in proportion)', check=_positive),
    Parameter('max_goal_points', 100, 'points (via poses or joint targets) a goal may have', low=1))

MAX_DEFERRED = 100     # requests kept while the graph does not run yet (the topic's depth)
DEFERRED_SETTLE_CLOCKS = 8   # clocks after the last controller status before deferred requests run
# peer checks (0.5 s of wall time apart) that a node come up waits while another publisher is
# listed on the reference topic: a killed predecessor's lease (8 s) and 2 s more
SHARED_STREAM_WAIT_CHECKS = 20
# a node come up in a graph that ran before it: its controller statuses older than its first
# clock by this much are history (the controller reports at least once per second of sim
# time, control.status_every), and it waits for one published after it came up ...
HISTORY_AGE_NS = 1_000_000_000
# ... for at most this much sim time (a controller that no longer reports): then it goes on
LIVE_STATUS_WAIT_NS = 3_000_000_000

# a move whose start the controller's statuses have passed by this much of sim time without
# naming it (holding, another move or none): the controller has not taken its stream (its
# reader has not matched this node's publisher: CI saw a restarted node's samples never reach
# it). In lockstep the controller starts the move at its first instant; real time may skip a
# few late instants first
STREAM_TAKEN_GRACE_NS = 500_000_000

# a peer that leaves the graph: what follows for the arm
PEER_CONSEQUENCES = {'controller': 'the boards brake on their watchdog',
                     'plant': 'sim time stopped'}


class _Named(str, Enum):
    def __str__(self):
        return self.value

    __format__ = str.__format__


class GoalState(_Named):
    IDLE = 'idle'
    WAITING = 'waiting'          # at the gate, for the first goal
    ACCEPTED = 'accepted'
    EXECUTING = 'executing'      # its first sample is out
    SUCCEEDED = 'succeeded'
    ABORTED = 'aborted'
    REJECTED = 'rejected'
    STOPPED = 'stopped'          # ended by a stop request; the arm holds where measured


class Level(_Named):
    INFO = 'info'                # a status: OK
    ERROR = 'error'


@dataclass(frozen=True)
class Idle:
    t_ns: int                    # an empty reference: no move at this instant


@dataclass(frozen=True)
class Sample:
    t_ns: int                    # the instant the sample is for
    index: int                   # into the trajectory's samples
    trajectory: Trajectory


@dataclass(frozen=True)
class Status:
    state: GoalState
    level: Level
    reason: str
    values: Dict[str, str]       # further keys (goal_id, start_time, ...), as text
    t_ns: Optional[int]          # sim time when it was said (None: no clock yet)


@dataclass(frozen=True)
class Log:
    level: Level
    text: str


@dataclass
class _Move:
    trajectory: Trajectory
    goal_id: str
    peaks: dict
    info: dict                   # the trajectory's info without arrays (status, log)
    start_ns: Optional[int] = None     # None: to be scheduled at the next clock
    stop_id: str = ''                  # a stop request's id: no more samples are streamed


def check_frame(frame_id: str):
    if frame_id not in ('', BASE_FRAME):
        raise GoalRejected(f"frame_id {frame_id!r}: poses must be given in '{BASE_FRAME}'")


class ReferenceStream:
    def __init__(self, description, model, parameters):
        """``parameters``: :data:`TRAJECTORY_PARAMETERS` validated (the node's values)."""
        self.description, self.model = description, model
        self.cartesian_method = parameters.cartesian_method
        self.tolerance_m = parameters.bounded_deviation_tolerance
        self.pose_duration = parameters.pose_duration
        self.max_goal_duration = parameters.max_goal_duration
        self.max_goal_points = parameters.max_goal_points
        self.lead_cycles = parameters.lead_cycles
        self.check_singularities = parameters.check_singularities
        self.joint_names = description.joint_names
        self.period = 1.0 / description.control.rate
        self.period_ns = int(round(self.period * 1e9))
        self.now_ns: Optional[int] = None       # last clock
        self.setpoint = None                    # controller's hold position (its status)
        self.controller_mode = 'unknown'
        self.move: Optional[_Move] = None
        self.next_index = 0                     # the active move's next sample
        self.goal_count = 0
        self.covered_ns: Optional[int] = None   # the latest instant the stream has covered
        first_goal_at = parameters.first_goal_at
        self.gate_ns = int(round(first_goal_at * 1e9 / self.period_ns)) * self.period_ns \
            if first_goal_at > 0 else None      # closed until the first goal comes
        self.gate_announced = False
        self.peers_seen = set()                 # names of PEER_CONSEQUENCES seen on the graph
        self.goals = GoalTable()                # the requests' goal ids, each acted on once
        self.deferred = []                      # requests that came before the graph ran
        self.status_ns = None                   # stamp of the newest controller status taken
        self.oldest_status_ns = None            # stamp of the oldest one received
        self.first_clock_ns = None              # the first clock this node received
        self.clocks_since_status = 0
        self.ready = False                      # requests are acted on (see _graph_ready)
        self.stream_shared = False              # another publisher listed on the reference topic
        self.holding_checks = {}                # start-up conditions holding requests back:
                                                # the peer checks each has held (_hold_requests)
        self._out = []

    # --- inputs ------------------------------------------------------------------------
    def initial_status(self) -> list:
        self._status(GoalState.IDLE, Level.INFO, '')
        return self._flush()

    def take_clock(self, t_ns: int) -> list:
        self.now_ns = t_ns
        if self.first_clock_ns is None:
            self.first_clock_ns = t_ns
        self.clocks_since_status += 1
        self._graph_ready()                     # judged from the start, not at the first request
        self._stream()
        self._mark_idle()
        self._run_deferred()
        return self._flush()

    def take_controller_status(self, values: Mapping[str, str], t_ns: Optional[int] = None) -> list:
        """``t_ns``: the status's stamp. A status older than one taken already (the latched
        history a node gets when it comes up) does not set the mode or the hold position."""
        if t_ns is not None and (self.oldest_status_ns is None or t_ns < self.oldest_status_ns):
            self.oldest_status_ns = t_ns
        if t_ns is not None and self.status_ns is not None and t_ns < self.status_ns:
            return self._flush()
        if t_ns is not None:
            self.status_ns = t_ns
        self.controller_mode = values.get('mode', self.controller_mode)
        if 'hold_position' in values:           # the setpoint a new move starts from
            try:
                self.setpoint = np.array(json.loads(values['hold_position']), dtype=float)
            except ValueError:
                pass
        self.clocks_since_status = 0
        kind, reason = values.get('event_kind', ''), values.get('event_reason', '')
        move = self.move
        if move is not None and self.controller_mode == Mode.STOPPED and kind != Event.STOPPED:
            # the controller stopped (a fault) while this goal was planned: it cannot run
            self.move = None
            self._status(GoalState.ABORTED, Level.ERROR, 'the controller has stopped after a fault: '
                         f'{values.get("reason", "")}', goal_id=move.goal_id)
            return self._flush()
        if move is None or move.start_ns is None:
            return self._flush()
        ours = values.get('move_id') == str(move.start_ns)
        errors = {k[len('move_'):]: values[k] for k in ('move_max_joint_error', 'move_max_tool_deviation')
                  if ours and values.get(k)}
        if kind == Event.FINISHED and ours:
            self.move = None
            self._status(GoalState.SUCCEEDED, Level.INFO, '', goal_id=move.goal_id, **errors)
        elif kind == Event.HALTED and ours:
            self.move = None
            self._log(Level.INFO, f'goal {move.goal_id} stopped (request {move.stop_id}): {reason}')
            self._status(GoalState.STOPPED, Level.INFO, f'stopped by request {move.stop_id}: {reason}',
                         goal_id=move.goal_id, stop_id=move.stop_id, **errors)
        elif kind == Event.STOPPED or (kind == Event.ABORTED and ours):
            self.move = None                    # aborted: outside its tolerances, the controller holds
            self._status(GoalState.ABORTED, Level.ERROR, reason, goal_id=move.goal_id, **errors)
        elif not ours and t_ns is not None and t_ns >= move.start_ns + STREAM_TAKEN_GRACE_NS:
            self._not_taken(move, t_ns, values)
        return self._flush()

    def _not_taken(self, move: _Move, t_ns: int, values: Mapping[str, str]):
        """The controller's status, stamped well after the move's start, does not name the
        move: none of its samples reached the controller. The goal ends aborted, naming that,
        rather than streaming a move nobody follows and never ending (the arm holds)."""
        self.move = None
        other = values.get('move_id', '')
        reason = (f'the controller did not take this goal\'s stream: its status at t = {t_ns * 1e-9:.4f} s '
                  f'({values.get("mode", "?")}, move {other or "none"}) is '
                  f'{(t_ns - move.start_ns) * 1e-9:.3f} s after the move\'s start at '
                  f't = {move.start_ns * 1e-9:.4f} s: no reference sample of it reached the controller '
                  '(its subscription has not matched this node\'s publisher, or it refused the stream: '
                  'see its log); the arm holds')
        self._log(Level.ERROR, f'goal {move.goal_id}: {reason}')
        self._status(GoalState.ABORTED, Level.ERROR, reason, goal_id=move.goal_id)

    def check_peers(self, present: Mapping[str, bool]) -> list:
        """``present``: for each name of :data:`PEER_CONSEQUENCES`, is it on the graph now."""
        for name, consequence in PEER_CONSEQUENCES.items():
            if present[name]:
                self.peers_seen.add(name)
                continue
            if name not in self.peers_seen:
                continue
            self.peers_seen.discard(name)
            when = f' at t = {self.now_ns * 1e-9:.4f} s' if self.now_ns is not None else ''
            reason = f'the {name} left the graph (process ended){when}; {consequence}'
            self._log(Level.ERROR, reason)
            if self.move is not None:
                goal_id = self.move.goal_id
                self.move = None
                self._status(GoalState.ABORTED, Level.ERROR, reason, goal_id=goal_id)
            else:
                self._status(GoalState.IDLE, Level.ERROR, reason)
        return self._flush()

    def note_reference_publishers(self, count: int, checked: bool = False) -> list:
        """The publishers the graph lists on the reference topic, this node's own included
        (``checked``: the periodic peer check, else a look when a request comes). A node come
        up at once after its predecessor can find that one's publisher still listed (until its
        removal or its lease reaches the graph), and the controller refuses a stream with two
        publishers: requests wait, at start-up, until this node's is the only one, or for
        :data:`SHARED_STREAM_WAIT_CHECKS` checks; then they are acted on (a second trajectory
        node that really runs: the controller refuses the stream and the goals end aborted,
        naming it)."""
        self.stream_shared = count > 1
        self._hold_requests('shared stream', self.stream_shared, checked,
                            f'{count} publishers on the reference topic (another trajectory node?): '
                            'the controller refuses a shared stream; requests are acted on now, '
                            'their moves will be refused')
        return self._flush()

    def note_reference_match(self, matched: int, listed: int, checked: bool = False) -> list:
        """Start-up: ``matched``, the subscriptions this node's reference publisher has matched;
        ``listed``, those the graph lists on the topic (the controller's, the recorder's). A
        sample published before a reader has matched is not delivered to it (the topic is
        volatile): CI saw a restarted node's move reach the controller from its 92nd sample on
        (refused as a jump, aborted). Requests wait until every listed subscription has
        matched (at least one), or for :data:`SHARED_STREAM_WAIT_CHECKS` peer checks (then a
        move nobody takes ends aborted: :meth:`take_controller_status`)."""
        self._hold_requests('unmatched stream', matched < max(1, listed), checked,
                            f'the reference publisher has matched {matched} of the {listed} '
                            'subscriptions listed on its topic: requests are acted on now')
        return self._flush()

    def _hold_requests(self, name: str, holds: bool, checked: bool, giving_up: str):
        """A start-up condition that holds requests back while it ``holds``, for at most
        :data:`SHARED_STREAM_WAIT_CHECKS` peer checks (``checked``) in a row; then
        ``giving_up`` is logged and requests are acted on all the same."""
        if not holds:
            self.holding_checks.pop(name, None)
        elif checked and not self.ready:
            self.holding_checks[name] = self.holding_checks.get(name, 0) + 1
            if self.holding_checks[name] == SHARED_STREAM_WAIT_CHECKS:
                self._log(Level.ERROR, giving_up)
        else:
            self.holding_checks.setdefault(name, 0)

    def take_goal(self, kind: str, plan: Callable[[np.ndarray], Trajectory],
                  goal_id: Optional[str] = None) -> list:
        """A goal; ``goal_id`` None: the node makes one (``KIND-N``, the typed goal topics)."""
        self.goal_count += 1
        if goal_id is None:
            goal_id = f'{kind}-{self.goal_count}'
        try:
            q0 = self._start_state()
            trajectory = plan(q0)
            peaks = check_trajectory(self.model, trajectory, self.check_singularities)
        except (GoalRejected, ValueError, KeyError) as exc:
            return self._reject(goal_id, str(exc).strip('"\''))
        gate, self.gate_ns = self.gate_ns, None   # the first goal, accepted or not, opens the gate
        # planning took wall time while sim time ran on: the start is set at the next clock,
        # or, the first goal behind a closed gate, on the cycle after the gate
        self.move = _Move(trajectory, goal_id, peaks,
                          {k: v for k, v in trajectory.info.items() if not isinstance(v, np.ndarray)})
        self.next_index = 0
        if gate is not None:
            self._schedule(gate + self.period_ns)
            self._stream()
        return self._flush()

    def _reject(self, goal_id: str, reason: str) -> list:
        """A goal rejected: nothing changes but the gate (the first goal opens it)."""
        gate, self.gate_ns = self.gate_ns, None
        self._log(Level.ERROR, f'goal {goal_id or "(no goal_id)"} rejected: {reason}')
        self._status(GoalState.REJECTED, Level.ERROR, reason, goal_id=goal_id)
        if gate is not None and self.now_ns is not None:
            self._mark_idle()
        return self._flush()

    def take_request(self, text: str) -> list:
        """A request of the goal-request protocol (the JSON text of ``/umis/trajectory/goal``).
        Each goal id is acted on once: the same request again is ignored (a transient-local
        re-delivery), the id with other content is rejected; a malformed request is rejected
        naming the key and value (``goal_id`` '' when none could be read)."""
        if not self._graph_ready() or self.deferred:
            # the node has just come up (a request published before it, delivered now): the
            # request waits until the graph runs (a clock and the controller's hold position)
            if len(self.deferred) < MAX_DEFERRED:
                self.deferred.append(text)
                self._log(Level.INFO, 'goal request received before the graph runs (another publisher '
                                      'still listed on the reference topic: a predecessor leaving)'
                          if self.stream_shared and self.now_ns is not None and self.setpoint is not None
                          else 'goal request received before the graph runs (no /clock or no '
                                      'controller state yet): it is acted on once it does')
                return self._flush()
        try:
            request = parse_request(text, self.model.dof)
        except RequestError as exc:
            if exc.goal_id:
                verdict = self.goals.admit(exc.goal_id, raw_canonical(text))
                if verdict == GoalTable.REPEAT:
                    return self._flush()
                if verdict == GoalTable.CONFLICT:
                    return self._reject(exc.goal_id, self._conflict(exc.goal_id))
            return self._reject(exc.goal_id, str(exc))
        verdict = self.goals.admit(request.goal_id, request.canonical)
        if verdict == GoalTable.REPEAT:
            self._log(Level.INFO, f'goal {request.goal_id}: delivered again; acted on already, ignored')
            return self._flush()
        if verdict == GoalTable.CONFLICT:
            return self._reject(request.goal_id, self._conflict(request.goal_id))
        if request.kind == 'stop':
            return self.stop(request.goal_id)
        return self.take_goal(request.kind, lambda q0: self.plan_request(q0, request), request.goal_id)

    def _graph_ready(self) -> bool:
        """Requests can be acted on: sim time runs and the controller's hold position is known.
        A node that has just come up takes the controller's latched statuses in a burst, oldest
        first: the first time, it waits a few clocks after a status (the burst's end: the newest)."""
        if not self.ready:
            held = any(n < SHARED_STREAM_WAIT_CHECKS for n in self.holding_checks.values())
            self.ready = (self.now_ns is not None and self.setpoint is not None
                          and self.clocks_since_status >= DEFERRED_SETTLE_CLOCKS and not held
                          and self._history_complete())
        return self.ready

    def _history_complete(self) -> bool:
        """The hold position taken is the controller's newest. A node come up in a graph that
        ran before it gets the latched statuses in a burst that can pause mid-way (a lost sample
        waits for its repair; delivery keeps the order): a pause of a few clocks is no proof of
        its end, and a move planned from an older hold is refused as a jump (CI: "axis 4 jumps
        0.0199 rad", two goals back). Such a node waits for a status stamped at or after its
        first clock: published after it came up, it arrives after the whole history. A graph
        that has just started has no history: its first status is as young as the clock."""
        if self.first_clock_ns is None:
            return False
        if self.oldest_status_ns is None:       # statuses without a stamp: nothing to order
            return True
        joined = self.oldest_status_ns < self.first_clock_ns - HISTORY_AGE_NS
        if not joined or self.status_ns >= self.first_clock_ns:
            return True
        if self.now_ns - self.first_clock_ns >= LIVE_STATUS_WAIT_NS:
            self._log(Level.INFO, f'no controller status since this node came up '
                                  f'({LIVE_STATUS_WAIT_NS * 1e-9:g} s of sim time): planning from '
                                  'the newest latched one')
            return True
        return False

    def _run_deferred(self):
        """The requests that came before the graph ran, in order, once it runs."""
        if not self.deferred or not self._graph_ready():
            return
        waiting, self.deferred = self.deferred, []
        for text in waiting:
            records = self.take_request(text)    # its _flush returns self._out (and empties it):
            self._out += records                 # `self._out += self.take_request()` doubled it

    def _conflict(self, goal_id: str) -> str:
        first = self.goals.first(goal_id)
        return (f'goal_id {goal_id}: used already for another request ({first[:160]}); '
                'a goal id names one request: choose a new one')

    def plan_request(self, q0, request: GoalRequest) -> Trajectory:
        duration = request.duration if request.duration is not None else self.pose_duration
        if request.kind == 'move':
            return self.plan_named(q0, request.move)
        if request.kind == 'joints':
            return self.plan_joint(q0, self.joint_names, [list(request.positions)], [duration])
        if request.kind == 'pose':
            return self.plan_cartesian(q0, [pose_from_xyz_euler(*request.positions)], [duration])
        if request.via_kind == 'joints':
            return self.plan_joint(q0, self.joint_names, [list(p) for p in request.via_points],
                                   request.via_times)
        return self.plan_cartesian(q0, [pose_from_xyz_euler(*p) for p in request.via_points],
                                   request.via_times)

    def stop(self, stop_id: str) -> list:
        """A stop request: the active move's stream ends at the next instant not covered yet;
        the controller halts the move there (it holds where measured) and the goal ends
        ``stopped``. The request itself succeeds at once, naming the goal it stops."""
        move = self.move
        if move is None:
            self._status(GoalState.SUCCEEDED, Level.INFO, 'no active move: nothing to stop',
                         goal_id=stop_id, stopped_goal='')
        elif move.stop_id:
            self._status(GoalState.SUCCEEDED, Level.INFO, f'goal {move.goal_id} is stopping already '
                         f'(request {move.stop_id})', goal_id=stop_id, stopped_goal=move.goal_id)
        elif move.start_ns is None or self.next_index == 0:       # nothing streamed: it ends here
            self.move = None
            self._log(Level.INFO, f'goal {move.goal_id} stopped (request {stop_id}) before its first sample')
            self._status(GoalState.STOPPED, Level.INFO, f'stopped by request {stop_id} before its '
                         'first sample', goal_id=move.goal_id, stop_id=stop_id)
            self._status(GoalState.SUCCEEDED, Level.INFO, f'stopped goal {move.goal_id}',
                         goal_id=stop_id, stopped_goal=move.goal_id)
        elif self.next_index >= len(move.trajectory):
            self._status(GoalState.SUCCEEDED, Level.INFO, f'goal {move.goal_id} has streamed every '
                         'sample: it ends on its own', goal_id=stop_id, stopped_goal='')
        else:
            move.stop_id = stop_id
            at = self.covered_ns + self.period_ns
            self._log(Level.INFO, f'goal {move.goal_id}: stop request {stop_id}: its stream ends at '
                                  f't = {at * 1e-9:.4f} s')
            self._status(GoalState.SUCCEEDED, Level.INFO, f'goal {move.goal_id} stops at '
                         f't = {at * 1e-9:.4f} s', goal_id=stop_id, stopped_goal=move.goal_id,
                         stop_time=f'{at * 1e-9:.4f}')
        return self._flush()

    # --- goals from arrays (the node parses the messages) ----------------------------------
    def plan_joint(self, q0, names, positions, times) -> Trajectory:
        """``positions``: one list per point, in the order of ``names``; ``times``: s from start."""
        names = list(names)
        if sorted(names) != sorted(self.joint_names):
            raise GoalRejected(f'joint goal: joint_names {names} must be exactly {self.joint_names}')
        order = [names.index(n) for n in self.joint_names]
        if not positions:
            raise GoalRejected('joint goal: no points')
        targets = []
        for i, point in enumerate(positions):
            if len(point) != len(names):
                raise GoalRejected(f'joint goal: point {i} has {len(point)} positions, '
                                   f'expected {len(names)}')
            targets.append([point[j] for j in order])
        return plan_joint_move(self.model, q0, targets, self.on_grid(times), self.period)

    def plan_pose(self, q0, pose: np.ndarray) -> Trajectory:
        """A tool pose (4x4, base frame) reached in ``pose_duration``."""
        return plan_cartesian_move(self.model, q0, [pose], [self.on_grid([self.pose_duration])[0]],
                                   self.period, self.cartesian_method, self.tolerance_m)

    def plan_cartesian(self, q0, poses, times) -> Trajectory:
        """Tool poses (4x4, base frame) at ``times`` (s from start)."""
        if not poses:
            raise GoalRejected('Cartesian goal: no points')
        method = self.cartesian_method if len(poses) == 1 else 'ik'
        return plan_cartesian_move(self.model, q0, poses, self.on_grid(times), self.period,
                                   method, self.tolerance_m)

    def plan_named(self, q0, name: str) -> Trajectory:
        return plan_named_move(self.model, self.description.move(name), q0, self.period)

    def on_grid(self, times) -> list:
        """Round times up to the controller period (a move ends on a cycle), once they are
        checked: finite, increasing, at most ``max_goal_duration`` and ``max_goal_points``."""
        times = list(times)
        if len(times) > self.max_goal_points:
            raise GoalRejected(f'goal: {len(times)} points, at most {self.max_goal_points} '
                               '(parameter max_goal_points)')
        previous = 0.0
        for i, t in enumerate(times):
            if not (math.isfinite(t) and t > previous):
                raise GoalRejected(f'goal: point {i} at {t!r} s from the start: times must be '
                                   f'finite and increasing from 0 (the previous: {previous:g} s)')
            previous = t
        if times and times[-1] > self.max_goal_duration:
            raise GoalRejected(f'goal: {times[-1]:g} s long, at most {self.max_goal_duration:g} s '
                               '(parameter max_goal_duration); not planned')
        return [np.ceil(t / self.period - 1e-6) * self.period for t in times]

    # --- what happens when ---------------------------------------------------------------
    def _start_state(self) -> np.ndarray:
        if self.now_ns is None or self.setpoint is None:
            raise GoalRejected('the graph is not running yet (no /clock or no controller state)')
        if self.move is not None:
            raise GoalRejected(f'a move is active (goal {self.move.goal_id}); wait for its end')
        if self.controller_mode == Mode.STOPPED:
            raise GoalRejected('the controller has stopped after a fault; reset the boards first')
        return self.setpoint.copy()

    def _schedule(self, start_ns: Optional[int] = None):
        """The move's first instant: given (the gate), or the first the stream has not covered,
        at least ``lead_cycles + 1`` cycles after the clock."""
        move = self.move
        if start_ns is None:
            start_ns = (self.now_ns // self.period_ns + self.lead_cycles + 1) * self.period_ns
            if self.covered_ns is not None:
                start_ns = max(start_ns, self.covered_ns + self.period_ns)
        move.start_ns = start_ns
        trajectory = move.trajectory
        self._log(Level.INFO, f'goal {move.goal_id} accepted: {trajectory.kind} move of '
                              f'{trajectory.duration:g} s from t = {start_ns * 1e-9:.4f} s {move.info}')
        self._status(GoalState.ACCEPTED, Level.INFO, '', goal_id=move.goal_id,
                     start_time=f'{start_ns * 1e-9:.4f}', start_ns=start_ns, duration=f'{trajectory.duration:g}',
                     kind=trajectory.kind, peak_torque=np.round(move.peaks['peak_torque'], 1).tolist(),
                     **move.info)

    def _mark_idle(self, up_to: Optional[int] = None):
        """An empty reference for every instant up to the horizon (or ``up_to``) that no
        sample covers. A closed gate caps the horizon."""
        horizon = self.now_ns + self.lead_cycles * self.period_ns if up_to is None else up_to
        if self.gate_ns is not None:
            horizon = min(horizon, self.gate_ns)
        t = self.now_ns if self.covered_ns is None else self.covered_ns + self.period_ns
        while t <= horizon:
            self._out.append(Idle(t))
            t += self.period_ns
        self.covered_ns = horizon if self.covered_ns is None else max(self.covered_ns, horizon)
        if self.gate_ns is not None and self.covered_ns >= self.gate_ns and not self.gate_announced:
            self.gate_announced = True    # latched: a launcher that missed the last clocks knows
            self._status(GoalState.WAITING, Level.INFO,
                         f'for the first goal: the stream waits at t = {self.gate_ns * 1e-9:.4f} s')

    def _stream(self):
        """The active move's samples up to the horizon."""
        if self.move is None or self.now_ns is None:
            return
        if self.move.start_ns is None:
            self._schedule()
        move = self.move
        if move.stop_id:                          # stopped: the instants ahead are "no move"
            return
        horizon = self.now_ns + self.lead_cycles * self.period_ns
        while self.next_index < len(move.trajectory):
            k = self.next_index
            t = move.start_ns + k * self.period_ns
            if t > horizon:
                break
            if k == 0:
                self._mark_idle(t - self.period_ns)    # the stream stays contiguous up to the start
            self._out.append(Sample(t, k, move.trajectory))
            self.covered_ns = t if self.covered_ns is None else max(self.covered_ns, t)
            if k == 0:
                self._status(GoalState.EXECUTING, Level.INFO, '', goal_id=move.goal_id)
            self.next_index += 1

    # --- outputs -------------------------------------------------------------------------
    def _status(self, state: GoalState, level: Level, reason: str, **values):
        self._out.append(Status(state, level, reason, {k: str(v) for k, v in values.items()},
                                self.now_ns))

    def _log(self, level: Level, text: str):
        self._out.append(Log(level, text))

    def _flush(self) -> list:
        out, self._out = self._out, []
        return out
