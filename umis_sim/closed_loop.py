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
from umis_control.control.tool_point import ToolPoint
from umis_control.model.payload import with_payload
from umis_control.model import RobotDescription, gravity_torque
from umis_control.model.kinematics import tool_poses
from umis_control.model.robot import RobotModel
from umis_control.trajectory import Trajectory
from umis_sim.board import BoardConfig, JointBoard
from umis_sim.board_core import BoardBank, BoardBankCycle
from umis_sim.lockstep import integrate_cycle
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
        # the boards' side of the bus as the nodes run it (umis_sim.board_cycle: lockstep,
        # latency 1, the controller always there), all six in one compiled core
        # (umis_sim.board_core, the scalar boards' numbers bit for bit)
        bus = BoardBankCycle(BoardBank([b.config for b in boards]))
        s = plant.read()
        # the controller node's own cycle (umis_control.control.cycle), stepped in graph order
        core = ControllerCycle(
            model, lambda q0: build_law(model, law, gains, period, friction_compensation, q_start=q0),
            period=period, max_data_age=description.control.max_data_age, lockstep=True,
            tolerances=Tolerances.from_settings(description.control),
            encoder_resolution=[2 * np.pi / j.drive.encoder_counts_per_rev for j in description.joints],
            tool_position=ToolPoint(model),    # tool_pose(model, q)[:3, 3], compiled
            gravity=lambda q: gravity_torque(model, q))
        period_ns = int(round(period * 1e9))
        end_ns = int(round(start_time / period)) * period_ns + int(round(trajectory.duration * 1e9))
        pos = np.tile(s.positions, (n_per, 1))
        vel = np.tile(s.velocities, (n_per, 1))
        first = int(round(start_time / period))
        n_cycles = first + len(trajectory) + int(round(settle_after / period))
        dof = model.dof
        times = np.empty(n_cycles)
        q_true, q_measured = np.empty((n_cycles, dof)), np.empty((n_cycles, dof))
        q_desired, effort = np.empty((n_cycles, dof)), np.empty((n_cycles, dof))
        tracking = np.zeros(n_cycles, dtype=bool)
        modes, events = [], []
        axes = range(1, dof + 1)
        for k in range(n_cycles):
            t_ns = k * period_ns
            t = t_ns * 1e-9
            q_m, v_m = bus.frame(k, t, pos, vel)
            q_measured[k] = q_m
            i = k - first
            ref = None
            if 0 <= i < len(trajectory):
                ref = ReferenceSample(t, trajectory.positions[i], trajectory.velocities[i],
                                      trajectory.accelerations[i], end_ns * 1e-9, 'move')
                tracking[k] = True
            outs = core.take_reference(t_ns, ref)          # the stream covers t (4 ahead in the graph)
            outs += core.take_reports(t_ns, list(zip(axes, q_m.tolist(), v_m.tolist())))
            result = outs[-1].result
            bus.command(t, result.effort)       # the command; it releases a waiting drive
            times[k] = t
            q_true[k] = pos[-1]
            q_desired[k] = result.q_desired
            effort[k] = result.effort
            modes.append(result.mode)
            if result.event:
                events.append((t, result.event))
            pos, vel, _ = integrate_cycle(plant, *bus.drive())   # as the plant node runs it
        # the tool points, after the run (tool_poses: tool_pose of each row, bit for bit)
        tool_true = tool_poses(model, q_true)[:, :3, 3].copy()
        tool_desired = tool_poses(model, q_desired)[:, :3, 3].copy()
        moving = np.flatnonzero(tracking)
        tool_desired[moving] = [trajectory.tool_poses[k - first][:3, 3] for k in moving]
        return ClosedLoopRun(times, q_true, q_measured, q_desired, effort, tool_true,
                             tool_desired, tracking, modes, events)
    finally:
        plant.close()
