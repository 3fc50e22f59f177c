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

from dataclasses import dataclass
from typing import List, Optional

from .board import BoardReport, BoardState, JointBoard
from .injection import FaultyLink, LinkFaults

__all__ = ['BoardCycle', 'Drive', 'CONTROLLER_GONE']

CONTROLLER_GONE = 'the controller left the graph'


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
        self.rejections: List[str] = []    # why values were refused, for the node's log

    # --- the plant's side ----------------------------------------------------------------
    def frame(self, cycle: int, t: float, positions, velocities):
        """(report, drive, again): the report of ``cycle`` (None: an old frame), the drive to
        send now (None: it waits for the command), ``again``: a frame sent again."""
        if cycle == self.cycle:
            return self.report, (self.answered if self.answered and self.answered.cycle == cycle
                                 else None), True
        if cycle < self.cycle:
            return None, None, False
        self.cycle, self.cycle_time = cycle, t
        positions = self.link.encoder(t, positions, self.board.config.resolution)
        self.report = self.board.process_samples(positions, velocities)
        # cycle 0 waits for the command answering report 0, then commands lag `latency`
        self.required_stamp = max(0.0, t - self.latency * self.cycle_period)
        if (self.lockstep and self.board.state is not BoardState.FAULT
                and self.last_command_stamp < self.required_stamp - 1e-12
                and (self.controller_present or (self.wait_for_controller and not self.controller_seen))):
            self.pending = True
            return self.report, None, False
        return self.report, self.finish(), False

    def finish(self) -> Drive:
        """The drive of the current cycle, from the latched command (the watchdog decides)."""
        self.pending = False
        out = self.board.efforts_for_next_cycle(self.cycle_time)
        self.answered = Drive(self.cycle, bool(out.brake[-1]), tuple(out.efforts))
        return self.answered

    # --- the controller's side -------------------------------------------------------------
    def command(self, stamp: float, effort) -> Optional[Drive]:
        """A command stamped with the report instant it answers (``effort`` None: the message
        had none for this joint, already rejected). The drive it releases, if any."""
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
