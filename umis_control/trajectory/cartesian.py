"""Cartesian paths of the tool point and their joint-space image (001 §6.3, §6.4, annex IX).

A :class:`CartesianPath` goes through tool poses at given times: the tool point follows
quintic segments through the positions (a straight line when there are two poses), the
orientation turns about a fixed axis on each segment with that segment's quintic time
scaling (constant when start and end orientations agree, as in the reference move).

:func:`joint_samples` turns a path into joint positions by inverse kinematics on the solution
branch of the start (Newton steps from the previous sample), joint velocities by (4.17),
accelerations by (6.8); where the Jacobian is within the description's singularity margins
it falls back to differentiating the joint positions.

:func:`bounded_deviation_knots` is Taylor's bounded-deviation method as the seed's annex IX
codes it: split a straight segment at its Cartesian midpoint until the forward kinematics of
the joint-space midpoint is within epsilon of it, per coordinate.
"""
from __future__ import annotations

import math

import numpy as np

from umis_control.model import (Frame, KinematicsError, RobotModel, SingularityError,
                                forward_kinematics, frame_index, jacobian_from_frames,
                                joint_accelerations_from_twist, joint_rates_from_twist,
                                tool_pose)
from umis_control.model import coupled_chain

from . import _sampling
from .polynomial import PiecewiseQuintic, Quintic

__all__ = ['rotation_vector', 'rotation_from_vector', 'CartesianPath', 'track_ik',
           'joint_samples', 'joint_samples_reference', 'bounded_deviation_knots', 'JointSamples']


def rotation_vector(R) -> np.ndarray:
    """Axis times angle (rad) of a rotation matrix (the log map), angle in [0, pi]."""
    R = np.asarray(R, dtype=float)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * np.linalg.norm(w)
    c = 0.5 * (np.trace(R) - 1.0)
    angle = math.atan2(s, c)
    if angle < 1e-9:
        return 0.5 * w
    if math.pi - angle < 1e-6:        # near pi: axis from the symmetric part
        M = 0.5 * (R + np.eye(3))
        axis = M[int(np.argmax(np.diag(M)))]
        axis = axis / np.linalg.norm(axis)
        if np.dot(axis, w) < 0:
            axis = -axis
        return axis * angle
    return w * (angle / (2.0 * s))


def rotation_from_vector(r) -> np.ndarray:
    """Rodrigues: the rotation of angle |r| about r / |r|."""
    r = np.asarray(r, dtype=float)
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


class CartesianPath:
    """Tool poses (4x4, base frame) at strictly increasing times; at rest at both ends."""

    def __init__(self, poses, times):
        poses = [np.asarray(T, dtype=float) for T in poses]
        times = np.asarray(times, dtype=float)
        if len(poses) < 2 or len(poses) != len(times):
            raise ValueError('Cartesian path: need at least two poses, one time each')
        self.poses, self.times = poses, times
        self.position = PiecewiseQuintic(times, np.array([T[:3, 3] for T in poses]))
        self._rotations = []
        for i in range(len(poses) - 1):
            R0 = poses[i][:3, :3]
            r = rotation_vector(R0.T @ poses[i + 1][:3, :3])         # body-frame rotation
            self._rotations.append((R0, r, Quintic(times[i], times[i + 1], (0, 0, 0), (1, 0, 0))))

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def evaluate(self, t: float):
        """(pose 4x4, twist [v; w], twist derivative [a; wd]) at time t (base frame)."""
        p, v, a = self.position.evaluate(t)
        i = int(np.searchsorted(self.times, t, side='right')) - 1
        i = min(max(i, 0), len(self._rotations) - 1)
        R0, r, scaling = self._rotations[i]
        s, sd, sdd = (float(x[0]) for x in scaling.evaluate(t))
        axis_world = R0 @ r              # the rotation axis is fixed: w = R0 r sd
        T = np.eye(4)
        T[:3, :3] = R0 @ rotation_from_vector(r * s)
        T[:3, 3] = p
        return T, np.concatenate([v, axis_world * sd]), np.concatenate([a, axis_world * sdd])

    def poses_at(self, times) -> np.ndarray:
        """The pose of :meth:`evaluate` at every time, (N, 4, 4): compiled, the same numbers."""
        return _sampling.path_poses(*self.kernel_arrays(), np.ascontiguousarray(times, dtype=float))

    def kernel_arrays(self) -> tuple:
        """The path as the compiled kernels take it (:mod:`._sampling`): knot times (m,),
        position coefficients (m-1, 6, 3), per segment R0 (3, 3), r (3,), time-scaling
        coefficients (6, 1) and span (t0, tf)."""
        rotations = self._rotations
        return (self.times, np.array([seg.coefficients for seg in self.position.segments]),
                np.array([R0 for R0, _, _ in rotations]), np.array([r for _, r, _ in rotations]),
                np.array([sc.coefficients for _, _, sc in rotations]),
                np.array([(sc.t0, sc.tf) for _, _, sc in rotations]))

    def pose_at_fraction(self, u: float) -> np.ndarray:
        """Pose of a two-pose path at the fraction u of the straight line (0..1)."""
        T0, T1 = self.poses[0], self.poses[-1]
        R0, r, _ = self._rotations[0]
        T = np.eye(4)
        T[:3, :3] = R0 @ rotation_from_vector(r * u)
        T[:3, 3] = T0[:3, 3] + u * (T1[:3, 3] - T0[:3, 3])
        return T

    def time_at_fraction(self, u: float) -> float:
        """Inverse of the time scaling of a two-pose path (monotonic): t with s(t) = u."""
        _, _, scaling = self._rotations[0]
        lo, hi = scaling.t0, scaling.tf
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if float(scaling.evaluate(mid)[0][0]) < u:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)


def _pose_error(T_target, T) -> np.ndarray:
    return np.concatenate([T_target[:3, 3] - T[:3, 3], rotation_vector(T_target[:3, :3] @ T[:3, :3].T)])


def track_ik(model: RobotModel, T_target, q_guess, tol: float = 1e-11, max_iterations: int = 20):
    """Joint angles reaching ``T_target`` near ``q_guess``: Newton steps with the Jacobian.

    From a nearby guess (the previous sample of a path) this stays on the guess's solution
    branch. Raises KinematicsError if it does not converge (the pose is out of reach there).
    """
    q = np.array(q_guess, dtype=float)
    tool = frame_index(model, Frame.TOOL)
    for _ in range(max_iterations):
        frames = forward_kinematics(model, q)
        err = _pose_error(T_target, frames[tool])
        if float(np.max(np.abs(err))) < tol:
            return q
        J = (jacobian_from_frames(frames, frames[tool, :3, 3]) if model.is_standard_serial
             else coupled_chain.point_jacobian(model, frames, frames[tool, :3, 3]))  # J_s G
        try:
            step = np.linalg.solve(J, err)
        except np.linalg.LinAlgError:
            raise KinematicsError('inverse kinematics: singular Jacobian on the path') from None
        q = q + step
    raise KinematicsError('inverse kinematics: no convergence on the path (pose out of reach)')


class JointSamples:
    """Joint positions, velocities, accelerations of a sampled path, and how they were got."""

    def __init__(self, times, positions, velocities, accelerations, poses, fallback_samples):
        self.times, self.positions = times, positions
        self.velocities, self.accelerations = velocities, accelerations
        self.poses = poses
        self.fallback_samples = fallback_samples     # indices computed by differentiation


def _sample_times(path: CartesianPath, period: float) -> np.ndarray:
    n_steps = int(round(path.duration / period))
    times = path.times[0] + np.arange(n_steps + 1) * period
    times[-1] = min(times[-1], path.times[-1])
    return times


def joint_samples(model: RobotModel, path: CartesianPath, q_start, period: float) -> JointSamples:
    """Sample ``path`` every ``period`` s from its start: IK, (4.17), (6.8), fallback.

    Compiled (:mod:`._sampling`); the numbers are :func:`joint_samples_reference`'s, bit for
    bit. A model without the decoupled wrist (no singularity measures), or not a standard-DH
    serial arm (a coupled chain: seed 000's), takes the reference.
    """
    if not model.is_standard_serial or not model.is_decoupled or model.dof != 6:
        return joint_samples_reference(model, path, q_start, period)     # the kernel: standard DH
    times = _sample_times(path, period)
    limits = model.description.singularity
    knots, position, R0, r, scaling, span = path.kernel_arrays()
    axis = np.array([R0 @ r for R0, r, _ in path._rotations])      # as evaluate() computes it
    status, k, q, qd, qdd, poses, fallback = _sampling.sample_path(
        model.alpha, model.a, model.d, model.tool_transform, limits.arm_det_min,
        limits.wrist_det_min, knots, position, R0, r, axis, scaling, span, times,
        np.array(q_start, dtype=float), float(period))
    if status == _sampling.SINGULAR_JACOBIAN:
        raise KinematicsError('inverse kinematics: singular Jacobian on the path')
    if status == _sampling.NO_CONVERGENCE:
        raise KinematicsError('inverse kinematics: no convergence on the path (pose out of reach)')
    if status == _sampling.SINGULAR_SOLVE:
        raise np.linalg.LinAlgError('Singular matrix')
    fallback = [int(i) for i in np.flatnonzero(fallback)]
    _differentiate_fallback(q, qd, qdd, times, fallback)
    return JointSamples(times, q, qd, qdd, poses, fallback)


def _differentiate_fallback(q, qd, qdd, times, fallback):
    if fallback:       # differentiate the joint positions (§6.3, last paragraph)
        dq = np.gradient(q, times, axis=0)
        ddq = np.gradient(dq, times, axis=0)
        for k in fallback:
            qd[k], qdd[k] = dq[k], ddq[k]


def joint_samples_reference(model: RobotModel, path: CartesianPath, q_start,
                            period: float) -> JointSamples:
    """:func:`joint_samples` in Python, sample by sample: the reference it is tested against."""
    times = _sample_times(path, period)
    n = model.dof
    q = np.empty((len(times), n))
    qd = np.empty_like(q)
    qdd = np.empty_like(q)
    poses = np.empty((len(times), 4, 4))
    fallback = []
    guess = np.array(q_start, dtype=float)
    for k, t in enumerate(times):
        T, twist, twist_dot = path.evaluate(t)
        poses[k] = T
        q[k] = track_ik(model, T, guess)
        try:
            qd[k] = joint_rates_from_twist(model, q[k], twist)                   # (4.17)
            qdd[k] = joint_accelerations_from_twist(model, q[k], qd[k], twist_dot)  # (6.8)
        except SingularityError:
            fallback.append(k)
            qd[k] = qd[k - 1] if k else 0.0
            qdd[k] = 0.0
        guess = q[k] + qd[k] * period + 0.5 * qdd[k] * period ** 2
    _differentiate_fallback(q, qd, qdd, times, fallback)
    return JointSamples(times, q, qd, qdd, poses, fallback)


def bounded_deviation_knots(model: RobotModel, path: CartesianPath, q_start, epsilon: float,
                            max_depth: int = 16):
    """Taylor's bounded deviation on a straight two-pose path (annex IX).

    Returns the knots as a list of (fraction u, joint angles), start and end included; the
    number of intermediate points is ``len(knots) - 2``. The deviation test is the seed's:
    every coordinate of the tool point at the joint-space midpoint within ``epsilon`` (m).
    """
    if len(path.poses) != 2:
        raise ValueError('bounded deviation: needs a straight segment (two poses)')
    if not epsilon > 0:
        raise ValueError(f'bounded deviation: epsilon must be > 0 m, got {epsilon!r}')
    q0 = track_ik(model, path.poses[0], q_start)
    q1 = _follow(model, path, q0, 0.0, 1.0)
    knots = [(0.0, q0)]

    def split(ua, qa, ub, qb, depth):
        um = 0.5 * (ua + ub)
        Pm = path.pose_at_fraction(um)
        q_mid = 0.5 * (qa + qb)
        deviation = np.abs(tool_pose(model, q_mid)[:3, 3] - Pm[:3, 3])
        if np.all(deviation < epsilon) or depth >= max_depth:
            knots.append((ub, qb))
            return
        qm = track_ik(model, Pm, q_mid)
        split(ua, qa, um, qm, depth + 1)
        split(um, qm, ub, qb, depth + 1)

    split(0.0, q0, 1.0, q1, 0)
    return knots


def _follow(model, path, q, ua, ub, steps=64):
    """IK at fraction ub, reached from fraction ua by small steps (same branch)."""
    for u in np.linspace(ua, ub, steps + 1)[1:]:
        q = track_ik(model, path.pose_at_fraction(float(u)), q)
    return q
