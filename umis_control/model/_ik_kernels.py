"""Compiled closed-form IK of a decoupled 6R arm: all 8 solutions and their marks (numba).

The same algorithm as :mod:`._ik_reference` (001 section 3.3, eq. 3.21-3.89), the same
floating-point operations in the same order: numpy's matrix products through
:mod:`._blas_order`, Python's ``math.hypot`` and ``math.remainder`` as CPython computes
them, forward kinematics and the singularity measures by the model's kernels. The results
equal the reference's bit for bit (``tests/test_ik_kernel.py``).

numba keys its disk cache on a kernel's own file only: after editing a kernel this module
calls (``_kernels``, ``_blas_order``), touch this file or clear its ``__pycache__``, or the cached
code keeps the old callee (the bit-for-bit tests would show it).
"""
import math

import numpy as np
from numba import njit

from ._blas_order import (dot3, fma, hypot, matmul_into, matvec3, norm3, norm_difference,
                          np_remainder, py_remainder)
from ._kernels import link_frames, link_frames_into

_OPTS = dict(cache=True, nogil=True, fastmath=False, error_model='numpy')

_TWO_PI = 2.0 * math.pi
_DEGENERATE = 1e-10       # relative: below this a trigonometric equation has lost its angle
_ROOT_SLACK = 1.0 + 1e-12 * 1e3     # |ratio| beyond this: the root is complex
_DUPLICATE_TOL = 1e-9      # rad: two solutions closer than this are the same
_RESIDUAL_TOL = 1e-8       # m and rad: FK check of every solution

# status of ik_solutions
OK, NO_ELBOW, NO_SHOULDER, NO_SOLUTION = 0, 1, 2, 3


@njit(**_OPTS)
def _solve_trig(a, b, c, scale, roots):
    """Roots x of a cos(x) + b sin(x) + c = 0 into ``roots``: their count, -1 if any x solves it."""
    r = hypot(a, b)
    if r <= _DEGENERATE * scale:
        return -1 if abs(c) <= _DEGENERATE * scale else 0
    ratio = -c / r
    if abs(ratio) > _ROOT_SLACK:
        return 0
    ratio = min(1.0, max(-1.0, ratio))
    base, half = math.atan2(b, a), math.acos(ratio)
    if half > 1e-15:
        roots[0], roots[1] = base + half, base - half
        return 2
    roots[0] = base
    return 1


@njit(**_OPTS)
def _rot_z(t, out):
    c, s = math.cos(t), math.sin(t)
    out[0, 0], out[0, 1], out[0, 2] = c, -s, 0.0
    out[1, 0], out[1, 1], out[1, 2] = s, c, 0.0
    out[2, 0], out[2, 1], out[2, 2] = 0.0, 0.0, 1.0


@njit(**_OPTS)
def _rot_x(t, out):
    c, s = math.cos(t), math.sin(t)
    out[0, 0], out[0, 1], out[0, 2] = 1.0, 0.0, 0.0
    out[1, 0], out[1, 1], out[1, 2] = 0.0, c, -s
    out[2, 0], out[2, 1], out[2, 2] = 0.0, s, c


@njit(**_OPTS)
def _rot_product(first, t_first, second, t_second, out):
    """R(first axis, t_first) @ R(second axis, t_second); axis 0 is x, 2 is z."""
    A, B = np.empty((3, 3)), np.empty((3, 3))
    if first == 0:
        _rot_x(t_first, A)
    else:
        _rot_z(t_first, A)
    if second == 0:
        _rot_x(t_second, B)
    else:
        _rot_z(t_second, B)
    matmul_into(A, B, out)


@njit(**_OPTS)
def _wrap_into_limits(q, lower, upper, reference, out):
    """Each angle shifted by 2 k pi into its limits if it can be, else nearest the reference."""
    for i in range(q.shape[0]):
        base = py_remainder(q[i], _TWO_PI)
        lo, hi = lower[i], upper[i]
        best, best_gap, found_inside = 0.0, np.inf, False
        for pass_inside in (True, False):       # the limits' candidates first, else all
            if not pass_inside and found_inside:
                break
            for k in range(-2, 3):
                c = base + k * _TWO_PI
                if pass_inside:
                    if not (lo - 1e-12 <= c <= hi + 1e-12):
                        continue
                    c = min(max(c, lo), hi)
                    found_inside = True
                gap = abs(c - reference[i])
                if gap < best_gap:
                    best, best_gap = c, gap
        out[i] = best


@njit(**_OPTS)
def _triple_cross(ax, ay, az, bx, by, bz, cx, cy, cz):
    """a . (b x c), as jacobian._triple writes it."""
    ux, uy, uz = by * cz - bz * cy, bz * cx - bx * cz, bx * cy - by * cx
    return ax * ux + ay * uy + az * uz


@njit(**_OPTS)
def measures_from_frames(F):
    """det J11 and det J22 from the frames, as jacobian.singularity_measures (4.21)-(4.34)."""
    wx, wy, wz = F[4, 0, 3], F[4, 1, 3], F[4, 2, 3]
    cols = np.empty((3, 3))
    for i in range(3):
        zx, zy, zz = F[i, 0, 2], F[i, 1, 2], F[i, 2, 2]
        rx, ry, rz = wx - F[i, 0, 3], wy - F[i, 1, 3], wz - F[i, 2, 3]
        cols[i, 0] = zy * rz - zz * ry
        cols[i, 1] = zz * rx - zx * rz
        cols[i, 2] = zx * ry - zy * rx
    arm = _triple_cross(cols[0, 0], cols[0, 1], cols[0, 2], cols[1, 0], cols[1, 1], cols[1, 2],
                        cols[2, 0], cols[2, 1], cols[2, 2])
    wrist = _triple_cross(F[3, 0, 2], F[3, 1, 2], F[3, 2, 2], F[4, 0, 2], F[4, 1, 2],
                          F[4, 2, 2], F[5, 0, 2], F[5, 1, 2], F[5, 2, 2])
    return arm, wrist


@njit(**_OPTS)
def measures_of_rows(alpha, a, d, Q, tool):
    """det J11 and det J22 (two arrays (N,)) of every row of Q (N, 6)."""
    arm, wrist = np.empty(Q.shape[0]), np.empty(Q.shape[0])
    frames = np.zeros((Q.shape[1] + 2, 4, 4))
    for k in range(Q.shape[0]):
        link_frames_into(alpha, a, d, Q[k], tool, frames)
        arm[k], wrist[k] = measures_from_frames(frames)
    return arm, wrist


@njit(**_OPTS)
def _rotation_error(T, R):
    """kinematics.rotation_error(T[:3, :3], R): angle of T^T R."""
    E = np.empty((3, 3))
    Ta = np.ascontiguousarray(T[:3, :3].T)
    matmul_into(Ta, R, E)
    c = (((E[0, 0] + E[1, 1]) + E[2, 2]) - 1.0) / 2.0
    s = 0.5 * norm3(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    return math.atan2(s, c)


@njit(**_OPTS)
def ik_solutions(alpha, a, d, tool, tool_inv, lower, upper, reach, arm_det_min,
                 wrist_det_min, T_tool, reference):
    """Every solution of the tool pose T_tool (4x4), sorted as the reference sorts them.

    Returns (status, count, q (8, 6), inside (8, 6) per joint, marks (8, 4): det J11,
    det J22, position error (m), orientation error (rad); where (4,): W (m) and |W - d_1 z|^2).
    """
    Q = np.empty((8, 6))
    inside = np.zeros((8, 6), dtype=np.bool_)
    marks = np.empty((8, 4))
    where = np.empty(4)
    Tf = np.empty((4, 4))
    matmul_into(T_tool, tool_inv, Tf)                                    # flange pose
    Rf = np.ascontiguousarray(Tf[:3, :3])
    # p_W = p - Q (a_6, d_6 sin(alpha_6), d_6 cos(alpha_6)), eq. (3.24)-(3.27)
    v0, v1, v2 = matvec3(Rf, a[5], d[5] * math.sin(alpha[5]), d[5] * math.cos(alpha[5]))
    x, y, z = Tf[0, 3] - v0, Tf[1, 3] - v1, Tf[2, 3] - v2
    rho2 = x * x + y * y + (z - d[0]) * (z - d[0])
    where[0], where[1], where[2], where[3] = x, y, z, rho2
    # W in frame 2 coordinates: s(theta_3) = b + Rx(alpha_2) Rz(theta_3) w
    w0, w1, w2 = a[2], -math.sin(alpha[2]) * d[3], math.cos(alpha[2]) * d[3]
    b0, b1, b2 = a[1], -math.sin(alpha[1]) * d[2], math.cos(alpha[1]) * d[2]
    ca2, sa2 = math.cos(alpha[1]), math.sin(alpha[1])
    # C cos(t3) + D sin(t3) + E = 0 (3.35)
    C = 2.0 * a[1] * w0 + 2.0 * d[1] * sa2 * w1
    D = -2.0 * a[1] * w1 + 2.0 * d[1] * sa2 * w0
    E = (d[1] * d[1] + dot3(b0, b1, b2, b0, b1, b2) + dot3(w0, w1, w2, w0, w1, w2)
         + 2.0 * d[2] * w2 + 2.0 * d[1] * ca2 * (d[2] + w2) - rho2)
    t3_roots = np.empty(2)
    n3 = _solve_trig(C, D, E, reach * reach, t3_roots)
    if n3 < 0:                  # axes 3 and 4 coaxial: theta_3 free (singular)
        t3_roots[0], n3 = reference[2], 1
    if n3 == 0:
        return NO_ELBOW, 0, Q, inside, marks, where
    ca1, sa1 = math.cos(alpha[0]), math.sin(alpha[0])
    arm = np.empty((4, 3))
    n_arm = 0
    P, Rxt, Rzt, P2 = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    t1_roots = np.empty(2)
    for i3 in range(n3):
        t3 = t3_roots[i3]
        _rot_product(0, alpha[1], 2, t3, P)
        s0, s1, s2 = matvec3(P, w0, w1, w2)
        s0, s1, s2 = b0 + s0, b1 + s1, b2 + s2
        # F cos(t1) + G sin(t1) + K = 0 (3.41)
        F, G = -sa1 * y, sa1 * x
        K = ca1 * (z - d[0]) - d[1] - s2
        n1 = _solve_trig(F, G, K, reach, t1_roots)
        if n1 < 0:              # W on the axis of joint 1: any theta_1 (singular)
            t1_roots[0], n1 = reference[0], 1
        for i1 in range(n1):
            t1 = t1_roots[i1]
            _rot_x(alpha[0], Rxt)
            _rot_z(t1, Rzt)
            matmul_into(Rxt.T, Rzt.T, P2)
            u0, u1, u2 = matvec3(P2, x - 0.0, y - 0.0, z - d[0])
            u2 -= d[1]
            # Rz(theta_2) s = t in x, y  (3.53)-(3.55)
            arm[n_arm, 0] = t1
            arm[n_arm, 1] = math.atan2(u1, u0) - math.atan2(s1, s0)
            arm[n_arm, 2] = t3
            n_arm += 1
    if n_arm == 0:
        return NO_SHOULDER, 0, Q, inside, marks, where
    cand = np.empty((8, 6))
    n_cand = 0
    sa4, ca4 = math.sin(alpha[3]), math.cos(alpha[3])
    sa5, ca5 = math.sin(alpha[4]), math.cos(alpha[4])
    R03, tmp, A = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    R36p, M, N = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    t4_roots = np.empty(2)
    for ia in range(n_arm):
        R03[:, :] = 0.0
        R03[0, 0] = R03[1, 1] = R03[2, 2] = 1.0
        for i in range(3):
            _rot_z(arm[ia, i], A)
            matmul_into(R03, A, tmp)
            _rot_x(alpha[i], A)
            matmul_into(tmp, A, R03)
        _rot_x(alpha[5], A)
        matmul_into(R03.T, Rf, tmp)
        matmul_into(tmp, A.T, R36p)                                      # (3.56)
        # e_5 . e_6 = cos(alpha_5) (3.57)-(3.65): W cos(t4) + X sin(t4) + Y = 0
        n4 = _solve_trig(-sa4 * R36p[1, 2], sa4 * R36p[0, 2], ca4 * R36p[2, 2] - ca5, 1.0,
                         t4_roots)
        if n4 < 0:              # axes 4 and 6 aligned: theta_4 free (wrist singularity 4.33)
            t4_roots[0], n4 = reference[3], 1
        for i4 in range(n4):
            t4 = t4_roots[i4]
            _rot_product(0, -alpha[3], 2, -t4, tmp)
            matmul_into(tmp, R36p, M)                                    # = Rz5 Rx5 Rz6 (3.68)
            t5 = math.atan2(M[0, 2] / sa5, -M[1, 2] / sa5)              # (3.86)-(3.88)
            _rot_product(0, -alpha[4], 2, -t5, tmp)
            matmul_into(tmp, M, N)                                       # = Rz6 (3.76)-(3.78)
            cand[n_cand, 0], cand[n_cand, 1], cand[n_cand, 2] = arm[ia, 0], arm[ia, 1], arm[ia, 2]
            cand[n_cand, 3], cand[n_cand, 4] = t4, t5
            cand[n_cand, 5] = math.atan2(N[1, 0], N[0, 0])
            n_cand += 1

    R = np.ascontiguousarray(T_tool[:3, :3])
    count = 0
    q = np.empty(6)
    for ic in range(n_cand):
        _wrap_into_limits(cand[ic], lower, upper, reference, q)
        duplicate = False
        for j in range(count):
            gap = 0.0
            for i in range(6):
                gap = max(gap, abs(np_remainder(q[i] - Q[j, i] + math.pi, _TWO_PI) - math.pi))
            if gap < _DUPLICATE_TOL:
                duplicate = True
                break
        if duplicate:
            continue
        frames = link_frames(alpha, a, d, q, tool)
        T = frames[7]
        pos_err = norm3(T[0, 3] - T_tool[0, 3], T[1, 3] - T_tool[1, 3], T[2, 3] - T_tool[2, 3])
        rot_err = _rotation_error(T, R)
        if pos_err > _RESIDUAL_TOL or rot_err > _RESIDUAL_TOL:
            continue            # a root lost to rounding at the edge of the work space
        Q[count] = q
        for i in range(6):
            inside[count, i] = (q[i] >= lower[i]) and (q[i] <= upper[i])
        arm_m, wrist_m = measures_from_frames(frames)
        marks[count, 0], marks[count, 1] = arm_m, wrist_m
        marks[count, 2], marks[count, 3] = pos_err, rot_err
        count += 1
    if count == 0:
        return NO_SOLUTION, 0, Q, inside, marks, where
    # stable sort: inside the limits first, then nearest the reference
    keys = np.empty(count)
    outside = np.empty(count, dtype=np.bool_)
    for j in range(count):
        keys[j] = norm_difference(Q[j], reference)
        outside[j] = not inside[j].all()
    order = np.arange(count)
    for j in range(1, count):               # insertion sort, stable
        k = order[j]
        m = j - 1
        while m >= 0 and ((outside[order[m]] and not outside[k])
                          or (outside[order[m]] == outside[k] and keys[order[m]] > keys[k])):
            order[m + 1] = order[m]
            m -= 1
        order[m + 1] = k
    return OK, count, Q[order], inside[order], marks[order], where


@njit(**_OPTS)
def is_rotation(T):
    """np.allclose(R^T R, I, atol=1e-9) and det R >= 0 for R = T[:3, :3] (rtol 1e-5)."""
    for i in range(3):
        for j in range(3):
            acc = T[0, i] * T[0, j]
            acc = fma(T[1, i], T[1, j], acc)
            acc = fma(T[2, i], T[2, j], acc)
            want = 1.0 if i == j else 0.0
            if not abs(acc - want) <= 1e-9 + 1e-5 * abs(want):
                return False
    det = _triple_cross(T[0, 0], T[1, 0], T[2, 0], T[0, 1], T[1, 1], T[2, 1],
                        T[0, 2], T[1, 2], T[2, 2])
    return det >= 0.0
