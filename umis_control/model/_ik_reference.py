"""The pure-Python IK, kept as the reference the compiled one is tested against.

Closed-form inverse kinematics of a decoupled 6R arm (001 section 3.3, eq. 3.21-3.89).

Position of the wrist centre W gives theta_1..3 (two roots of theta_3, two of theta_1 each,
theta_2 by atan2); the wrist orientation gives theta_4 (two roots), theta_5 and theta_6.
Each trigonometric equation a cos(x) + b sin(x) + c = 0 is solved as
x = atan2(b, a) +- acos(-c / hypot(a, b)), which is the seed's half-angle form (3.49)-(3.52),
(3.66)-(3.67) without its division by (E - C), (W + Y).
"""
from __future__ import annotations

import math

import numpy as np

from .errors import UnreachablePoseError
from .inverse_kinematics import IKSolution
from .jacobian import singularity_measures
from .kinematics import rotation_error, tool_pose
from .robot import RobotModel, check_joint_vector

__all__ = ['inverse_kinematics_reference']

_TWO_PI = 2.0 * math.pi
_DEGENERATE = 1e-10       # relative: below this a trigonometric equation has lost its angle
_ROOT_EPS = 1e-12          # relative: discriminant slack before a root is declared complex
_DUPLICATE_TOL = 1e-9      # rad: two solutions closer than this are the same
_RESIDUAL_TOL = 1e-8       # m and rad: FK check of every solution


def _rot_z(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_x(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _solve_trig(a: float, b: float, c: float, scale: float) -> list:
    """Real roots x of a cos(x) + b sin(x) + c = 0; [] if none, None if any x solves it.

    ``scale`` is the size of the coefficients for a well-posed equation (1 for unit vectors,
    the arm's reach or its square for lengths): below 1e-10 of it, a and b count as zero.
    """
    r = math.hypot(a, b)
    if r <= _DEGENERATE * scale:
        return None if abs(c) <= _DEGENERATE * scale else []
    ratio = -c / r
    if abs(ratio) > 1.0 + _ROOT_EPS * 1e3:
        return []
    ratio = min(1.0, max(-1.0, ratio))
    base, half = math.atan2(b, a), math.acos(ratio)
    return [base + half, base - half] if half > 1e-15 else [base]


def _wrist_center_position(model: RobotModel, T_flange: np.ndarray) -> np.ndarray:
    """p_W = p - Q (a_6, d_6 sin(alpha_6), d_6 cos(alpha_6)), eq. (3.24)-(3.27)."""
    a6, d6, al6 = model.a[5], model.d[5], model.alpha[5]
    return T_flange[:3, 3] - T_flange[:3, :3] @ np.array([a6, d6 * math.sin(al6),
                                                          d6 * math.cos(al6)])


def _position_solutions(model: RobotModel, pw: np.ndarray, theta1_hint: float,
                        theta3_hint: float) -> list:
    """(theta_1, theta_2, theta_3) reaching W, eq. (3.28)-(3.55). Raises if out of reach."""
    al, a, d = model.alpha, model.a, model.d
    x, y, z = pw
    rho2 = x * x + y * y + (z - d[0]) ** 2
    # W in frame 2 coordinates: s(theta_3) = b + Rx(alpha_2) Rz(theta_3) w
    w = np.array([a[2], -math.sin(al[2]) * d[3], math.cos(al[2]) * d[3]])
    b = np.array([a[1], -math.sin(al[1]) * d[2], math.cos(al[1]) * d[2]])
    ca2, sa2 = math.cos(al[1]), math.sin(al[1])
    # |p_W - d_1 z|^2 = d_2^2 + |s|^2 + 2 d_2 s_z  ->  C cos(t3) + D sin(t3) + E = 0 (3.35)
    C = 2.0 * a[1] * w[0] + 2.0 * d[1] * sa2 * w[1]
    D = -2.0 * a[1] * w[1] + 2.0 * d[1] * sa2 * w[0]
    E = (d[1] ** 2 + b @ b + w @ w + 2.0 * d[2] * w[2] + 2.0 * d[1] * ca2 * (d[2] + w[2])
         - rho2)
    reach = float(np.sum(np.abs(a)) + np.sum(np.abs(d)))
    theta3_roots = _solve_trig(C, D, E, reach * reach)
    if theta3_roots is None:     # axes 3 and 4 coaxial: theta_3 free (singular)
        theta3_roots = [theta3_hint]
    if not theta3_roots:
        raise UnreachablePoseError(
            f'wrist centre ({x:.4f}, {y:.4f}, {z:.4f}) m is out of reach: its distance '
            f'{math.sqrt(rho2):.4f} m from the shoulder has no elbow solution (eq. 3.50)')
    ca1, sa1 = math.cos(al[0]), math.sin(al[0])
    out = []
    for t3 in theta3_roots:
        s = b + _rot_x(al[1]) @ _rot_z(t3) @ w
        # z row of Q1^T (p_W - d_1 z) = d_2 + s_z (3.31): F cos(t1) + G sin(t1) + K = 0 (3.41)
        F, G = -sa1 * y, sa1 * x
        K = ca1 * (z - d[0]) - d[1] - s[2]
        theta1_roots = _solve_trig(F, G, K, reach)
        if theta1_roots is None:     # W on the axis of joint 1: any theta_1 (singular)
            theta1_roots = [theta1_hint]
        for t1 in theta1_roots:
            t = _rot_x(al[0]).T @ _rot_z(t1).T @ (pw - np.array([0.0, 0.0, d[0]]))
            t[2] -= d[1]
            # Rz(theta_2) s = t in x, y  (3.53)-(3.55)
            t2 = math.atan2(t[1], t[0]) - math.atan2(s[1], s[0])
            out.append((t1, t2, t3))
    if not out:
        raise UnreachablePoseError(
            f'wrist centre ({x:.4f}, {y:.4f}, {z:.4f}) m is out of reach: no shoulder '
            f'angle theta_1 solves eq. (3.52)')
    return out


def _wrist_solutions(model: RobotModel, R36p: np.ndarray, theta4_hint: float) -> list:
    """(theta_4, theta_5, theta_6, degenerate) with Rz4 Rx4 Rz5 Rx5 Rz6 = R36p, eq. (3.56)-(3.88)."""
    al = model.alpha
    sa4, ca4 = math.sin(al[3]), math.cos(al[3])
    sa5, ca5 = math.sin(al[4]), math.cos(al[4])
    r = R36p[:, 2]
    # e_5 . e_6 = cos(alpha_5) (3.57)-(3.65): W cos(t4) + X sin(t4) + Y = 0
    roots = _solve_trig(-sa4 * r[1], sa4 * r[0], ca4 * r[2] - ca5, 1.0)
    degenerate = roots is None
    if degenerate:               # axes 4 and 6 aligned: theta_4 free (wrist singularity 4.33)
        roots = [theta4_hint]
    out = []
    for t4 in roots:
        M = _rot_x(-al[3]) @ _rot_z(-t4) @ R36p          # = Rz5 Rx5 Rz6 (3.68)
        t5 = math.atan2(M[0, 2] / sa5, -M[1, 2] / sa5)    # (3.86)-(3.88)
        N = _rot_x(-al[4]) @ _rot_z(-t5) @ M             # = Rz6 (3.76)-(3.78)
        t6 = math.atan2(N[1, 0], N[0, 0])
        out.append((t4, t5, t6, degenerate))
    return out


def _wrap_into_limits(model: RobotModel, q_dh: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Each angle shifted by 2 k pi into its limits if it can be, else to the value nearest
    the reference."""
    q = q_dh
    out = np.empty_like(q)
    for i, value in enumerate(q):
        base = math.remainder(value, _TWO_PI)
        candidates = [base + k * _TWO_PI for k in (-2, -1, 0, 1, 2)]
        lo, hi = model.lower_limits[i], model.upper_limits[i]
        inside = [min(max(c, lo), hi) for c in candidates if lo - 1e-12 <= c <= hi + 1e-12]
        pool = inside or candidates
        out[i] = min(pool, key=lambda c: abs(c - reference[i]))
    return out


def inverse_kinematics_reference(model: RobotModel, T_tool, reference=None) -> list:
    """Every real solution reaching the tool pose ``T_tool`` (4x4, base frame), up to 8.

    The reference of :func:`~.inverse_kinematics.inverse_kinematics`. Each is checked by
    forward kinematics, marked inside/outside the joint limits and singular or not. Sorted:
    inside the limits first, then nearest to ``reference`` (default: the middle of the
    limits). Raises UnreachablePoseError if no real solution exists.
    Solutions at a singularity are reported (``wrist_singular``, ``arm_singular``), with the
    free angle set from ``reference``.
    """
    model.require_decoupled('inverse_kinematics')
    T_tool = np.asarray(T_tool, dtype=float)
    if T_tool.shape != (4, 4) or not np.isfinite(T_tool).all():
        raise ValueError('pose: expected a finite 4x4 homogeneous transform')
    R = T_tool[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise ValueError('pose: rotation part is not a rotation matrix')
    if reference is None:
        reference = 0.5 * (model.lower_limits + model.upper_limits)
    reference = check_joint_vector(model, reference, 'reference')

    T_flange = T_tool @ np.linalg.inv(model.tool_transform)
    pw = _wrist_center_position(model, T_flange)
    candidates = []
    for t1, t2, t3 in _position_solutions(model, pw, reference[0], reference[2]):
        R03 = np.eye(3)
        for i, t in enumerate((t1, t2, t3)):
            R03 = R03 @ _rot_z(t) @ _rot_x(model.alpha[i])
        R36p = R03.T @ T_flange[:3, :3] @ _rot_x(model.alpha[5]).T     # (3.56)
        for t4, t5, t6, _ in _wrist_solutions(model, R36p, reference[3]):
            candidates.append(np.array([t1, t2, t3, t4, t5, t6]))

    limits = model.description.singularity
    solutions = []
    for q_dh in candidates:
        q = _wrap_into_limits(model, q_dh, reference)
        if any(np.max(np.abs(np.remainder(q - s.q + math.pi, _TWO_PI) - math.pi))
               < _DUPLICATE_TOL for s in solutions):
            continue
        T = tool_pose(model, q)
        pos_err = float(np.linalg.norm(T[:3, 3] - T_tool[:3, 3]))
        rot_err = rotation_error(T[:3, :3], R)
        if pos_err > _RESIDUAL_TOL or rot_err > _RESIDUAL_TOL:
            continue        # a root lost to rounding at the edge of the work space
        inside = model.within_limits(q)
        measures = singularity_measures(model, q)
        solutions.append(IKSolution(
            q=q, within_limits=bool(inside.all()),
            violated_joints=tuple(n for n, ok in zip(model.joint_names, inside) if not ok),
            arm_measure=measures.arm, wrist_measure=measures.wrist,
            arm_singular=abs(measures.arm) < limits.arm_det_min,
            wrist_singular=abs(measures.wrist) < limits.wrist_det_min,
            position_error=pos_err, orientation_error=rot_err))
    if not solutions:
        raise UnreachablePoseError('no inverse-kinematics solution reproduces the pose '
                                   '(at the boundary of the work space)')
    solutions.sort(key=lambda s: (not s.within_limits,
                                  float(np.linalg.norm(s.q - reference))))
    for s in solutions:
        s.q.setflags(write=False)
    return solutions

