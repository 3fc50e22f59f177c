"""Dynamics of a coupled chain with loop bodies, in the actuated joints' coordinates.

tau = M(q) qdd + V(q, qd) + G(q) (seed 000, (4.8); 001, (5.16)), q the actuated joints
(motor side of the coupling, N*m at the joint output), every body counted: the DH chain's
links and the loop's bodies (crank, coupler). Projected Newton-Euler (Kane's form): each
body's Newton-Euler wrench at its centre of mass, mapped by its Jacobians with respect to q,

    tau = sum_b  Jv_b^T m_b (a_b - g) + Jw_b^T (I_b wd_b + w_b x I_b w_b),
    M   = sum_b  m_b Jv_b^T Jv_b + Jw_b^T I_b Jw_b,

with I_b = R_b I_b' R_b^T in the base frame; a body its motor turns alone carries that drive's
rotor, N^2 J_m about the joint's axis (``drive.rotor_inertia``,
:func:`~umis_control.model.coupled_chain.chain_tree`). This is the Lagrange model the seed sets out
(4.1)-(4.9) with tau = M qdd + h + dU/dq (the sign of its Q_i corrected, reference 6), and,
for a serial standard-DH arm with G = I, the same numbers as Newton-Euler (5.3)-(5.13).
Because the coupling is linear, tau = G^T tau_s holds for the chain's own links.

This is the reference, pure numpy (about 2.5 ms a call); :mod:`_coupled_kernels` compiles the
same sums for the hot path (the public functions of :mod:`dynamics` call it).
"""
from __future__ import annotations

import numpy as np

from .coupled_chain import chain_motion, chain_tree
from .robot import RobotModel

__all__ = ['coupled_inverse_dynamics', 'coupled_mass_matrix', 'coupled_potential_energy',
           'body_centres']


def _bodies(model: RobotModel, motion):
    """(mass, centre of mass (base frame), Jv of the centre, Jw, inertia in the base frame,
    w, wd, a of the centre) per body."""
    for body in chain_tree(model).bodies:
        k = body.step
        R = motion.rotation[k]
        r = R @ body.center_of_mass
        w, wd = motion.angular_velocity[k], motion.angular_acceleration[k]
        Jw = motion.angular_jacobian[k]
        Jv = motion.linear_jacobian[k] + np.cross(Jw.T, r).T
        a = motion.acceleration[k] + np.cross(wd, r) + np.cross(w, np.cross(w, r))
        yield (body.mass, motion.origin[k] + r, Jv, Jw, R @ body.total_inertia @ R.T, w, wd, a)


def coupled_inverse_dynamics(model: RobotModel, q, qd, qdd, gravity: bool = True) -> np.ndarray:
    """tau (N*m per actuated joint) = M qdd + V + G, without friction. Arrays not checked."""
    base = -model.gravity if gravity else None          # (5.8): the base accelerates at -g
    motion = chain_motion(model, q, qd, qdd, base)
    tau = np.zeros(model.dof)
    for mass, _, Jv, Jw, inertia, w, wd, a in _bodies(model, motion):
        tau += Jv.T @ (mass * a) + Jw.T @ (inertia @ wd + np.cross(w, inertia @ w))
    return tau


def coupled_mass_matrix(model: RobotModel, q) -> np.ndarray:
    """M(q) (dof x dof), symmetric positive definite, in the actuated joints' coordinates."""
    motion = chain_motion(model, q)
    M = np.zeros((model.dof, model.dof))
    for mass, _, Jv, Jw, inertia, *_ in _bodies(model, motion):
        M += mass * Jv.T @ Jv + Jw.T @ inertia @ Jw
    return 0.5 * (M + M.T)


def body_centres(model: RobotModel, q) -> list:
    """(name, mass (kg), centre of mass (m, base frame)) of every body: links, then loop bodies."""
    names = ([l.name for l in model.description.links]
             + [b.name for b in model.description.loop_bodies])
    motion = chain_motion(model, q)
    return [(name, mass, centre) for name, (mass, centre, *_) in
            zip(names, _bodies(model, motion))]


def coupled_potential_energy(model: RobotModel, q) -> float:
    """U = -sum_b m_b g . c_b (J), zero at the base origin; dU/dq = G(q) (4.5), (4.9)."""
    return float(-sum(mass * (model.gravity @ centre)
                      for _, mass, centre in body_centres(model, q)))
