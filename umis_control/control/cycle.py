"""The controller's 400 Hz cycle around the law, without ROS: which instant runs when.

The node (umis_control.controller_node) only translates topics to the calls below and
publishes what they return; the in-process loop (umis_sim.closed_loop) steps the same object,
so the two cannot drift apart.

Inputs, all stamped with the sim instant (ns) they belong to:

* :meth:`ControllerCycle.take_reports`: boards' reports (axis, q, qd) of an instant. A cycle
  starts when every board's report of one instant is in (the EtherCAT frame: all axes at
  once); a board given up as lost is not waited for.
* :meth:`ControllerCycle.take_reference`: a reference sample, or ``None`` for "no move at
  t". In lockstep the stream covers every instant, and a cycle waits until it has covered
  its own; cycles that became ready meanwhile then run in order.
* :meth:`ControllerCycle.set_board_fault`: a board's own diagnostics (ERROR or cleared).
* :meth:`ControllerCycle.check_liveness`: what the middleware says of the peers. A waited-for
  peer that has left the graph is given up: a lost board (the move stops naming it), a lost
  stream (the move stops), every board gone (stop without a cycle). No wall-clock timeout.

Each returns the cycles it ran (:class:`CycleOutput`), oldest first; :attr:`notes` collects
what the node should log. Board data older than ``max_data_age`` (sim s) or a board in fault
stops the move (the supervisor holds where the arm was measured); implausible samples are
replaced before the law sees them (umis_control.control.plausibility).
"""
from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass
from typing import Callable, List, Optional

import numpy as np

from . import _cycle_kernels as kernels
from .plausibility import EncoderCheck
from .supervisor import CycleResult, ReferenceSample, Supervisor, Tolerances

__all__ = ['ControllerCycle', 'CycleOutput', 'REPORT_MARGIN']

REPORT_MARGIN = 0.5        # rad past a stop: no arm gets there; a report that says so is not data
REPORT_MAX_VELOCITY = 1.0e4   # rad/s: beyond it a velocity is not an estimate of anything
MAX_SKIPPED_START = 40      # real time: cycles of a move's start the controller may not have seen
REFERENCE_TORQUE_FACTOR = 2.0   # a sample needing more than this x a joint's torque limit (the
                                # boards' reject factor) is not a move the planner would make


def _move_start(move_id: str, fallback: float) -> float:
    """The sim time (s) a move starts at, from its id (the stream's start instant in ns); a
    sample's own time when the id is not one (no allowance for skipped instants then)."""
    try:
        start = int(move_id) * 1e-9
    except (TypeError, ValueError):
        return fallback
    return start if math.isfinite(start) and start <= fallback else fallback


def _vector(x, n: int) -> bool:
    """A float array of shape (n,): what the compiled reference test takes as it is."""
    return type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,)


@dataclass
class CycleOutput:
    t_ns: int                    # the instant of the reports this cycle answers
    q: np.ndarray                # what the law used (board data, repaired if implausible)
    qd: np.ndarray
    result: CycleResult
    implausible: list            # axes whose sample was replaced this cycle
    commanded: bool = True       # False: a stop without data (no command, only the event)


class ControllerCycle:
    def __init__(self, model, make_law: Callable, *, period: float, max_data_age: float,
                 lockstep: bool = True, tolerances: Tolerances = Tolerances(),
                 encoder_resolution=None, tool_position=None, gravity=None, compiled: bool = True):
        """``make_law(q_start)``: the control law, built on the first complete set of reports
        (the independent PID scales by the inertia there). ``compiled`` False: every step in
        its numpy reference (the compiled kernels' reference, for the tests)."""
        self.compiled = compiled
        self.dof = model.dof
        self.make_law = make_law
        self.period = period
        self.max_data_age = max_data_age
        self.lockstep = lockstep
        self.tolerances = tolerances
        self.tool_position = tool_position
        self.gravity = gravity
        resolution = encoder_resolution if encoder_resolution is not None else np.zeros(self.dof)
        self.encoder_check = EncoderCheck(model.velocity_limits, period, resolution)
        self.encoder_check.compiled = compiled
        self.supervisor: Optional[Supervisor] = None
        self.stream_covered_ns = -1             # the reference stream's latest instant
        self.stream_alive = False               # lockstep waits for the stream once it has spoken
        self.reports = {}                       # stamp ns -> {axis: (q, qd)}
        self.last_report = {}                   # axis -> (stamp ns, q, qd)
        self.references = {}                    # stamp ns -> ReferenceSample
        self.active_end_ns = -1                 # end of the streaming move (ns), -1: none
        self.faults = {}                        # axis -> reason, from the boards' diagnostics
        self.lost_boards = {}                   # axis -> why
        self.pending: Optional[int] = None      # an instant waiting for the reference stream
        self.last_cycle_ns = -1
        self.cycles = 0
        self.compute_times = []                 # s of wall time of each cycle's supervisor + law
        self.compute_cpu_times = []             # s of this thread's CPU time of the same
        self.notes = []                         # (level, text) for the node's log
        self.lower, self.upper = model.lower_limits, model.upper_limits
        self.velocity_limits = model.velocity_limits
        # a sample is checked like a goal: the torque it needs (5.16) plus friction (5.19)
        from umis_control.model import DynamicsWorkspace
        self._dynamics = DynamicsWorkspace(model)
        self._torque_limits = np.asarray(model.effort_limits, dtype=float) * REFERENCE_TORQUE_FACTOR
        self._joint_names = list(model.description.joint_names)
        self.rejected_reports = 0               # reports that could not be measurements
        self.rejected_references = 0            # samples that could not be followed
        self.last_reference: Optional[ReferenceSample] = None
        self.refused_references = {}            # stamp ns -> why its sample was refused
        self.idle_instants = set()              # stamps the stream covered with "no move"
        self.refused_moves = {}                 # stamp ns -> the move id of a refused sample
        self.goal_ids = {}                      # move id (its start, ns) -> the client's goal id
        # the report's bounds as floats (the fast test of report_problem's)
        self._report_low = [float(x - REPORT_MARGIN) for x in self.lower]
        self._report_high = [float(x + REPORT_MARGIN) for x in self.upper]
        self._lower = np.ascontiguousarray(self.lower, dtype=float)
        self._upper = np.ascontiguousarray(self.upper, dtype=float)
        self._vlim = np.ascontiguousarray(self.velocity_limits, dtype=float)
        self._axes = range(1, self.dof + 1)

    # --- inputs ------------------------------------------------------------------------
    def report_problem(self, axis, q: float, qd: float) -> str:
        """Why a board's report cannot be a measurement ('' if it can): the axis, finite
        values, a position within the stops by REPORT_MARGIN, a speed below REPORT_MAX_VELOCITY.
        A merely implausible sample (an encoder glitch) is the plausibility check's to repair."""
        if not (isinstance(axis, int) and 1 <= axis <= self.dof):
            return f'report for axis {axis!r}: expected 1..{self.dof}'
        if not (math.isfinite(q) and math.isfinite(qd)):
            return f'joint_board_{axis}: report q = {q!r}, qd = {qd!r} is not finite'
        if not self.lower[axis - 1] - REPORT_MARGIN <= q <= self.upper[axis - 1] + REPORT_MARGIN:
            return (f'joint_board_{axis}: report q = {q:.6g} rad is {REPORT_MARGIN} rad beyond the '
                    f'stops [{self.lower[axis - 1]:.4g}, {self.upper[axis - 1]:.4g}]')
        if abs(qd) > REPORT_MAX_VELOCITY:       # a glitch is the plausibility check's (finer)
            return f'joint_board_{axis}: report qd = {qd:.6g} rad/s is beyond {REPORT_MAX_VELOCITY:g} rad/s'
        return ''

    def take_reports(self, t: int, reports) -> List[CycleOutput]:
        """(axis, q, qd) reports of instant ``t``; [] for an instant already answered. A report
        that cannot be a measurement is refused (a note says why): its axis is not in."""
        if t <= self.last_cycle_ns:
            return []
        entry = self.reports.setdefault(t, {})
        low, high, dof = self._report_low, self._report_high, self.dof
        for axis, q, qd in reports:
            q, qd = float(q), float(qd)
            # report_problem's tests, inlined for the usual case (NaN fails them all)
            if (self.compiled and type(axis) is int and 1 <= axis <= dof
                    and low[axis - 1] <= q <= high[axis - 1]
                    and -REPORT_MAX_VELOCITY <= qd <= REPORT_MAX_VELOCITY):
                problem = ''
            else:
                problem = self.report_problem(axis, q, qd)
            if problem:
                self.rejected_reports += 1
                self.notes.append(('warn', f't = {t * 1e-9:.4f} s: refused: {problem}'))
                continue
            self.last_report[axis] = (t, q, qd)
            entry[axis] = (q, qd)
        if self.complete(entry):
            return self._try_cycle(t)
        return self._check_stale()

    def reference_problem(self, sample: ReferenceSample) -> str:
        """Why a reference sample cannot be followed ('' if it can): finite, within the stops,
        within the velocity limits, a move that ends at or after the sample, no faster from
        where it starts than the limits allow. One compiled test
        (``_cycle_kernels.reference_ok``); :meth:`reference_problem_reference` says why."""
        n = self.dof
        x, v, a = sample.q, sample.qd, sample.qdd
        if not (self.compiled and _vector(x, n) and _vector(v, n) and _vector(a, n)
                and isinstance(sample.time, float) and isinstance(sample.end_time, float)):
            return self.reference_problem_reference(sample)
        origin, dt = self._rate_origin(sample)
        if origin is not None and not _vector(origin, n):
            return self.reference_problem_reference(sample)
        if kernels.reference_ok(x, v, a, sample.end_time, sample.time, self._lower, self._upper,
                                self._vlim, x if origin is None else origin, dt,
                                origin is not None):
            return self.torque_problem(x, v, a, sample.time)
        return self.reference_problem_reference(sample)

    def torque_problem(self, q, qd, qdd, time: float) -> str:
        """'' if a sample's torque (inverse dynamics plus friction at its q, qd, qdd: float
        arrays of length dof) is within REFERENCE_TORQUE_FACTOR x every joint's limit, else
        why (a goal's check, 5.16, 5.19)."""
        w = self._dynamics
        tau = w.inverse_dynamics(q, qd, qdd) + w.friction_torque(qd)
        over = np.flatnonzero(~(np.abs(tau) <= self._torque_limits))
        if not over.size:
            return ''
        j = int(over[0])
        return (f'reference at t = {time:.4f} s: {self._joint_names[j]} needs '
                f'{tau[j]:.1f} N*m (more than {REFERENCE_TORQUE_FACTOR:g} x its limit '
                f'{self._torque_limits[j] / REFERENCE_TORQUE_FACTOR:.1f} N*m)')

    def _rate_origin(self, sample: ReferenceSample):
        """(origin, dt): where a sample's move comes from and how long ago (s), for the rate
        test of continuity; (None, 0.0): no rate to check."""
        prev = self.last_reference
        if prev is not None and prev.move_id == sample.move_id:
            if sample.time <= prev.time:
                return None, 0.0         # an instant already seen: no rate to check
            return prev.q, sample.time - prev.time      # (real time may skip instants)
        if self.supervisor is not None and self.supervisor.hold_position is not None:
            origin, dt = self.supervisor.hold_position, self.period   # a move starts from it
            if not self.lockstep:       # real time: the move's first instants may be skipped
                skipped = sample.time - _move_start(sample.move_id, sample.time)
                dt += min(skipped, MAX_SKIPPED_START * self.period)
            return origin, dt
        return None, 0.0

    def reference_problem_reference(self, sample: ReferenceSample) -> str:
        """:meth:`reference_problem` in numpy, the words of each problem (the reference)."""
        if not all(np.isfinite(x).all() and np.shape(x) == (self.dof,)
                   for x in (sample.q, sample.qd, sample.qdd)):
            return f'reference at t = {sample.time:.4f} s: expected {self.dof} finite values each'
        outside = np.flatnonzero((sample.q < self.lower - 1e-9) | (sample.q > self.upper + 1e-9))
        if outside.size:
            return (f'reference at t = {sample.time:.4f} s: axis {int(outside[0]) + 1} at '
                    f'{sample.q[outside[0]]:.6g} rad is outside its stops')
        fast = np.flatnonzero(np.abs(sample.qd) > self.velocity_limits * (1 + 1e-6))
        if fast.size:
            return (f'reference at t = {sample.time:.4f} s: axis {int(fast[0]) + 1} at '
                    f'{sample.qd[fast[0]]:.6g} rad/s is beyond its velocity limit')
        if not (math.isfinite(sample.end_time) and sample.end_time >= sample.time - 1e-9):
            return f'reference at t = {sample.time:.4f} s: its move ends at {sample.end_time!r} s, before it'
        # continuous: from the previous sample (or the hold position a move starts from) no
        # faster than the velocity limits allow
        origin, dt = self._rate_origin(sample)
        if origin is not None:
            jump = np.flatnonzero(np.abs(sample.q - origin) > self.velocity_limits * dt * 1.5 + 1e-6)
            if jump.size:
                a = int(jump[0])
                return (f'reference at t = {sample.time:.4f} s: axis {a + 1} jumps '
                        f'{sample.q[a] - origin[a]:+.6g} rad from {origin[a]:.6g} (beyond its velocity limit)')
        return self.torque_problem(np.asarray(sample.q, float), np.asarray(sample.qd, float),
                                   np.asarray(sample.qdd, float), sample.time)

    def take_reference(self, t: int, sample: Optional[ReferenceSample]) -> List[CycleOutput]:
        """A sample for instant ``t``, or None: the stream says "no move at t". A sample that
        cannot be followed is refused (a note says why): the instant is covered without it,
        so a move in progress stops there as on a missing sample."""
        if sample is not None:
            if t <= self.last_cycle_ns:
                return []
            problem = self.reference_problem(sample)
            if problem:
                return self.refuse_reference(t, problem, sample.move_id)
            self.references[t] = sample
            self.last_reference = sample
        elif t > self.last_cycle_ns:
            self.idle_instants.add(t)           # "no move at t" (inside a move: a stop)
        return self._covered(t)

    def note_goal(self, move_id: str, goal_id: str):
        """The goal id of the move that starts at ``move_id`` (the trajectory node's accepted
        status): the events of that move carry it. The last 100 are kept."""
        self.goal_ids[move_id] = goal_id
        if len(self.goal_ids) > 100:
            del self.goal_ids[next(iter(self.goal_ids))]

    def refuse_reference(self, t: int, problem: str, move_id: str = '') -> List[CycleOutput]:
        """The stream's message for instant ``t`` cannot be followed (``problem`` says why):
        the instant is covered without a sample; a move in progress is aborted there, and a
        move (``move_id``) whose first sample is refused is aborted before it starts."""
        if t <= self.last_cycle_ns:
            return []
        self.rejected_references += 1
        self.refused_references[t] = problem
        if move_id:
            self.refused_moves[t] = move_id
        self.notes.append(('error', f'refused: {problem}'))
        return self._covered(t)

    def set_board_fault(self, axis: int, reason: Optional[str]):
        if reason:
            self.faults[axis] = reason
        else:
            self.faults.pop(axis, None)

    def check_liveness(self, stream_present: bool, board_present: Callable[[int], bool],
                       any_board_present: bool) -> List[CycleOutput]:
        """Waits last as long as the peer is alive: here the middleware's answer decides."""
        outs = self._check_boards(board_present, any_board_present)
        if self.pending is None or stream_present:
            return outs
        t = self.pending
        self.pending = None
        self.stream_alive = False          # no more waiting until the stream speaks again
        if self.reference_due(t) and self.tracking:
            self.notes.append(('error', f't = {t * 1e-9:.4f} s: the trajectory node left the graph '
                                        'mid-move (process ended): stopping the move, holding'))
            self.active_end_ns = -1
            outs += self.run_cycle(t, 'reference stream lost: the trajectory node left the graph')
        else:
            self.notes.append(('warn', f't = {t * 1e-9:.4f} s: the trajectory node left the graph; '
                                       'holding without a reference stream'))
            outs += self.run_cycle(t)
        return outs + self._run_ready()

    # --- when an instant runs ------------------------------------------------------------
    def complete(self, entry: dict) -> bool:
        """Every board's report of the instant is in (a lost board is not waited for)."""
        return all(a in entry or a in self.lost_boards for a in range(1, self.dof + 1))

    @property
    def tracking(self) -> bool:
        return self.supervisor is not None and self.supervisor.mode == 'tracking'

    def reference_due(self, t: int) -> bool:
        """A sample for t is expected: a move is streaming and t is inside it."""
        return self.active_end_ns >= t

    def _covered(self, t: int) -> List[CycleOutput]:
        self.stream_covered_ns = max(self.stream_covered_ns, t)
        self.stream_alive = True
        if self.pending is not None and self.pending <= t:
            return self._try_cycle(self.pending) + self._run_ready()
        return []

    def _run_ready(self) -> List[CycleOutput]:
        """Complete report sets that arrived while an older cycle waited, in order."""
        outs = []
        for t in sorted(k for k, e in self.reports.items() if self.complete(e) and k > self.last_cycle_ns):
            if self.pending is not None:
                break
            outs += self._try_cycle(t)
        return outs

    def _try_cycle(self, t: int) -> List[CycleOutput]:
        if self.pending is not None and self.pending < t:
            return []               # an older cycle waits for the stream: this one runs after it
        waiting = self.lockstep and (
            (self.stream_alive and self.stream_covered_ns < t)       # the stream has not reached t
            or (t not in self.references and t not in self.refused_references
                and t not in self.idle_instants and self.reference_due(t) and self.tracking))
        if waiting:
            self.pending = t
            return []
        self.pending = None
        return self.run_cycle(t)

    def _check_stale(self) -> List[CycleOutput]:
        """Run the oldest incomplete cycle once a newer one shows its data is too old."""
        if not self.reports:
            return []
        newest, oldest = max(self.reports), min(self.reports)
        if newest - oldest > int(self.max_data_age * 1e9) and not self.complete(self.reports[oldest]):
            return self.run_cycle(oldest)
        return []

    def _check_boards(self, board_present, any_board_present) -> List[CycleOutput]:
        """A board whose report is awaited and whose process has left the graph is lost."""
        waiting = [t for t, e in self.reports.items() if t > self.last_cycle_ns and not self.complete(e)]
        if not waiting:
            return self._check_all_boards_gone(any_board_present)
        entry = self.reports[min(waiting)]
        missing = [a for a in range(1, self.dof + 1) if a not in entry and a not in self.lost_boards]
        gone = [a for a in missing if not board_present(a)]
        if not gone:
            return []
        for a in gone:
            self.lost_boards[a] = 'left the graph (process ended)'
        names = ', '.join(f'joint_board_{a}' for a in gone)
        self.notes.append(('error', f'{names} left the graph (process ended): cycles run without '
                                    f'{"it" if len(gone) == 1 else "them"}; the move stops'))
        return self._run_ready()

    def _check_all_boards_gone(self, any_board_present: bool) -> List[CycleOutput]:
        """No report is awaited; if every board has left (the bus process ended), stop."""
        if self.supervisor is None or len(self.lost_boards) == self.dof or any_board_present:
            return []
        for a in range(1, self.dof + 1):
            self.lost_boards.setdefault(a, 'left the graph (process ended)')
        reason = f'every joint board lost: left the graph (joint_board_1..{self.dof})'
        self.notes.append(('error', f'{reason}: no data, no command; the boards brake on their own'))
        self.active_end_ns = -1
        result = self.supervisor.stop(reason)
        if result is None:
            return []
        return [CycleOutput(self.last_cycle_ns, self.supervisor.hold_position, np.zeros(self.dof),
                            result, [], commanded=False)]

    def _gather(self, t: int, data: dict, stale: list):
        """(q, qd) of instant ``t`` with a board's report missing: its last one (too old: a
        line in ``stale``); (None, None) if a board never reported."""
        q = np.empty(self.dof)
        qd = np.empty(self.dof)
        for axis in range(1, self.dof + 1):
            if axis in data:
                q[axis - 1], qd[axis - 1] = data[axis]
            elif axis in self.last_report:
                stamp, q[axis - 1], qd[axis - 1] = self.last_report[axis]
                age = (t - stamp) * 1e-9
                if age > self.max_data_age and axis not in self.lost_boards:
                    stale.append(f'joint_board_{axis} data {age:.4f} s old (max {self.max_data_age:g} s)')
            else:
                return None, None        # never heard of this board: nothing to control yet
        return q, qd

    # --- the cycle itself ------------------------------------------------------------------
    def run_cycle(self, t: int, problem: str = '') -> List[CycleOutput]:
        self.pending = None
        data = self.reports.pop(t, {})
        if self.reports:
            for old in [k for k in self.reports if k < t]:
                del self.reports[old]
        stale = []
        if len(data) == self.dof:               # every board reported (the usual cycle)
            values = [data[axis] for axis in self._axes]
            q = np.array([x for x, _ in values])
            qd = np.array([v for _, v in values])
        else:
            q, qd = self._gather(t, data, stale)
            if q is None:
                return []                # never heard of a board: nothing to control yet
        dt = (t - self.last_cycle_ns) * 1e-9 if self.last_cycle_ns >= 0 else None
        q, qd, implausible = self.encoder_check.filter(q, qd, dt)
        if implausible:
            self.notes.append(('warn', f't = {t * 1e-9:.4f} s: implausible sample from '
                                       f'{", ".join(f"joint_board_{a}" for a in implausible)} '
                                       '(encoder glitch?): not used, extrapolated from the last good one'))
        if self.supervisor is None:
            self.supervisor = Supervisor(self.make_law(q), self.gravity, self.tolerances,
                                         self.tool_position, compiled=self.compiled)
        problems = [problem] if problem else []
        if self.lost_boards:
            problems += [f'joint_board_{a} lost: {why}' for a, why in sorted(self.lost_boards.items())]
        problems += stale
        failing = self.encoder_check.failing()
        if failing:
            problems += [f'joint_board_{a} encoder implausible for {self.encoder_check.max_implausible} '
                         'cycles in a row' for a in failing]
        if self.faults:
            problems += [f'joint_board_{a} in fault: {r}' for a, r in sorted(self.faults.items())]
        reference = self.references.pop(t, None)
        for old in [k for k in self.references if k < t]:
            del self.references[old]
        if reference is not None and reference.move_id == self.supervisor.aborted_move:
            reference = None                     # what was streamed of a move aborted here
        if reference is not None:
            self.active_end_ns = int(round(reference.end_time * 1e9))
        refused = self.refused_references.pop(t, '')
        for old in [k for k in self.refused_references if k < t]:
            del self.refused_references[old]
        refused_move = self.refused_moves.pop(t, '')
        if self.refused_moves:
            self.refused_moves = {k: v for k, v in self.refused_moves.items() if k > t}
        halted = (reference is None and t in self.idle_instants and self.reference_due(t)
                  and self.tracking)
        if self.idle_instants:
            self.idle_instants = {k for k in self.idle_instants if k > t}
        # no garbage collection inside the law's compute: one due now runs just after it
        collecting = gc.isenabled()
        gc.disable()
        cpu_started = time.thread_time()        # this thread's CPU: the compute without preemption
        started = time.perf_counter()
        try:
            result = self.supervisor.cycle(t * 1e-9, q, qd, reference, '; '.join(problems),
                                           refused, halted, refused_move)
        finally:
            self.compute_times.append(time.perf_counter() - started)
            self.compute_cpu_times.append(time.thread_time() - cpu_started)
            if collecting:
                gc.enable()
        if len(self.compute_times) > 100000:
            del self.compute_times[:50000]
            del self.compute_cpu_times[:50000]
        self.last_cycle_ns = t
        self.cycles += 1
        if result.mode != 'tracking':
            self.active_end_ns = -1 if result.event or result.mode == 'stopped' else self.active_end_ns
        return [CycleOutput(t, q, qd, result, implausible)]
