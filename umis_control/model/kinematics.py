"""Forward kinematics and the seed's Euler X-Y-Z angles (001 section 3.2).

Poses are 4x4 homogeneous transforms in the base frame (frame 0, z up), metres.
"""
from __future__ import annotations

import math
from enum import StrEnum
from typing import NamedTuple

import numpy as np

from . import _kernels, coupled_chain
from .robot import RobotModel, check_joint_vector

__all__ = ['Frame', 'frame_index', 'frame_pose', 'forward_kinematics', 'flange_pose', 'tool_pose',
           'tool_poses',
           'wrist_center',
           'euler_xyz_from_rotation', 'rotation_from_euler_xyz', 'ToolPose', 'pose_to_xyz_euler',
           'pose_from_xyz_euler', 'rotation_error']


class ToolPose(NamedTuple):
    """Position (m) and the seed's Euler angles X-Y-Z (rad), Q = Rx(phi) Ry(theta) Rz(psi)."""
    x: float
    y: float
    z: float
    phi: float
    theta: float
    psi: float


class Frame(StrEnum):
    """The named frames of :func:`forward_kinematics`'s stack; :func:`frame_index` places them.

    Their indices follow from the description (the number of joints), never from constants.
    """
    BASE = 'base'                   # frame 0, the identity
    WRIST_CENTRE = 'wrist_centre'   # DH frame dof - 2: its origin is W, where axes 4, 5, 6 meet (3.21)
    FLANGE = 'flange'               # DH frame dof, attached to the last link
    TOOL = 'tool'                   # the flange times the description's tool transform


def frame_index(model: RobotModel, frame) -> int:
    """Index of ``frame`` (a :class:`Frame` or its name) in the stack of forward_kinematics.

    The wrist centre exists only on a decoupled arm (spherical wrist, section 3.3).
    """
    frame = _frame(frame)
    if frame is Frame.BASE:
        return 0
    if frame is Frame.FLANGE:
        return model.dof
    if frame is Frame.TOOL:
        return model.dof + 1
    model.require_decoupled('the wrist centre frame')
    return model.dof - 2


def _frame(frame) -> Frame:
    try:
        return Frame(frame)
    except ValueError:
        raise ValueError(f'frame: expected one of {", ".join(Frame)}, got {frame!r}') from None


def forward_kinematics(model: RobotModel, q) -> np.ndarray:
    """Transforms of every frame in the base frame, shape (dof + 2, 4, 4).

    Index 0 is the base (identity), i is DH frame i (link i; index dof is the flange), and
    the last is the tool point. Eq. (3.11), (3.19)-(3.20). :func:`frame_index` names them.
    q are the actuated joints; with a coupling (q_s = G q, ``kinematics.coupling``) the DH
    frames are those of the serial-equivalent chain (:mod:`coupled_chain`).
    """
    q = check_joint_vector(model, q)
    if not model.is_standard_serial:        # coupled chain, modified DH, loop bodies
        return coupled_chain.chain_frames(model, q)
    return _kernels.link_frames(model.alpha, model.a, model.d, q,
                                model.tool_transform)


def frame_pose(model: RobotModel, q, frame) -> np.ndarray:
    """Pose (4x4, base frame) of a named :class:`Frame` at joint angles q."""
    return forward_kinematics(model, q)[frame_index(model, frame)]


def tool_poses(model: RobotModel, Q) -> np.ndarray:
    """Tool poses (N, 4, 4) of N configurations Q (N, dof): tool_pose of each row, bit for bit."""
    Q = np.ascontiguousarray(Q, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != model.dof or not np.isfinite(Q).all():
        raise ValueError(f'configurations: expected finite rows of {model.dof} joint values, '
                         f'got shape {Q.shape}')
    if not model.is_standard_serial:          # a coupled chain: the generic one, row by row
        return np.array([tool_pose(model, q) for q in Q])
    return _kernels.tool_poses(model.alpha, model.a, model.d, Q, model.tool_transform)


def flange_pose(model: RobotModel, q) -> np.ndarray:
    return frame_pose(model, q, Frame.FLANGE)


def tool_pose(model: RobotModel, q) -> np.ndarray:
    return frame_pose(model, q, Frame.TOOL)


def wrist_center(model: RobotModel, q) -> np.ndarray:
    """Wrist centre W: origin of frame 4 (axes 4, 5, 6 meet there), eq. (3.21)."""
    model.require_decoupled('wrist_center')
    return frame_pose(model, q, Frame.WRIST_CENTRE)[:3, 3].copy()


def rotation_from_euler_xyz(phi: float, theta: float, psi: float) -> np.ndarray:
    """Q = Rx(phi) Ry(theta) Rz(psi), eq. (3.13)-(3.15)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        [ct * cp, -ct * sp, st],
        [sf * st * cp + cf * sp, -sf * st * sp + cf * cp, -sf * ct],
        [-cf * st * cp + sf * sp, cf * st * sp + sf * cp, cf * ct]])


def euler_xyz_from_rotation(Q) -> tuple:
    """(phi, theta, psi) of Q = Rx(phi) Ry(theta) Rz(psi), eq. (3.16)-(3.18).

    theta is in [-pi/2, pi/2]. At theta = +-pi/2 (gimbal lock) phi and psi are not separable;
    psi is set to 0 and phi carries the whole rotation about x.
    """
    Q = np.asarray(Q, dtype=float)
    q13 = min(1.0, max(-1.0, Q[0, 2]))
    ct = math.sqrt(max(0.0, 1.0 - q13 * q13))
    theta = math.atan2(q13, ct)                              # (3.17)
    if ct > 1e-12:
        phi = math.atan2(-Q[1, 2] / ct, Q[2, 2] / ct)        # (3.16)
        psi = math.atan2(-Q[0, 1] / ct, Q[0, 0] / ct)        # (3.18)
    else:  # Q = Rx(phi) Ry(+-pi/2) with psi = 0: q21 = sin(phi), q22 = cos(phi)
        phi = math.atan2(Q[1, 0], Q[1, 1])
        psi = 0.0
    return phi, theta, psi


def pose_to_xyz_euler(T) -> ToolPose:
    T = np.asarray(T, dtype=float)
    phi, theta, psi = euler_xyz_from_rotation(T[:3, :3])
    return ToolPose(float(T[0, 3]), float(T[1, 3]), float(T[2, 3]), phi, theta, psi)


def pose_from_xyz_euler(x, y, z, phi, theta, psi) -> np.ndarray:
    values = np.array([x, y, z, phi, theta, psi], dtype=float)
    if not np.isfinite(values).all():
        names = ('x', 'y', 'z', 'phi', 'theta', 'psi')
        bad = names[int(np.flatnonzero(~np.isfinite(values))[0])]
        raise ValueError(f'pose: {bad} is not finite')
    T = np.eye(4)
    T[:3, :3] = rotation_from_euler_xyz(phi, theta, psi)
    T[:3, 3] = (x, y, z)
    return T


def rotation_error(R_a, R_b) -> float:
    """Angle (rad) of the rotation taking R_b to R_a."""
    R = np.asarray(R_a).T @ np.asarray(R_b)
    c = (np.trace(R) - 1.0) / 2.0
    # acos loses precision near 0; use the skew part there
    s = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(math.atan2(s, c))
