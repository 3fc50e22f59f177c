"""Rigid-body dynamics (001 chapter 5): tau = M(q) qdd + V(q, qd) + G(q) + F(qd) (5.23).

One Newton-Euler routine (5.3-5.13) and, from it, M, V and G by zeroing terms (seed
section 9.3.1). Friction is a separate term (5.17-5.22). Torques in N*m at the joint output.

The functions check their arguments. For a loop that checked them once, a
:class:`DynamicsWorkspace` made once from the model (Pinocchio's data next to its model)
gives the same numbers, bit for bit, without the checks.
"""
from __future__ import annotations

import numpy as np

from . import _coupled_kernels, _kernels, coupled_dynamics
from .kinematics import forward_kinematics
from .robot import RobotModel, check_joint_vector

__all__ = ['inverse_dynamics', 'inverse_dynamics_many', 'mass_matrix', 'coriolis_centrifugal',
           'gravity_torque',
           'friction_torque', 'friction_torque_unchecked', 'forward_dynamics', 'kinetic_energy',
           'potential_energy', 'base_acceleration', 'DynamicsWorkspace']

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


def base_acceleration(model: RobotModel, gravity: bool = True) -> np.ndarray:
    """Acceleration of frame 0 that Newton-Euler starts from (m/s^2): -gravity (5.8), or 0."""
    return -model.gravity if gravity else _ZERO3


def inverse_dynamics(model: RobotModel, q, qd, qdd, gravity: bool = True) -> np.ndarray:
    """tau = M qdd + V + G (5.16) by Newton-Euler; without friction."""
    q = check_joint_vector(model, q, 'q')
    qd = check_joint_vector(model, qd, 'qd')
    qdd = check_joint_vector(model, qdd, 'qdd')
    if not model.is_standard_serial:        # actuated joints' torques, loop bodies included
        return _coupled_kernels.tree_arrays(model).rnea(q, qd, qdd,
                                                        base_acceleration(model, gravity))
    return _kernels.rnea(model.alpha, model.a, model.d, model.mass,
                         model.center_of_mass, model.inertia, q, qd, qdd,
                         base_acceleration(model, gravity))


def inverse_dynamics_many(model: RobotModel, Q, QD, QDD, gravity: bool = True) -> np.ndarray:
    """:func:`inverse_dynamics` of every row of Q, QD, QDD (N, dof): torques (N, dof).

    The same numbers as one call per row, bit for bit."""
    rows = []
    for X, what in ((Q, 'q'), (QD, 'qd'), (QDD, 'qdd')):
        X = np.ascontiguousarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != model.dof or not np.isfinite(X).all():
            raise ValueError(f'{what}: expected finite rows of {model.dof} joint values, '
                             f'got shape {X.shape}')
        rows.append(X)
    if not rows[0].shape == rows[1].shape == rows[2].shape:
        raise ValueError('q, qd, qdd: expected the same number of rows')
    if not model.is_standard_serial:          # a coupled chain: the generic one, row by row
        return np.array([inverse_dynamics(model, *r, gravity=gravity) for r in zip(*rows)])
    return _kernels.rnea_rows(model.alpha, model.a, model.d, model.mass, model.center_of_mass,
                              model.inertia, *rows, base_acceleration(model, gravity))


def mass_matrix(model: RobotModel, q) -> np.ndarray:
    """M(q), symmetric positive definite (dof x dof)."""
    q = check_joint_vector(model, q, 'q')
    if not model.is_standard_serial:
        return _coupled_kernels.tree_arrays(model).mass_matrix(q)
    return _kernels.mass_matrix(model.alpha, model.a, model.d, model.mass,
                                model.center_of_mass, model.inertia, q)


def coriolis_centrifugal(model: RobotModel, q, qd) -> np.ndarray:
    """V(q, qd) = ID(q, qd, 0, g = 0)."""
    return inverse_dynamics(model, q, qd, np.zeros(model.dof), gravity=False)


def gravity_torque(model: RobotModel, q) -> np.ndarray:
    """G(q) = ID(q, 0, 0, g)."""
    zero = np.zeros(model.dof)
    return inverse_dynamics(model, q, zero, zero, gravity=True)


def friction_torque(model: RobotModel, qd, *, viscous: bool = True) -> np.ndarray:
    """F(qd) = c sign(qd) + mu qd with direction-dependent c, mu (5.19)-(5.22).

    ``viscous=False``: the Coulomb term alone (5.18), what the seed's robot compensated.
    u_{-1}(0) = 0 (5.22): at qd = 0 exactly the friction torque is 0 (static friction is
    the plant's business, not this model's).
    """
    return friction_torque_unchecked(model, check_joint_vector(model, qd, 'qd'), viscous=viscous)


def friction_torque_unchecked(model: RobotModel, qd: np.ndarray, *,
                              viscous: bool = True) -> np.ndarray:
    """:func:`friction_torque` of a float array of length dof, not checked (the hot path)."""
    k = model.friction_coefficients
    return _friction(k[:, 0], k[:, 1], k[:, 2], k[:, 3], qd, viscous)


def _friction(coulomb_positive, coulomb_negative, viscous_positive, viscous_negative,
              qd: np.ndarray, viscous: bool) -> np.ndarray:
    """The friction model, written once: T_sp, T_sn (N*m), T_vp, T_vn (N*m*s/rad) per joint."""
    positive, negative = qd > 0.0, qd < 0.0
    coulomb = np.where(positive, coulomb_positive, 0.0) - np.where(negative, coulomb_negative, 0.0)
    if not viscous:
        return coulomb                                                              # (5.18)
    mu = np.where(positive, viscous_positive, 0.0) + np.where(negative, viscous_negative, 0.0)
    return coulomb + mu * qd                                                        # (5.19)


def forward_dynamics(model: RobotModel, q, qd, tau, gravity: bool = True,
                     friction: bool = False) -> np.ndarray:
    """qdd = M^-1 (tau - V - G - F) (5.24)."""
    tau = check_joint_vector(model, tau, 'tau')
    q = check_joint_vector(model, q, 'q')
    qd = check_joint_vector(model, qd, 'qd')
    if not model.is_standard_serial:
        bias = _coupled_kernels.tree_arrays(model).rnea(q, qd, np.zeros(model.dof),
                                                        base_acceleration(model, gravity))
    else:
        bias = _kernels.rnea(model.alpha, model.a, model.d, model.mass,
                             model.center_of_mass, model.inertia, q, qd, np.zeros(model.dof),
                             base_acceleration(model, gravity))
    if friction:
        bias = bias + friction_torque(model, qd)
    return np.linalg.solve(mass_matrix(model, q), tau - bias)


def kinetic_energy(model: RobotModel, q, qd) -> float:
    """0.5 qd^T M(q) qd (J)."""
    qd = check_joint_vector(model, qd, 'qd')
    return float(0.5 * qd @ mass_matrix(model, q) @ qd)


def potential_energy(model: RobotModel, q) -> float:
    """Gravitational potential energy -sum m_i g . p_ci (J), zero at the base origin."""
    if not model.is_standard_serial:        # the loop bodies too
        return coupled_dynamics.coupled_potential_energy(model, check_joint_vector(model, q))
    frames = forward_kinematics(model, q)
    energy = 0.0
    for i in range(model.dof):
        T = frames[i + 1]
        p = T[:3, :3] @ model.center_of_mass[i] + T[:3, 3]
        energy -= model.mass[i] * float(model.gravity @ p)
    return energy


class DynamicsWorkspace:
    """The dynamics of one model for a hot loop: made once, no checks per call.

    Pinocchio's model/data split: the model stays immutable; the workspace binds the arrays
    the kernels take and the gravity base acceleration (5.8). Arguments must be float arrays
    of length dof (checked once by the caller); results equal :func:`inverse_dynamics` and
    :func:`friction_torque` bit for bit.
    """
    __slots__ = ('model', 'gravity_base_acceleration', '_alpha', '_a', '_d', '_mass', '_com',
                 '_inertia', '_sp', '_sn', '_vp', '_vn')

    def __new__(cls, model: RobotModel):
        if cls is DynamicsWorkspace and not model.is_standard_serial:
            cls = _CoupledDynamicsWorkspace     # a coupled chain or loop bodies: no kernels
        return object.__new__(cls)

    def __init__(self, model: RobotModel):
        self.model = model
        self.gravity_base_acceleration = base_acceleration(model, True)
        self._alpha, self._a, self._d = model.alpha, model.a, model.d
        self._mass, self._com, self._inertia = model.mass, model.center_of_mass, model.inertia
        # the friction columns T_sp, T_sn, T_vp, T_vn, sliced once
        self._sp, self._sn, self._vp, self._vn = (
            np.ascontiguousarray(model.friction_coefficients[:, i]) for i in range(4))

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """tau = M(q) qdd + V(q, qd) + G(q) (5.16), gravity on, without friction (N*m)."""
        return _kernels.rnea(self._alpha, self._a, self._d, self._mass, self._com, self._inertia,
                             q, qd, qdd, self.gravity_base_acceleration)

    def friction_torque(self, qd: np.ndarray, *, viscous: bool = True) -> np.ndarray:
        """F(qd) (5.18) or (5.19), as :func:`friction_torque_unchecked`."""
        return _friction(self._sp, self._sn, self._vp, self._vn, qd, viscous)


class _CoupledDynamicsWorkspace(DynamicsWorkspace):
    """The workspace of a coupled chain: the same interface, the compiled tree kernel
    (:mod:`_coupled_kernels`; :mod:`coupled_dynamics` is its pure reference)."""
    __slots__ = ('_tree',)

    def __init__(self, model: RobotModel):
        super().__init__(model)
        self._tree = _coupled_kernels.tree_arrays(model)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return self._tree.rnea(q, qd, qdd, self.gravity_base_acceleration)
