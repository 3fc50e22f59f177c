"""The plant's side of the lockstep handshake, without ROS.

Cycle k: the plant publishes the encoder samples of t_k, waits for every board's drive of
cycle k, integrates the cycle's servo periods. It waits in sim time (sim time does not move)
for as long as the board is alive; a board whose process has left the graph is *lost*: its
joint is braked (axes with a brake) or left unpowered, and the plant goes on with the others.
Whether a board is alive is the middleware's answer (:mod:`umis_msgs_py.liveness`), never a
timeout on its data, so a slow board is never taken for a dead one.

With a recorder that takes part (``recorder_lag_cycles`` > 0), cycle k also waits until the
recorder has received every periodic topic up to t_{k - lag}: the recorder's backlog stays
bounded whatever the load, so a lockstep recording loses nothing.
"""
from __future__ import annotations

import numpy as np

__all__ = ['DriveCollector', 'recorder_due', 'integrate_cycle']


def integrate_cycle(plant, efforts, brakes):
    """Step the plant through the servo periods of one cycle (rows of ``efforts``/``brakes``);
    the encoder samples of the cycle: (positions, velocities, efforts), one row per period."""
    return plant.step_cycle(efforts, brakes)


class DriveCollector:
    """The boards' drives of the current cycle, and the boards given up as lost."""

    def __init__(self, dof: int, periods_per_cycle: int):
        self.dof = dof
        self.periods = periods_per_cycle
        self.drives = {}            # axis -> (cycle, brake, efforts)
        self.lost = {}              # axis -> (cycle it was lost at, reason)

    def take(self, axis: int, cycle: int, brake: bool, efforts):
        self.drives[axis] = (int(cycle), bool(brake), np.asarray(efforts, dtype=float))

    def missing(self, cycle: int) -> list:
        """Axes, not lost, whose drive of ``cycle`` has not come."""
        return [a for a in range(1, self.dof + 1)
                if a not in self.lost and self.drives.get(a, (-1,))[0] != cycle]

    def lose(self, axis: int, cycle: int, reason: str):
        self.lost.setdefault(axis, (cycle, reason))
        self.drives.pop(axis, None)

    def regain(self, axis: int) -> bool:
        """A lost board is back on the graph: wait for it again from the next cycle."""
        return self.lost.pop(axis, None) is not None

    @property
    def all_lost(self) -> bool:
        return len(self.lost) == self.dof

    def inputs(self, cycle: int, latest: bool = False):
        """(efforts, brakes), one row per servo period: the drives of ``cycle`` (``latest``:
        the newest drive of each board, real-time mode); an axis without one (lost, or never
        heard of) is unpowered with its brake engaged."""
        n = self.periods
        efforts = np.zeros((n, self.dof))
        brakes = np.ones((n, self.dof), dtype=bool)
        for axis, (c, brake, e) in self.drives.items():
            if (c == cycle or latest) and axis not in self.lost:
                efforts[:, axis - 1] = e
                brakes[:, axis - 1] = brake
        return efforts, brakes


def recorder_due(cycle_time_ns: int, progress_ns: int, lag_cycles: int, period_ns: int) -> bool:
    """True when the recorder has received enough for the cycle at ``cycle_time_ns`` to start."""
    if lag_cycles <= 0:
        return True
    needed = cycle_time_ns - lag_cycles * period_ns
    return needed < 0 or progress_ns >= needed
