"""Plausibility of the boards' data, before the law uses it (no ROS).

An encoder glitch (a corrupted sample, a count jump) gives a position step no arm can make
in one 2.5 ms cycle, and a velocity estimate far beyond the joint's limit. Such a sample is
not used: the joint's position is extrapolated from the last good sample and its velocity
kept; the sample is counted and reported. The same problem for ``max_implausible`` cycles in
a row is not a glitch but a failing encoder: it stops the move.
"""
from __future__ import annotations

import numpy as np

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

    def filter(self, q, qd, dt=None):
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
        return [int(a) + 1 for a in np.flatnonzero(self.run >= self.max_implausible)]
