"""Moves planned in full before anything moves, and checked against the model (001 ch. 6).

A goal (joint targets, tool poses, or a named move of the config) becomes a
:class:`Trajectory`: joint positions, velocities and accelerations sampled at the controller
period, with the desired tool pose of every sample. :func:`check_trajectory` then checks the
whole of it: reachable, inside the joint limits (mechanical limits with their DH offsets),
away from singularities, within the velocity limits and, by inverse dynamics with the
model's friction, within the torque limits. A goal that fails raises :class:`GoalRejected`
naming the first problem (joint, time, value, limit).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from umis_control.model import (JointLimitError, KinematicsError, UnreachablePoseError,
                                friction_torque_unchecked, inverse_dynamics_many,
                                inverse_kinematics, nearest_solution, singularity_measures_many,
                                tool_pose, tool_poses)
from umis_control.model.robot import RobotModel, check_joint_vector

from .cartesian import CartesianPath, bounded_deviation_knots, joint_samples
from .polynomial import PiecewiseQuintic

__all__ = ['Trajectory', 'GoalRejected', 'plan_joint_move', 'plan_cartesian_move',
           'check_trajectory', 'line_deviation', 'plan_named_move']


class GoalRejected(Exception):
    """A goal that cannot be executed; the message says why. Nothing has moved."""


@dataclass
class Trajectory:
    """Samples every ``period`` s from t = 0 (relative to the start of the move)."""
    kind: str                       # 'joint' or 'cartesian'
    period: float
    times: np.ndarray               # (N,)
    positions: np.ndarray           # (N, dof) rad
    velocities: np.ndarray          # (N, dof) rad/s
    accelerations: np.ndarray       # (N, dof) rad/s^2
    tool_poses: np.ndarray          # (N, 4, 4) desired tool pose, base frame
    info: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def __len__(self):
        return len(self.times)


def _check_times(times, what: str) -> np.ndarray:
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or not np.isfinite(t).all():
        raise GoalRejected(f'{what}: times must be finite numbers (s)')
    if t[0] <= 0 or np.any(np.diff(t) <= 0):
        raise GoalRejected(f'{what}: times from start must be > 0 and strictly increasing, '
                           f'got {list(np.round(t, 6))}')
    return t


def _grid(duration: float, period: float) -> np.ndarray:
    n = int(round(duration / period))
    if abs(n * period - duration) > 1e-9:
        raise GoalRejected(f'duration {duration:g} s is not a multiple of the controller '
                           f'period {period:g} s')
    return np.arange(n + 1) * period


def plan_joint_move(model: RobotModel, q_start, targets, times, period: float) -> Trajectory:
    """Quintic segments in joint space from ``q_start`` through ``targets`` (rest at the end).

    ``targets`` is a list of joint vectors reached at ``times`` (s from the start).
    """
    q_start = check_joint_vector(model, q_start, 'start')
    times = _check_times(times, 'joint move')
    pts = []
    for i, q in enumerate(targets):
        try:
            pts.append(check_joint_vector(model, q, f'point {i}'))
        except ValueError as exc:
            raise GoalRejected(str(exc)) from None
    if len(pts) != len(times):
        raise GoalRejected(f'joint move: {len(pts)} points but {len(times)} times')
    times = np.concatenate([[0.0], times])
    spline = PiecewiseQuintic(times, np.vstack([q_start] + pts))
    grid = _grid(times[-1], period)
    q, qd, qdd = spline.evaluate_many(grid)
    poses = tool_poses(model, q)
    return Trajectory('joint', period, grid, q, qd, qdd, poses,
                      {'points': len(pts)})


def _target_solution(model, T, reference, what):
    try:
        return nearest_solution(inverse_kinematics(model, T, reference), reference)
    except UnreachablePoseError as exc:
        raise GoalRejected(f'{what}: unreachable: {exc}') from None
    except JointLimitError as exc:
        raise GoalRejected(f'{what}: outside the joint limits: {exc}') from None
    except ValueError as exc:
        raise GoalRejected(f'{what}: {exc}') from None


def plan_cartesian_move(model: RobotModel, q_start, poses, times, period: float,
                        method: str = 'ik', tolerance: float = 1e-4) -> Trajectory:
    """Tool-point move from the pose of ``q_start`` through ``poses`` at ``times``.

    ``method='ik'``: every sample by IK, (4.17), (6.8) (the seed's 1600-point approach, §6.6).
    ``method='bounded_deviation'`` (one segment only): joints by IK only at the knots of
    Taylor's method for ``tolerance`` (m), quintic segments in joint space between them with
    the exact velocities and accelerations at the knots; ``info['knots']`` says how many
    intermediate points it needed.
    """
    q_start = check_joint_vector(model, q_start, 'start')
    times = _check_times(times, 'Cartesian move')
    poses = [np.asarray(T, dtype=float) for T in poses]
    if len(poses) != len(times):
        raise GoalRejected(f'Cartesian move: {len(poses)} poses but {len(times)} times')
    # every target must have a solution inside the limits before anything is sampled
    reference = q_start
    for i, T in enumerate(poses):
        reference = _target_solution(model, T, reference, f'pose {i}').q
    T0 = tool_pose(model, q_start)
    path = CartesianPath([T0] + poses, np.concatenate([[0.0], times]))
    grid = _grid(path.duration, period)
    info = {'method': method}
    try:
        if method == 'ik':
            s = joint_samples(model, path, q_start, period)
            q, qd, qdd, tool = s.positions, s.velocities, s.accelerations, s.poses
            info['fallback_samples'] = len(s.fallback_samples)
        elif method == 'bounded_deviation':
            if len(poses) != 1:
                raise GoalRejected('bounded deviation: only for a single straight segment')
            knots = bounded_deviation_knots(model, path, q_start, tolerance)
            k_times = [path.time_at_fraction(u) for u, _ in knots]
            k_times[0], k_times[-1] = 0.0, path.duration
            rates = [path.evaluate(t) for t in k_times]
            from umis_control.model import joint_accelerations_from_twist, joint_rates_from_twist
            k_q = np.array([qk for _, qk in knots])
            k_qd = np.array([joint_rates_from_twist(model, qk, r[1]) for qk, r in zip(k_q, rates)])
            k_qdd = np.array([joint_accelerations_from_twist(model, qk, v, r[2])
                              for qk, v, r in zip(k_q, k_qd, rates)])
            spline = PiecewiseQuintic(k_times, k_q, k_qd, k_qdd)
            q, qd, qdd = spline.evaluate_many(grid)
            tool = path.poses_at(grid)
            info['knots'] = len(knots) - 2
            info['tolerance'] = tolerance
        else:
            raise GoalRejected(f"method: expected 'ik' or 'bounded_deviation', got {method!r}")
    except KinematicsError as exc:
        raise GoalRejected(f'Cartesian move: {exc}') from None
    traj = Trajectory('cartesian', period, grid, q, qd, qdd, tool, info)
    info['max_line_deviation'] = line_deviation(model, traj)
    return traj


def line_deviation(model: RobotModel, traj: Trajectory) -> float:
    """Largest distance (m) between the FK of the joint samples and the desired tool point."""
    reached = tool_poses(model, traj.positions)[:, :3, 3]
    return float(np.max(np.linalg.norm(reached - traj.tool_poses[:, :3, 3], axis=1)))


def check_trajectory(model: RobotModel, traj: Trajectory, check_singularities: bool = True,
                     effort_margin: float = 1.0) -> dict:
    """Raise GoalRejected at the first sample that breaks a limit; return the peak figures.

    Torques are the model's inverse dynamics plus friction along the move, against
    ``effort_margin`` x the saturation torque of each axis.
    """
    names = model.joint_names
    lo, hi = model.lower_limits, model.upper_limits
    Q, QD, times = traj.positions, traj.velocities, traj.times
    outside = (Q < lo - 1e-9) | (Q > hi + 1e-9)
    k = _first_row(outside)
    if k is not None:
        q, j = Q[k], int(np.flatnonzero(outside[k])[0])
        raise GoalRejected(
            f'outside the joint limits: {names[j]} reaches {q[j]:.4f} rad at '
            f't = {times[k]:.4f} s (DH limits {lo[j]:.4f}..{hi[j]:.4f} rad)')
    vmax = model.velocity_limits
    peak_v = np.max(np.abs(QD), axis=0)
    over = np.flatnonzero(peak_v > vmax)
    if over.size:
        j = int(over[0])
        k = int(np.argmax(np.abs(QD[:, j])))
        raise GoalRejected(f'too fast: {names[j]} at {peak_v[j]:.4f} rad/s at t = '
                           f'{times[k]:.4f} s (limit {vmax[j]:.4f} rad/s)')
    limits = model.description.singularity
    worst_arm = worst_wrist = np.inf
    if check_singularities and model.is_decoupled:
        arm, wrist = (np.abs(m) for m in singularity_measures_many(model, Q))
        k = _first_row((wrist < limits.wrist_det_min) | (arm < limits.arm_det_min))
        if k is not None:
            kind = 'wrist' if wrist[k] < limits.wrist_det_min else 'shoulder/elbow'
            raise GoalRejected(
                f'too close to a {kind} singularity at t = {times[k]:.4f} s '
                f'(|det J11| = {arm[k]:.3g} m^3, |det J22| = {wrist[k]:.3g}; '
                f'margins {limits.arm_det_min:g}, {limits.wrist_det_min:g})')
        worst_arm, worst_wrist = float(np.min(arm)), float(np.min(wrist))
    tau_max = model.effort_limits * effort_margin
    # inverse dynamics plus friction of every sample (5.16), (5.19)
    tau = (inverse_dynamics_many(model, Q, QD, traj.accelerations)
           + friction_torque_unchecked(model, QD))
    k = _first_row(np.abs(tau) > tau_max)
    if k is not None:
        j = int(np.flatnonzero(np.abs(tau[k]) > tau_max)[0])
        raise GoalRejected(f'torque limit: {names[j]} needs {tau[k, j]:.1f} N*m at '
                           f't = {times[k]:.4f} s (limit {tau_max[j]:.1f} N*m)')
    peak_tau = np.maximum(np.zeros(model.dof), np.max(np.abs(tau), axis=0))
    return {'peak_velocity': peak_v, 'peak_torque': peak_tau,
            'min_arm_measure': worst_arm, 'min_wrist_measure': worst_wrist}


def _first_row(flags: np.ndarray):
    """Index of the first sample (row) with a flag set, or None."""
    rows = flags.any(axis=1) if flags.ndim == 2 else flags
    k = int(np.argmax(rows))
    return k if rows[k] else None


def plan_named_move(model: RobotModel, move, q_start, period: float) -> Trajectory:
    """Plan a move of the config (:class:`~umis_control.model.description.NamedMove`)."""
    from umis_control.model import pose_from_xyz_euler
    if move.kind == 'joint':
        return plan_joint_move(model, q_start, move.targets, move.times, period)
    T_start = tool_pose(model, check_joint_vector(model, q_start, 'start'))
    poses = []
    for target in move.targets:
        if move.relative:
            T = T_start.copy()
            T[:3, 3] = T_start[:3, 3] + np.asarray(target)
        else:
            T = pose_from_xyz_euler(*target)
        poses.append(T)
    return plan_cartesian_move(model, q_start, poses, move.times, period, move.method, move.tolerance)
