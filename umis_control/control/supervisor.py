"""The controller's cycle, without ROS: which setpoint to track, when to stop and hold.

Each 400 Hz cycle gets the boards' measured positions and estimated velocities (never the
plant's true state), the reference sample for this instant if a move is streaming, and
what is wrong with the board data (a board in fault, data too old). Modes:

* ``holding``: no move active; track the hold position at rest (gravity + PD);
* ``tracking``: a move is streaming; track its samples; at its end, hold its last point;
* ``settling``: the move's last sample has passed but the arm is not yet within the goal
  tolerance; it has ``goal_time`` to get there (joint_trajectory_controller's goal_time);
* ``stopped``: the board data went bad during a move (fault, stale data): the move is
  dropped and the arm holds where it was measured; a new move is accepted only once the
  data is good again (:meth:`Supervisor.data_good` returns to ``holding``).

A move whose stream ends before its last sample (the trajectory node covers an instant of the
move with "no move": an operator's stop request) is halted: the arm holds where it was
measured, event ``halted`` (its own outcome, not a fault: the mode is ``holding``).

A move succeeds ("finished") only within its tolerances (:class:`Tolerances`, the config's
``control.tolerances``): a joint beyond its path tolerance or the tool beyond its deviation
while the move runs, or a joint not within its goal tolerance ``goal_time`` after the end,
aborts the move ("aborted: tolerance: ..."; the arm holds where it was measured). A hold
that drifts beyond the hold tolerance from where it started is reported ("drifting: ...").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Optional

import numpy as np

from . import _cycle_kernels as kernels
from .laws import ComputedTorque, ControlLaw, IndependentPID, _vectors
from .tool_point import ToolPoint

__all__ = ['ReferenceSample', 'CycleResult', 'Supervisor', 'Tolerances', 'Mode', 'Event']


class _Named(str, Enum):
    """A choice that is also its name as a string (statuses, logs, comparisons)."""
    def __str__(self):
        return self.value

    __format__ = str.__format__


class Mode(_Named):
    WAITING = 'waiting'        # no data yet
    HOLDING = 'holding'
    TRACKING = 'tracking'
    SETTLING = 'settling'      # past the move's end, not yet within the goal tolerance
    STOPPED = 'stopped'        # the board data went bad: holding where measured


class Event(_Named):
    STARTED = 'started'
    FINISHED = 'finished'      # within its tolerances
    STOPPED = 'stopped'        # a problem with the data (reason: which board, why)
    ABORTED = 'aborted'        # outside its tolerances, or the stream late (reason: the figure)
    RECOVERED = 'recovered'
    DRIFTING = 'drifting'      # a hold drifting beyond its tolerance (reason: the figure)
    HALTED = 'halted'          # the stream ended the move early (a stop request): holding


@dataclass(frozen=True)
class Tolerances:
    """rad per axis (path, goal, hold), s (goal_time), m (tool); None / 0: not checked."""
    path: Optional[np.ndarray] = None
    goal: Optional[np.ndarray] = None
    goal_time: float = 0.0
    tool: float = 0.0
    hold: Optional[np.ndarray] = None

    @classmethod
    def from_settings(cls, control) -> 'Tolerances':
        vec = lambda v: np.asarray(v, dtype=float) if len(v) else None   # noqa: E731
        return cls(vec(control.path_tolerance), vec(control.goal_tolerance), control.goal_time,
                   control.tool_tolerance, vec(control.hold_tolerance))


def _beyond(errors, limits, what: str) -> str:
    """The worst joint beyond its limit, in words; '' if none."""
    if limits is None:
        return ''
    excess = np.abs(errors) / limits
    i = int(np.argmax(excess))
    if excess[i] <= 1.0:
        return ''
    return f'joint {i + 1} {what} {abs(errors[i]):.4g} rad > {limits[i]:.4g} rad'



@dataclass(frozen=True)
class ReferenceSample:
    time: float                  # s, sim time of the sample
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    end_time: float              # s, sim time of the move's last sample
    move_id: str = ''


@dataclass
class CycleResult:
    effort: np.ndarray
    mode: str
    q_desired: np.ndarray
    qd_desired: np.ndarray
    error: np.ndarray            # q_d - q
    error_rate: np.ndarray       # qd_d - qd
    event: str = ''              # the event in words: 'started', 'stopped: <reason>', ...
    move_id: str = ''
    event_kind: Optional[Event] = None
    event_reason: str = ''


def _event(kind: Event, reason: str = '') -> tuple:
    """(text, kind, reason) of an event."""
    return (f'{kind.value}: {reason}' if reason else kind.value), kind, reason


class Supervisor:
    def __init__(self, law: ControlLaw, gravity_torque=None, tolerances: Tolerances = Tolerances(),
                 tool_position=None, compiled: bool = True):
        """``compiled`` False: the numpy reference of every compiled step (the law's too)."""
        self.law = law
        if not compiled and hasattr(law, 'compiled'):
            law.compiled = False
        self.mode = Mode.WAITING
        self.hold_position: Optional[np.ndarray] = None
        self.move_id = ''
        self.stop_reason = ''
        self.aborted_move = ''                  # its remaining samples are ignored
        self.tolerances = tolerances
        self._gravity = gravity_torque          # q -> G(q): preload of an independent PID
        self._tool = tool_position              # q -> tool point (m): the tool-deviation check
        self._settle_deadline = 0.0
        self._hold_anchor = None                # measured q where the current hold began
        self._drifting = False
        self._last_sample: Optional[ReferenceSample] = None
        self.missed_samples = 0                 # tracking, no sample for the instant (real time)
        self.max_missed = 4                     # in a row: the stream's lead; then the move stops
        # the current (or last) move's largest |q_d - q| per joint and tool deviation (m) over
        # its samples: bookkeeping for the status, never an input of the law
        self.move_max_error: Optional[np.ndarray] = None
        self.move_max_tool = float('nan')
        # the path check in one compiled call (_path_violation_reference is its reference):
        # with no tool check, or the model's own tool point (ToolPoint)
        self.compiled = compiled and (tool_position is None or (
            isinstance(tool_position, ToolPoint) and tool_position.compiled))
        # the laws whose tracked cycle is one compiled call with the path check (their
        # torque not overridden by a subclass)
        self._fused_law = ('computed_torque' if isinstance(law, ComputedTorque)
                           and type(law).torque is ComputedTorque.torque else
                           'independent_pid' if isinstance(law, IndependentPID)
                           and type(law).torque is IndependentPID.torque else '')
        none = np.zeros(0)
        self._path_tol = tolerances.path if tolerances.path is not None else none
        if isinstance(tool_position, ToolPoint):
            frames = tool_position.frames.shape           # the supervisor's own scratch
            self._tool_arrays = tool_position.arrays + (np.zeros(frames), np.zeros(frames))
        else:
            self._tool_arrays = (none, none, none, np.zeros((4, 4)), np.zeros((2, 4, 4)),
                                 np.zeros((2, 4, 4)))

    def _start_hold(self, q):
        self._hold_anchor = np.array(q, dtype=float)
        self._drifting = False

    def _track(self, q, qd, q_d, qd_d, qdd_d):
        """(violation, effort) of a tracked sample: :meth:`_path_violation`'s words, and the
        law's output on the sample when the move is within its tolerances (None otherwise:
        the law then runs on the hold). One compiled call for the laws of this package
        (``_cycle_kernels.track_*``); the reference: ``_path_violation`` then ``law.torque``."""
        law = self.law
        kind = self._fused_law
        mme = self.move_max_error
        tol = self.tolerances
        if not (kind and self.compiled and law.compiled and type(mme) is np.ndarray
                and mme.dtype == np.float64 and mme.shape == q.shape
                and _vectors(q.shape[0], q, qd, q_d, qd_d, qdd_d)
                and (tol.path is None or self._path_tol.shape == q.shape)):
            violation = self._path_violation(q, q_d)
            return violation, None
        has_tool = self._tool is not None
        if kind == 'computed_torque':
            beyond, deviation, violated, effort = kernels.track_computed_torque(
                q, q_d, mme, self._path_tol, tol.path is not None, has_tool, float(tol.tool),
                *self._tool_arrays, law._table, law._com, law._inertia,
                law._dynamics.gravity_base_acceleration, law._has_ki, law._friction_code,
                law._friction_from_desired, law.period, law.integral, law.saturated, law._raw,
                qd, qd_d, qdd_d)
        else:
            beyond, deviation, violated, effort = kernels.track_independent_pid(
                q, q_d, mme, self._path_tol, tol.path is not None, has_tool, float(tol.tool),
                *self._tool_arrays, law._table, law._has_ki, law.period, law.integral,
                law.saturated, law._raw, qd, qd_d)
        text = _beyond(q_d - q, tol.path, 'path error') if beyond else ''
        if has_tool:
            self.move_max_tool = max(self.move_max_tool, deviation)
            if not text and tol.tool > 0 and deviation > tol.tool:
                text = f'tool deviation {deviation:.4g} m > {tol.tool:.4g} m'
        return text, (None if violated else effort)

    def _path_violation(self, q, q_d) -> str:
        """Why the move is off its path ('' if not); the move's largest errors updated."""
        mme = self.move_max_error
        if not (self.compiled and type(mme) is np.ndarray and mme.shape == q.shape
                and q_d.shape == q.shape and mme.dtype == np.float64
                and (self.tolerances.path is None or self._path_tol.shape == q.shape)):
            return self._path_violation_reference(q, q_d)
        tol = self.tolerances
        beyond, deviation = kernels.path_check(q, q_d, mme, self._path_tol,
                                               tol.path is not None, self._tool is not None,
                                               *self._tool_arrays)
        text = _beyond(q_d - q, tol.path, 'path error') if beyond else ''
        if self._tool is not None:
            self.move_max_tool = max(self.move_max_tool, deviation)
            if not text and tol.tool > 0 and deviation > tol.tool:
                text = f'tool deviation {deviation:.4g} m > {tol.tool:.4g} m'
        return text

    def _path_violation_reference(self, q, q_d) -> str:
        """The numpy path check (the reference of :meth:`_path_violation`)."""
        tol = self.tolerances
        error = q_d - q
        self.move_max_error = np.maximum(self.move_max_error, np.abs(error))
        text = _beyond(error, tol.path, 'path error')
        if self._tool is not None:
            deviation = float(np.linalg.norm(self._tool(q) - self._tool(q_d)))
            self.move_max_tool = max(self.move_max_tool, deviation)
            if not text and tol.tool > 0 and deviation > tol.tool:
                text = f'tool deviation {deviation:.4g} m > {tol.tool:.4g} m'
        return text

    def stop(self, reason: str) -> Optional[CycleResult]:
        """Stop without a cycle (no data will come: every board is gone). The result carries
        the event and the hold; None if already stopped."""
        if self.mode is Mode.STOPPED or self.hold_position is None:
            return None
        self.mode, self.stop_reason = Mode.STOPPED, reason
        zero = np.zeros_like(self.hold_position)
        text, kind, why = _event(Event.STOPPED, reason)
        return CycleResult(zero, self.mode, self.hold_position, zero, zero, zero, text,
                           self.move_id, kind, why)

    def _abort(self, q, reason: str) -> tuple:
        """Drop the move (its remaining samples are ignored), hold where measured."""
        self.hold_position = q.copy()
        self.mode, self.aborted_move = Mode.HOLDING, self.move_id
        self._start_hold(q)
        return _event(Event.ABORTED, reason)

    def cycle(self, t: float, q, qd, reference: Optional[ReferenceSample] = None,
              problem: str = '', refused: str = '', halted: bool = False,
              refused_move: str = '') -> CycleResult:
        """One cycle. ``problem``: a fault (the move stops, STOPPED until it clears);
        ``refused``: the instant's reference sample was refused (the move in progress is
        aborted with that reason; the arm holds where measured); ``halted``: the stream said
        "no move" at an instant of the move being tracked (a stop request): the move ends
        here, the arm holds where measured (event ``halted``); ``refused_move``: the move
        whose sample was refused: one that has not started is aborted (reported once) and the
        arm goes on holding."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        event = ('', None, '')
        effort = None                      # the law's output, when a tracked cycle computed it
        if refused and not problem and self.mode in (Mode.TRACKING, Mode.SETTLING):
            event = self._abort(q, f'reference refused: {refused}')
            reference = None
        elif (refused and not problem and refused_move and self.mode is Mode.HOLDING
              and refused_move not in (self.move_id, self.aborted_move)):
            self.move_id, self.aborted_move = refused_move, refused_move   # never started
            self.move_max_error = None
            event = _event(Event.ABORTED, f'reference refused: {refused}')
        elif halted and not problem and reference is None and self.mode is Mode.TRACKING:
            self.hold_position = q.copy()
            self.mode, self.aborted_move = Mode.HOLDING, self.move_id
            self._start_hold(q)
            event = _event(Event.HALTED, f'the stream ended the move at t = {t:.4f} s (a stop '
                                         'request): holding where measured')
        if self.mode is Mode.WAITING:         # first data: hold where the arm is
            self.hold_position = q.copy()
            self.law.reset()
            if isinstance(self.law, IndependentPID) and self._gravity is not None:
                self.law.preload(self._gravity(q))
            self.mode = Mode.HOLDING
            self._start_hold(q)
        if problem:
            if self.mode is not Mode.STOPPED:
                event = _event(Event.STOPPED, problem)
                if self.mode is Mode.TRACKING:
                    self.hold_position = q.copy()
                self.mode, self.stop_reason = Mode.STOPPED, problem
            reference = None
        elif self.mode is Mode.STOPPED:
            self.mode, self.stop_reason, event = Mode.HOLDING, '', _event(Event.RECOVERED)
            self._start_hold(q)
        zero = np.zeros(q.shape)
        if reference is not None and reference.move_id and reference.move_id == self.aborted_move:
            reference = None                   # the rest of an aborted move's stream
        tol = self.tolerances
        if reference is not None and self.mode in (Mode.HOLDING, Mode.TRACKING, Mode.SETTLING):
            if self.mode is not Mode.TRACKING or reference.move_id != self.move_id:
                event = _event(Event.STARTED)
                self.move_max_error = np.zeros_like(q)
                self.move_max_tool = 0.0 if self._tool is not None else math.nan
            self.mode, self.move_id = Mode.TRACKING, reference.move_id
            self._last_sample, self.missed_samples = reference, 0
            q_d, qd_d, qdd_d = reference.q, reference.qd, reference.qdd
            violation, effort = self._track(q, qd, np.asarray(q_d, dtype=float), qd_d, qdd_d)
            if violation:
                event = self._abort(q, f'tolerance: {violation}')
                q_d, qd_d, qdd_d = self.hold_position, zero, zero
            elif reference.time >= reference.end_time - 1e-9:
                self.hold_position = np.array(reference.q, dtype=float)
                if _beyond(self.hold_position - q, tol.goal, 'goal error'):
                    self.mode, self._settle_deadline = Mode.SETTLING, t + tol.goal_time
                else:
                    self.mode, event = Mode.HOLDING, _event(Event.FINISHED)
                    self._start_hold(q)
        elif (self.mode is Mode.TRACKING and self._last_sample is not None
              and t < self._last_sample.end_time - 1e-9):
            # a sample is late (real time: the stream runs behind): track the last one a few
            # cycles, then stop; a move never 'finishes' before its end
            self.missed_samples += 1
            if self.missed_samples > self.max_missed:
                event = self._abort(q, f'reference stream late: no sample for {self.missed_samples} '
                                       f'cycles (t = {t:.4f} s)')
                q_d, qd_d, qdd_d = self.hold_position, zero, zero
            else:
                q_d, qd_d, qdd_d = self._last_sample.q, zero, zero
        else:
            if self.mode is Mode.TRACKING:     # the stream's last sample has passed
                self.mode, event = Mode.HOLDING, _event(Event.FINISHED)
                self._start_hold(q)
            elif self.mode is Mode.SETTLING:
                miss = _beyond(self.hold_position - q, tol.goal, 'goal error')
                if not miss:
                    self.mode, event = Mode.HOLDING, _event(Event.FINISHED)
                    self._start_hold(q)
                elif t >= self._settle_deadline - 1e-9:
                    event = self._abort(q, f'tolerance: {miss} {tol.goal_time:g} s after the end')
            elif self.mode is Mode.HOLDING and not event[0] and self._hold_anchor is not None:
                drift = _beyond(q - self._hold_anchor, tol.hold, 'drifted')
                if drift and not self._drifting:
                    event = _event(Event.DRIFTING, f'{drift} from where the hold began')
                self._drifting = bool(drift)
            q_d, qd_d, qdd_d = self.hold_position, zero, zero
        if effort is None:
            effort = self.law.torque(q, qd, q_d, qd_d, qdd_d)
        text, kind, why = event
        return CycleResult(effort, self.mode, np.asarray(q_d), np.asarray(qd_d), q_d - q,
                           qd_d - qd, text, self.move_id, kind, why)
