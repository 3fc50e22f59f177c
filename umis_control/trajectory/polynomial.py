"""Quintic polynomials with position, velocity and acceleration at both ends (001 §6.2).

A :class:`Quintic` interpolates one or several coordinates between two instants, eq.
(6.1)-(6.6). A :class:`PiecewiseQuintic` chains quintics through via points (§6.5); the
velocity and acceleration chosen at each via point are shared by the two segments that
meet there, so velocity and acceleration are continuous along the whole move (the cubic
segments of fig. 6.4 are not, and the single high-order polynomial (6.9) grows
ill-conditioned with the number of points).
"""
from __future__ import annotations

import numpy as np

from . import _sampling

__all__ = ['quintic_coefficients', 'Quintic', 'PiecewiseQuintic', 'via_point_rates']


def quintic_coefficients(t0: float, tf: float, start, end) -> np.ndarray:
    """Coefficients a_0..a_5 (rows) of q(t) = sum a_k t^k, eq. (6.3)-(6.5): A = T^-1 B.

    ``start`` and ``end`` are (q, qd, qdd), each a scalar or a vector of coordinates; the
    result has shape (6, n). The system is solved in the local time tau = t - t0, which keeps
    it well conditioned; :meth:`Quintic.evaluate` uses the same local time.
    """
    if not tf > t0:
        raise ValueError(f'quintic: the end time {tf!r} must be after the start time {t0!r}')
    h = tf - t0
    q0, v0, a0 = (np.atleast_1d(np.asarray(x, dtype=float)) for x in start)
    q1, v1, a1 = (np.atleast_1d(np.asarray(x, dtype=float)) for x in end)
    T = np.array([[1, 0, 0, 0, 0, 0],
                  [0, 1, 0, 0, 0, 0],
                  [0, 0, 2, 0, 0, 0],
                  [1, h, h**2, h**3, h**4, h**5],
                  [0, 1, 2 * h, 3 * h**2, 4 * h**3, 5 * h**4],
                  [0, 0, 2, 6 * h, 12 * h**2, 20 * h**3]], dtype=float)      # (6.3)
    B = np.vstack([q0, v0, a0, q1, v1, a1])
    if not np.isfinite(B).all():
        raise ValueError('quintic: boundary values must be finite')
    return np.linalg.solve(T, B)                                               # (6.5)


class Quintic:
    """q(t), qd(t), qdd(t) of eq. (6.6) on [t0, tf]; held at the end values outside."""

    def __init__(self, t0: float, tf: float, start, end):
        self.t0, self.tf = float(t0), float(tf)
        self.coefficients = quintic_coefficients(self.t0, self.tf, start, end)

    @property
    def duration(self) -> float:
        return self.tf - self.t0

    def evaluate(self, t: float):
        """(q, qd, qdd) at time t, eq. (6.6); t is clamped to [t0, tf]."""
        tau = min(max(t, self.t0), self.tf) - self.t0
        a = self.coefficients
        q = a[0] + tau * (a[1] + tau * (a[2] + tau * (a[3] + tau * (a[4] + tau * a[5]))))
        qd = a[1] + tau * (2 * a[2] + tau * (3 * a[3] + tau * (4 * a[4] + tau * 5 * a[5])))
        qdd = 2 * a[2] + tau * (6 * a[3] + tau * (12 * a[4] + tau * 20 * a[5]))
        return q, qd, qdd


def via_point_rates(times, points):
    """Velocity and acceleration at every point of a multi-point move (rest at both ends).

    At an interior via point the velocity is the mean of the slopes of the two neighbouring
    chords, or zero where they change sign (the move turns back there, so no overshoot);
    the acceleration is the change of slope over the mean interval. Both are shared by the
    segments meeting at the point, which makes velocity and acceleration continuous.
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[:, None]
    if len(t) != len(p) or len(t) < 2:
        raise ValueError('via points: need at least two points, one time each')
    if np.any(np.diff(t) <= 0):
        raise ValueError('via points: times must be strictly increasing')
    slopes = np.diff(p, axis=0) / np.diff(t)[:, None]
    v = np.zeros_like(p)
    a = np.zeros_like(p)
    for i in range(1, len(t) - 1):
        left, right = slopes[i - 1], slopes[i]
        same = np.sign(left) == np.sign(right)
        v[i] = np.where(same, 0.5 * (left + right), 0.0)
        a[i] = (right - left) / (0.5 * (t[i + 1] - t[i - 1]))
    return v, a


class PiecewiseQuintic:
    """Quintic segments through points at given times (rest at both ends by default)."""

    def __init__(self, times, points, velocities=None, accelerations=None):
        t = np.asarray(times, dtype=float)
        p = np.asarray(points, dtype=float)
        if p.ndim == 1:
            p = p[:, None]
        v_auto, a_auto = via_point_rates(t, p)
        v = v_auto if velocities is None else np.asarray(velocities, dtype=float).reshape(p.shape)
        a = a_auto if accelerations is None else np.asarray(accelerations, dtype=float).reshape(p.shape)
        self.times = t
        self.segments = [Quintic(t[i], t[i + 1], (p[i], v[i], a[i]), (p[i + 1], v[i + 1], a[i + 1]))
                         for i in range(len(t) - 1)]

    @property
    def t0(self) -> float:
        return float(self.times[0])

    @property
    def tf(self) -> float:
        return float(self.times[-1])

    def evaluate(self, t: float):
        i = int(np.searchsorted(self.times, t, side='right')) - 1
        i = min(max(i, 0), len(self.segments) - 1)
        return self.segments[i].evaluate(t)

    def evaluate_many(self, times):
        """(q, qd, qdd), each (len(times), n): :meth:`evaluate` of every time, the same numbers."""
        return _sampling.piecewise_many(
            self.times, np.array([seg.coefficients for seg in self.segments]),
            np.array([(seg.t0, seg.tf) for seg in self.segments]),
            np.ascontiguousarray(times, dtype=float))
