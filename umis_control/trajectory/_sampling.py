"""Compiled sampling of a Cartesian path (numba): the loop of cartesian.joint_samples.

Per sample: the path's pose and twists (quintic position, fixed-axis rotation), the joint
angles by Newton steps from the previous sample's prediction (track_ik), the joint rates
(4.17) and accelerations (6.8), or a fallback mark within the singularity margins. The same
floating-point operations as the Python loop, in the same order: numpy's products through
``model._blas_order``, its solves through the same LAPACK routine (``model._lapack``), the
model's own FK and Jacobian kernels. ``tests/test_planning_exact.py`` checks the numbers
bit for bit against the Python loop (``cartesian.joint_samples_reference``).

numba keys its disk cache on a kernel's own file only: after editing a kernel this module
calls (``model._kernels``, ``_ik_kernels``, ``_blas_order``, ``_lapack``), touch this file
or clear its ``__pycache__``, or the cached code keeps the old callee (the bit-for-bit tests
would show it).
"""
import math

import numpy as np
from numba import njit

from umis_control.model._blas_order import dot3, matmul_into, norm3
from umis_control.model._ik_kernels import measures_from_frames
from umis_control.model._kernels import link_frames, point_bias_acceleration, point_jacobian
from umis_control.model._lapack import solve_into

_OPTS = dict(cache=True, nogil=True, fastmath=False, error_model='numpy')

# status of sample_path
OK, SINGULAR_JACOBIAN, NO_CONVERGENCE, SINGULAR_SOLVE = 0, 1, 2, 3


@njit(**_OPTS)
def _segment(times, t, count):
    """int(np.searchsorted(times, t, side='right')) - 1, clamped to 0..count-1."""
    i = 0
    while i < times.shape[0] and times[i] <= t:
        i += 1
    return min(max(i - 1, 0), count - 1)


@njit(**_OPTS)
def _quintic(a, t0, tf, t, q, qd, qdd):
    """Quintic.evaluate (6.6): coefficients a (6, n), into q, qd, qdd (n,)."""
    tau = min(max(t, t0), tf) - t0
    for j in range(a.shape[1]):
        q[j] = a[0, j] + tau * (a[1, j] + tau * (a[2, j] + tau * (a[3, j] + tau * (
            a[4, j] + tau * a[5, j]))))
        qd[j] = a[1, j] + tau * (2 * a[2, j] + tau * (3 * a[3, j] + tau * (
            4 * a[4, j] + tau * 5 * a[5, j])))
        qdd[j] = 2 * a[2, j] + tau * (6 * a[3, j] + tau * (12 * a[4, j] + tau * 20 * a[5, j]))


@njit(**_OPTS)
def piecewise_many(knots, coefficients, spans, times):
    """PiecewiseQuintic.evaluate at every time: segment i's coefficients (6, n) and span
    (t0, tf) in ``coefficients[i]``, ``spans[i]``; (q, qd, qdd), each (len(times), n)."""
    N, n = times.shape[0], coefficients.shape[2]
    q, qd, qdd = np.empty((N, n)), np.empty((N, n)), np.empty((N, n))
    for k in range(N):
        i = _segment(knots, times[k], coefficients.shape[0])
        _quintic(coefficients[i], spans[i, 0], spans[i, 1], times[k], q[k], qd[k], qdd[k])
    return q, qd, qdd


@njit(**_OPTS)
def _rotation_from_vector(r0, r1, r2, out):
    """cartesian.rotation_from_vector (Rodrigues) into out (3, 3)."""
    angle = norm3(r0, r1, r2)
    out[:, :] = 0.0
    if angle < 1e-12:
        out[0, 0] = out[1, 1] = out[2, 2] = 1.0
        return
    k0, k1, k2 = r0 / angle, r1 / angle, r2 / angle
    K = np.zeros((3, 3))
    K[0, 1], K[0, 2] = -k2, k1
    K[1, 0], K[1, 2] = k2, -k0
    K[2, 0], K[2, 1] = -k1, k0
    KK = np.empty((3, 3))
    matmul_into(K, K, KK)
    s, c = math.sin(angle), 1 - math.cos(angle)
    for i in range(3):
        for j in range(3):
            out[i, j] = ((1.0 if i == j else 0.0) + s * K[i, j]) + c * KK[i, j]


@njit(**_OPTS)
def _rotation_vector(R, out):
    """cartesian.rotation_vector (the log map) of R (3, 3) into out[3:6]."""
    w0, w1, w2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    s = 0.5 * norm3(w0, w1, w2)
    c = 0.5 * (((R[0, 0] + R[1, 1]) + R[2, 2]) - 1.0)
    angle = math.atan2(s, c)
    if angle < 1e-9:
        out[3], out[4], out[5] = 0.5 * w0, 0.5 * w1, 0.5 * w2
        return
    if math.pi - angle < 1e-6:        # near pi: axis from the symmetric part
        best = 0
        for i in range(1, 3):
            if 0.5 * (R[i, i] + 1.0) > 0.5 * (R[best, best] + 1.0):
                best = i
        m = np.empty(3)
        for j in range(3):
            m[j] = 0.5 * (R[best, j] + (1.0 if best == j else 0.0))
        n = norm3(m[0], m[1], m[2])
        m0, m1, m2 = m[0] / n, m[1] / n, m[2] / n
        if dot3(m0, m1, m2, w0, w1, w2) < 0:
            m0, m1, m2 = -m0, -m1, -m2
        out[3], out[4], out[5] = m0 * angle, m1 * angle, m2 * angle
        return
    f = angle / (2.0 * s)
    out[3], out[4], out[5] = w0 * f, w1 * f, w2 * f


@njit(**_OPTS)
def _track(alpha, a, d, tool, T, q, tol, max_iterations):
    """track_ik: Newton steps from q (updated in place) to the pose T. Returns a status."""
    err = np.empty(6)
    step = np.empty(6)
    Rt = np.empty((3, 3))
    Rd = np.ascontiguousarray(T[:3, :3])
    for _ in range(max_iterations):
        frames = link_frames(alpha, a, d, q, tool)
        F = frames[q.shape[0] + 1]
        for i in range(3):
            err[i] = T[i, 3] - F[i, 3]
        matmul_into(Rd, F[:3, :3].T, Rt)
        _rotation_vector(Rt, err)
        worst = 0.0
        for i in range(6):
            worst = max(worst, abs(err[i]))
        if worst < tol:
            return OK
        J = point_jacobian(frames, np.ascontiguousarray(F[:3, 3]))
        if not solve_into(J, err, step):
            return SINGULAR_JACOBIAN
        for i in range(q.shape[0]):
            q[i] = q[i] + step[i]
    return NO_CONVERGENCE


@njit(**_OPTS)
def _path_pose(knots, position, rotation_start, rotation_vector, scaling, scaling_span, t, T,
               p, v, acc):
    """CartesianPath.evaluate's pose at t into T (4x4), the position's rates into v, acc:
    returns (segment, sd, sdd) of the time scaling."""
    i = _segment(knots, t, position.shape[0])
    _quintic(position[i], knots[i], knots[i + 1], t, p, v, acc)
    s3, sd3, sdd3 = np.empty(1), np.empty(1), np.empty(1)
    _quintic(scaling[i], scaling_span[i, 0], scaling_span[i, 1], t, s3, sd3, sdd3)
    s = s3[0]
    r = rotation_vector[i]
    Rv = np.empty((3, 3))
    _rotation_from_vector(r[0] * s, r[1] * s, r[2] * s, Rv)
    T[:, :] = 0.0
    matmul_into(rotation_start[i], Rv, T[:3, :3])
    T[0, 3], T[1, 3], T[2, 3], T[3, 3] = p[0], p[1], p[2], 1.0
    return i, sd3[0], sdd3[0]


@njit(**_OPTS)
def path_poses(knots, position, rotation_start, rotation_vector, scaling, scaling_span, times):
    """CartesianPath.evaluate's pose at every time: (len(times), 4, 4)."""
    poses = np.empty((times.shape[0], 4, 4))
    p, v, acc = np.empty(3), np.empty(3), np.empty(3)
    for k in range(times.shape[0]):
        _path_pose(knots, position, rotation_start, rotation_vector, scaling, scaling_span,
                   times[k], poses[k], p, v, acc)
    return poses


@njit(**_OPTS)
def sample_path(alpha, a, d, tool, arm_det_min, wrist_det_min, knots, position, rotation_start,
                rotation_vector, rotation_axis, scaling, scaling_span, times, q_start, period):
    """Sample the path at ``times``: (status, sample, q, qd, qdd, poses, fallback).

    ``knots`` (m,): the path's times; per segment i: ``position[i]`` (6, 3) the quintic's
    coefficients; ``rotation_start[i]`` R0 (3, 3), ``rotation_vector[i]`` r (body frame),
    ``rotation_axis[i]`` R0 r (the twist's axis, computed as numpy does); ``scaling[i]``
    (6, 1) the time scaling's coefficients on ``scaling_span[i]`` (t0, tf).
    """
    N, n = times.shape[0], q_start.shape[0]
    q = np.empty((N, n))
    qd = np.empty((N, n))
    qdd = np.empty((N, n))
    poses = np.empty((N, 4, 4))
    fallback = np.zeros(N, dtype=np.bool_)
    p, v, acc = np.empty(3), np.empty(3), np.empty(3)
    twist, twist_dot, rhs = np.empty(6), np.empty(6), np.empty(6)
    guess = q_start.copy()
    for k in range(N):
        T = poses[k]
        i, sd, sdd = _path_pose(knots, position, rotation_start, rotation_vector, scaling,
                                scaling_span, times[k], T, p, v, acc)
        for j in range(3):
            twist[j], twist[3 + j] = v[j], rotation_axis[i, j] * sd
            twist_dot[j], twist_dot[3 + j] = acc[j], rotation_axis[i, j] * sdd
        qk = q[k]
        qk[:] = guess
        status = _track(alpha, a, d, tool, T, qk, 1e-11, 20)
        if status != OK:
            return status, k, q, qd, qdd, poses, fallback
        frames = link_frames(alpha, a, d, qk, tool)
        arm, wrist = measures_from_frames(frames)
        if abs(wrist) < wrist_det_min or abs(arm) < arm_det_min:
            fallback[k] = True
            for j in range(n):
                qd[k, j] = qd[k - 1, j] if k else 0.0
                qdd[k, j] = 0.0
        else:
            point = np.ascontiguousarray(frames[n + 1, :3, 3])
            J = point_jacobian(frames, point)
            if not solve_into(J, twist, qd[k]):                          # (4.17)
                return SINGULAR_SOLVE, k, q, qd, qdd, poses, fallback
            bias = point_bias_acceleration(frames, point, qd[k])
            for j in range(6):
                rhs[j] = twist_dot[j] - bias[j]
            if not solve_into(J, rhs, qdd[k]):                           # (6.8)
                return SINGULAR_SOLVE, k, q, qd, qdd, poses, fallback
        for j in range(n):
            guess[j] = (qk[j] + qd[k, j] * period) + (0.5 * qdd[k, j]) * (period * period)
    return OK, N, q, qd, qdd, poses, fallback
