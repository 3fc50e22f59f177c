"""The whole loop in one process, without ROS: plant, boards, supervisor and law.

The same cores as the node graph (:mod:`umis_sim.plant`, :mod:`umis_sim.board`,
:mod:`umis_control.control`), stepped in the order the lockstep graph runs them: at cycle k
each board takes the plant's encoder samples, reports, drives the cycle with the command
answering report k-1 (``command_latency_cycles`` 1; cycle 0 waits for its own command),
then latches the controller's command for report k. Used to check the graph against an
independent in-process run, to sweep options fast (perturbation studies) and in tests.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from umis_control.control import ReferenceSample, build_law
from umis_control.control.cycle import ControllerCycle
from umis_control.control.supervisor import Tolerances
from umis_control.model.payload import with_payload
from umis_control.model import RobotDescription, gravity_torque, tool_pose
from umis_control.model.robot import RobotModel
from umis_control.trajectory import Trajectory
from umis_sim.board import BoardConfig, JointBoard
from umis_sim.board_cycle import BoardCycle
from umis_sim.lockstep import DriveCollector, integrate_cycle
from umis_sim.plant import Plant, PlantOptions

__all__ = ['ClosedLoopRun', 'run_closed_loop', 'make_boards']


@dataclass
class ClosedLoopRun:
    times: np.ndarray          # (K,) s, cycle instants
    q_true: np.ndarray         # (K, n) plant positions at the cycle instants
    q_measured: np.ndarray     # (K, n) boards' reports
    q_desired: np.ndarray      # (K, n)
    effort: np.ndarray         # (K, n) commanded
    tool_true: np.ndarray      # (K, 3) tool point of the plant
    tool_desired: np.ndarray   # (K, 3)
    tracking: np.ndarray       # (K,) bool, a move sample was tracked
    modes: list
    events: list = field(default_factory=list)     # (t, event) of the supervisor


def make_boards(description: RobotDescription, periods_per_cycle=5, ideal_sensing=False,
                phase_offsets=None, watchdog_timeout=0.010, reject_factor=2.0,
                board_settings=None):
    """One board per joint; ``board_settings``: per axis, a mapping of further
    :class:`BoardConfig` fields (torque_factor, current_loop_bandwidth, counts_per_rev)."""
    boards = []
    for i, j in enumerate(description.joints):
        boards.append(JointBoard(BoardConfig.for_joint(
            j, reject_factor=reject_factor, periods_per_cycle=periods_per_cycle,
            watchdog_timeout=watchdog_timeout,
            phase_offset=(phase_offsets[i] if phase_offsets else 0), ideal_sensing=ideal_sensing,
            **(dict(board_settings[i]) if board_settings else {}))))
    return boards


def run_closed_loop(description: RobotDescription, trajectory: Trajectory, *,
                    plant_options: PlantOptions, law: str = 'computed_torque',
                    gains: str = 'hand_tuned', friction_compensation: str = 'coulomb',
                    ideal_sensing: bool = False, start_time: float = 0.5,
                    settle_after: float = 0.5, controller_payload: float = 0.0,
                    phase_offsets=None, controller_description=None,
                    board_settings=None) -> ClosedLoopRun:
    """Hold, run ``trajectory`` from ``start_time`` (s), hold ``settle_after`` s more.

    ``controller_payload`` (kg): the payload the controller's model knows of (the plant's is
    ``plant_options.payload_mass``). ``phase_offsets``: servo periods each board lags the bus
    (None: synchronised). ``controller_description``: the arm as the controller's model
    knows it (its masses, inertias and friction estimate), when it is not the plant's
    ``description`` (a model error, :mod:`umis_sim.fidelity`). ``board_settings``: per axis,
    further board fields (:func:`make_boards`)."""
    model = RobotModel.from_description(with_payload(
        controller_description if controller_description is not None else description,
        controller_payload))
    period = trajectory.period
    n_per = int(round(period / plant_options.time_step))
    plant = Plant(description, plant_options)
    try:
        boards = make_boards(description, n_per, ideal_sensing, phase_offsets,
                             board_settings=board_settings)
        # the boards' side of the bus as the nodes run it (umis_sim.board_cycle): lockstep,
        # latency 1, the controller always there
        bus = [BoardCycle(b, i + 1, wait_for_controller=True) for i, b in enumerate(boards)]
        collector = DriveCollector(model.dof, n_per)
        s = plant.read()
        # the controller node's own cycle (umis_control.control.cycle), stepped in graph order
        core = ControllerCycle(
            model, lambda q0: build_law(model, law, gains, period, friction_compensation, q_start=q0),
            period=period, max_data_age=description.control.max_data_age, lockstep=True,
            tolerances=Tolerances.from_settings(description.control),
            encoder_resolution=[2 * np.pi / j.drive.encoder_counts_per_rev for j in description.joints],
            tool_position=lambda q: tool_pose(model, q)[:3, 3],
            gravity=lambda q: gravity_torque(model, q))
        period_ns = int(round(period * 1e9))
        end_ns = int(round(start_time / period)) * period_ns + int(round(trajectory.duration * 1e9))
        pos = np.tile(s.positions, (n_per, 1))
        vel = np.tile(s.velocities, (n_per, 1))
        first = int(round(start_time / period))
        n_cycles = first + len(trajectory) + int(round(settle_after / period))
        rec = {k: [] for k in ('t', 'qt', 'qm', 'qd', 'tau', 'pt', 'pd', 'trk', 'mode')}
        events = []
        for k in range(n_cycles):
            t_ns = k * period_ns
            t = t_ns * 1e-9
            pos_by_axis, vel_by_axis = pos.T.tolist(), vel.T.tolist()     # as the frame's slices
            frames = [bc.frame(k, t, pos_by_axis[i], vel_by_axis[i]) for i, bc in enumerate(bus)]
            reports = [report for report, _, _ in frames]
            drives = [drive for _, drive, _ in frames]
            q_m = np.array([r.position for r in reports])
            i = k - first
            ref = None
            if 0 <= i < len(trajectory):
                ref = ReferenceSample(t, trajectory.positions[i], trajectory.velocities[i],
                                      trajectory.accelerations[i], end_ns * 1e-9, 'move')
            outs = core.take_reference(t_ns, ref)          # the stream covers t (4 ahead in the graph)
            outs += core.take_reports(t_ns, [(a + 1, r.position, r.velocity) for a, r in enumerate(reports)])
            result = outs[-1].result
            for j, bc in enumerate(bus):       # the command; it releases a waiting drive
                released = bc.command(t, float(result.effort[j]))
                if drives[j] is None:
                    drives[j] = released
            q_true = pos[-1].copy()
            rec['t'].append(t)
            rec['qt'].append(q_true)
            rec['qm'].append(q_m)
            rec['qd'].append(result.q_desired.copy())
            rec['tau'].append(result.effort.copy())
            rec['pt'].append(tool_pose(model, q_true)[:3, 3].copy())
            rec['pd'].append(trajectory.tool_poses[i][:3, 3].copy() if ref is not None
                             else tool_pose(model, result.q_desired)[:3, 3].copy())
            rec['trk'].append(ref is not None)
            rec['mode'].append(result.mode)
            if result.event:
                events.append((t, result.event))
            for j, d in enumerate(drives):       # the plant's side, as the plant node runs it
                collector.take(j + 1, k, d.brake, d.efforts)
            pos, vel, _ = integrate_cycle(plant, *collector.inputs(k))
        return ClosedLoopRun(np.array(rec['t']), np.array(rec['qt']), np.array(rec['qm']),
                             np.array(rec['qd']), np.array(rec['tau']), np.array(rec['pt']),
                             np.array(rec['pd']), np.array(rec['trk']), rec['mode'], events)
    finally:
        plant.close()
