"""Differential kinematics (001 chapter 4, eq. 6.8): Jacobian, Jdot*qd, joint rates.

The Jacobian is the geometric one, in the base frame, of a point fixed to the last link
(the tool point by default): rows [v; omega] -- a linear velocity and an angular velocity,
not the derivative of the Euler angles.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import _coupled_kernels, _ik_kernels, _kernels, coupled_chain
from .errors import SingularityError
from .kinematics import Frame, forward_kinematics, frame_index
from .robot import RobotModel, check_joint_vector

__all__ = ['jacobian_from_frames', 'geometric_jacobian', 'jacobian_dot_qd', 'SingularityMeasures',
           'singularity_measures', 'singularity_measures_many', 'check_singularity',
           'joint_rates_from_twist',
           'joint_accelerations_from_twist']


_POINTS = (Frame.TOOL, Frame.FLANGE)     # frames whose origin is fixed to the last link


def _point(model: RobotModel, frames: np.ndarray, point) -> np.ndarray:
    if point not in _POINTS:
        raise ValueError(f'point: expected {" or ".join(repr(str(p)) for p in _POINTS)}, '
                         f'got {point!r}')
    return frames[frame_index(model, point), :3, 3]


def jacobian_from_frames(frames: np.ndarray, point) -> np.ndarray:
    """J, 6 x dof, of ``point`` (3 values, m, base frame; fixed to the last link) from frames.

    The hot-path variant of :func:`geometric_jacobian`: ``frames`` is what forward_kinematics
    returned, and nothing is checked.
    """
    return _kernels.point_jacobian(frames, np.ascontiguousarray(point))


def geometric_jacobian(model: RobotModel, q, point: Frame = Frame.TOOL) -> np.ndarray:
    """J(q), 6 x dof, base frame: [v; w] = J qd (4.7), (4.14)."""
    frames = forward_kinematics(model, q)
    if not model.is_standard_serial:        # with respect to the actuated joints: J_s G
        return coupled_chain.point_jacobian(model, frames, _point(model, frames, point))
    return jacobian_from_frames(frames, _point(model, frames, point))


def jacobian_dot_qd(model: RobotModel, q, qd, point: Frame = Frame.TOOL) -> np.ndarray:
    """Jdot(q, qd) qd (6,): the point's [a; wd] when qdd = 0 and gravity is off."""
    qd = check_joint_vector(model, qd, 'qd')
    frames = forward_kinematics(model, q)
    if not model.is_standard_serial:
        offset = frames[model.dof, :3, :3].T @ (_point(model, frames, point)
                                                 - frames[model.dof, :3, 3])
        return _coupled_kernels.tree_arrays(model).point_bias_acceleration(     # compiled
            np.asarray(q, dtype=float), qd, model.dof - 1, offset)
    return _kernels.point_bias_acceleration(
        frames, np.ascontiguousarray(_point(model, frames, point)), qd)


class SingularityMeasures(NamedTuple):
    """det J11 (m^3) at the wrist centre, eq. (4.22), (4.34), and det J22 = det[z4 z5 z6] (4.23)."""
    arm: float
    wrist: float


def singularity_measures(model: RobotModel, q) -> SingularityMeasures:
    """The seed's decomposition det J = det J11 det J22 (4.21) of a decoupled arm."""
    model.require_decoupled('singularity_measures')
    if not model.is_standard_serial:        # det B, det E of J = [[B, 0], [D, E]] (000: 3.25)
        arm, wrist = coupled_chain.block_measures(model, check_joint_vector(model, q),
                                                  frame_index(model, Frame.WRIST_CENTRE))
        return SingularityMeasures(arm, wrist)
    frames = forward_kinematics(model, q)
    wrist = frame_index(model, Frame.WRIST_CENTRE)
    w = frames[wrist, :3, 3]
    # columns z_i x (w - o_i) for the arm's axes i = 0, 1, 2, and the wrist's axes z_3, z_4,
    # z_5 (frames wrist - 1 .. wrist + 1); det[a b c] = a . (b x c)
    # (written out: np.cross and np.linalg.det cost ~40 us each on 3-vectors)
    cols = [_cross(frames[i, :3, 2], w - frames[i, :3, 3]) for i in range(3)]
    return SingularityMeasures(_triple(*cols), _triple(frames[wrist - 1, :3, 2],
                                                       frames[wrist, :3, 2],
                                                       frames[wrist + 1, :3, 2]))


def singularity_measures_many(model: RobotModel, Q) -> SingularityMeasures:
    """:func:`singularity_measures` of every row of Q (N, dof): arrays arm (N,) and wrist (N,)."""
    model.require_decoupled('singularity_measures')
    Q = np.ascontiguousarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != model.dof or not np.isfinite(Q).all():
        raise ValueError(f'configurations: expected finite rows of {model.dof} joint values, '
                         f'got shape {Q.shape}')
    if not model.is_standard_serial:          # a coupled chain: the generic one, row by row
        rows = [singularity_measures(model, q) for q in Q]
        return SingularityMeasures(np.array([r.arm for r in rows]), np.array([r.wrist for r in rows]))
    arm, wrist = _ik_kernels.measures_of_rows(model.alpha, model.a, model.d, Q,
                                              model.tool_transform)
    return SingularityMeasures(arm, wrist)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _triple(a, b, c) -> float:
    bc = _cross(b, c)
    return float(a[0] * bc[0] + a[1] * bc[1] + a[2] * bc[2])


def check_singularity(model: RobotModel, q) -> SingularityMeasures:
    """Raise SingularityError if q is within the description's margins of a singularity."""
    m = singularity_measures(model, q)
    limits = model.description.singularity
    if abs(m.wrist) < limits.wrist_det_min:
        raise SingularityError(
            f'wrist singularity (eq. 4.33): |det J22| = {abs(m.wrist):.3g} < '
            f'{limits.wrist_det_min:g} (axes 4 and 6 nearly aligned)', 'wrist', m.wrist)
    if abs(m.arm) < limits.arm_det_min:
        raise SingularityError(
            f'shoulder/elbow singularity (eq. 4.34): |det J11| = {abs(m.arm):.3g} m^3 < '
            f'{limits.arm_det_min:g} m^3', 'arm', m.arm)
    return m


def _twist(values, what: str) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.shape != (6,):
        raise ValueError(f'{what}: expected 6 values [vx vy vz wx wy wz], got shape {x.shape}')
    if not np.isfinite(x).all():
        names = ('vx', 'vy', 'vz', 'wx', 'wy', 'wz')
        raise ValueError(f'{what}: {names[int(np.flatnonzero(~np.isfinite(x))[0])]} is not finite')
    return x


def joint_rates_from_twist(model: RobotModel, q, twist, point: Frame = Frame.TOOL) -> np.ndarray:
    """qd = J^-1 [v; w] (4.17). Raises SingularityError near a singularity."""
    twist = _twist(twist, 'twist')
    check_singularity(model, q)
    return np.linalg.solve(geometric_jacobian(model, q, point), twist)


def joint_accelerations_from_twist(model: RobotModel, q, qd, twist_dot,
                                   point: Frame = Frame.TOOL) -> np.ndarray:
    """qdd = J^-1 ([a; wd] - Jdot qd) (6.8). Raises SingularityError near a singularity."""
    twist_dot = _twist(twist_dot, 'twist_dot')
    check_singularity(model, q)
    rhs = twist_dot - jacobian_dot_qd(model, q, qd, point)
    return np.linalg.solve(geometric_jacobian(model, q, point), rhs)
