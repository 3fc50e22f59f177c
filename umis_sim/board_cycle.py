"""One joint board's side of the bus handshake, without ROS (around umis_sim.board).

Per controller cycle k the plant's frame brings the encoder samples of t_k: the board reports
(:meth:`BoardCycle.frame`) and sends the plant its torques for the next servo periods
(a :class:`Drive`). In lockstep, while a controller is on the graph, the drive waits for the
command answering report k - latency (1, as the EtherCAT frame: the controller overlaps the
plant; cycle 0 waits for the answer to report 0): :meth:`BoardCycle.command` releases it. A
command answers even when its value is invalid (the board rejects the value; the watchdog
counts it as no command). A controller that has left the graph answers nothing more
(:meth:`BoardCycle.controller_presence`): the drive goes out and the watchdog brakes in sim
time. A frame sent again (a message lost before discovery matched) is reported and answered
again; a command for an instant already latched is ignored (one per instant).

The node (umis_sim.joint_board_node) and the in-process loop (umis_sim.closed_loop) both
step this object.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional

from umis_msgs_py.parameters import MODES, Parameter, ParameterSchema

from .board import BoardConfig, BoardReport, BoardState, JointBoard
from .injection import FaultyLink, LinkFaults

__all__ = ['BoardCycle', 'Drive', 'CONTROLLER_GONE', 'BOARD_PARAMETERS', 'BOARDS_PROCESS_PARAMETERS',
           'build_board_cycle']


def _positive(value):
    return None if value > 0 else f'must be > 0, got {value!r}'


# the joint board node's parameters (umis_sim.joint_board_node), validated once at start-up
BOARD_PARAMETERS = ParameterSchema(
    Parameter('axis', 0, 'axis number, 1..dof', low=0),
    Parameter('config', '', 'robot description YAML (empty: the shipped UMIS file)'),
    Parameter('mode', 'lockstep', "'lockstep' or 'realtime'", choices=MODES),
    Parameter('watchdog_timeout', 0.010, 'sim seconds without a valid command before the board '
              'stops driving', check=_positive),
    Parameter('phase_offset', 0, 'servo periods this board lags the bus (0: synchronised)', low=0),
    Parameter('ideal_sensing', False, 'report the true position and velocity'),
    Parameter('encoder_counts_per_rev', 0, 'encoder counts per joint revolution (0: the '
              "description's)", low=0),
    Parameter('torque_factor', 1.0, "the drive's torque over the commanded one (the motor's "
              'real torque constant over its nominal one)', low=0.5, high=1.5),
    Parameter('current_loop_bandwidth', 0.0, "the drive's current loop, first order (Hz; 0: "
              'the torque follows the command at once)', low=0.0),
    Parameter('fidelity', '', "a profile of the description's fidelity: section (the emulated "
              "robot's imperfections): this axis's drive, phase and encoder from it, over the "
              "four parameters above ('': none)"),
    Parameter('reject_factor', 2.0, 'a command beyond reject_factor x the reducer peak torque '
              'is invalid', low=1.0),
    Parameter('periods_per_cycle', 5, 'servo periods per controller cycle', low=1),
    Parameter('command_latency_cycles', 1, 'lockstep: the drive of cycle k uses the command '
              'answering the report of cycle k - latency (1: as an EtherCAT frame, the '
              'controller overlaps the plant; 0: none)', low=0, high=1),
    Parameter('wait_for_controller', False, 'lockstep: wait for the command of every cycle even '
              'before a controller is discovered (a graph with a controller: its first cycles '
              'must not run unpowered and braked)'),
    Parameter('inject_drop_rate', 0.0, 'fault injection: probability that a command is lost on '
              'the bus', low=0.0, high=1.0),
    Parameter('inject_duplicate_rate', 0.0, 'fault injection: probability that a command '
              'arrives twice', low=0.0, high=1.0),
    Parameter('inject_delay_cycles', 0, 'fault injection: commands reach the board this many '
              'cycles late', low=0, high=100),
    Parameter('inject_seed', 0, 'fault injection: seed of the drops and duplicates'),
    Parameter('inject_glitch_time', -1.0, 'fault injection: sim s of one encoder glitch (< 0: none)'),
    Parameter('inject_glitch_counts', 0, 'fault injection: the glitch, in encoder counts'),
    Parameter('inject_from', 0.0, 'fault injection: sim s from which commands are dropped, '
              'repeated or delayed', low=0.0),
    Parameter('inject_axes', [0], 'fault injection: the axes it applies to ([0]: all)'),
)

# the joint_boards process (every board of the description, one executor)
BOARDS_PROCESS_PARAMETERS = ParameterSchema(
    BOARD_PARAMETERS['config'], BOARD_PARAMETERS['periods_per_cycle'],
    Parameter('bus', True, 'one combined frame each way for all boards (joint_boards/state, '
              'joint_boards/drive) instead of per-axis topics'))


def build_board_cycle(p, description) -> 'BoardCycle':
    """One board and its side of the bus from validated parameters ``p`` (of
    :data:`BOARD_PARAMETERS`) and the robot description. A bad combination raises ValueError
    naming the parameter."""
    if not 1 <= p.axis <= description.dof:
        raise ValueError(f'parameter axis: must be 1..{description.dof}, got {p.axis}')
    injected = list(p.inject_axes) == [0] or p.axis in p.inject_axes
    faults = LinkFaults(p.inject_drop_rate if injected else 0.0,
                        p.inject_duplicate_rate if injected else 0.0,
                        p.inject_delay_cycles if injected else 0, p.inject_seed,
                        p.inject_glitch_time, p.inject_glitch_counts if injected else 0,
                        p.inject_from)
    drive = dict(phase_offset=p.phase_offset, ideal_sensing=p.ideal_sensing,
                 counts_per_rev=p.encoder_counts_per_rev, torque_factor=p.torque_factor,
                 current_loop_bandwidth=p.current_loop_bandwidth)
    if p.fidelity:                    # the profile's part for this axis (umis_sim.fidelity)
        from .fidelity import board_settings
        drive = board_settings(description, p.fidelity, p.axis, p.periods_per_cycle)
        drive['ideal_sensing'] = drive['ideal_sensing'] or p.ideal_sensing
    board = JointBoard(BoardConfig.for_joint(
        description.joints[p.axis - 1], reject_factor=p.reject_factor,
        periods_per_cycle=p.periods_per_cycle, watchdog_timeout=p.watchdog_timeout, **drive))
    return BoardCycle(board, p.axis, lockstep=p.mode == 'lockstep',
                      command_latency=p.command_latency_cycles,
                      wait_for_controller=p.wait_for_controller,
                      link=FaultyLink(faults, p.axis))

CONTROLLER_GONE = 'the controller left the graph'
MAX_CYCLE = 2 ** 31            # cycle indices a frame may carry (int32: 62 days at 400 Hz)
MAX_POSITION = 1.0e3           # rad: beyond it an encoder sample is not a measurement
MAX_VELOCITY = 1.0e4           # rad/s


@dataclass
class Drive:
    cycle: int
    brake: bool                  # engaged at the end of the cycle
    efforts: tuple               # N*m per servo period

    def as_data(self) -> list:
        """[brake, effort per servo period]: the drive topic's layout."""
        return [float(self.brake)] + list(self.efforts)


class BoardCycle:
    def __init__(self, board: JointBoard, axis: int, *, lockstep: bool = True,
                 command_latency: int = 1, wait_for_controller: bool = False,
                 link: Optional[FaultyLink] = None):
        if command_latency not in (0, 1):
            raise ValueError(f'command_latency_cycles: expected 0 or 1, got {command_latency}')
        self.board = board
        self.axis = axis
        self.lockstep = lockstep
        self.latency = command_latency
        self.wait_for_controller = wait_for_controller
        self.link = link or FaultyLink(LinkFaults(), axis)
        cfg = board.config
        self.cycle_period = cfg.periods_per_cycle * cfg.servo_period
        self.cycle = -1
        self.cycle_time = 0.0
        self.required_stamp = 0.0          # sim time of the report the awaited command answers
        self.pending = False               # a lockstep cycle waits for its command
        self.controller_present = False    # a publisher of effort commands is on the graph
        self.controller_seen = False       # ... has been, once
        self.answered: Optional[Drive] = None
        self.report: Optional[BoardReport] = None
        self.last_command_stamp = -1.0
        self.ignored_repeats = 0
        self.rejected_frames = 0
        self.untrusted = ''                # why commands are refused (their topic's publishers)
        self.frames_untrusted = ''         # why frames are refused (their topic's publishers)
        self.hold: Optional[tuple] = None  # (brake, torque) held after distrust, until reset
        self.rejections: List[str] = []    # why values were refused, for the node's log
        self.published_state = board.state          # the state the diagnostics last said
        self.cycles_per_second = int(round(1.0 / self.cycle_period))
        self.status_every = self.cycles_per_second      # diagnostics once a second

    # --- the plant's side ----------------------------------------------------------------
    def frame_problem(self, cycle: int, t: float, positions, velocities) -> str:
        """Why a new frame cannot be taken ('' if it can): samples per cycle, finite and
        physical values, the stamp of its cycle, the cycle next in order (lockstep: the next
        one exactly; real time: within a second ahead)."""
        cfg = self.board.config
        n = cfg.periods_per_cycle
        where = f'{cfg.joint_name}: frame {cycle}'
        if len(positions) != n or len(velocities) != n:
            return (f'{where}: expected {n} samples, got {len(positions)} positions and '
                    f'{len(velocities)} velocities')
        if not 0 <= cycle < MAX_CYCLE:
            return f'{where}: cycle index out of 0..{MAX_CYCLE - 1}'
        if not math.isfinite(t) or abs(t - cycle * self.cycle_period) > 1e-6:
            return f'{where}: stamped {t!r} s, not its cycle\'s instant {cycle * self.cycle_period:.4f} s'
        if not all(math.isfinite(x) and abs(x) <= MAX_POSITION for x in positions) or \
                not all(math.isfinite(x) and abs(x) <= MAX_VELOCITY for x in velocities):
            return f'{where}: a sample is not finite or beyond {MAX_POSITION:g} rad, {MAX_VELOCITY:g} rad/s'
        if self.cycle >= 0:
            ahead = cycle - self.cycle
            limit = 1 if self.lockstep else self.cycles_per_second
            if ahead > limit:
                return (f'{where}: {ahead} cycles ahead of cycle {self.cycle} '
                        f'(at most {limit} {"in lockstep" if self.lockstep else "in real time"})')
        return ''

    def frame(self, cycle: int, t: float, positions, velocities):
        """(report, drive, again): the report of ``cycle`` (None: an old frame, or one refused:
        the reason is in :attr:`rejections`), the drive to send now (None: it waits for the
        command), ``again``: a frame sent again."""
        if self.frames_untrusted:
            if not 0 <= cycle < MAX_CYCLE:
                return None, None, False
            self.answered = self.hold_drive(cycle)
            return None, self.answered, False
        if cycle == self.cycle:
            return self.report, (self.answered if self.answered and self.answered.cycle == cycle
                                 else None), True
        if 0 <= cycle < self.cycle:
            return None, None, False
        problem = self.frame_problem(cycle, t, positions, velocities)
        if problem:
            self.refuse_frame(problem)
            return None, None, False
        self.cycle, self.cycle_time = cycle, t
        positions = self.link.encoder(t, positions, self.board.config.resolution)
        self.report = self.board.process_samples(positions, velocities)
        # cycle 0 waits for the command answering report 0, then commands lag `latency`
        self.required_stamp = max(0.0, t - self.latency * self.cycle_period)
        if (self.lockstep and self.board.state is not BoardState.FAULT and not self.untrusted
                and self.last_command_stamp < self.required_stamp - 1e-12
                and (self.controller_present or (self.wait_for_controller and not self.controller_seen))):
            self.pending = True
            return self.report, None, False
        return self.report, self.finish(), False

    def refuse_frame(self, reason: str):
        """A frame not taken (counted in the diagnostics, the reason for the node's log)."""
        self.rejected_frames += 1
        self.rejections.append(reason if reason.startswith(self.board.config.joint_name)
                               else f'{self.board.config.joint_name}: {reason}')

    def finish(self) -> Drive:
        """The drive of the current cycle, from the latched command (the watchdog decides)."""
        self.pending = False
        if self.hold is not None:
            self.answered = self.hold_drive(self.cycle)
            return self.answered
        out = self.board.efforts_for_next_cycle(self.cycle_time)
        self.answered = Drive(self.cycle, bool(out.brake[-1]), tuple(out.efforts))
        return self.answered

    # --- the controller's side -------------------------------------------------------------
    def command(self, stamp: float, effort) -> Optional[Drive]:
        """A command stamped with the report instant it answers (``effort`` None: the message
        had none for this joint, already rejected). The drive it releases, if any."""
        if self.untrusted:
            self.board.reject(f'{self.board.config.joint_name}: {self.untrusted}')
            self.rejections.append(self.board.last_rejection)
            return None
        if not (math.isfinite(stamp) and 0.0 <= stamp <= self.cycle_time + 1e-9) or self.cycle < 0:
            self.board.reject(f'{self.board.config.joint_name}: command stamped {stamp!r} s answers '
                              f'no report made (the last at {self.cycle_time:.4f} s)')
            self.rejections.append(self.board.last_rejection)
            return None
        self.controller_present = self.controller_seen = True
        if effort is not None:
            delivered = self.link.deliver(stamp, effort)           # as the bus delivers it
            if not delivered and self.link.dropped:
                self.board.silence_cause = f'{self.link.dropped} commands lost on the bus (injected)'
            for sent, value in delivered:
                if sent <= self.last_command_stamp + 1e-12:
                    self.ignored_repeats += 1                      # one command per instant
                elif self.board.command(value, self.cycle_time):
                    self.last_command_stamp = sent
                    if self.board.silence_cause != CONTROLLER_GONE:
                        self.board.silence_cause = ''
                elif self.board.last_rejection and self.board.state is not BoardState.FAULT:
                    self.rejections.append(self.board.last_rejection)
        if self.pending and stamp >= self.required_stamp - 1e-12:
            return self.finish()
        return None

    def command_for(self, stamp: float, names, efforts) -> Optional[Drive]:
        """A command message (joint names, efforts) stamped with the report instant it answers:
        this joint's effort by name; a message without it is rejected (named) but still
        answers the instant (:meth:`command`)."""
        name = self.board.config.joint_name
        try:
            effort = efforts[list(names).index(name)]
        except (ValueError, IndexError):
            effort = None
            reason = (f'{name}: command names {list(names)} with {len(efforts)} efforts: '
                      'no effort for this joint')
            self.board.reject(reason)
            self.rejections.append(reason)
        return self.command(stamp, effort)

    # --- trust: who publishes the board's inputs (umis_msgs_py.trust decides) -------------
    def distrust_commands(self, reason: str) -> Optional[Drive]:
        """The effort-command topic has a publisher the graph does not name, or more than one:
        the board cannot tell the controller's commands from the others, so it refuses every
        command and holds (:meth:`hold_drive`) until the operator resets it. Returns the drive
        of a waiting cycle (it goes out now: no deadlock)."""
        self.untrusted = reason
        self._enter_hold(reason)
        return self.finish() if self.pending else None

    def distrust_frames(self, reason: str):
        """The encoder-frame topic is not the plant's alone: no sample is taken (no report),
        each frame is answered with the hold drive (the plant's time goes on), until the
        operator resets the board once the plant is the only publisher again."""
        self.frames_untrusted = reason
        self._enter_hold(reason)
        self.pending = False
        self.cycle = -1                  # the next trusted frame starts the count again

    def trust_again(self, commands: bool):
        """The topic's publishers are the graph's again; the hold stays until a reset."""
        if commands:
            self.untrusted = ''
        else:
            self.frames_untrusted = ''

    def _enter_hold(self, reason: str):
        """The fault reaction a drive engineer sets for a corrupted command link: the axis keeps
        the torque it was driving (its last report's, one cycle older than any command the
        check may have missed), neither more nor less, so the arm stays where it is; an axis
        with a brake also engages it (the motor holds the load while the brake takes it, as
        at any powered stop: a brake alone, loaded at once, lets the joint creep). The board is
        in fault (ERROR, named) until the operator's reset."""
        b = self.board
        cfg = b.config
        if self.hold is None:
            torque = 0.0
            if b.state is BoardState.ENABLED and self.report is not None:
                torque = max(-cfg.effort_limit, min(cfg.effort_limit, self.report.effort))
            self.hold = (cfg.has_brake, torque)
        held = f'holding {self.hold[1]:.4g} N*m' + (', braked' if cfg.has_brake else '')
        b.inject_fault(f'{reason} ({held} until reset)')
        b.silence_cause = reason

    def hold_drive(self, cycle: int) -> Drive:
        """The drive of ``cycle`` while holding: the brake, or the held torque."""
        brake, torque = self.hold
        return Drive(cycle, brake, (torque,) * self.board.config.periods_per_cycle)

    def controller_presence(self, present: bool) -> Optional[Drive]:
        """The middleware's answer (a liveness check, not a timeout). Returns the drive of a
        waiting cycle that nobody will answer any more."""
        if present:
            self.controller_present = self.controller_seen = True
            if self.board.silence_cause == CONTROLLER_GONE:
                self.board.silence_cause = ''
            return None
        if self.controller_present:
            self.board.silence_cause = CONTROLLER_GONE
        self.controller_present = False
        if self.pending and self.controller_seen:
            return self.finish()
        return None

    # --- what the board tells the operator (diagnostics, services) -------------------------
    def status_after(self, drive: Drive) -> Optional[str]:
        """After a fresh drive: the diagnostic message to publish when the board's state has
        changed (the fault's reason, or the new state) or once a second; else None."""
        b = self.board
        if b.state is not self.published_state:
            self.published_state = b.state
            return b.fault_reason or b.state.value
        if drive.cycle % self.status_every == 0:
            return b.state.value
        return None

    def reset(self) -> tuple:
        """The reset service: (success, message)."""
        name = self.board.config.joint_name
        if self.untrusted or self.frames_untrusted:
            return False, f'{name}: not reset: {self.untrusted or self.frames_untrusted}'
        if not self.board.reset():
            return False, f'{name}: not in fault ({self.board.state.value})'
        self.published_state = self.board.state
        self.hold = None
        return True, f'{name}: fault cleared'

    def inject_fault(self) -> str:
        """The fault drill service: the board faults as a real drive would; the reason."""
        self.board.inject_fault(f'{self.board.config.joint_name}: injected fault (drive fault drill)')
        self.published_state = self.board.state
        return self.board.fault_reason

    def diagnostic_values(self) -> list:
        """(key, value) pairs of the board's diagnostic status."""
        b, link = self.board, self.link
        values = [('state', b.state.value), ('fault_reason', b.fault_reason),
                  ('rejected_commands', str(b.rejected_commands)),
                  ('last_rejection', b.last_rejection),
                  ('ignored_repeats', str(self.ignored_repeats)),
                  ('rejected_frames', str(self.rejected_frames)),
                  ('stale_cycles', str(b.stale_cycles)),
                  ('max_command_age_ms', f'{b.max_command_age * 1e3:.3f}'),
                  ('untrusted', self.untrusted or self.frames_untrusted),
                  ('hold', '' if self.hold is None else
                   f'{self.hold[1]:.6g} N*m' + (', brake' if self.hold[0] else ''))]
        if link.faults.active:
            values += [('injected_drops', str(link.dropped)),
                       ('injected_duplicates', str(link.duplicated)),
                       ('injected_glitches', str(link.glitches))]
        return values
