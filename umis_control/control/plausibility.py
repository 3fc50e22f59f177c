"""Plausibility of the boards' data, before the law uses it (no ROS).

An encoder glitch (a corrupted sample, a count jump) gives a position step no arm can make
in one 2.5 ms cycle, and a velocity estimate far beyond the joint's limit. Such a sample is
not used: the joint's position is extrapolated from the last good sample and its velocity
kept; the sample is counted and reported. The same problem for ``max_implausible`` cycles in
a row is not a glitch but a failing encoder: it stops the move.

``filter`` is one compiled call (:mod:`._cycle_kernels`); ``filter_reference`` is the numpy
code it replaces, equal bit for bit (the tests compare them); ``compiled = False`` makes
``filter`` the reference.
"""
from __future__ import annotations

import numpy as np

from . import _cycle_kernels as kernels

__all__ = ['EncoderCheck']


class EncoderCheck:
    def __init__(self, velocity_limits, period: float, resolution, factor: float = 3.0,
                 margin_counts: int = 20, max_implausible: int = 3):
        self.vmax = np.asarray(velocity_limits, dtype=float)
        self.period = float(period)
        self.factor = factor
        self.margin = margin_counts * np.asarray(resolution, float)
        self.step_limit = factor * self.vmax * self.period + self.margin
        self.rate_limit = factor * self.vmax
        self.max_implausible = max_implausible
        self._last = None               # (q, qd) of the last good (or repaired) sample
        self.run = np.zeros_like(self.vmax, dtype=int)
        self.rejected = np.zeros_like(self.vmax, dtype=int)
        self.compiled = True
        self._failing = 0               # axes implausible max_implausible cycles in a row

    def filter(self, q, qd, dt=None):
        """(q, qd) to use (new arrays), and the axes (1-based) whose sample was implausible
        this cycle; as :meth:`filter_reference`."""
        if not self.compiled:
            return self.filter_reference(q, qd, dt)
        q_in = np.asarray(q, dtype=float)
        qd_in = np.asarray(qd, dtype=float)
        n = self.vmax.shape[0]
        if q_in.shape != (n,) or qd_in.shape != (n,):
            return self.filter_reference(q, qd, dt)
        q_out, qd_out, bad = np.empty(n), np.empty(n), np.empty(n, dtype=bool)
        last = self._last
        if last is None:
            q_prev = qd_prev = q_out
            span = self.period
        else:
            q_prev, qd_prev = last
            span = self.period if dt is None else max(dt, self.period)
        n_bad, self._failing = kernels.encoder_filter(
            q_in, qd_in, q_prev, qd_prev, last is not None, span, dt is None, self.step_limit,
            self.factor, self.vmax, self.margin, self.rate_limit, self.run, self.rejected,
            self.max_implausible, q_out, qd_out, bad)
        self._last = (q_out, qd_out)
        return q_out, qd_out, ([int(a) + 1 for a in np.flatnonzero(bad)] if n_bad else [])

    def filter_reference(self, q, qd, dt=None):
        """(q, qd) to use, and the axes (1-based) whose sample was implausible this cycle.
        ``dt`` (s): time since the last sample, when it is not one period (real time can skip
        an instant); the step the arm may make grows with it."""
        q = np.array(q, dtype=float)
        qd = np.array(qd, dtype=float)
        bad = np.abs(qd) > self.rate_limit
        if self._last is not None:
            q_prev, qd_prev = self._last
            span = self.period if dt is None else max(dt, self.period)
            limit = self.step_limit if dt is None else self.factor * self.vmax * span + self.margin
            bad |= np.abs(q - q_prev) > limit
            q = np.where(bad, q_prev + qd_prev * span, q)
            qd = np.where(bad, qd_prev, qd)
        else:
            qd = np.where(bad, 0.0, qd)
        self.run = np.where(bad, self.run + 1, 0)
        self.rejected += bad
        self._last = (q, qd)
        return q, qd, [int(a) + 1 for a in np.flatnonzero(bad)]

    def failing(self) -> list:
        """Axes implausible for ``max_implausible`` cycles in a row."""
        if self.compiled and not self._failing:
            return []
        return [int(a) + 1 for a in np.flatnonzero(self.run >= self.max_implausible)]
