"""Compiled numeric kernels of the model (numba, cached on disk).

Plain loops over scalars: numpy's small-array calls cost microseconds each (np.cross on
3-vectors about 16 us), which a 400 Hz loop cannot afford. These functions take the model's
arrays explicitly and know nothing of UMIS. The public API is in the sibling modules.

Conventions: standard DH, frame i attached to link i, joint i turns about z_{i-1}.
R_i = rotation of frame i in frame i-1 (3.5); p*_i = origin of frame i relative to frame
i-1, expressed in frame i (4.3): (a_i, d_i sin alpha_i, d_i cos alpha_i).
"""
import numpy as np
from numba import njit

_OPTS = dict(cache=True, nogil=True, fastmath=False, error_model='numpy')


@njit(**_OPTS)
def link_frames(alpha, a, d, q, tool):
    """Base-frame transforms of frames 0..n and of the tool: shape (n + 2, 4, 4). (3.19-3.20)"""
    out = np.zeros((q.shape[0] + 2, 4, 4))
    link_frames_into(alpha, a, d, q, tool, out)
    return out


@njit(inline='always', **_OPTS)
def link_frames_into(alpha, a, d, q, tool, out):
    """:func:`link_frames` into ``out`` (n + 2, 4, 4): zeros, or what it held from a previous call
    (the bottom rows are never written)."""
    n = q.shape[0]
    for k in range(4):
        out[0, k, k] = 1.0
    for i in range(n):
        th = q[i]
        c, s = np.cos(th), np.sin(th)
        ca, sa = np.cos(alpha[i]), np.sin(alpha[i])
        # A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha), eq. (3.5), (3.10)
        A00, A01, A02, A03 = c, -ca * s, sa * s, a[i] * c
        A10, A11, A12, A13 = s, ca * c, -sa * c, a[i] * s
        A20, A21, A22, A23 = 0.0, sa, ca, d[i]
        P = out[i]
        T = out[i + 1]
        for r in range(3):
            p0, p1, p2 = P[r, 0], P[r, 1], P[r, 2]
            T[r, 0] = p0 * A00 + p1 * A10 + p2 * A20
            T[r, 1] = p0 * A01 + p1 * A11 + p2 * A21
            T[r, 2] = p0 * A02 + p1 * A12 + p2 * A22
            T[r, 3] = p0 * A03 + p1 * A13 + p2 * A23 + P[r, 3]
        T[3, 3] = 1.0
    F = out[n]
    T = out[n + 1]
    for r in range(3):
        for cidx in range(4):
            acc = 0.0
            for k in range(4):
                acc += F[r, k] * tool[k, cidx]
            T[r, cidx] = acc
    T[3, 3] = 1.0


@njit(**_OPTS)
def rnea(alpha, a, d, mass, com, inertia, q, qd, qdd, base_acc):
    """Newton-Euler inverse dynamics, eq. (5.3)-(5.13): joint torques (n,).

    ``base_acc`` is the acceleration of frame 0 in frame 0: minus gravity (5.8) includes the
    weight; zeros leave gravity out. No end-effector wrench (5.14-5.15).
    """
    n = q.shape[0]
    tau = np.empty(n)
    rnea_into(alpha, a, d, mass, com, inertia, q, qd, qdd, base_acc, np.empty((n, 3, 3)),
              np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), tau)
    return tau


@njit(inline='always', **_OPTS)
def rnea_into(alpha, a, d, mass, com, inertia, q, qd, qdd, base_acc, R, pstar, Fm, Nm, tau):
    """:func:`rnea` into ``tau`` (n,), with scratch arrays R (n, 3, 3), pstar, Fm, Nm (n, 3)."""
    n = q.shape[0]
    wx = wy = wz = 0.0          # angular velocity of link i-1, frame i-1 (4.5)
    ax = ay = az = 0.0          # angular acceleration
    vx, vy, vz = base_acc[0], base_acc[1], base_acc[2]   # linear acceleration of origin
    for i in range(n):
        th = q[i]
        c, s = np.cos(th), np.sin(th)
        ca, sa = np.cos(alpha[i]), np.sin(alpha[i])
        R[i, 0, 0], R[i, 0, 1], R[i, 0, 2] = c, -ca * s, sa * s
        R[i, 1, 0], R[i, 1, 1], R[i, 1, 2] = s, ca * c, -sa * c
        R[i, 2, 0], R[i, 2, 1], R[i, 2, 2] = 0.0, sa, ca
        px, py, pz = a[i], d[i] * sa, d[i] * ca
        pstar[i, 0], pstar[i, 1], pstar[i, 2] = px, py, pz
        # (4.1): w_i = R_i^T (w_{i-1} + z0 qd_i)
        ux, uy, uz = wx, wy, wz + qd[i]
        nwx = c * ux + s * uy
        nwy = -ca * s * ux + ca * c * uy + sa * uz
        nwz = sa * s * ux - sa * c * uy + ca * uz
        # (5.3): wd_i = R_i^T (wd_{i-1} + z0 qdd_i + w_{i-1} x z0 qd_i)
        ux, uy, uz = ax + wy * qd[i], ay - wx * qd[i], az + qdd[i]
        nax = c * ux + s * uy
        nay = -ca * s * ux + ca * c * uy + sa * uz
        naz = sa * s * ux - sa * c * uy + ca * uz
        # (5.6): vd_i = wd_i x p* + w_i x (w_i x p*) + R_i^T vd_{i-1}
        rvx = c * vx + s * vy
        rvy = -ca * s * vx + ca * c * vy + sa * vz
        rvz = sa * s * vx - sa * c * vy + ca * vz
        t1x, t1y, t1z = nwy * pz - nwz * py, nwz * px - nwx * pz, nwx * py - nwy * px
        vx = nay * pz - naz * py + nwy * t1z - nwz * t1y + rvx
        vy = naz * px - nax * pz + nwz * t1x - nwx * t1z + rvy
        vz = nax * py - nay * px + nwx * t1y - nwy * t1x + rvz
        wx, wy, wz, ax, ay, az = nwx, nwy, nwz, nax, nay, naz
        # (5.7): vc_i = wd_i x r_ci + w_i x (w_i x r_ci) + vd_i  (the seed's w x (wd x r) is a typo)
        rx, ry, rz = com[i, 0], com[i, 1], com[i, 2]
        t2x, t2y, t2z = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
        cx = ay * rz - az * ry + wy * t2z - wz * t2y + vx
        cy = az * rx - ax * rz + wz * t2x - wx * t2z + vy
        cz = ax * ry - ay * rx + wx * t2y - wy * t2x + vz
        m = mass[i]
        Fm[i, 0], Fm[i, 1], Fm[i, 2] = m * cx, m * cy, m * cz          # (5.9)
        I = inertia[i]
        Iwx = I[0, 0] * wx + I[0, 1] * wy + I[0, 2] * wz
        Iwy = I[1, 0] * wx + I[1, 1] * wy + I[1, 2] * wz
        Iwz = I[2, 0] * wx + I[2, 1] * wy + I[2, 2] * wz
        Nm[i, 0] = I[0, 0] * ax + I[0, 1] * ay + I[0, 2] * az + wy * Iwz - wz * Iwy   # (5.10)
        Nm[i, 1] = I[1, 0] * ax + I[1, 1] * ay + I[1, 2] * az + wz * Iwx - wx * Iwz
        Nm[i, 2] = I[2, 0] * ax + I[2, 1] * ay + I[2, 2] * az + wx * Iwy - wy * Iwx

    fx = fy = fz = 0.0      # force of link i+1 on link i, frame i+1 (5.14)
    nx = ny = nz = 0.0      # moment (5.15)
    for i in range(n - 1, -1, -1):
        px, py, pz = pstar[i, 0], pstar[i, 1], pstar[i, 2]
        if i == n - 1:
            gx, gy, gz = fx, fy, fz
            hx, hy, hz = nx, ny, nz
        else:
            Rn = R[i + 1]
            # R_{i+1}^T p*_i, moment arm of f_{i+1} in frame i+1
            qx = Rn[0, 0] * px + Rn[1, 0] * py + Rn[2, 0] * pz
            qy = Rn[0, 1] * px + Rn[1, 1] * py + Rn[2, 1] * pz
            qz = Rn[0, 2] * px + Rn[1, 2] * py + Rn[2, 2] * pz
            mx = nx + qy * fz - qz * fy
            my = ny + qz * fx - qx * fz
            mz = nz + qx * fy - qy * fx
            hx = Rn[0, 0] * mx + Rn[0, 1] * my + Rn[0, 2] * mz
            hy = Rn[1, 0] * mx + Rn[1, 1] * my + Rn[1, 2] * mz
            hz = Rn[2, 0] * mx + Rn[2, 1] * my + Rn[2, 2] * mz
            gx = Rn[0, 0] * fx + Rn[0, 1] * fy + Rn[0, 2] * fz
            gy = Rn[1, 0] * fx + Rn[1, 1] * fy + Rn[1, 2] * fz
            gz = Rn[2, 0] * fx + Rn[2, 1] * fy + Rn[2, 2] * fz
        # (5.12): n_i = R_{i+1}[n_{i+1} + (R_{i+1}^T p*_i) x f_{i+1}] + (p*_i + r_ci) x F_i + N_i
        sx, sy, sz = px + com[i, 0], py + com[i, 1], pz + com[i, 2]
        Fx, Fy, Fz = Fm[i, 0], Fm[i, 1], Fm[i, 2]
        nx = hx + sy * Fz - sz * Fy + Nm[i, 0]
        ny = hy + sz * Fx - sx * Fz + Nm[i, 1]
        nz = hz + sx * Fy - sy * Fx + Nm[i, 2]
        fx, fy, fz = gx + Fx, gy + Fy, gz + Fz     # (5.11)
        # (5.13): tau_i = n_i . (R_i^T z0), R_i^T z0 = third row of R_i
        tau[i] = nx * R[i, 2, 0] + ny * R[i, 2, 1] + nz * R[i, 2, 2]


@njit(**_OPTS)
def mass_matrix(alpha, a, d, mass, com, inertia, q):
    """M(q), column j = ID(q, 0, e_j, g = 0) (seed section 9.3.1)."""
    n = q.shape[0]
    M = np.empty((n, n))
    zero = np.zeros(n)
    e = np.zeros(n)
    g0 = np.zeros(3)
    for j in range(n):
        e[j] = 1.0
        col = rnea(alpha, a, d, mass, com, inertia, q, zero, e, g0)
        e[j] = 0.0
        for i in range(n):
            M[i, j] = col[i]
    # symmetric by construction up to rounding: average the two halves
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (M[i, j] + M[j, i])
            M[i, j] = v
            M[j, i] = v
    return M


@njit(**_OPTS)
def point_jacobian(frames, point):
    """Geometric Jacobian (6, n) in the base frame of a point fixed to the last link.

    Column i: [z_{i-1} x (p - o_{i-1}); z_{i-1}] (4.22-4.23 generalised to the whole arm).
    """
    n = frames.shape[0] - 2
    J = np.empty((6, n))
    for i in range(n):
        zx, zy, zz = frames[i, 0, 2], frames[i, 1, 2], frames[i, 2, 2]
        rx = point[0] - frames[i, 0, 3]
        ry = point[1] - frames[i, 1, 3]
        rz = point[2] - frames[i, 2, 3]
        J[0, i] = zy * rz - zz * ry
        J[1, i] = zz * rx - zx * rz
        J[2, i] = zx * ry - zy * rx
        J[3, i], J[4, i], J[5, i] = zx, zy, zz
    return J


@njit(**_OPTS)
def point_bias_acceleration(frames, point, qd):
    """Jdot(q, qd) qd for a point fixed to the last link: [a_p; wd] with qdd = 0, no gravity."""
    n = frames.shape[0] - 2
    wx = wy = wz = 0.0
    ax = ay = az = 0.0
    lx = ly = lz = 0.0           # linear acceleration of origin o_{i-1}
    for i in range(n):
        zx, zy, zz = frames[i, 0, 2] * qd[i], frames[i, 1, 2] * qd[i], frames[i, 2, 2] * qd[i]
        # wd_i = wd_{i-1} + w_{i-1} x z_{i-1} qd_i ; w_i = w_{i-1} + z_{i-1} qd_i
        ax += wy * zz - wz * zy
        ay += wz * zx - wx * zz
        az += wx * zy - wy * zx
        wx += zx
        wy += zy
        wz += zz
        if i < n - 1:
            tx = frames[i + 1, 0, 3] - frames[i, 0, 3]
            ty = frames[i + 1, 1, 3] - frames[i, 1, 3]
            tz = frames[i + 1, 2, 3] - frames[i, 2, 3]
        else:
            tx = point[0] - frames[i, 0, 3]
            ty = point[1] - frames[i, 1, 3]
            tz = point[2] - frames[i, 2, 3]
        # a_i = a_{i-1} + wd_i x r + w_i x (w_i x r), r fixed in link i
        cx, cy, cz = wy * tz - wz * ty, wz * tx - wx * tz, wx * ty - wy * tx
        lx += ay * tz - az * ty + wy * cz - wz * cy
        ly += az * tx - ax * tz + wz * cx - wx * cz
        lz += ax * ty - ay * tx + wx * cy - wy * cx
    out = np.empty(6)
    out[0], out[1], out[2], out[3], out[4], out[5] = lx, ly, lz, ax, ay, az
    return out


@njit(**_OPTS)
def tool_poses(alpha, a, d, Q, tool):
    """The tool pose (4x4) of every row of Q (N, n), as link_frames(...)[n + 1] gives it."""
    n = Q.shape[1]
    frames = np.zeros((n + 2, 4, 4))
    out = np.empty((Q.shape[0], 4, 4))
    for k in range(Q.shape[0]):
        link_frames_into(alpha, a, d, Q[k], tool, frames)
        out[k] = frames[n + 1]
    return out


@njit(**_OPTS)
def rnea_rows(alpha, a, d, mass, com, inertia, Q, QD, QDD, base_acc):
    """rnea of every row of Q, QD, QDD (N, n): torques (N, n)."""
    n = Q.shape[1]
    R, pstar, Fm, Nm = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    out = np.empty(Q.shape)
    for k in range(Q.shape[0]):
        rnea_into(alpha, a, d, mass, com, inertia, Q[k], QD[k], QDD[k], base_acc, R, pstar, Fm, Nm,
                  out[k])
    return out
