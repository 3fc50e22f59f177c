"""Control laws of the control PC, without ROS (001 chapter 7, §10.2, §10.4.3).

* :class:`ComputedTorque`: tau = M(q) tau' + V(q, qd) + G(q) + F (7.1)-(7.3), with
  tau' = qdd_d + Kv E' + Kp E (7.5), (7.7), and, with integral gains, + Ki int E (7.18)
  (the PID variant, with anti-windup). M tau' + V + G is one Newton-Euler pass with
  qdd = tau'. Friction compensation: none (the seed's simulation, §9.3), Coulomb (the
  robot, §10.2, eq. 5.18) or full (Coulomb and viscous, 5.19).
* :class:`IndependentPID`: the baseline of §10.4.3, one PID per axis with no model, gains in
  N*m per rad: the acceleration gains scaled by each axis's inertia M_ii at the start. With
  ``control.pid_position_gain`` > 0 it is a drive's axis loop instead: a position P loop
  (that gain, 1/s) over a velocity PI loop, no velocity feed-forward.

Every law saturates its output to the axis torque limits (table XI.1). Anti-windup: the
integral stops growing while the output is saturated in the error's direction, and is
clamped to ``integral_limit`` (its contribution, in the law's units).
"""
from __future__ import annotations

import numpy as np

from umis_control.model import DynamicsWorkspace, RobotModel, mass_matrix

from . import _cycle_kernels as kernels
from .choices import FrictionCompensation, FrictionVelocity, choice_values, parse_choice
from .gains import Gains, gains_from_settings, response_time_factor, response_time_pid_gains
from .registry import LawOptions, register_law

__all__ = ['FRICTION_COMPENSATIONS', 'ControlLaw', 'ComputedTorque', 'ComputedTorquePID',
           'IndependentPID']

FRICTION_COMPENSATIONS = choice_values(FrictionCompensation)
_FLOAT = np.dtype(float)


def _vectors(n: int, *xs) -> bool:
    """All of ``xs`` are float arrays of shape (n,): what the compiled laws take as they are."""
    for x in xs:
        if type(x) is not np.ndarray or x.dtype != _FLOAT or x.shape != (n,):
            return False
    return True


class ControlLaw:
    """Common part: saturation, integral with anti-windup, fixed period.

    A law is a subclass with a ``name``, ``torque(q, qd, q_d, qd_d, qdd_d)`` and a class
    method ``build(model, options: LawOptions)``; ``@register_law`` makes it a choice of
    build_law, the controller node and the CLI.

    ``compiled`` (the laws here): ``torque`` is one compiled call
    (:mod:`._cycle_kernels`), equal bit for bit to ``torque_reference``, the numpy code it
    replaces (the reference the tests compare it with); False: ``torque`` is the reference.
    """
    name = 'law'
    compiled = False

    @classmethod
    def build(cls, model: RobotModel, options: LawOptions) -> 'ControlLaw':
        raise NotImplementedError(f'{cls.__name__}.build')

    def __init__(self, model: RobotModel, gains: Gains, period: float, integral_limit=np.inf):
        if not period > 0:
            raise ValueError(f'control law: period must be > 0 s, got {period!r}')
        self.model, self.gains, self.period = model, gains, float(period)
        self.limits = model.effort_limits.copy()
        self.integral = np.zeros(model.dof)         # int E dt (rad s)
        self.integral_limit = np.broadcast_to(np.asarray(integral_limit, dtype=float),
                                              (model.dof,)).copy()
        self.saturated = np.zeros(model.dof, dtype=bool)
        self._raw = np.zeros(model.dof)              # the last unsaturated output (anti-windup)

    def _parameter_table(self, scale=None) -> np.ndarray:
        """The compiled law's constants, one row each (rows named in _cycle_kernels)."""
        m, g = self.model, self.gains
        k = m.friction_coefficients
        rows = [m.alpha, m.a, m.d, m.mass, g.kp, g.kv, g.ki, self.integral_limit, self.limits,
                k[:, 0], k[:, 1], k[:, 2], k[:, 3], np.ones(m.dof) if scale is None else scale]
        table = np.empty((kernels.LAW_ROWS, m.dof))
        for i, row in enumerate(rows):
            table[i] = np.broadcast_to(np.asarray(row, dtype=float), (m.dof,))
        return table

    def reset(self):
        self.integral[:] = 0.0
        self.saturated[:] = False

    def _integrate(self, e: np.ndarray, scale: np.ndarray):
        ki = self.gains.ki
        if not np.any(ki):
            return np.zeros_like(e)
        # anti-windup: no integration while saturated and the error pushes further out
        grow = ~(self.saturated & (np.sign(e) == np.sign(self._raw)))
        self.integral = np.where(grow, self.integral + e * self.period, self.integral)
        with np.errstate(invalid='ignore', divide='ignore'):
            bound = np.where(ki > 0, self.integral_limit / (ki * scale), np.inf)
        self.integral = np.clip(self.integral, -bound, bound)
        return ki * self.integral

    def _saturate(self, tau: np.ndarray) -> np.ndarray:
        self._raw = tau
        self.saturated = np.abs(tau) > self.limits
        return np.clip(tau, -self.limits, self.limits)



@register_law
class ComputedTorque(ControlLaw):
    name = 'computed_torque'

    def __init__(self, model: RobotModel, gains: Gains, period: float,
                 friction: FrictionCompensation = FrictionCompensation.COULOMB,
                 friction_velocity: FrictionVelocity = FrictionVelocity.DESIRED,
                 integral_limit=np.inf):
        super().__init__(model, gains, period, integral_limit)
        self.friction = parse_choice(FrictionCompensation, friction, 'friction compensation')
        self.friction_velocity = parse_choice(FrictionVelocity, friction_velocity,
                                              'friction velocity')
        if np.any(gains.ki):
            self.name = ComputedTorquePID.name
        self._dynamics = DynamicsWorkspace(model)
        self._friction_on = self.friction is not FrictionCompensation.NONE
        self._friction_viscous = self.friction is FrictionCompensation.FULL
        self._friction_from_desired = self.friction_velocity is FrictionVelocity.DESIRED
        self._ones = np.ones(model.dof)
        self._zeros = np.zeros(model.dof)
        # the compiled law (a standard serial chain: the Newton-Euler kernel inlined)
        self.compiled = model.is_standard_serial
        self._table = self._parameter_table()
        self._com, self._inertia = model.center_of_mass, model.inertia
        self._has_ki = bool(np.any(gains.ki))
        self._friction_code = {FrictionCompensation.NONE: kernels.FRICTION_NONE,
                               FrictionCompensation.COULOMB: kernels.FRICTION_COULOMB,
                               FrictionCompensation.FULL: kernels.FRICTION_FULL}[self.friction]

    @classmethod
    def build(cls, model: RobotModel, options: LawOptions) -> 'ComputedTorque':
        """PD gains of ``options.gains`` from the description's control settings."""
        c = model.description.control
        return cls(model, gains_from_settings(options.gains, c, model.dof), options.period,
                   options.friction, options.friction_velocity, integral_limit=c.integral_limit)

    def friction_compensation(self, qd: np.ndarray) -> np.ndarray:
        """F of (7.3): Coulomb (5.18) or Coulomb + viscous (5.19), direction dependent."""
        if not self._friction_on:
            return np.zeros_like(qd)
        return self._dynamics.friction_torque(qd, viscous=self._friction_viscous)

    def torque(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """tau (N*m), saturated (a new array)."""
        if not (self.compiled and _vectors(self.model.dof, q, qd, q_d, qd_d, qdd_d)):
            return self.torque_reference(q, qd, q_d, qd_d, qdd_d)
        return kernels.computed_torque(
            self._table, self._com, self._inertia, self._dynamics.gravity_base_acceleration,
            self._has_ki, self._friction_code, self._friction_from_desired, self.period,
            self.integral, self.saturated, self._raw, q, qd, q_d, qd_d, qdd_d)

    def torque_reference(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """The law in numpy (the reference of the compiled ``torque``)."""
        g = self.gains
        e = q_d - q                                                              # (7.6)
        tau_prime = qdd_d + g.kv * (qd_d - qd) + g.kp * e                         # (7.7)
        tau_prime = tau_prime + self._integrate(e, self._ones)                   # (7.18)
        tau = self._dynamics.inverse_dynamics(q, qd, tau_prime)                  # (7.1)-(7.3)
        if not self._friction_on:
            return self._saturate(tau + self._zeros)     # + 0: as with F = 0, -0.0 becomes 0.0
        v_f = qd_d if self._friction_from_desired else qd
        return self._saturate(tau + self._dynamics.friction_torque(v_f,
                                                                   viscous=self._friction_viscous))


@register_law
class ComputedTorquePID(ComputedTorque):
    """The PID variant (7.18): the PD gains of ``options.gains`` and the integral gains of the
    triple pole of control.pid_response_time (7.19)-(7.20)."""
    name = 'computed_torque_pid'

    @classmethod
    def build(cls, model: RobotModel, options: LawOptions) -> 'ComputedTorquePID':
        c = model.description.control
        g = gains_from_settings(options.gains, c, model.dof)
        pid = response_time_pid_gains(c.pid_response_time, model.dof)
        return cls(model, Gains(g.kp, g.kv, pid.ki, g.method + '+integral'), options.period,
                   options.friction, options.friction_velocity, integral_limit=c.integral_limit)


@register_law
class IndependentPID(ControlLaw):
    """tau_i = J_i (Kp e_i + Kv e_i' + Ki int e_i): no model terms (the baseline of §10.4.3).

    ``inertia`` (kg m^2 per axis) turns the acceleration gains into torque gains; the
    integral can be preloaded (``preload``) with a holding torque so that releasing the
    brakes does not drop the arm (bumpless start, as a drive does).
    """
    name = 'independent_pid'

    def __init__(self, model: RobotModel, gains: Gains, period: float, inertia,
                 integral_limit=np.inf, position_gain: float = 0.0, velocity_response_time: float = 0.0):
        super().__init__(model, gains, period, integral_limit)
        self.inertia = np.asarray(inertia, dtype=float).reshape(model.dof)
        if not np.all(self.inertia > 0):
            raise ValueError(f'independent PID: axis inertias must be > 0, got {list(self.inertia)}')
        # the drive's cascade: velocity command position_gain * e (no feed-forward: the
        # following error of a move is its velocity / position_gain), velocity PI loop with a
        # critically damped double pole whose 5% response time is velocity_response_time
        self.position_gain = float(position_gain)
        if not (np.isfinite(self.position_gain) and self.position_gain >= 0):
            raise ValueError(f'independent PID: position gain must be >= 0 1/s, got {position_gain!r}')
        if self.position_gain > 0:
            if not velocity_response_time > 0:
                raise ValueError('independent PID: the cascade needs a velocity response time > 0 s, '
                                 f'got {velocity_response_time!r}')
            a = response_time_factor(2) / float(velocity_response_time)
            self.velocity_kv, self.velocity_ki = 2.0 * a, a * a
        self.velocity_integral = np.zeros(model.dof)        # int (position_gain e - qd) dt (rad)
        # compiled: the PID (one call, _cycle_kernels.independent_pid); the cascade is numpy
        self.compiled = self.position_gain == 0
        self._table = self._parameter_table(self.inertia)
        self._has_ki = bool(np.any(gains.ki))

    def reset(self):
        super().reset()
        self.velocity_integral[:] = 0.0

    @classmethod
    def build(cls, model: RobotModel, options: LawOptions) -> 'IndependentPID':
        """Gains of the triple pole of control.pid_response_time, scaled by M_ii(q_start)."""
        c = model.description.control
        g = response_time_pid_gains(c.pid_response_time, model.dof)
        if options.q_start is None:
            raise ValueError('independent_pid: needs the start configuration (inertia M_ii)')
        inertia = np.diag(mass_matrix(model, options.q_start)).copy()
        return cls(model, g, options.period, inertia, integral_limit=c.integral_limit * inertia,
                   position_gain=c.pid_position_gain, velocity_response_time=c.pid_response_time)

    def preload(self, holding_torque):
        if self.position_gain > 0:
            self.velocity_integral = np.asarray(holding_torque, dtype=float) / (self.velocity_ki * self.inertia)
            return
        ki = self.gains.ki * self.inertia
        with np.errstate(invalid='ignore', divide='ignore'):
            self.integral = np.where(ki > 0, np.asarray(holding_torque) / ki, 0.0)

    def _cascade_torque(self, q, qd, q_d) -> np.ndarray:
        ev = self.position_gain * (q_d - q) - qd                  # the velocity loop's error
        grow = ~(self.saturated & (np.sign(ev) == np.sign(self._raw)))    # anti-windup
        vi = np.where(grow, self.velocity_integral + ev * self.period, self.velocity_integral)
        # the drive's integrator carries the holding torque: clamped at the axis's torque
        # limit (the PID variant's integral_limit, an acceleration, would not hold the wrist)
        bound = self.limits / (self.velocity_ki * self.inertia)
        self.velocity_integral = np.clip(vi, -bound, bound)
        return self._saturate(self.inertia * (self.velocity_kv * ev + self.velocity_ki * self.velocity_integral))

    def torque(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        if not (self.compiled and _vectors(self.model.dof, q, qd, q_d, qd_d)):
            return self.torque_reference(q, qd, q_d, qd_d, qdd_d)
        return kernels.independent_pid(self._table, self._has_ki, self.period, self.integral,
                                       self.saturated, self._raw, q, qd, q_d, qd_d)

    def torque_reference(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """The law in numpy (the reference of the compiled ``torque``), and the cascade."""
        if self.position_gain > 0:
            return self._cascade_torque(q, qd, q_d)
        g = self.gains
        e = q_d - q
        tau = self.inertia * (g.kp * e + g.kv * (qd_d - qd)) \
            + self.inertia * self._integrate(e, self.inertia)
        return self._saturate(tau)
