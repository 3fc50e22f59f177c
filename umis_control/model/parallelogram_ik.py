"""Closed-form inverse kinematics of the parallelogram-shoulder arm (seed 000, 2.21-2.29).

The arm (``kinematics.kind: parallelogram_shoulder``): axes 2 and 3 coaxial at the shoulder
O, a planar parallelogram driving the forearm, a spherical wrist at P. Its modified-DH
serial-equivalent chain 0-1-2-c-4-5-6 (combined table of 000 section 2.2.3, a_{c-1} read as
L2) has the shape

    alpha_{i-1} = (0, pi/2, 0, pi/2, -pi/2, pi/2),  a_{i-1} = (0, 0, L2, 0, 0, 0),
    d_i = (d_1, 0, 0, L4, 0, d_6),

its variables q_s = (theta_1, theta_2, alpha, theta_4, theta_5, theta_6), alpha the passive
elbow angle; theta_3 = theta_2 + alpha is the forearm's absolute angle. Frame 0 is at the
shoulder height d_1 below O (seed: d_1 = 0), z up. Solutions are returned in the actuated
joints q = G^-1 q_s (the description's coupling).

Shoulder (2.21)-(2.23): with rho = |OP|^2, R = (rho - L2^2 - L4^2) / (2 L2 L4) is sin(alpha)
exactly, so the seed's roots lambda = S2 of rho l^2 - 2Z(R L4 + L2) l + L4^2 (R^2 - 1) + Z^2 = 0
are reached without its division by C2 (annex B (3), singular at the example's lambda = 1):
alpha = asin R or pi - asin R, each with theta_1 = atan2(Y, X) or + pi, then in the arm's
plane (r, Z) = Rot(theta_2) (L2 + L4 S_alpha, -L4 C_alpha). 4 shoulder solutions; with the
wrist's two (2.25)-(2.29), up to 8.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .coupled_chain import violated_stops
from .errors import NotDecoupledError, UnreachablePoseError
from .inverse_kinematics import IKSolution
from .jacobian import singularity_measures
from .kinematics import rotation_error, tool_pose
from .robot import RobotModel, check_joint_vector

__all__ = ['ShoulderSolution', 'parallelogram_lengths', 'shoulder_solutions',
           'wrist_solutions', 'inverse_kinematics_parallelogram']

_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi
_TABLE_ALPHAS = (0.0, _HALF_PI, 0.0, _HALF_PI, -_HALF_PI, _HALF_PI)   # alpha_{i-1}
_TABLE_TOL = 1e-12        # rad and m: the table's zeros and right angles
_AXIS_TOL = 1e-12         # relative to the reach: P on axis 1 (theta_1 free)
_REACH_TOL = 1e-12        # |R| up to 1 + this counts as reachable (straight or folded arm)
_WRIST_TOL = 1e-12        # |S5| below this: axes 4 and 6 aligned (theta_4 free)
_DUPLICATE_TOL = 1e-9     # rad
_RESIDUAL_TOL = 1e-8      # m and rad


class ShoulderSolution(NamedTuple):
    """One shoulder solution (rad): theta_3 = theta_2 + alpha is the forearm's absolute angle."""
    theta_1: float
    theta_2: float
    theta_3: float
    alpha: float
    theta_1_free: bool          # P on axis 1 (singularity 2, 3.28): theta_1 taken from the hint


def parallelogram_lengths(model: RobotModel) -> tuple:
    """(d_1, L2, L4, d_6) of the table, or NotDecoupledError if it has another shape."""
    alpha, a, d = model.alpha, model.a, model.d
    ok = (model.dof == 6 and np.allclose(alpha, _TABLE_ALPHAS, rtol=0.0, atol=_TABLE_TOL)
          and np.allclose(a[[0, 1, 3, 4, 5]], 0.0, rtol=0.0, atol=_TABLE_TOL)
          and np.allclose(d[[1, 2, 4]], 0.0, rtol=0.0, atol=_TABLE_TOL)
          and a[2] > 0.0 and d[3] > 0.0)
    if not ok:
        raise NotDecoupledError(
            f'{model.description.source}: kind parallelogram_shoulder needs the modified-DH '
            'table alpha = (0, pi/2, 0, pi/2, -pi/2, pi/2), a = (0, 0, L2, 0, 0, 0), '
            'd = (d1, 0, 0, L4, 0, d6) (seed 000, section 2.2.3)')
    return float(d[0]), float(a[2]), float(d[3]), float(d[5])


def shoulder_solutions(model: RobotModel, wrist_centre, theta_1_hint: float = 0.0) -> list:
    """The shoulder solutions placing the wrist centre P (m, base frame), eq. (2.21)-(2.23).

    Raises UnreachablePoseError if |R| > 1 (2.3.4).
    """
    d1, L2, L4, _ = parallelogram_lengths(model)
    X, Y, Z = float(wrist_centre[0]), float(wrist_centre[1]), float(wrist_centre[2]) - d1
    rho = X * X + Y * Y + Z * Z
    R = (rho - L2 * L2 - L4 * L4) / (2.0 * L2 * L4)                     # (2.21)
    if abs(R) > 1.0 + _REACH_TOL:
        raise UnreachablePoseError(
            f'wrist centre ({X:.4f}, {Y:.4f}, {Z + d1:.4f}) m is out of reach: |OP| = '
            f'{math.sqrt(rho):.4f} m, outside [{abs(L2 - L4):.4f}, {L2 + L4:.4f}] (R = {R:.6g})')
    elbow = math.asin(min(1.0, max(-1.0, R)))
    alphas = [elbow] if abs(elbow) == _HALF_PI else [elbow, math.pi - elbow]
    radial = math.hypot(X, Y)
    free = radial <= _AXIS_TOL * (L2 + L4)
    if free:                                  # (3.28): P on z0, any theta_1
        branches = [(theta_1_hint, 0.0)]
    else:
        base = math.atan2(Y, X)
        branches = [(base, radial), (base + math.pi, -radial)]
    out = []
    for alpha in alphas:
        A, B = L2 + L4 * math.sin(alpha), L4 * math.cos(alpha)
        for theta_1, r in branches:
            theta_2 = math.atan2(Z, r) - math.atan2(-B, A)
            out.append(ShoulderSolution(theta_1, theta_2, theta_2 + alpha, alpha, free))
    return out


def _rotation_base_to_forearm(theta_1: float, theta_3: float) -> np.ndarray:
    """0Rc, eq. (2.10): the forearm frame Rc's rotation, theta_3 the forearm's angle."""
    c1, s1, c3, s3 = math.cos(theta_1), math.sin(theta_1), math.cos(theta_3), math.sin(theta_3)
    return np.array([[c1 * c3, -c1 * s3, s1], [s1 * c3, -s1 * s3, -c1], [s3, c3, 0.0]])


def wrist_solutions(R_c6: np.ndarray, theta_4_hint: float = 0.0) -> list:
    """(theta_4, theta_5, theta_6) with cR6 (2.12) = R_c6, eq. (2.25)-(2.29); 2, or 1 if S5 = 0."""
    c5 = min(1.0, max(-1.0, -R_c6[1, 2]))                               # (2.25)
    s5 = math.sqrt(max(0.0, 1.0 - c5 * c5))
    if s5 < _WRIST_TOL:          # axes 4 and 6 aligned: only theta_4 +- theta_6 is defined
        t4 = theta_4_hint
        if c5 > 0.0:                                                    # (2.28): theta_4 + theta_6
            return [(t4, 0.0, math.atan2(R_c6[2, 0], R_c6[0, 0]) - t4)]
        return [(t4, math.pi, math.atan2(R_c6[2, 0], -R_c6[0, 0]) + t4)]  # (2.29): theta_6 - theta_4
    out = []
    for sign in (1.0, -1.0):
        t4 = math.atan2(sign * R_c6[2, 2], sign * R_c6[0, 2])           # (2.26)
        t6 = math.atan2(-sign * R_c6[1, 1], sign * R_c6[1, 0])          # (2.27)
        out.append((t4, math.atan2(sign * s5, c5), t6))
    return out


def _wrap_into_limits(model: RobotModel, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Each actuated angle shifted by whole turns into its limits if it can be, else to the
    shift nearest the reference."""
    out = np.empty_like(q)
    for i, value in enumerate(q):
        turns = [math.remainder(value, _TWO_PI) + k * _TWO_PI for k in range(-2, 3)]
        lo, hi = model.lower_limits[i], model.upper_limits[i]
        inside = [t for t in turns if lo - 1e-12 <= t <= hi + 1e-12]
        out[i] = min(inside or turns, key=lambda t: abs(t - reference[i]))
    return out


def _same_angles(q_a: np.ndarray, q_b: np.ndarray) -> bool:
    """Equal to _DUPLICATE_TOL, turns apart."""
    gap = np.remainder(q_a - q_b + math.pi, _TWO_PI) - math.pi
    return float(np.abs(gap).max()) < _DUPLICATE_TOL


def _checked_solution(model: RobotModel, q: np.ndarray, T_tool: np.ndarray):
    """q as an IKSolution: FK residuals, the stops it violates, det B and det E; None if
    its pose is off by more than _RESIDUAL_TOL (a root lost to rounding)."""
    reached = tool_pose(model, q)
    position_error = float(np.linalg.norm(reached[:3, 3] - T_tool[:3, 3]))
    orientation_error = rotation_error(reached[:3, :3], T_tool[:3, :3])
    if max(position_error, orientation_error) > _RESIDUAL_TOL:
        return None
    q.setflags(write=False)
    violated = violated_stops(model, q)
    arm, wrist = singularity_measures(model, q)
    margins = model.description.singularity
    return IKSolution(q=q, within_limits=not violated, violated_joints=violated,
                      arm_measure=arm, wrist_measure=wrist,
                      arm_singular=abs(arm) < margins.arm_det_min,
                      wrist_singular=abs(wrist) < margins.wrist_det_min,
                      position_error=position_error, orientation_error=orientation_error)


def inverse_kinematics_parallelogram(model: RobotModel, T_tool, reference=None) -> list:
    """Every solution (up to 4 shoulder x 2 wrist) reaching ``T_tool`` (4x4, base frame).

    As :func:`~umis_control.model.inverse_kinematics.inverse_kinematics`: each checked by
    forward kinematics, marked inside/outside the stops (``violated_joints`` names the
    actuated joints and the passive coordinates, e.g. ``alpha``, out of range) and singular
    or not (det B, det E = -S5); sorted inside first, then nearest ``reference``. q are the
    actuated joints.
    """
    _, _, _, d6 = parallelogram_lengths(model)
    T_tool = np.asarray(T_tool, dtype=float)
    rotation_ok = (T_tool.shape == (4, 4) and np.isfinite(T_tool).all()
                   and np.abs(T_tool[:3, :3].T @ T_tool[:3, :3] - np.eye(3)).max() <= 1e-9
                   and np.linalg.det(T_tool[:3, :3]) > 0.0)
    if not rotation_ok:
        raise ValueError('pose: expected a finite 4x4 transform whose rotation part is a rotation')
    if reference is None:
        reference = 0.5 * (model.lower_limits + model.upper_limits)
    reference = check_joint_vector(model, reference, 'reference')
    T_flange = T_tool @ np.linalg.inv(model.tool_transform)
    R06 = T_flange[:3, :3]
    wrist_centre = T_flange[:3, 3] - d6 * R06[:, 2]
    hint = model.coupling @ reference            # the free angles at singularities, as q_s
    candidates = []
    for s in shoulder_solutions(model, wrist_centre, hint[0]):
        R_c6 = _rotation_base_to_forearm(s.theta_1, s.theta_3).T @ R06   # (2.24)
        for t4, t5, t6 in wrist_solutions(R_c6, hint[3]):
            q_s = np.array([s.theta_1, s.theta_2, s.alpha, t4, t5, t6])
            candidates.append(np.linalg.solve(model.coupling, q_s))
    solutions = []
    for q in candidates:
        q = _wrap_into_limits(model, q, reference)
        if not any(_same_angles(q, known.q) for known in solutions):
            solution = _checked_solution(model, q, T_tool)
            if solution is not None:
                solutions.append(solution)
    if not solutions:
        raise UnreachablePoseError('no inverse-kinematics solution reproduces the pose '
                                   '(at the boundary of the work space)')
    solutions.sort(key=lambda s: (not s.within_limits, float(np.linalg.norm(s.q - reference))))
    return solutions
