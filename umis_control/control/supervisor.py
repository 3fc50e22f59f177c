"""The controller's cycle, without ROS: which setpoint to track, when to stop and hold.

Each 400 Hz cycle gets the boards' measured positions and estimated velocities (never the
plant's true state), the reference sample for this instant if a move is streaming, and
what is wrong with the board data (a board in fault, data too old). Modes:

* ``holding``: no move active; track the hold position at rest (gravity + PD);
* ``tracking``: a move is streaming; track its samples; at its end, hold its last point;
* ``stopped``: the board data went bad during a move (fault, stale data): the move is
  dropped and the arm holds where it was measured; a new move is accepted only once the
  data is good again (:meth:`Supervisor.data_good` returns to ``holding``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .laws import ControlLaw, IndependentPID

__all__ = ['ReferenceSample', 'CycleResult', 'Supervisor']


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
    event: str = ''              # 'started', 'finished', 'stopped: <reason>', 'recovered'
    move_id: str = ''


class Supervisor:
    def __init__(self, law: ControlLaw, gravity_torque=None):
        self.law = law
        self.mode = 'waiting'
        self.hold_position: Optional[np.ndarray] = None
        self.move_id = ''
        self.stop_reason = ''
        self._gravity = gravity_torque          # q -> G(q): preload of an independent PID

    def stop(self, reason: str) -> Optional[CycleResult]:
        """Stop without a cycle (no data will come: every board is gone). The result carries
        the event and the hold; None if already stopped."""
        if self.mode == 'stopped' or self.hold_position is None:
            return None
        self.mode, self.stop_reason = 'stopped', reason
        zero = np.zeros_like(self.hold_position)
        return CycleResult(zero, self.mode, self.hold_position, zero, zero, zero,
                           f'stopped: {reason}', self.move_id)

    def cycle(self, t: float, q, qd, reference: Optional[ReferenceSample] = None,
              problem: str = '') -> CycleResult:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        event = ''
        if self.mode == 'waiting':            # first data: hold where the arm is
            self.hold_position = q.copy()
            self.law.reset()
            if isinstance(self.law, IndependentPID) and self._gravity is not None:
                self.law.preload(self._gravity(q))
            self.mode = 'holding'
        if problem:
            if self.mode != 'stopped':
                event = f'stopped: {problem}'
                if self.mode == 'tracking':
                    self.hold_position = q.copy()
                self.mode, self.stop_reason = 'stopped', problem
            reference = None
        elif self.mode == 'stopped':
            self.mode, self.stop_reason, event = 'holding', '', 'recovered'
        zero = np.zeros_like(q)
        if reference is not None and self.mode in ('holding', 'tracking'):
            if self.mode == 'holding' or reference.move_id != self.move_id:
                event = 'started'
            self.mode, self.move_id = 'tracking', reference.move_id
            q_d, qd_d, qdd_d = reference.q, reference.qd, reference.qdd
            if reference.time >= reference.end_time - 1e-9:
                self.hold_position = np.array(reference.q, dtype=float)
                self.mode, event = 'holding', 'finished'
        else:
            if self.mode == 'tracking':        # the stream stopped before its end
                self.mode, event = 'holding', 'finished'
            q_d, qd_d, qdd_d = self.hold_position, zero, zero
        effort = self.law.torque(q, qd, q_d, qd_d, qdd_d)
        return CycleResult(effort, self.mode, np.asarray(q_d), np.asarray(qd_d), q_d - q,
                           qd_d - qd, event, self.move_id)
