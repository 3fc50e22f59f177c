"""Several joint boards as one compiled core working on arrays, without ROS.

:class:`BoardBank` holds the servo-loop state of every board of a bus (one row per axis) and
does per controller cycle what :class:`umis_sim.board.JointBoard` does per board (001 section
8.3-8.4, fig. 8.10): quantise the encoder samples, the ten-period velocity, latch and check the
commands, the watchdog, the torque saturation, the brakes, the drive's current loop, each as
one numba call over all axes and servo periods (no Python per axis or per period). The scalar
:class:`JointBoard` stays the reference: ``tests/test_board_core.py`` compares the two bit for
bit on random samples and commands over many cycles, faults, rejections and watchdog trips
included. The same floating-point operations in the same order (no fast-math).

What needs words (the watchdog's fault reason, a rejected command's reason) is built in Python,
only on the cycles where it happens, with the same text as the scalar board.

:class:`BoardBankCycle` is the boards' side of the lockstep handshake of the in-process loop
(:mod:`umis_sim.closed_loop`) for this bank: what :class:`umis_sim.board_cycle.BoardCycle`
does per board with latency 1, waiting for the controller, no fault injection.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .board import VELOCITY_WINDOW, BoardConfig, BoardReport, BoardState

__all__ = ['BoardBank', 'BoardBankCycle']

_OPTS = dict(cache=True, nogil=True, fastmath=False, error_model='numpy')

DISABLED, ENABLED, FAULT = 0, 1, 2
_STATES = (BoardState.DISABLED, BoardState.ENABLED, BoardState.FAULT)
_HISTORY = VELOCITY_WINDOW + 1

# The bank's arrays, one row per axis (a few packed arrays: a compiled call's cost grows with
# its number of arguments). Settings, float: (n, 8); int: (n, 7).
RES, PERIOD, TIMEOUT, LIMIT, REJECT, FACTOR, LAG, LAG_MEAN = range(8)
REPORTED, PHASE, PERIODS, IDEAL, BRAKE, IDEAL_DRIVE, LAGGING = range(7)
# State, float: (n, 10); int: (n, 11).
(COMMAND, COMMAND_TIME, PREVIOUS, LAST_EFFORT, DRIVE_TORQUE, MAX_AGE, REPORT_POS, REPORT_VEL,
 TRIPPED_AT, LAST_STAMP) = range(10)
(STATE, HAS_COMMAND, H_START, H_COUNT, STALE, BRAKE_END, WHICH, ACCEPTED, PENDING, FRESH,
 REFUSED) = range(11)
# what a call tells the Python side (bits of its return value)
TRIPPED, REJECTED, BAD_FRAME, STILL_PENDING = 1, 2, 4, 8


@njit(inline='always', **_OPTS)
def _clamp(limit, value):
    """max(-limit, min(limit, value)) as Python computes it."""
    low = value if not (limit < value) else limit
    return low if not (low < -limit) else -limit


@njit(**_OPTS)
def bank_process(positions, true_velocities, F, I, X, S, H):
    """JointBoard.process_samples of every axis: ``positions``/``true_velocities`` (periods,
    axes), oldest first; H (axes, VELOCITY_WINDOW + 1) is the ring of quantised positions."""
    periods, axes = positions.shape
    size = H.shape[1]
    for a in range(axes):
        res = F[a, RES]
        for k in range(periods):
            # round() half to even; + 0.0: round(-0.3) * res is 0.0, not -0.0
            measured = np.rint(positions[k, a] / res) * res + 0.0
            count = S[a, H_COUNT]
            if count < size:
                H[a, (S[a, H_START] + count) % size] = measured
                S[a, H_COUNT] = count + 1
            else:
                H[a, S[a, H_START]] = measured
                S[a, H_START] = (S[a, H_START] + 1) % size
            if k == I[a, REPORTED]:
                if I[a, IDEAL]:
                    X[a, REPORT_POS] = positions[k, a]
                    X[a, REPORT_VEL] = true_velocities[k, a]
                else:
                    X[a, REPORT_POS] = measured
                    count = S[a, H_COUNT]
                    if count < 2:
                        X[a, REPORT_VEL] = 0.0
                    else:
                        newest = H[a, (S[a, H_START] + count - 1) % size]
                        oldest = H[a, S[a, H_START]]
                        X[a, REPORT_VEL] = (newest - oldest) / ((count - 1) * F[a, PERIOD])


@njit(**_OPTS)
def bank_efforts(cycle_start, F, I, X, S, efforts):
    """JointBoard.efforts_for_next_cycle of the axes flagged S[:, WHICH]: their columns of
    ``efforts`` (periods, axes) filled (the drive's torques), S[:, BRAKE_END] the brake of the
    last period, X[:, TRIPPED_AT] the instant the watchdog tripped (NaN: it did not).
    Returns TRIPPED if one did."""
    n = efforts.shape[0]
    out = 0
    for a in range(efforts.shape[1]):
        if not S[a, WHICH]:
            continue
        X[a, TRIPPED_AT] = np.nan
        T = F[a, PERIOD]
        limit = F[a, LIMIT]
        if S[a, STATE] == ENABLED:
            age = cycle_start - X[a, COMMAND_TIME]
            if age > I[a, PERIODS] * T + 1e-9:
                S[a, STALE] += 1
                if age > X[a, MAX_AGE]:
                    X[a, MAX_AGE] = age
        if (S[a, STATE] == ENABLED and I[a, PHASE] == 0
                and cycle_start + (n - 1) * T - X[a, COMMAND_TIME] <= F[a, TIMEOUT] + 1e-9):
            e = _clamp(limit, X[a, COMMAND])
            X[a, PREVIOUS] = X[a, COMMAND]
            X[a, LAST_EFFORT] = e
            for p in range(n):
                efforts[p, a] = e
            brake = False
        else:
            brake = False
            for p in range(n):
                t = cycle_start + p * T
                if S[a, STATE] == ENABLED and t - X[a, COMMAND_TIME] > F[a, TIMEOUT] + 1e-9:
                    S[a, STATE] = FAULT
                    X[a, TRIPPED_AT] = t
                    out |= TRIPPED
                if S[a, STATE] == ENABLED:
                    cmd = X[a, PREVIOUS] if p < I[a, PHASE] else X[a, COMMAND]
                    efforts[p, a] = _clamp(limit, cmd)
                    brake = False
                else:
                    efforts[p, a] = 0.0
                    brake = I[a, BRAKE] != 0
            X[a, PREVIOUS] = X[a, COMMAND] if S[a, HAS_COMMAND] else 0.0
            X[a, LAST_EFFORT] = efforts[n - 1, a]
        S[a, BRAKE_END] = brake
        if not I[a, IDEAL_DRIVE]:                 # JointBoard._drive
            k = F[a, FACTOR]
            y = X[a, DRIVE_TORQUE]
            for p in range(n):
                target = k * efforts[p, a]
                if I[a, LAGGING]:
                    mean = target + (y - target) * F[a, LAG_MEAN]
                    y = target + (y - target) * F[a, LAG]
                else:
                    mean = y = target
                efforts[p, a] = _clamp(limit, mean)
            X[a, DRIVE_TORQUE] = y
    return out


@njit(**_OPTS)
def bank_command(values, time, F, X, S):
    """JointBoard.command of the axes flagged S[:, WHICH]: S[:, ACCEPTED] 1 where latched. A
    value not finite or beyond the reject limit is rejected (REJECTED returned: the caller
    says why), in fault or not; in fault a valid one is not latched."""
    out = 0
    for a in range(values.shape[0]):
        S[a, ACCEPTED] = 0
        if not S[a, WHICH]:
            continue
        v = values[a]
        if not np.isfinite(v) or abs(v) > F[a, REJECT]:
            out |= REJECTED
            continue
        if S[a, STATE] == FAULT:
            continue
        X[a, PREVIOUS] = X[a, COMMAND] if S[a, HAS_COMMAND] else 0.0
        X[a, COMMAND] = v
        S[a, HAS_COMMAND] = 1
        X[a, COMMAND_TIME] = time
        S[a, STATE] = ENABLED
        S[a, ACCEPTED] = 1
    return out


@njit(**_OPTS)
def bank_frame_cycle(positions, true_velocities, t, required_stamp, F, I, X, S, H, efforts):
    """BoardCycle.frame of every board (lockstep, latency 1, the controller there): check the
    samples (BAD_FRAME: nothing done), report; a board not in fault whose command answering
    ``required_stamp`` has not come waits for it (S[:, PENDING]); the others drive now."""
    for k in range(positions.shape[0]):
        for a in range(positions.shape[1]):
            x, v = positions[k, a], true_velocities[k, a]
            if not (np.isfinite(x) and abs(x) <= 1.0e3 and np.isfinite(v) and abs(v) <= 1.0e4):
                return BAD_FRAME
    bank_process(positions, true_velocities, F, I, X, S, H)
    out = 0
    for a in range(positions.shape[1]):
        waits = S[a, STATE] != FAULT and X[a, LAST_STAMP] < required_stamp - 1e-12
        S[a, PENDING] = waits
        S[a, WHICH] = not waits
        if waits:
            out |= STILL_PENDING
    return out | bank_efforts(t, F, I, X, S, efforts)


@njit(**_OPTS)
def bank_command_cycle(values, stamp, cycle_time, required_stamp, F, I, X, S, efforts, brakes):
    """BoardCycle.command of every board with one command message: a command for an instant
    already latched is ignored; the drives waiting for this answer go out. ``brakes`` (periods,
    axes): each board's brake at the end of its drive, on every period (as the plant takes it)."""
    for a in range(values.shape[0]):
        fresh = not (stamp <= X[a, LAST_STAMP] + 1e-12)      # one command per instant
        S[a, WHICH] = S[a, FRESH] = fresh
        # a refusal the node logs: a fresh value rejected by a board not in fault
        S[a, REFUSED] = fresh and S[a, STATE] != FAULT and not (
            np.isfinite(values[a]) and abs(values[a]) <= F[a, REJECT])
    out = bank_command(values, cycle_time, F, X, S)
    release = stamp >= required_stamp - 1e-12
    for a in range(values.shape[0]):
        if S[a, ACCEPTED]:
            X[a, LAST_STAMP] = stamp
        S[a, WHICH] = S[a, PENDING] and release
        if S[a, WHICH]:
            S[a, PENDING] = 0
    out |= bank_efforts(cycle_time, F, I, X, S, efforts)
    for a in range(values.shape[0]):
        if S[a, PENDING]:
            out |= STILL_PENDING
        for p in range(brakes.shape[0]):
            brakes[p, a] = S[a, BRAKE_END] != 0
    return out


class BoardBank:
    """The boards of one bus, one row per axis: the state of :class:`JointBoard` in arrays.

    Every board must have the same ``periods_per_cycle`` (one bus cycle)."""

    def __init__(self, configs):
        configs = list(configs)
        if not configs:
            raise ValueError('BoardBank: no board configuration')
        if not all(isinstance(c, BoardConfig) for c in configs):
            raise ValueError('BoardBank: expected BoardConfig items')
        periods = {c.periods_per_cycle for c in configs}
        if len(periods) != 1:
            raise ValueError(f'BoardBank: the boards of one bus need the same periods_per_cycle, '
                             f'got {sorted(periods)}')
        self.configs = configs
        self.dof = n = len(configs)
        self.periods = P = periods.pop()
        self.F = F = np.zeros((n, 8))
        self.I = I = np.zeros((n, 7), dtype=np.int64)
        for a, c in enumerate(configs):
            F[a, RES], F[a, PERIOD], F[a, TIMEOUT] = c.resolution, c.servo_period, c.watchdog_timeout
            F[a, LIMIT], F[a, REJECT], F[a, FACTOR] = c.effort_limit, c.reject_above, c.torque_factor
            if c.current_loop_bandwidth > 0:            # as JointBoard.__init__
                tau = 1.0 / (2.0 * math.pi * c.current_loop_bandwidth)
                F[a, LAG] = math.exp(-c.servo_period / tau)
                F[a, LAG_MEAN] = tau / c.servo_period * (1.0 - F[a, LAG])
            I[a] = (P - 1 - c.phase_offset, c.phase_offset, c.periods_per_cycle, c.ideal_sensing,
                    c.has_brake, c.torque_factor == 1.0 and c.current_loop_bandwidth == 0.0,
                    c.current_loop_bandwidth > 0)
        self.X = X = np.zeros((n, 10))
        self.S = S = np.zeros((n, 11), dtype=np.int64)
        self.H = np.zeros((n, _HISTORY))
        X[:, COMMAND_TIME] = -math.inf
        X[:, LAST_STAMP] = -1.0
        X[:, TRIPPED_AT] = np.nan
        self.fault_reason = [''] * n
        self.silence_cause = [''] * n
        self.rejected_commands = [0] * n
        self.last_rejection = [''] * n
        self.efforts = np.zeros((P, n))          # the last drive's torques, the bank's own
        self._warm_up()

    def _warm_up(self):
        """Load (or compile) the kernels here, not in a real-time cycle: on scratch copies."""
        F, I, P, n = self.F, self.I, self.periods, self.dof
        X, S, H, E = self.X.copy(), self.S.copy(), self.H.copy(), np.zeros((P, n))
        zeros = np.zeros((P, n))
        bank_process(zeros, zeros, F, I, X, S, H)
        bank_efforts(0.0, F, I, X, S, E)
        bank_command(np.zeros(n), 0.0, F, X, S)
        bank_frame_cycle(zeros, zeros, 0.0, 0.0, F, I, X, S, H, E)
        bank_command_cycle(np.zeros(n), 0.0, 0.0, 0.0, F, I, X, S, E, np.zeros((P, n), dtype=np.bool_))

    # --- what the scalar board exposes, per axis (0-based index) ----------------------------
    def state(self, a: int) -> BoardState:
        return _STATES[self.S[a, STATE]]

    def report(self, a: int) -> BoardReport:
        """The last report of one board, as JointBoard.process_samples gives it."""
        X = self.X
        return BoardReport(float(X[a, REPORT_POS]), float(X[a, REPORT_VEL]),
                           float(X[a, LAST_EFFORT]), self.state(a))

    @property
    def report_positions(self) -> np.ndarray:
        return self.X[:, REPORT_POS]

    @property
    def report_velocities(self) -> np.ndarray:
        return self.X[:, REPORT_VEL]

    @property
    def brakes(self) -> np.ndarray:
        """The brake of each board at the end of its last drive."""
        return self.S[:, BRAKE_END] != 0

    def stale_cycles(self, a: int) -> int:
        return int(self.S[a, STALE])

    def max_command_age(self, a: int) -> float:
        return float(self.X[a, MAX_AGE])

    # --- the cycle's work ------------------------------------------------------------------
    def process_samples(self, positions, true_velocities):
        """Every board's samples of one cycle, (periods, axes) oldest first: the reported
        (positions, velocities) (views of the bank's state, valid until the next call)."""
        bank_process(np.asarray(positions, dtype=float), np.asarray(true_velocities, dtype=float),
                     self.F, self.I, self.X, self.S, self.H)
        return self.report_positions, self.report_velocities

    def _which(self, which):
        self.S[:, WHICH] = 1 if which is None else np.asarray(which, dtype=bool)

    def command(self, efforts, time: float, which=None) -> np.ndarray:
        """Latch one command per board (``which``: the boards that got one, default all),
        received at sim time ``time``: True where latched. An invalid value is rejected with
        the scalar board's words."""
        self._which(which)
        values = np.asarray(efforts, dtype=float)
        if bank_command(values, time, self.F, self.X, self.S) & REJECTED:
            self._reject_invalid(values)
        return self.S[:, ACCEPTED] != 0

    def _reject_invalid(self, values):
        for a in range(self.dof):
            v, cfg = float(values[a]), self.configs[a]
            if not self.S[a, WHICH]:
                continue
            if not math.isfinite(v):
                self.reject(a, f'{cfg.joint_name}: command {v!r} is not a finite number')
            elif abs(v) > cfg.reject_above:
                self.reject(a, f'{cfg.joint_name}: command {v:.6g} N*m is out of range '
                               f'(|effort| <= {cfg.reject_above:g})')

    def reject(self, a: int, reason: str):
        """Count an invalid command (it counts as no command for the watchdog)."""
        self.rejected_commands[a] += 1
        self.last_rejection[a] = reason

    def inject_fault(self, a: int, reason: str):
        self.S[a, STATE] = FAULT
        self.fault_reason[a] = reason

    def reset(self, a: int) -> bool:
        if self.S[a, STATE] != FAULT:
            return False
        self.S[a, STATE] = DISABLED
        self.fault_reason[a] = ''
        self.S[a, HAS_COMMAND] = 0
        self.X[a, COMMAND] = 0.0
        self.X[a, COMMAND_TIME] = -math.inf
        return True

    def efforts_for_next_cycle(self, cycle_start: float, which=None):
        """The drive of the servo periods starting at ``cycle_start`` for the boards ``which``
        (default all): (efforts (periods, axes), brake of each board's last period); the bank's
        own arrays (the columns of the other boards are left as they were)."""
        self._which(which)
        if bank_efforts(cycle_start, self.F, self.I, self.X, self.S, self.efforts) & TRIPPED:
            self._name_trips()
        return self.efforts, self.brakes

    def _name_trips(self):
        for a in np.flatnonzero(~np.isnan(self.X[:, TRIPPED_AT])):
            cfg, cause = self.configs[a], self.silence_cause[a]
            age = float(self.X[a, TRIPPED_AT]) - float(self.X[a, COMMAND_TIME])
            self.fault_reason[a] = (f'watchdog: no valid command for {age:.4f} s '
                                    f'(timeout {cfg.watchdog_timeout:g} s)'
                                    + (f': {cause}' if cause else ''))


class BoardBankCycle:
    """The boards' side of the lockstep handshake in the in-process loop, for a whole bank:
    what one :class:`umis_sim.board_cycle.BoardCycle` per board does there (command latency 1,
    waiting for the controller, which is always there; no fault injection on the link), in one
    compiled call per step.

    Per cycle k: :meth:`frame` (reports; the drives of the boards whose command answering
    report k - 1 has come), then :meth:`command` with the controller's answer to report k (it
    releases the drives still waiting), then :meth:`drive`: the cycle's (efforts, brakes) rows
    for the plant, as :class:`umis_sim.lockstep.DriveCollector` assembles them."""

    def __init__(self, bank: BoardBank):
        self.bank = bank
        periods = {c.periods_per_cycle * c.servo_period for c in bank.configs}
        if len(periods) != 1:
            raise ValueError('BoardBankCycle: the boards of one bus need the same servo_period')
        self.cycle_period = periods.pop()
        self.cycle = -1
        self.cycle_time = 0.0
        self.required_stamp = 0.0
        self.rejections = []           # why values were refused (BoardCycle.rejections)
        self._pending = False
        self._brakes = np.zeros((bank.periods, bank.dof), dtype=bool)

    def frame(self, cycle: int, t: float, positions, velocities):
        """The plant's samples of ``cycle``, (periods, axes) float arrays: the reports
        (positions, velocities; views of the bank's state). A frame a BoardCycle would refuse
        raises ValueError (the loop has no other source of frames)."""
        if cycle != self.cycle + 1 or abs(t - cycle * self.cycle_period) > 1e-6:
            raise ValueError(f'frame {cycle} at {t!r} s: expected frame {self.cycle + 1} at its '
                             f'instant {(self.cycle + 1) * self.cycle_period:.4f} s')
        b = self.bank
        required = max(0.0, t - self.cycle_period)
        flags = bank_frame_cycle(positions, velocities, t, required, b.F, b.I, b.X, b.S, b.H,
                                 b.efforts)
        if flags & BAD_FRAME:
            raise ValueError(f'frame {cycle}: a sample is not finite or beyond 1000 rad, '
                             '10000 rad/s')
        self.cycle, self.cycle_time, self.required_stamp = cycle, t, required
        self._pending = bool(flags & STILL_PENDING)
        if flags & TRIPPED:
            b._name_trips()
        return b.report_positions, b.report_velocities

    def command(self, stamp: float, efforts):
        """The controller's command answering the report at ``stamp`` (every board's effort)."""
        if not (math.isfinite(stamp) and 0.0 <= stamp <= self.cycle_time + 1e-9) or self.cycle < 0:
            raise ValueError(f'command stamped {stamp!r} s answers no report made '
                             f'(the last at {self.cycle_time:.4f} s)')
        b = self.bank
        values = np.asarray(efforts, dtype=float)
        flags = bank_command_cycle(values, stamp, self.cycle_time, self.required_stamp, b.F, b.I,
                                   b.X, b.S, b.efforts, self._brakes)
        self._pending = bool(flags & STILL_PENDING)
        if flags & REJECTED:
            b.S[:, WHICH] = b.S[:, FRESH]          # (WHICH now flags the released boards)
            b._reject_invalid(values)
            for a in np.flatnonzero(b.S[:, REFUSED]):
                self.rejections.append(b.last_rejection[a])
        if flags & TRIPPED:
            b._name_trips()

    def drive(self):
        """(efforts, brakes), one row per servo period, for the plant (the bank's arrays, filled
        by :meth:`command`)."""
        if self._pending:
            raise RuntimeError(f'cycle {self.cycle}: boards '
                               f'{(np.flatnonzero(self.bank.S[:, PENDING]) + 1).tolist()} still '
                               'wait for their command')
        return self.bank.efforts, self._brakes
