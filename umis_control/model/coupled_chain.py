"""Kinematics of an arm whose motors drive its DH chain through a coupling, with loop bodies.

The general case behind every description that is not a plain standard-DH serial arm:

- the DH table (standard or modified, ``kinematics.convention``) is a serial-equivalent
  chain whose variables are q_s = G q, q being the actuated joints (``kinematics.coupling``;
  seed 000: alpha = theta_3 - theta_2 at a parallelogram's passive elbow);
- bodies of a closed loop (``loop_bodies``: a crank, a coupler) hang off a frame of that
  chain through their own steps Rx(alpha) Tx(a) Rz(theta) Tz(d), each theta an offset plus
  a linear combination of q.

Every body is then a node of one tree of revolute steps whose angles are linear in q, and
one forward recursion gives poses, velocities, accelerations and the Jacobians d(v, w)/dq
of every node. Frames are in the base frame (frame 0, z up), metres; Jacobians are
geometric ([v; w], not Euler rates) and taken with respect to the actuated joints q.
Pure numpy: correctness first (the standard-DH serial arm keeps its numba kernels).
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .description_records import DHConvention
from .errors import ModelError
from .robot import RobotModel

__all__ = ['ChainMotion', 'chain_tree', 'chain_motion', 'chain_frames', 'serial_coordinates',
           'point_jacobian', 'point_bias_acceleration', 'violated_stops', 'block_measures']


def _rot_x(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class _Step:
    """One revolute step: (pre_R, pre_p), then Rz(theta) about the new z, then (post_R, post_p).

    theta = offset + coefficients . q. Modified DH: pre = Rx(alpha) Tx(a), post = Tz(d);
    standard DH: pre = I, post = Tz(d) Tx(a) Rx(alpha).
    """
    parent: int                      # index of the parent step, -1: the base
    pre_rotation: np.ndarray
    pre_translation: np.ndarray
    post_rotation: np.ndarray
    post_translation: np.ndarray
    coefficients: np.ndarray         # (dof,)
    offset: float


@dataclass(frozen=True)
class _Body:
    step: int                        # the step whose frame carries the body
    mass: float
    center_of_mass: np.ndarray       # in that frame (m)
    inertia: np.ndarray              # about the centre of mass, in that frame (kg*m^2)
    rotor: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # N^2 J_m u u^T, u the axis

    @property
    def total_inertia(self) -> np.ndarray:
        """The body's and its rotor's inertia (kg*m^2): what the dynamics take."""
        return self.inertia + self.rotor


@dataclass(frozen=True)
class ChainTree:
    """Steps 0..dof-1 are the DH chain (step i: frame i + 1), then the loop bodies' steps.

    ``pre``, ``post``: the chain's steps' fixed parts as 4x4 transforms, for the poses alone.
    """
    steps: tuple
    bodies: tuple                    # the links 1..dof, then the loop bodies
    pre: tuple
    post: tuple


def _dh_step(convention: DHConvention, alpha: float, a: float, d: float, parent: int,
             coefficients, offset: float = 0.0) -> _Step:
    if convention is DHConvention.MODIFIED:
        return _Step(parent, _rot_x(alpha), np.array([a, 0.0, 0.0]), np.eye(3),
                     np.array([0.0, 0.0, d]), np.asarray(coefficients, dtype=float), offset)
    return _Step(parent, np.eye(3), np.zeros(3), _rot_x(alpha), np.array([a, 0.0, d]),
                 np.asarray(coefficients, dtype=float), offset)


_TREES: 'weakref.WeakKeyDictionary[RobotModel, ChainTree]' = weakref.WeakKeyDictionary()


def chain_tree(model: RobotModel) -> ChainTree:
    """The model's tree of steps and bodies, built once per model."""
    tree = _TREES.get(model)
    if tree is not None:
        return tree
    convention = model.description.kinematics.convention
    steps = [_dh_step(convention, model.alpha[i], model.a[i], model.d[i], i - 1,
                      model.coupling[i]) for i in range(model.dof)]
    bodies = [_Body(i, float(model.mass[i]), model.center_of_mass[i], model.inertia[i])
              for i in range(model.dof)]
    for body in model.description.loop_bodies:
        parent = body.from_frame - 1
        for s in body.steps:
            steps.append(_dh_step(DHConvention.MODIFIED, s.alpha, s.a, s.d, parent,
                                  s.coefficients, s.theta_offset))
            parent = len(steps) - 1
        bodies.append(_Body(parent, body.mass, np.array(body.center_of_mass),
                            np.array(body.inertia)))
    bodies = _with_rotors(model, steps, bodies)
    chain = steps[:model.dof]
    tree = ChainTree(tuple(steps), tuple(bodies),
                     tuple(_homogeneous(s.pre_rotation, s.pre_translation) for s in chain),
                     tuple(_homogeneous(s.post_rotation, s.post_translation) for s in chain))
    _TREES[model] = tree
    return tree


def _with_rotors(model: RobotModel, steps: list, bodies: list) -> list:
    """Each drive's rotor (``drive.rotor_inertia`` J_m, ratio N) on the body its motor turns
    alone (the first step whose angle is q_j, coefficients e_j: the DH link, or seed 000's
    crank), about that joint's axis u: N^2 J_m u u^T, the rotor reflected to the joint and
    turning with that body. The kinetic energy 1/2 N^2 J_m (w . u)^2 is 1/2 N^2 J_m qd_j^2
    when the body's rate along its axis is qd_j alone (axes perpendicular to every axis before
    them); otherwise its cross terms are N times the real rotor's (N J_m)."""
    reflected = model.reflected_inertia
    if reflected is None or not reflected.any():
        return bodies
    carried = {b.step: i for i, b in enumerate(bodies)}
    out = list(bodies)
    for j, inertia in enumerate(reflected):
        if inertia <= 0.0:
            continue
        unit = np.zeros(model.dof)
        unit[j] = 1.0
        k = next((k for k, s in enumerate(steps) if k in carried
                  and np.array_equal(s.coefficients, unit)), None)
        if k is None:
            raise ModelError(f'{model.description.source}: joints.{model.joint_names[j]}.drive.'
                             'rotor_inertia: no body turns with this motor alone (a joint '
                             'whose angle is this motor\'s q) to carry the rotor')
        u = steps[k].post_rotation.T @ np.array([0.0, 0.0, 1.0])   # the axis, in the body's frame
        b = out[carried[k]]
        out[carried[k]] = _Body(b.step, b.mass, b.center_of_mass, b.inertia,
                                inertia * np.outer(u, u))
    return out


class ChainMotion(NamedTuple):
    """Per step k (base frame): the frame's rotation R (k,3,3) and origin o (k,3); angular
    velocity w and acceleration wd; the origin's acceleration a (including the base's);
    Jacobians Jw, Jv (k,3,dof) of w and of the origin's velocity with respect to q."""
    rotation: np.ndarray
    origin: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray
    acceleration: np.ndarray
    angular_jacobian: np.ndarray
    linear_jacobian: np.ndarray


def chain_motion(model: RobotModel, q, qd=None, qdd=None, base_acceleration=None) -> ChainMotion:
    """The forward recursion over every step of the tree.

    ``base_acceleration``: of frame 0 (m/s^2), -gravity for Newton-Euler (5.8); default 0.
    Float arrays of length dof, not checked.
    """
    tree = chain_tree(model)
    n, k = model.dof, len(tree.steps)
    q = np.asarray(q, dtype=float)
    qd = np.zeros(n) if qd is None else np.asarray(qd, dtype=float)
    qdd = np.zeros(n) if qdd is None else np.asarray(qdd, dtype=float)
    a0 = np.zeros(3) if base_acceleration is None else np.asarray(base_acceleration, dtype=float)
    R, o = np.empty((k, 3, 3)), np.empty((k, 3))
    w, wd, acc = np.empty((k, 3)), np.empty((k, 3)), np.empty((k, 3))
    Jw, Jv = np.empty((k, 3, n)), np.empty((k, 3, n))
    zero3, zero_j = np.zeros(3), np.zeros((3, n))
    for i, s in enumerate(tree.steps):
        if s.parent < 0:
            Rp, op, wp, wdp, ap, Jwp, Jvp = np.eye(3), zero3, zero3, zero3, a0, zero_j, zero_j
        else:
            p = s.parent
            Rp, op, wp, wdp, ap, Jwp, Jvp = R[p], o[p], w[p], wd[p], acc[p], Jw[p], Jv[p]
        theta = s.offset + s.coefficients @ q
        rate, rate_dot = s.coefficients @ qd, s.coefficients @ qdd
        R_axis = Rp @ s.pre_rotation
        o_axis = op + Rp @ s.pre_translation
        z = R_axis[:, 2]
        R_turned = R_axis @ _rot_z(theta)
        R[i] = R_turned @ s.post_rotation
        o[i] = o_axis + R_turned @ s.post_translation
        w[i] = wp + rate * z
        wd[i] = wdp + rate_dot * z + rate * np.cross(wp, z)
        r1, r2 = o_axis - op, o[i] - o_axis
        a_axis = ap + np.cross(wdp, r1) + np.cross(wp, np.cross(wp, r1))
        acc[i] = a_axis + np.cross(wd[i], r2) + np.cross(w[i], np.cross(w[i], r2))
        Jw[i] = Jwp + np.outer(z, s.coefficients)
        Jv[i] = (Jvp + np.cross(Jwp.T, o[i] - op).T
                 + np.outer(np.cross(z, r2), s.coefficients))
    return ChainMotion(R, o, w, wd, acc, Jw, Jv)


def serial_coordinates(model: RobotModel, q) -> np.ndarray:
    """q_s = G q: the DH table's variables from the actuated joints (rad)."""
    return model.coupling @ np.asarray(q, dtype=float)


def _homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation, translation
    return T


def chain_frames(model: RobotModel, q) -> np.ndarray:
    """The stack of :func:`~umis_control.model.kinematics.forward_kinematics`: (dof + 2, 4, 4).

    Index 0 the base, i the DH frame i (link i; modified DH: the frame of joint i's axis),
    dof the flange, the last the tool point. q: the actuated joints, not checked.
    """
    tree = chain_tree(model)
    n = model.dof
    theta = model.coupling @ np.asarray(q, dtype=float)        # q_s = G q (no offsets on the chain)
    frames = np.empty((n + 2, 4, 4))
    frames[0] = np.eye(4)
    turn = np.eye(4)
    for i in range(n):
        c, s = math.cos(theta[i]), math.sin(theta[i])
        turn[0, 0], turn[0, 1], turn[1, 0], turn[1, 1] = c, -s, s, c
        frames[i + 1] = frames[i] @ tree.pre[i] @ turn @ tree.post[i]
    frames[n + 1] = frames[n] @ model.tool_transform
    return frames


def point_jacobian(model: RobotModel, frames: np.ndarray, point) -> np.ndarray:
    """J (6 x dof), base frame, of ``point`` (m, base frame) fixed to the last link:
    [v; w] = J qd with qd the actuated joints' rates, J = J_s G.

    ``frames``: :func:`chain_frames`. Joint i of the chain turns about z of DH frame i
    (modified DH) or i - 1 (standard DH), through that frame's origin.
    """
    n = model.dof
    axes = frames[1:n + 1] if model.description.kinematics.convention is DHConvention.MODIFIED \
        else frames[:n]
    z, o = axes[:, :3, 2], axes[:, :3, 3]
    J_serial = np.vstack([np.cross(z, np.asarray(point, dtype=float) - o).T, z.T])
    return J_serial @ model.coupling


def point_bias_acceleration(model: RobotModel, q, qd, point_offset) -> np.ndarray:
    """Jdot qd (6,): [a; wd] of a point fixed to the last link when qdd = 0, gravity off.

    ``point_offset``: the point in the last DH frame (m).
    """
    motion = chain_motion(model, q, qd)
    last = model.dof - 1
    w, wd = motion.angular_velocity[last], motion.angular_acceleration[last]
    r = motion.rotation[last] @ np.asarray(point_offset, dtype=float)
    a = motion.acceleration[last] + np.cross(wd, r) + np.cross(w, np.cross(w, r))
    return np.concatenate([a, wd])


def violated_stops(model: RobotModel, q) -> tuple:
    """Names of the stops q violates: actuated joints' limits, then the passive stops on q_s."""
    q = np.asarray(q, dtype=float)
    inside = model.within_limits(q)
    names = [n for n, ok in zip(model.joint_names, inside) if not ok]
    q_s = serial_coordinates(model, q)
    names += [p.name for p in model.description.kinematics.passive_limits
              if not p.min <= q_s[p.index] <= p.max]
    return tuple(names)


class BlockMeasures(NamedTuple):
    """det B (m^3) and det E of J = [[B, 0], [D, E]] at the wrist centre (seed 000, 3.25)."""
    arm: float
    wrist: float


def block_measures(model: RobotModel, q, wrist_centre_frame: int) -> BlockMeasures:
    """det J = det B det E of an arm whose last three joints do not move the wrist centre.

    B = d(P)/d(q_1, q_2, q_3), the position rows of the first three columns; E the angular
    rows of the last three. ``wrist_centre_frame``: the DH frame whose origin is P.
    """
    frames = chain_frames(model, q)
    J = point_jacobian(model, frames, frames[wrist_centre_frame, :3, 3])
    return BlockMeasures(float(np.linalg.det(J[:3, :3])), float(np.linalg.det(J[3:, 3:])))
