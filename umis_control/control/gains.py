"""Gains of the servo loop (001 §7.3.1, §7.4, §9.3.2).

Computed torque makes the error dynamics linear and decoupled, E'' + Kv E' + Kp E = 0 (7.8),
so the gains follow from the wanted poles:

* method 1, natural frequency (7.9)-(7.11): Kp = wn^2, Kv = 2 xi wn (xi = 1: no overshoot);
* method 2, response time (7.12)-(7.17): a double real pole lambda_0 = -4.73 / Tr,
  Kp = lambda_0^2, Kv = -2 lambda_0. Tr = 0.2 s gives (9.4), (9.5): 559.32, 47.30;
* PID (7.18)-(7.20): a triple pole, lambda^3 + Kv lambda^2 + Kp lambda + Ki = (lambda -
  lambda_0)^3: Kv = -3 lambda_0, Kp = 3 lambda_0^2, Ki = -lambda_0^3, with lambda_0 set so
  that the triple pole's 5% response time is Tr.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .choices import GainsMethod

__all__ = ['Gains', 'hand_tuned_gains', 'natural_frequency_gains', 'response_time_gains',
           'response_time_pid_gains', 'response_time_factor', 'gains_from_settings']


class Gains(NamedTuple):
    """Per-axis gains of tau' (7.5)/(7.18): 1/s^2, 1/s and 1/s^3 (acceleration units)."""
    kp: np.ndarray
    kv: np.ndarray
    ki: np.ndarray
    method: str


def _vec(x, dof: int, what: str) -> np.ndarray:
    v = np.broadcast_to(np.asarray(x, dtype=float), (dof,)).copy()
    if not np.isfinite(v).all() or np.any(v < 0):
        raise ValueError(f'gains: {what} must be finite and >= 0, got {list(v)}')
    return v


def hand_tuned_gains(kp, kv, ki=0.0, dof: int = 6) -> Gains:
    """Given gains; the seed's (9.6), (9.7) are the description's control.hand_tuned."""
    return Gains(_vec(kp, dof, 'kp'), _vec(kv, dof, 'kv'), _vec(ki, dof, 'ki'),
                 GainsMethod.HAND_TUNED.value)


def natural_frequency_gains(wn: float, xi: float = 1.0, dof: int = 6) -> Gains:
    """Method 1 (7.10): Kp = wn^2, Kv = 2 xi wn."""
    if not wn > 0 or not xi > 0:
        raise ValueError(f'gains: natural frequency and damping must be > 0, got {wn!r}, {xi!r}')
    return Gains(_vec(wn * wn, dof, 'kp'), _vec(2 * xi * wn, dof, 'kv'), np.zeros(dof),
                 GainsMethod.NATURAL_FREQUENCY.value)


def response_time_factor(order: int) -> float:
    """x such that a pole of multiplicity ``order`` at -x/Tr settles to 5% in Tr.

    Order 2 returns the seed's 4.73 (7.17) (the exact root of (1 + x) e^-x = 0.05 is 4.744);
    other orders solve sum_k x^k / k! e^-x = 0.05 by bisection.
    """
    if order == 2:
        return 4.73
    def residual(x):
        return sum(x ** k / math.factorial(k) for k in range(order)) * math.exp(-x) - 0.05
    lo, hi = 0.1, 50.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if residual(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def response_time_gains(tr: float, dof: int = 6) -> Gains:
    """Method 2 (7.15)-(7.17): lambda_0 = -4.73 / Tr, Kp = lambda_0^2, Kv = -2 lambda_0."""
    if not tr > 0:
        raise ValueError(f'gains: response time must be > 0 s, got {tr!r}')
    lam = -response_time_factor(2) / tr                                      # (7.17)
    return Gains(_vec(lam * lam, dof, 'kp'), _vec(-2 * lam, dof, 'kv'), np.zeros(dof),
                 GainsMethod.RESPONSE_TIME.value)


def response_time_pid_gains(tr: float, dof: int = 6) -> Gains:
    """(7.19)-(7.20) with a triple pole whose 5% response time is Tr."""
    if not tr > 0:
        raise ValueError(f'gains: response time must be > 0 s, got {tr!r}')
    lam = -response_time_factor(3) / tr
    return Gains(_vec(3 * lam * lam, dof, 'kp'), _vec(-3 * lam, dof, 'kv'),
                 _vec(-lam ** 3, dof, 'ki'), 'response_time_pid')


# how each method reads the description's control settings (ControlSettings)
_FROM_SETTINGS = {
    GainsMethod.HAND_TUNED: lambda c, dof: hand_tuned_gains(c.hand_tuned_kp, c.hand_tuned_kv,
                                                            dof=dof),
    GainsMethod.NATURAL_FREQUENCY: lambda c, dof: natural_frequency_gains(c.natural_frequency,
                                                                          dof=dof),
    GainsMethod.RESPONSE_TIME: lambda c, dof: response_time_gains(c.response_time, dof),
}


def gains_from_settings(method: GainsMethod, control, dof: int) -> Gains:
    """The PD gains of ``method`` from a description's control settings."""
    return _FROM_SETTINGS[GainsMethod(method)](control, dof)
