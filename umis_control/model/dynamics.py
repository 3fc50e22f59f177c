"""Rigid-body dynamics (001 chapter 5): tau = M(q) qdd + V(q, qd) + G(q) + F(qd) (5.23).

One Newton-Euler routine (5.3-5.13) and, from it, M, V and G by zeroing terms (seed
section 9.3.1). Friction is a separate term (5.17-5.22). Torques in N*m at the joint output.
"""
from __future__ import annotations

import numpy as np

from . import _kernels
from .kinematics import forward_kinematics
from .robot import RobotModel, check_joint_vector

__all__ = ['inverse_dynamics', 'mass_matrix', 'coriolis_centrifugal', 'gravity_torque',
           'friction_torque', 'forward_dynamics', 'kinetic_energy', 'potential_energy']

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


def _base_acc(model: RobotModel, gravity: bool) -> np.ndarray:
    return -model.gravity if gravity else _ZERO3


def inverse_dynamics(model: RobotModel, q, qd, qdd, gravity: bool = True) -> np.ndarray:
    """tau = M qdd + V + G (5.16) by Newton-Euler; without friction."""
    q = check_joint_vector(model, q, 'q')
    qd = check_joint_vector(model, qd, 'qd')
    qdd = check_joint_vector(model, qdd, 'qdd')
    return _kernels.rnea(model.alpha, model.a, model.d, model.mass,
                         model.center_of_mass, model.inertia, q, qd, qdd,
                         _base_acc(model, gravity))


def mass_matrix(model: RobotModel, q) -> np.ndarray:
    """M(q), symmetric positive definite (dof x dof)."""
    q = check_joint_vector(model, q, 'q')
    return _kernels.mass_matrix(model.alpha, model.a, model.d, model.mass,
                                model.center_of_mass, model.inertia, q)


def coriolis_centrifugal(model: RobotModel, q, qd) -> np.ndarray:
    """V(q, qd) = ID(q, qd, 0, g = 0)."""
    return inverse_dynamics(model, q, qd, np.zeros(model.dof), gravity=False)


def gravity_torque(model: RobotModel, q) -> np.ndarray:
    """G(q) = ID(q, 0, 0, g)."""
    zero = np.zeros(model.dof)
    return inverse_dynamics(model, q, zero, zero, gravity=True)


def friction_torque(model: RobotModel, qd) -> np.ndarray:
    """F(qd) = c sign(qd) + mu qd with direction-dependent c, mu (5.19)-(5.22).

    u_{-1}(0) = 0 (5.22): at qd = 0 exactly the friction torque is 0 (static friction is
    the plant's business, not this model's).
    """
    qd = check_joint_vector(model, qd, 'qd')
    k = model.friction_coefficients
    positive, negative = qd > 0.0, qd < 0.0
    coulomb = np.where(positive, k[:, 0], 0.0) - np.where(negative, k[:, 1], 0.0)
    viscous = np.where(positive, k[:, 2], 0.0) + np.where(negative, k[:, 3], 0.0)
    return coulomb + viscous * qd


def forward_dynamics(model: RobotModel, q, qd, tau, gravity: bool = True,
                     friction: bool = False) -> np.ndarray:
    """qdd = M^-1 (tau - V - G - F) (5.24)."""
    tau = check_joint_vector(model, tau, 'tau')
    q = check_joint_vector(model, q, 'q')
    qd = check_joint_vector(model, qd, 'qd')
    bias = _kernels.rnea(model.alpha, model.a, model.d, model.mass,
                         model.center_of_mass, model.inertia, q, qd, np.zeros(model.dof),
                         _base_acc(model, gravity))
    if friction:
        bias = bias + friction_torque(model, qd)
    return np.linalg.solve(mass_matrix(model, q), tau - bias)


def kinetic_energy(model: RobotModel, q, qd) -> float:
    """0.5 qd^T M(q) qd (J)."""
    qd = check_joint_vector(model, qd, 'qd')
    return float(0.5 * qd @ mass_matrix(model, q) @ qd)


def potential_energy(model: RobotModel, q) -> float:
    """Gravitational potential energy -sum m_i g . p_ci (J), zero at the base origin."""
    frames = forward_kinematics(model, q)
    energy = 0.0
    for i in range(model.dof):
        T = frames[i + 1]
        p = T[:3, :3] @ model.center_of_mass[i] + T[:3, 3]
        energy -= model.mass[i] * float(model.gravity @ p)
    return energy
