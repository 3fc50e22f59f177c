"""The plant's per-servo-period arithmetic, compiled (numba), without Python per joint.

:func:`motor_targets` is the velocity motor's (target, force limit) of every joint for one
servo period: friction (5.19) as a force bound, the joint-limit stops, the brakes. It is the
numpy version it replaced (``tests/test_plant.py`` compares the two), element for element,
the same floating-point operations in the same order (no fast-math: bit for bit).
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ['motor_targets', 'motor_targets_reference']


@njit(cache=True, nogil=True, fastmath=False, error_model='numpy')
def motor_targets(q, qd, brakes, has_brake, lower, upper, friction, stop_stiffness, stop_torque,
                  brake_torque, target, force):
    """Fill ``target`` (rad/s) and ``force`` (N*m) for one period; ``friction`` rows are
    (T_sp, T_sn, T_vp, T_vn) per joint."""
    for j in range(q.shape[0]):
        v = qd[j]
        if v < 0.0:
            f = friction[j, 1] + friction[j, 3] * -v
        else:
            f = friction[j, 0] + friction[j, 2] * v
        t = 0.0
        back_from_upper = -stop_stiffness * (q[j] - upper[j])
        back_from_lower = stop_stiffness * (lower[j] - q[j])
        above = q[j] > upper[j] and v > back_from_upper
        below = q[j] < lower[j] and v < back_from_lower
        if above:
            t = back_from_upper
        if below:
            t = back_from_lower
        if above or below:
            f = stop_torque
        if brakes[j] and has_brake[j]:
            t = 0.0
            f = brake_torque
        target[j] = t
        force[j] = f


def motor_targets_reference(q, qd, brakes, has_brake, lower, upper, friction, stop_stiffness,
                            stop_torque, brake_torque):
    """The same in numpy (the version the plant used before): the tests' reference."""
    k = friction
    moving_neg = qd < 0.0
    force = np.where(moving_neg, k[:, 1] + k[:, 3] * -qd, k[:, 0] + k[:, 2] * qd)
    target = np.zeros(q.shape[0])
    back_from_upper = -stop_stiffness * (q - upper)
    back_from_lower = stop_stiffness * (lower - q)
    above = (q > upper) & (qd > back_from_upper)
    below = (q < lower) & (qd < back_from_lower)
    target = np.where(above, back_from_upper, target)
    target = np.where(below, back_from_lower, target)
    force = np.where(above | below, stop_torque, force)
    engaged = brakes & has_brake
    target = np.where(engaged, 0.0, target)
    force = np.where(engaged, brake_torque, force)
    return target, force
