"""Control laws of the control PC, without ROS (001 chapter 7, §10.2, §10.4.3).

* :class:`ComputedTorque`: tau = M(q) tau' + V(q, qd) + G(q) + F (7.1)-(7.3), with
  tau' = qdd_d + Kv E' + Kp E (7.5), (7.7), and, with integral gains, + Ki int E (7.18)
  (the PID variant, with anti-windup). M tau' + V + G is one Newton-Euler pass with
  qdd = tau'. Friction compensation: none (the seed's simulation, §9.3), Coulomb (the
  robot, §10.2, eq. 5.18) or full (Coulomb and viscous, 5.19).
* :class:`IndependentPID`: the baseline of §10.4.3, one PID per axis with no model, gains in
  N*m per rad: the acceleration gains scaled by each axis's inertia M_ii at the start.

Every law saturates its output to the axis torque limits (table XI.1). Anti-windup: the
integral stops growing while the output is saturated in the error's direction, and is
clamped to ``integral_limit`` (its contribution, in the law's units).
"""
from __future__ import annotations

import numpy as np

from umis_control.model import _kernels
from umis_control.model.dynamics import _base_acc
from umis_control.model.robot import RobotModel

from .gains import Gains

__all__ = ['FRICTION_COMPENSATIONS', 'ControlLaw', 'ComputedTorque', 'IndependentPID']

FRICTION_COMPENSATIONS = ('none', 'coulomb', 'full')


class ControlLaw:
    """Common part: saturation, integral with anti-windup, fixed period."""
    name = 'law'

    def __init__(self, model: RobotModel, gains: Gains, period: float, integral_limit=np.inf):
        if not period > 0:
            raise ValueError(f'control law: period must be > 0 s, got {period!r}')
        self.model, self.gains, self.period = model, gains, float(period)
        self.limits = model.effort_limits.copy()
        self.integral = np.zeros(model.dof)         # int E dt (rad s)
        self.integral_limit = np.broadcast_to(np.asarray(integral_limit, dtype=float),
                                              (model.dof,)).copy()
        self.saturated = np.zeros(model.dof, dtype=bool)

    def reset(self):
        self.integral[:] = 0.0
        self.saturated[:] = False

    def _integrate(self, e: np.ndarray, scale: np.ndarray):
        ki = self.gains.ki
        if not np.any(ki):
            return np.zeros_like(e)
        # anti-windup: no integration while saturated and the error pushes further out
        grow = ~(self.saturated & (np.sign(e) == np.sign(self._last_raw)))
        self.integral = np.where(grow, self.integral + e * self.period, self.integral)
        with np.errstate(invalid='ignore', divide='ignore'):
            bound = np.where(ki > 0, self.integral_limit / (ki * scale), np.inf)
        self.integral = np.clip(self.integral, -bound, bound)
        return ki * self.integral

    def _saturate(self, tau: np.ndarray) -> np.ndarray:
        self._last_raw = tau
        self.saturated = np.abs(tau) > self.limits
        return np.clip(tau, -self.limits, self.limits)

    _last_raw = np.zeros(1)


class ComputedTorque(ControlLaw):
    name = 'computed_torque'

    def __init__(self, model: RobotModel, gains: Gains, period: float,
                 friction: str = 'coulomb', friction_velocity: str = 'desired',
                 integral_limit=np.inf):
        super().__init__(model, gains, period, integral_limit)
        if friction not in FRICTION_COMPENSATIONS:
            raise ValueError(f'friction compensation: expected one of {FRICTION_COMPENSATIONS}, '
                             f'got {friction!r}')
        if friction_velocity not in ('desired', 'measured'):
            raise ValueError(f"friction velocity: expected 'desired' or 'measured', got {friction_velocity!r}")
        self.friction, self.friction_velocity = friction, friction_velocity
        if np.any(gains.ki):
            self.name = 'computed_torque_pid'
        self._g = _base_acc(model, True)
        self._ones = np.ones(model.dof)

    def friction_compensation(self, qd: np.ndarray) -> np.ndarray:
        """F of (7.3): Coulomb (5.18) or Coulomb + viscous (5.19), direction dependent."""
        if self.friction == 'none':
            return np.zeros_like(qd)
        k = self.model.friction_coefficients
        positive, negative = qd > 0.0, qd < 0.0
        f = np.where(positive, k[:, 0], 0.0) - np.where(negative, k[:, 1], 0.0)
        if self.friction == 'full':
            f = f + (np.where(positive, k[:, 2], 0.0) + np.where(negative, k[:, 3], 0.0)) * qd
        return f

    def torque(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        m, g = self.model, self.gains
        e = q_d - q                                                              # (7.6)
        tau_prime = qdd_d + g.kv * (qd_d - qd) + g.kp * e                         # (7.7)
        tau_prime = tau_prime + self._integrate(e, self._ones)                   # (7.18)
        tau = _kernels.rnea(m.alpha, m.a, m.d, m.mass, m.center_of_mass, m.inertia,
                            q, qd, tau_prime, self._g)                           # (7.1)-(7.3)
        v_f = qd_d if self.friction_velocity == 'desired' else qd
        return self._saturate(tau + self.friction_compensation(v_f))


class IndependentPID(ControlLaw):
    """tau_i = J_i (Kp e_i + Kv e_i' + Ki int e_i): no model terms (the baseline of §10.4.3).

    ``inertia`` (kg m^2 per axis) turns the acceleration gains into torque gains; the
    integral can be preloaded (``preload``) with a holding torque so that releasing the
    brakes does not drop the arm (bumpless start, as a drive does).
    """
    name = 'independent_pid'

    def __init__(self, model: RobotModel, gains: Gains, period: float, inertia,
                 integral_limit=np.inf):
        super().__init__(model, gains, period, integral_limit)
        self.inertia = np.asarray(inertia, dtype=float).reshape(model.dof)
        if not np.all(self.inertia > 0):
            raise ValueError(f'independent PID: axis inertias must be > 0, got {list(self.inertia)}')

    def preload(self, holding_torque):
        ki = self.gains.ki * self.inertia
        with np.errstate(invalid='ignore', divide='ignore'):
            self.integral = np.where(ki > 0, np.asarray(holding_torque) / ki, 0.0)

    def torque(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        g = self.gains
        e = q_d - q
        tau = self.inertia * (g.kp * e + g.kv * (qd_d - qd)) \
            + self.inertia * self._integrate(e, self.inertia)
        return self._saturate(tau)
