"""The plant's loop without ROS: when sim time advances (lockstep) or how it is paced (real time).

Lockstep: publish the frame of cycle k, wait until every board has sent its drive for cycle k,
integrate the cycle's servo periods (umis_sim.lockstep), go on. Each wait lasts as long as
the peer is alive, asked of the middleware's graph every ``CHECK_PERIOD`` (a liveness check,
never a timeout on data): a board that has left is reported, its joint braked (or left
unpowered) and time goes on for the others; when every board is gone, sim time stops
(reported) until one comes back; a recorder that has left is reported and no longer waited
for. A frame not answered within ``RESEND_PERIOD`` is sent again (a message lost before
discovery matched: every receiver treats a repeat as idempotent).
Real time: paced by the wall clock from the moment the graph is complete; a cycle whose
integration ends more than a period after its deadline is late (counted and reported).

The loop talks to the world through ``ports`` (the node, or a test's stand-in):
``ok()``, ``spin(seconds)`` (deliver callbacks), ``graph_ready()``, ``board_alive(axis)``,
``recorder_alive()``, ``publish_frame(cycle, t_ns, samples)``, ``resend_frame()``,
``diagnostics(level, message, **values)`` with level 'ok', 'warn' or 'error', and
``log(level, text)``. ``clock`` is the wall clock (time.monotonic).
"""
from __future__ import annotations

import time

import numpy as np

from umis_msgs_py.liveness import CHECK_PERIOD
from umis_msgs_py.parameters import MODES, Parameter, ParameterSchema

from .lockstep import DriveCollector, integrate_cycle, recorder_due
from .plant import PlantOptions

__all__ = ['PlantLoop', 'PLANT_PARAMETERS', 'plant_options', 'RESEND_PERIOD']

RESEND_PERIOD = 0.25        # wall s: a frame no board has answered is sent again

PLANT_PARAMETERS = ParameterSchema(
    Parameter('config', '', 'robot description YAML (empty: the shipped UMIS file)'),
    Parameter('mode', 'lockstep', "'lockstep' (sim time waits for the boards) or 'realtime'",
              choices=MODES),
    Parameter('payload_mass', 0.0, 'payload at the tool point (kg)', low=0.0),
    Parameter('perturbation_percent', 0.0, 'random change of link masses and inertias (+-%)',
              low=0.0, high=100.0),
    Parameter('perturbation_seed', 0, 'seed of the perturbation'),
    Parameter('initial_positions', [0.0], 'initial joint angles (rad); [0.0] alone: middle of the limits'),
    Parameter('initial_velocities', [0.0], 'initial joint velocities (rad/s); [0.0] alone: at rest'),
    Parameter('gravity', True, 'gravity on'),
    Parameter('friction', True, 'joint friction of the description on'),
    Parameter('friction_factor', 1.0, "the arm's friction as a multiple of the description's "
              "(the controller compensates the description's; annex IV: the catalogue's maximum "
              'starting torque is 2-3 x the typical)', low=0.0, high=10.0),
    Parameter('fidelity', '', "a profile of the description's fidelity: section (the emulated "
              "robot's imperfections): the arm's friction factors over friction_factor and its "
              "unmodelled payload added to payload_mass ('': none)"),
    Parameter('periods_per_cycle', 5, 'servo periods (2 kHz) per controller cycle', low=1),
    Parameter('recorder_lag_cycles', 0, 'lockstep: cycle k waits until the recorder has received '
              'every periodic topic up to cycle k - lag (0: does not wait for it)', low=0),
    Parameter('startup_settle', 1.0, 'lockstep: wall seconds to let discovery settle once the '
              'graph is complete', low=0.0),
    Parameter('duration', 0.0, 'sim seconds to run; 0: until shut down', low=0.0),
    Parameter('required_publishers', [''], 'lockstep: topics that must have a publisher before '
              'time starts'),
    Parameter('required_subscriber_node', '', 'lockstep: a node in /umis (the recorder) that '
              'must subscribe to required_subscriber_topics before time starts'),
    Parameter('required_subscriber_topics', [''], 'lockstep: the topics '
              'required_subscriber_node must subscribe to'),
)


def plant_options(p, description=None) -> PlantOptions:
    """The plant's options from validated parameters (``[0.0]`` alone: the default state);
    ``fidelity``: the profile of ``description`` (None: the ``config`` file's) gives the
    friction factors and adds its unmodelled payload."""
    friction_factor, payload = p.friction_factor, p.payload_mass
    if p.fidelity:
        from umis_control.model import load_description
        from .fidelity import plant_settings
        part = plant_settings(description or load_description(p.config or None), p.fidelity)
        friction_factor, payload = part['friction_factor'], payload + part['payload_mass']
    return PlantOptions(
        gravity=p.gravity, friction=p.friction, friction_factor=friction_factor,
        payload_mass=payload,
        perturbation_percent=p.perturbation_percent, perturbation_seed=p.perturbation_seed,
        initial_positions=None if list(p.initial_positions) == [0.0] else tuple(p.initial_positions),
        initial_velocities=None if list(p.initial_velocities) == [0.0] else tuple(p.initial_velocities))


class PlantLoop:
    def __init__(self, plant, ports, *, periods_per_cycle: int = 5, mode: str = 'lockstep',
                 duration: float = 0.0, recorder_lag: int = 0, startup_settle: float = 1.0,
                 clock=time.monotonic):
        self.plant, self.ports, self.clock = plant, ports, clock
        self.dof, self.periods_per_cycle, self.mode = plant.dof, periods_per_cycle, mode
        self.duration, self.recorder_lag, self.startup_settle = duration, recorder_lag, startup_settle
        self.cycle_period_ns = int(round(plant.options.time_step * periods_per_cycle * 1e9))
        self.late_cycles = 0
        self.worst_lateness = 0.0              # wall s past a cycle's deadline (real time)
        self.slipped = 0.0                     # wall s sim time fell behind after late cycles
        self.collector = DriveCollector(self.dof, periods_per_cycle)
        self.recorder_progress_ns = -1
        self.recorder_gone = False
        self.refused_drives = 0
        # a board saturates its torque to the joint's limit: a drive beyond it is not a board's
        self.effort_limits = np.array([j.limits.effort for j in plant.description.joints])
        self.ended = False                     # the run reached its duration (a normal end)
        state = plant.read()
        # (cycle, samples) change together, in one assignment: a stop (SIGINT raises wherever
        # Python is) can never leave the samples of one instant under the stamp of another
        self.frame_state = (0, (np.tile(state.positions, (periods_per_cycle, 1)),
                                np.tile(state.velocities, (periods_per_cycle, 1)),
                                np.zeros((periods_per_cycle, self.dof))))

    @property
    def cycle(self) -> int:
        return self.frame_state[0]

    @property
    def samples(self):
        return self.frame_state[1]

    # --- inputs ----------------------------------------------------------------------------
    def drive_problem(self, axis: int, cycle: int, data) -> str:
        """Why a board's drive cannot be applied ('' if it can): its length, finite values, a
        brake of 0 or 1, torques within the joint's limit (the board saturates to it), the
        cycle being run (lockstep) or a recent one."""
        n = self.periods_per_cycle
        if len(data) != n + 1 or not np.isfinite(data).all():
            return f'expected {n + 1} finite values, got {len(data)}'
        if data[0] not in (0.0, 1.0):
            return f'brake {data[0]!r}: expected 0 or 1'
        limit = self.effort_limits[axis - 1]
        if np.max(np.abs(data[1:])) > limit * (1 + 1e-12):
            return (f'a torque of {np.max(np.abs(data[1:])):.6g} N*m is beyond the joint\'s limit '
                    f'{limit:g} N*m (boards saturate to it)')
        if not self.cycle - 1 <= cycle <= self.cycle:
            return f'cycle {cycle}: the plant is at cycle {self.cycle}'
        return ''

    def take_drive(self, axis: int, cycle: int, data) -> str:
        """One board's drive [brake, efforts...]; the reason if it is refused (ignored)."""
        problem = self.drive_problem(axis, cycle, data)
        if problem:
            self.refused_drives += 1
            return f'joint_board_{axis}/drive: {problem}; ignored'
        self.collector.take(axis, cycle, bool(data[0]), data[1:])
        return ''

    def take_bus_drive(self, cycle: int, data) -> str:
        """Every board's drive in one array (the bus); an error text if malformed (ignored)."""
        n = self.periods_per_cycle + 1
        data = np.asarray(data)
        if data.size != n * self.dof or not np.isfinite(data).all():
            self.refused_drives += 1
            return (f'joint_boards/drive: expected {n * self.dof} finite values ({self.dof} axes '
                    f'x [brake, {n - 1} efforts]), got {data.size}; ignored')
        rows = data.reshape(self.dof, n)
        fine = (self.cycle - 1 <= cycle <= self.cycle                 # the common case, at once
                and np.all((rows[:, 0] == 0.0) | (rows[:, 0] == 1.0))
                and np.all(np.abs(rows[:, 1:]).max(axis=1) <= self.effort_limits * (1 + 1e-12)))
        problems = [] if fine else [f'axis {a}: {p}' for a in range(1, self.dof + 1)
                                    if (p := self.drive_problem(a, cycle, rows[a - 1]))]
        if problems:                          # the bus frame is one message: all or nothing
            self.refused_drives += 1
            return f'joint_boards/drive: {problems[0]}; ignored'
        for axis in range(1, self.dof + 1):
            row = rows[axis - 1]
            self.collector.take(axis, cycle, bool(row[0]), row[1:])
        return ''

    def take_recorder_progress(self, t_ns: int):
        self.recorder_progress_ns = max(self.recorder_progress_ns, t_ns)

    # --- one cycle --------------------------------------------------------------------------
    def publish(self):
        cycle, samples = self.frame_state
        self.ports.publish_frame(cycle, cycle * self.cycle_period_ns, samples)

    def integrate(self):
        cycle = self.cycle
        efforts, brakes = self.collector.inputs(cycle, latest=self.mode == 'realtime')
        self.frame_state = (cycle + 1, integrate_cycle(self.plant, efforts, brakes))

    def finished(self) -> bool:
        self.ended = self.duration > 0 and self.plant.time >= self.duration - 1e-12
        return self.ended

    def figures(self) -> dict:
        return {'sim_time': round(self.plant.time, 4), 'cycles': self.cycle,
                'late_cycles': self.late_cycles,
                'worst_lateness_ms': round(self.worst_lateness * 1e3, 3),
                'slipped_ms': round(self.slipped * 1e3, 3),
                'refused_drives': self.refused_drives}

    def lost_boards(self) -> str:
        return ','.join(map(str, sorted(self.collector.lost)))

    # --- peers that leave and come back -------------------------------------------------------
    def lose_boards(self, axes, k: int):
        for a in axes:
            self.collector.lose(a, k, 'left the graph')
        names = ', '.join(f'joint_board_{a}' for a in axes)
        self.ports.log('error', f'cycle {k} (t = {k * self.cycle_period_ns * 1e-9:.4f} s): {names} '
                       'left the graph (process ended): braked or unpowered from this cycle on')
        self.ports.diagnostics('error', f'{names} lost: left the graph', cycle=k,
                               lost=self.lost_boards())

    def regain_boards(self):
        back = [a for a in list(self.collector.lost) if self.ports.board_alive(a)]
        for a in back:
            self.collector.regain(a)
        if back:
            names = ', '.join(f'joint_board_{a}' for a in back)
            self.ports.log('warn', f'cycle {self.cycle}: {names} back on the graph')
            self.ports.diagnostics('warn', f'{names} back', cycle=self.cycle)

    # --- the loops ----------------------------------------------------------------------------
    def run(self):
        (self.run_lockstep if self.mode == 'lockstep' else self.run_realtime)()

    def wait_for_graph(self) -> bool:
        ports = self.ports
        while ports.ok() and not ports.graph_ready():
            ports.spin(0.05)
        settle_end = self.clock() + self.startup_settle     # let every peer match every peer
        while ports.ok() and self.clock() < settle_end:
            ports.spin(0.05)
        return ports.ok()

    def run_lockstep(self):
        ports = self.ports
        if not self.wait_for_graph():
            return
        ports.log('info', 'all boards present: sim time starts (lockstep)')
        while ports.ok() and not self.finished():
            if self.collector.lost:
                self.regain_boards()
                if self.collector.all_lost and not self._wait_for_a_board():
                    return
            if not self._wait_for_recorder():
                return
            self.publish()
            if not self._wait_for_drives(self.cycle):
                return
            self.integrate()

    def _wait_for_drives(self, k: int) -> bool:
        ports = self.ports
        last_send = last_check = self.clock()
        while ports.ok():
            missing = self.collector.missing(k)
            if not missing:
                return True
            now = self.clock()
            if now - last_check > CHECK_PERIOD:     # a liveness check, not a timeout
                last_check = now
                gone = [a for a in missing if not ports.board_alive(a)]
                if gone:
                    self.lose_boards(gone, k)
                    continue
            if now - last_send > RESEND_PERIOD:     # a frame lost to discovery: send it again
                ports.resend_frame()
                last_send = now
            ports.spin(0.001)
        return False

    def _wait_for_recorder(self) -> bool:
        """Lockstep with a recorder: cycle k starts once it holds everything up to k - lag."""
        if self.recorder_lag <= 0 or self.recorder_gone:
            return True
        ports = self.ports
        t = self.cycle * self.cycle_period_ns
        last_check = self.clock()
        while ports.ok():
            if recorder_due(t, self.recorder_progress_ns, self.recorder_lag, self.cycle_period_ns):
                return True
            now = self.clock()
            if now - last_check > CHECK_PERIOD:
                last_check = now
                if not ports.recorder_alive():
                    self.recorder_gone = True
                    ports.log('error', f't = {t * 1e-9:.4f} s: the recorder left the graph; sim '
                              'time goes on without it (its file: umis recover)')
                    ports.diagnostics('error', 'recorder lost: left the graph', sim_time=t * 1e-9)
                    return True
            ports.spin(0.001)
        return False

    def _wait_for_a_board(self) -> bool:
        """Every board has left the graph: sim time stops (reported) until one comes back."""
        ports = self.ports
        ports.log('error', f'cycle {self.cycle}: every joint board has left the graph: sim time '
                  'stops here until a board comes back')
        last_report = self.clock()
        while ports.ok():
            self.regain_boards()
            if not self.collector.all_lost:
                return True
            if self.clock() - last_report > 1.0:
                last_report = self.clock()
                ports.diagnostics('error', 'stopped: every joint board lost', cycle=self.cycle,
                                  sim_time=self.plant.time)
            ports.spin(CHECK_PERIOD)
        return False

    def run_realtime(self):
        ports = self.ports
        if not self.wait_for_graph():
            return
        ports.log('info', 'graph complete: sim time starts (real time)')
        period = self.cycle_period_ns * 1e-9
        t0 = last_report = self.clock()
        while ports.ok() and not self.finished():
            self.publish()
            self.integrate()
            deadline = t0 + self.cycle * period
            now = self.clock()
            lateness = now - deadline
            self.worst_lateness = max(self.worst_lateness, lateness)
            if lateness > period:
                # more than a cycle behind: sim time slips behind the wall clock by the
                # lateness, and the next frames keep their period. Catching up instead sent
                # the missed frames back to back, faster than any controller can answer: a
                # command answered in time looked several cycles old in sim time, and a late
                # plant cycle of 4 ms tripped the boards' 10 ms watchdog (2 of 10 runs)
                self.late_cycles += 1
                self.slipped += lateness
                t0 += lateness
                deadline = now
            if now - last_report > 1.0:           # the figures survive a SIGINT stop
                last_report = now
                ports.diagnostics('warn' if self.late_cycles else 'ok', 'real time', **self.figures())
            while now < deadline:
                ports.spin(deadline - now)
                now = self.clock()
            ports.spin(0.0)

    def finish(self):
        """A normal end (duration): the last cycle's frame and the figures. After a stop
        (Ctrl-C) it publishes nothing: the last frame was published when its cycle began."""
        if not self.ended:
            return
        self.publish()
        lost = self.lost_boards()
        self.ports.diagnostics('warn' if lost else 'ok', 'finished', lost_boards=lost, **self.figures())
