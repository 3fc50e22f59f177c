"""Joint-board logic, without ROS (001 section 8.3-8.4, fig. 8.10).

One board per axis runs a 2 kHz servo loop: it reads its encoder, estimates velocity as the
seed's boards do (position difference over ten staggered counters, i.e. over the last ten
servo periods), latches the controller's torque command, saturates it to the axis limit
(table XI.1) and drives the joint. A watchdog stops driving when no valid command came for
too long: brake engaged (axes with a brake) or zero torque, and a fault that clears only on
an explicit reset.

Work is done per controller cycle: :meth:`JointBoard.process_samples` takes the encoder
samples of the servo periods of one cycle (five at 400 Hz / 2 kHz) and returns what the
board reports; :meth:`JointBoard.efforts_for_next_cycle` returns the torques of the next
periods, given the latched command. Between two commands a board's per-period work depends
only on its samples, so this gives the same numbers as a period-by-period exchange.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple, Optional

__all__ = ['BoardConfig', 'BoardState', 'BoardReport', 'CycleOutput', 'JointBoard']

VELOCITY_WINDOW = 10   # servo periods of the moving difference (fig. 8.10)


class BoardState(Enum):
    DISABLED = 'disabled'     # no command received yet: not driving, brake engaged
    ENABLED = 'enabled'       # driving the latched command
    FAULT = 'fault'           # watchdog tripped or reset pending: not driving


@dataclass(frozen=True)
class BoardConfig:
    """Per-axis settings. Times in seconds, torques in N*m, angles in rad."""
    joint_name: str
    effort_limit: float               # saturation (table XI.1, max during a manoeuvre)
    reject_above: float               # a command beyond this is invalid, not saturated
    counts_per_rev: int               # encoder resolution
    has_brake: bool
    servo_period: float = 0.0005      # 2 kHz
    periods_per_cycle: int = 5        # 400 Hz controller
    watchdog_timeout: float = 0.010   # four controller periods
    phase_offset: int = 0             # servo periods the board lags the bus (unsynchronised boards)
    ideal_sensing: bool = False       # pass the true position and velocity through
    # the drive (section 8.4: an ELMO Piccolo regulating the phase current): the torque it
    # gives is torque_factor x the command (the motor's real torque constant over the one the
    # current set-point is computed with), reached through a first-order current loop of
    # current_loop_bandwidth Hz (0: at once)
    torque_factor: float = 1.0
    current_loop_bandwidth: float = 0.0

    def __post_init__(self):
        if not self.effort_limit > 0 or not self.reject_above >= self.effort_limit:
            raise ValueError(f'{self.joint_name}: need 0 < effort_limit <= reject_above')
        if not 0 <= self.phase_offset < self.periods_per_cycle:
            raise ValueError(f'{self.joint_name}: phase_offset must be in '
                             f'0..{self.periods_per_cycle - 1} servo periods, got {self.phase_offset}')
        if not self.watchdog_timeout > 0 or not self.servo_period > 0:
            raise ValueError(f'{self.joint_name}: watchdog_timeout and servo_period must be > 0')
        if self.counts_per_rev <= 0:
            raise ValueError(f'{self.joint_name}: counts_per_rev must be positive')
        if not (math.isfinite(self.torque_factor) and 0.5 <= self.torque_factor <= 1.5):
            raise ValueError(f'{self.joint_name}: torque_factor must be in 0.5..1.5, got '
                             f'{self.torque_factor!r}')
        if not (math.isfinite(self.current_loop_bandwidth) and self.current_loop_bandwidth >= 0):
            raise ValueError(f'{self.joint_name}: current_loop_bandwidth must be >= 0 Hz, got '
                             f'{self.current_loop_bandwidth!r}')

    @classmethod
    def for_joint(cls, joint, *, reject_factor: float = 2.0, **settings) -> 'BoardConfig':
        """The board of one joint of the description: its torque limits (table XI.1), its
        encoder and brake; a command beyond ``reject_factor`` x the reducer's peak torque is
        invalid. ``settings``: the other fields (periods_per_cycle, watchdog_timeout, ...);
        ``counts_per_rev`` 0 or absent: the description's encoder."""
        counts = settings.pop('counts_per_rev', 0) or joint.drive.encoder_counts_per_rev
        return cls(joint_name=joint.name, effort_limit=joint.limits.effort,
                   reject_above=reject_factor * joint.limits.effort_peak,
                   counts_per_rev=counts, has_brake=joint.drive.brake, **settings)

    @property
    def resolution(self) -> float:
        """One encoder count (rad)."""
        return 2.0 * math.pi / self.counts_per_rev


class BoardReport(NamedTuple):
    """What the board reports to the controller side for one cycle."""
    position: float      # rad, quantised (or true with ideal sensing)
    velocity: float      # rad/s, estimated (or true)
    effort: float        # N*m, the torque applied in the last period
    state: BoardState


class CycleOutput(NamedTuple):
    efforts: tuple       # N*m per servo period of the next cycle
    brake: tuple         # brake engaged per servo period


class JointBoard:
    """The servo-loop state of one axis. Times are sim time (s) of the servo periods."""

    def __init__(self, config: BoardConfig):
        self.config = config
        self._resolution = config.resolution       # rad per count
        self.state = BoardState.DISABLED
        self.fault_reason = ''
        self._history = deque(maxlen=VELOCITY_WINDOW + 1)   # quantised positions
        self._command: Optional[float] = None
        self._command_time = -math.inf
        self._previous_command: float = 0.0
        self._last_effort = 0.0
        self.rejected_commands = 0
        self.last_rejection = ''
        self.silence_cause = ''       # why commands stopped, when the node knows (watchdog reason)
        self.stale_cycles = 0         # cycles driven on a command older than one cycle (a missed one)
        self.max_command_age = 0.0    # s, the oldest command a cycle was driven on
        self._drive_torque = 0.0      # N*m, the current loop's torque at the end of the last period
        self._ideal_drive = config.torque_factor == 1.0 and config.current_loop_bandwidth == 0.0
        if config.current_loop_bandwidth > 0:
            tau = 1.0 / (2.0 * math.pi * config.current_loop_bandwidth)
            self._lag = math.exp(-config.servo_period / tau)
            self._lag_mean = tau / config.servo_period * (1.0 - self._lag)

    # --- encoder side -------------------------------------------------------------------
    def quantise(self, position: float) -> float:
        res = self._resolution
        return round(position / res) * res

    def process_samples(self, positions, true_velocities) -> BoardReport:
        """Feed the encoder samples of one cycle (oldest first); return the report.

        With a phase offset of m periods the board reports the sample m periods old.
        """
        cfg = self.config
        res = self._resolution
        append = self._history.append
        reported_index = len(positions) - 1 - cfg.phase_offset
        report_pos = report_vel = 0.0
        for k in range(len(positions)):
            measured = round(positions[k] / res) * res           # quantise(), inlined
            append(measured)
            if k == reported_index:
                if cfg.ideal_sensing:
                    report_pos, report_vel = positions[k], true_velocities[k]
                else:
                    report_pos, report_vel = measured, self._velocity_estimate()
        return BoardReport(report_pos, report_vel, self._last_effort, self.state)

    def _velocity_estimate(self) -> float:
        """(theta_k - theta_{k-10}) / (10 T): ten staggered counters averaged (fig. 8.10)."""
        h = self._history
        if len(h) < 2:
            return 0.0
        span = len(h) - 1
        return (h[-1] - h[0]) / (span * self.config.servo_period)

    # --- command side -------------------------------------------------------------------
    def command(self, effort: float, time: float) -> bool:
        """Latch a torque command received at sim time ``time``. False if rejected."""
        cfg = self.config
        reason = ''
        if not isinstance(effort, (int, float)) or not math.isfinite(effort):
            reason = f'{cfg.joint_name}: command {effort!r} is not a finite number'
        elif abs(effort) > cfg.reject_above:
            reason = (f'{cfg.joint_name}: command {effort:.6g} N*m is out of range '
                      f'(|effort| <= {cfg.reject_above:g})')
        if reason:
            self.reject(reason)
            return False
        if self.state is BoardState.FAULT:
            return False               # a fault clears only on reset
        self._previous_command = self._command if self._command is not None else 0.0
        self._command = float(effort)
        self._command_time = time
        self.state = BoardState.ENABLED
        return True

    def reject(self, reason: str):
        """Count an invalid command (it counts as no command for the watchdog)."""
        self.rejected_commands += 1
        self.last_rejection = reason

    def inject_fault(self, reason: str):
        """Put the board in fault (a drive fault of the real board, e.g. over-temperature)."""
        self.state = BoardState.FAULT
        self.fault_reason = reason

    def reset(self) -> bool:
        """Clear a fault. The board drives again on the next valid command."""
        if self.state is not BoardState.FAULT:
            return False
        self.state = BoardState.DISABLED
        self.fault_reason = ''
        self._command = None
        self._command_time = -math.inf
        return True

    def efforts_for_next_cycle(self, cycle_start: float) -> CycleOutput:
        """Torques and brake of the servo periods starting at sim time ``cycle_start``."""
        cfg = self.config
        efforts, brakes = [], []
        if self.state is BoardState.ENABLED:      # what the watchdog sees, cycle by cycle
            age = cycle_start - self._command_time
            if age > cfg.periods_per_cycle * cfg.servo_period + 1e-9:
                self.stale_cycles += 1
                self.max_command_age = max(self.max_command_age, age)
        n = cfg.periods_per_cycle
        if (self.state is BoardState.ENABLED and cfg.phase_offset == 0
                and cycle_start + (n - 1) * cfg.servo_period - self._command_time
                <= cfg.watchdog_timeout + 1e-9):
            # the common case, the loop below without a trip: one command, clamped, n periods
            effort = max(-cfg.effort_limit, min(cfg.effort_limit, self._command))
            self._previous_command = self._command
            self._last_effort = effort
            if not self._ideal_drive:
                return CycleOutput(self._drive((effort,) * n), (False,) * n)
            return CycleOutput((effort,) * n, (False,) * n)
        for p in range(n):
            t = cycle_start + p * cfg.servo_period
            if self.state is BoardState.ENABLED and \
                    t - self._command_time > cfg.watchdog_timeout + 1e-9:
                self.state = BoardState.FAULT
                self.fault_reason = (
                    f'watchdog: no valid command for {t - self._command_time:.4f} s '
                    f'(timeout {cfg.watchdog_timeout:g} s)'
                    + (f': {self.silence_cause}' if self.silence_cause else ''))
            if self.state is BoardState.ENABLED:
                # a lagging board latches the new command m periods into the cycle
                cmd = self._previous_command if p < cfg.phase_offset else self._command
                effort = max(-cfg.effort_limit, min(cfg.effort_limit, cmd))
                brake = False
            else:
                effort, brake = 0.0, cfg.has_brake
            efforts.append(effort)
            brakes.append(brake)
        self._previous_command = self._command if self._command is not None else 0.0
        self._last_effort = efforts[-1]
        if not self._ideal_drive:
            return CycleOutput(self._drive(efforts), tuple(brakes))
        return CycleOutput(tuple(efforts), tuple(brakes))

    def _drive(self, efforts) -> tuple:
        """The torques the drive gives for these commanded ones (N*m, one per servo period):
        torque_factor x the command, through the first-order current loop (its mean over
        each period, exact for a command held over the period), within the axis limit."""
        cfg = self.config
        limit, k = cfg.effort_limit, cfg.torque_factor
        out = []
        y = self._drive_torque
        for e in efforts:
            target = k * e
            if cfg.current_loop_bandwidth > 0:
                mean = target + (y - target) * self._lag_mean
                y = target + (y - target) * self._lag
            else:
                mean = y = target
            out.append(max(-limit, min(limit, mean)))
        self._drive_torque = y
        return tuple(out)
