"""Compiled inverse dynamics of a coupled chain with loop bodies (numba, cached on disk).

The numbers of :func:`umis_control.model.coupled_dynamics.coupled_inverse_dynamics` (the pure
numpy reference, about 2.5 ms a call: a 400 Hz computed-torque law cannot afford it), in plain
loops over scalars: the same forward recursion over the tree of steps
(:func:`~umis_control.model.coupled_chain.chain_motion`), the same projected Newton-Euler sum
over the bodies (Kane's form), in another order of operations (agreement to rounding, not bit
for bit). Like :mod:`_kernels`, it takes arrays and knows nothing of a robot: the tree's steps
and bodies are flattened once per model by :func:`tree_arrays`.

Step i: R_axis = R_parent pre_R, o_axis = o_parent + R_parent pre_p, z = R_axis e_z; the frame
R_i = R_axis Rz(theta_i) post_R, o_i = o_axis + R_axis Rz(theta_i) post_p, theta_i = offset_i +
c_i . q; w_i = w_p + (c_i . qd) z, wd_i = wd_p + (c_i . qdd) z + (c_i . qd) w_p x z (5.3);
accelerations of the origins as (5.6); Jacobians Jw_i = Jw_p + z c_i^T, Jv_i = Jv_p +
Jw_p x (o_i - o_p) + (z x (o_i - o_axis)) c_i^T. Bodies: tau += Jv^T m (a_c - g) + Jw^T (I wd +
w x I w), I = R I' R^T (5.9), (5.10), each body's I' with its rotor's.
"""
from __future__ import annotations

import weakref

import numpy as np
from numba import njit

from .coupled_chain import chain_tree
from .robot import RobotModel

__all__ = ['TreeArrays', 'tree_arrays', 'tree_motion', 'coupled_rnea', 'coupled_mass_matrix',
           'coupled_point_bias']

_OPTS = dict(cache=True, nogil=True, fastmath=False, error_model='numpy')


class TreeArrays:
    """A model's tree of steps and bodies as contiguous arrays, the kernel's arguments."""
    __slots__ = ('parent', 'pre_rotation', 'pre_translation', 'post_rotation',
                 'post_translation', 'coefficients', 'offset', 'body_step', 'body_mass',
                 'body_com', 'body_inertia', '__weakref__')

    def __init__(self, model: RobotModel):
        tree = chain_tree(model)
        steps, bodies = tree.steps, tree.bodies
        self.parent = np.array([s.parent for s in steps], dtype=np.int64)
        self.pre_rotation = np.ascontiguousarray([s.pre_rotation for s in steps], dtype=float)
        self.pre_translation = np.ascontiguousarray([s.pre_translation for s in steps], dtype=float)
        self.post_rotation = np.ascontiguousarray([s.post_rotation for s in steps], dtype=float)
        self.post_translation = np.ascontiguousarray([s.post_translation for s in steps],
                                                     dtype=float)
        self.coefficients = np.ascontiguousarray([s.coefficients for s in steps], dtype=float)
        self.offset = np.array([s.offset for s in steps], dtype=float)
        self.body_step = np.array([b.step for b in bodies], dtype=np.int64)
        self.body_mass = np.array([b.mass for b in bodies], dtype=float)
        self.body_com = np.ascontiguousarray([b.center_of_mass for b in bodies], dtype=float)
        self.body_inertia = np.ascontiguousarray([b.total_inertia for b in bodies], dtype=float)
        for a in (self.parent, self.pre_rotation, self.pre_translation, self.post_rotation,
                  self.post_translation, self.coefficients, self.offset, self.body_step,
                  self.body_mass, self.body_com, self.body_inertia):
            a.setflags(write=False)

    def rnea(self, q, qd, qdd, base_acceleration) -> np.ndarray:
        """tau (N*m per actuated joint); float arrays of length dof and 3, not checked."""
        return coupled_rnea(self.parent, self.pre_rotation, self.pre_translation,
                            self.post_rotation, self.post_translation, self.coefficients,
                            self.offset, self.body_step, self.body_mass, self.body_com,
                            self.body_inertia, q, qd, qdd, base_acceleration)

    def point_bias_acceleration(self, q, qd, step: int, point_offset) -> np.ndarray:
        """:func:`coupled_point_bias` (as :func:`~umis_control.model.coupled_chain.point_bias_acceleration`
        for ``step`` the last link's)."""
        return coupled_point_bias(self.parent, self.pre_rotation, self.pre_translation,
                                  self.post_rotation, self.post_translation, self.coefficients,
                                  self.offset, q, qd, step,
                                  np.ascontiguousarray(point_offset, dtype=float))

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (dof x dof); q a float array of length dof, not checked."""
        return coupled_mass_matrix(self.parent, self.pre_rotation, self.pre_translation,
                                   self.post_rotation, self.post_translation, self.coefficients,
                                   self.offset, self.body_step, self.body_mass, self.body_com,
                                   self.body_inertia, q)


_ARRAYS: 'weakref.WeakKeyDictionary[RobotModel, TreeArrays]' = weakref.WeakKeyDictionary()


def tree_arrays(model: RobotModel) -> TreeArrays:
    """The model's :class:`TreeArrays`, made once per model."""
    arrays = _ARRAYS.get(model)
    if arrays is None:
        arrays = _ARRAYS[model] = TreeArrays(model)
    return arrays


@njit(inline='always', **_OPTS)
def tree_motion(parent, pre_R, pre_p, post_R, post_p, coeff, offset, q, qd, qdd, base_acc):
    """The forward recursion: per step R, o, w, wd, acc (base frame), Jw, Jv (3 x dof)."""
    k, n = parent.shape[0], q.shape[0]
    R = np.empty((k, 3, 3))
    o = np.empty((k, 3))
    w = np.empty((k, 3))
    wd = np.empty((k, 3))
    acc = np.empty((k, 3))
    Jw = np.empty((k, 3, n))
    Jv = np.empty((k, 3, n))
    Rp = np.empty((3, 3))
    Ra = np.empty((3, 3))
    Rt = np.empty((3, 3))
    for i in range(k):
        p = parent[i]
        if p < 0:
            for r in range(3):
                for c in range(3):
                    Rp[r, c] = 1.0 if r == c else 0.0
            opx = opy = opz = 0.0
            wpx = wpy = wpz = 0.0
            dpx = dpy = dpz = 0.0
            apx, apy, apz = base_acc[0], base_acc[1], base_acc[2]
        else:
            for r in range(3):
                for c in range(3):
                    Rp[r, c] = R[p, r, c]
            opx, opy, opz = o[p, 0], o[p, 1], o[p, 2]
            wpx, wpy, wpz = w[p, 0], w[p, 1], w[p, 2]
            dpx, dpy, dpz = wd[p, 0], wd[p, 1], wd[p, 2]
            apx, apy, apz = acc[p, 0], acc[p, 1], acc[p, 2]
        theta = offset[i]
        rate = 0.0
        rate_dot = 0.0
        for j in range(n):
            theta += coeff[i, j] * q[j]
            rate += coeff[i, j] * qd[j]
            rate_dot += coeff[i, j] * qdd[j]
        # the joint's axis: R_axis = R_p pre_R, o_axis = o_p + R_p pre_p
        for r in range(3):
            for c in range(3):
                Ra[r, c] = Rp[r, 0] * pre_R[i, 0, c] + Rp[r, 1] * pre_R[i, 1, c] \
                    + Rp[r, 2] * pre_R[i, 2, c]
        r1x = Rp[0, 0] * pre_p[i, 0] + Rp[0, 1] * pre_p[i, 1] + Rp[0, 2] * pre_p[i, 2]
        r1y = Rp[1, 0] * pre_p[i, 0] + Rp[1, 1] * pre_p[i, 1] + Rp[1, 2] * pre_p[i, 2]
        r1z = Rp[2, 0] * pre_p[i, 0] + Rp[2, 1] * pre_p[i, 1] + Rp[2, 2] * pre_p[i, 2]
        zx, zy, zz = Ra[0, 2], Ra[1, 2], Ra[2, 2]
        # turned about z: R_t = R_axis Rz(theta); R_i = R_t post_R, o_i = o_axis + R_t post_p
        ct, st = np.cos(theta), np.sin(theta)
        for r in range(3):
            Rt[r, 0] = Ra[r, 0] * ct + Ra[r, 1] * st
            Rt[r, 1] = Ra[r, 1] * ct - Ra[r, 0] * st
            Rt[r, 2] = Ra[r, 2]
        for r in range(3):
            for c in range(3):
                R[i, r, c] = Rt[r, 0] * post_R[i, 0, c] + Rt[r, 1] * post_R[i, 1, c] \
                    + Rt[r, 2] * post_R[i, 2, c]
        r2x = Rt[0, 0] * post_p[i, 0] + Rt[0, 1] * post_p[i, 1] + Rt[0, 2] * post_p[i, 2]
        r2y = Rt[1, 0] * post_p[i, 0] + Rt[1, 1] * post_p[i, 1] + Rt[1, 2] * post_p[i, 2]
        r2z = Rt[2, 0] * post_p[i, 0] + Rt[2, 1] * post_p[i, 1] + Rt[2, 2] * post_p[i, 2]
        o[i, 0], o[i, 1], o[i, 2] = opx + r1x + r2x, opy + r1y + r2y, opz + r1z + r2z
        # w_i = w_p + rate z; wd_i = wd_p + rate_dot z + rate w_p x z (5.3)
        wx, wy, wz = wpx + rate * zx, wpy + rate * zy, wpz + rate * zz
        dx = dpx + rate_dot * zx + rate * (wpy * zz - wpz * zy)
        dy = dpy + rate_dot * zy + rate * (wpz * zx - wpx * zz)
        dz = dpz + rate_dot * zz + rate * (wpx * zy - wpy * zx)
        w[i, 0], w[i, 1], w[i, 2] = wx, wy, wz
        wd[i, 0], wd[i, 1], wd[i, 2] = dx, dy, dz
        # the axis' origin on the parent, then the frame's origin on this step (5.6)
        t1x, t1y, t1z = wpy * r1z - wpz * r1y, wpz * r1x - wpx * r1z, wpx * r1y - wpy * r1x
        aax = apx + dpy * r1z - dpz * r1y + wpy * t1z - wpz * t1y
        aay = apy + dpz * r1x - dpx * r1z + wpz * t1x - wpx * t1z
        aaz = apz + dpx * r1y - dpy * r1x + wpx * t1y - wpy * t1x
        t2x, t2y, t2z = wy * r2z - wz * r2y, wz * r2x - wx * r2z, wx * r2y - wy * r2x
        acc[i, 0] = aax + dy * r2z - dz * r2y + wy * t2z - wz * t2y
        acc[i, 1] = aay + dz * r2x - dx * r2z + wz * t2x - wx * t2z
        acc[i, 2] = aaz + dx * r2y - dy * r2x + wx * t2y - wy * t2x
        # Jacobians of w and of the origin's velocity with respect to q
        ux, uy, uz = o[i, 0] - opx, o[i, 1] - opy, o[i, 2] - opz
        sx, sy, sz = zy * r2z - zz * r2y, zz * r2x - zx * r2z, zx * r2y - zy * r2x
        for j in range(n):
            c = coeff[i, j]
            if p < 0:
                jwx = jwy = jwz = 0.0
                jvx = jvy = jvz = 0.0
            else:
                jwx, jwy, jwz = Jw[p, 0, j], Jw[p, 1, j], Jw[p, 2, j]
                jvx, jvy, jvz = Jv[p, 0, j], Jv[p, 1, j], Jv[p, 2, j]
            Jw[i, 0, j], Jw[i, 1, j], Jw[i, 2, j] = jwx + zx * c, jwy + zy * c, jwz + zz * c
            Jv[i, 0, j] = jvx + jwy * uz - jwz * uy + sx * c
            Jv[i, 1, j] = jvy + jwz * ux - jwx * uz + sy * c
            Jv[i, 2, j] = jvz + jwx * uy - jwy * ux + sz * c
    return R, o, w, wd, acc, Jw, Jv


@njit(**_OPTS)
def coupled_rnea(parent, pre_R, pre_p, post_R, post_p, coeff, offset, body_step, body_mass,
                 body_com, body_inertia, q, qd, qdd, base_acc):
    """Inverse dynamics of the tree in the actuated joints q: tau (dof,).

    ``base_acc``: acceleration of frame 0 (minus gravity (5.8), or zeros)."""
    n = q.shape[0]
    R, o, w, wd, acc, Jw, Jv = tree_motion(parent, pre_R, pre_p, post_R, post_p, coeff, offset,
                                           q, qd, qdd, base_acc)
    tau = np.zeros(n)
    for b in range(body_step.shape[0]):
        s = body_step[b]
        m = body_mass[b]
        # the centre of mass: r = R com (base frame)
        rx = R[s, 0, 0] * body_com[b, 0] + R[s, 0, 1] * body_com[b, 1] + R[s, 0, 2] * body_com[b, 2]
        ry = R[s, 1, 0] * body_com[b, 0] + R[s, 1, 1] * body_com[b, 1] + R[s, 1, 2] * body_com[b, 2]
        rz = R[s, 2, 0] * body_com[b, 0] + R[s, 2, 1] * body_com[b, 1] + R[s, 2, 2] * body_com[b, 2]
        wx, wy, wz = w[s, 0], w[s, 1], w[s, 2]
        dx, dy, dz = wd[s, 0], wd[s, 1], wd[s, 2]
        tx, ty, tz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
        # m a_c (5.7), (5.9)
        fx = m * (acc[s, 0] + dy * rz - dz * ry + wy * tz - wz * ty)
        fy = m * (acc[s, 1] + dz * rx - dx * rz + wz * tx - wx * tz)
        fz = m * (acc[s, 2] + dx * ry - dy * rx + wx * ty - wy * tx)
        # I = R I' R^T; moment I wd + w x I w (5.10)
        I = np.empty((3, 3))
        for r in range(3):
            for c in range(3):
                acc_rc = 0.0
                for u in range(3):
                    row = R[s, r, 0] * body_inertia[b, 0, u] + R[s, r, 1] * body_inertia[b, 1, u] \
                        + R[s, r, 2] * body_inertia[b, 2, u]
                    acc_rc += row * R[s, c, u]
                I[r, c] = acc_rc
        Iwx = I[0, 0] * wx + I[0, 1] * wy + I[0, 2] * wz
        Iwy = I[1, 0] * wx + I[1, 1] * wy + I[1, 2] * wz
        Iwz = I[2, 0] * wx + I[2, 1] * wy + I[2, 2] * wz
        nx = I[0, 0] * dx + I[0, 1] * dy + I[0, 2] * dz + wy * Iwz - wz * Iwy
        ny = I[1, 0] * dx + I[1, 1] * dy + I[1, 2] * dz + wz * Iwx - wx * Iwz
        nz = I[2, 0] * dx + I[2, 1] * dy + I[2, 2] * dz + wx * Iwy - wy * Iwx
        for j in range(n):
            jwx, jwy, jwz = Jw[s, 0, j], Jw[s, 1, j], Jw[s, 2, j]
            # Jv of the centre: Jv of the origin + Jw x r
            jvx = Jv[s, 0, j] + jwy * rz - jwz * ry
            jvy = Jv[s, 1, j] + jwz * rx - jwx * rz
            jvz = Jv[s, 2, j] + jwx * ry - jwy * rx
            tau[j] += (jvx * fx + jvy * fy + jvz * fz) + (jwx * nx + jwy * ny + jwz * nz)
    return tau


@njit(**_OPTS)
def coupled_mass_matrix(parent, pre_R, pre_p, post_R, post_p, coeff, offset, body_step,
                        body_mass, body_com, body_inertia, q):
    """M(q), column j = ID(q, 0, e_j, g = 0) (001 section 9.3.1), symmetrised."""
    n = q.shape[0]
    M = np.empty((n, n))
    zero = np.zeros(n)
    e = np.zeros(n)
    g0 = np.zeros(3)
    for j in range(n):
        e[j] = 1.0
        col = coupled_rnea(parent, pre_R, pre_p, post_R, post_p, coeff, offset, body_step,
                           body_mass, body_com, body_inertia, q, zero, e, g0)
        e[j] = 0.0
        for i in range(n):
            M[i, j] = col[i]
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (M[i, j] + M[j, i])
            M[i, j] = v
            M[j, i] = v
    return M


@njit(**_OPTS)
def coupled_point_bias(parent, pre_R, pre_p, post_R, post_p, coeff, offset, q, qd, step,
                       point_offset):
    """Jdot qd (6,): [a; wd] of a point fixed to step ``step``'s frame (``point_offset`` in it,
    m) when qdd = 0, gravity off (4.17), (6.8)."""
    n = q.shape[0]
    R, o, w, wd, acc, Jw, Jv = tree_motion(parent, pre_R, pre_p, post_R, post_p, coeff, offset,
                                           q, qd, np.zeros(n), np.zeros(3))
    rx = R[step, 0, 0] * point_offset[0] + R[step, 0, 1] * point_offset[1] + R[step, 0, 2] * point_offset[2]
    ry = R[step, 1, 0] * point_offset[0] + R[step, 1, 1] * point_offset[1] + R[step, 1, 2] * point_offset[2]
    rz = R[step, 2, 0] * point_offset[0] + R[step, 2, 1] * point_offset[1] + R[step, 2, 2] * point_offset[2]
    wx, wy, wz = w[step, 0], w[step, 1], w[step, 2]
    dx, dy, dz = wd[step, 0], wd[step, 1], wd[step, 2]
    tx, ty, tz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
    out = np.empty(6)
    out[0] = acc[step, 0] + dy * rz - dz * ry + wy * tz - wz * ty
    out[1] = acc[step, 1] + dz * rx - dx * rz + wz * tx - wx * tz
    out[2] = acc[step, 2] + dx * ry - dy * rx + wx * ty - wy * tx
    out[3], out[4], out[5] = dx, dy, dz
    return out
