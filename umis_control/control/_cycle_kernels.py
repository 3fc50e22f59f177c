"""Compiled kernels of the controller's cycle (numba, cached on disk), no ROS.

The pure numpy code beside them (``ControlLaw.torque_reference``,
``EncoderCheck.filter_reference``, ``Supervisor._path_violation_reference``,
``ControllerCycle.reference_problem``) is the reference: these kernels do the same
floating-point operations in the same order, element by element, so their results are equal
bit for bit (tests/test_cycle_kernels.py compares them on random inputs and fault paths).
numpy's elementwise ``a * b + c`` rounds twice; so does ``a * b + c`` here (fastmath off: LLVM
fuses nothing). Where numpy calls BLAS (a norm), the order is :mod:`umis_control.model._blas_order`'s.

Why: a 400 Hz cycle of small numpy calls (about a microsecond each, dozens of them) is
mostly interpreter time, and in a loaded graph the longer the cycle, the likelier a
preemption lands inside it (the law's p99, issue 16). One call per step instead.
"""
import math

import numpy as np
from numba import njit

from umis_control.model._blas_order import norm_difference
from umis_control.model._kernels import link_frames_into, rnea_into

_OPTS = dict(cache=True, nogil=True, fastmath=False, error_model='numpy')

# rows of a law's parameter table (one column per axis)
ALPHA, A, D, MASS, KP, KV, KI, INTEGRAL_LIMIT, EFFORT_LIMIT, SP, SN, VP, VN, INERTIA_II = range(14)
LAW_ROWS = 14
# friction compensation of a computed-torque law
FRICTION_NONE, FRICTION_COULOMB, FRICTION_FULL = 0, 1, 2


@njit(inline='always', **_OPTS)
def _sign(x):
    """np.sign of a float: -1, 0 or 1 (NaN: NaN)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return x


@njit(inline='always', **_OPTS)
def _clip(x, lo, hi):
    """np.clip of a float: min(max(x, lo), hi), NaN propagated."""
    if x != x:
        return x
    if x < lo:
        x = lo
    if x > hi:
        x = hi
    return x


@njit(inline='always', **_OPTS)
def _integrate_into(P, scale, has_ki, period, e, integral, saturated, last_raw, out):
    """``ControlLaw._integrate``: ki * int E with anti-windup, into ``out``; integral updated."""
    n = e.shape[0]
    if not has_ki:
        for i in range(n):
            out[i] = 0.0
        return
    for i in range(n):
        # anti-windup: no integration while saturated and the error pushes further out
        grow = not (saturated[i] and _sign(e[i]) == _sign(last_raw[i]))
        x = integral[i] + e[i] * period if grow else integral[i]
        ki = P[KI, i]
        bound = P[INTEGRAL_LIMIT, i] / (ki * scale[i]) if ki > 0 else np.inf
        x = _clip(x, -bound, bound)
        integral[i] = x
        out[i] = ki * x


@njit(inline='always', **_OPTS)
def _saturate_into(P, tau, saturated, last_raw, out):
    """``ControlLaw._saturate``: clipped to the effort limits; saturated and last raw kept."""
    for i in range(tau.shape[0]):
        lim = P[EFFORT_LIMIT, i]
        last_raw[i] = tau[i]
        saturated[i] = abs(tau[i]) > lim
        out[i] = _clip(tau[i], -lim, lim)


@njit(**_OPTS)
def computed_torque(P, com, inertia, base_acc, has_ki, friction, from_desired, period,
                    integral, saturated, last_raw, q, qd, q_d, qd_d, qdd_d):
    """``ComputedTorque.torque_reference`` (7.1)-(7.7), (7.18), (5.18)/(5.19): a new array."""
    n = q.shape[0]
    e = np.empty(n)
    tau_prime = np.empty(n)
    for i in range(n):
        e[i] = q_d[i] - q[i]                                                  # (7.6)
    for i in range(n):
        tau_prime[i] = qdd_d[i] + P[KV, i] * (qd_d[i] - qd[i]) + P[KP, i] * e[i]   # (7.7)
    ones = np.ones(n)
    integ = np.empty(n)
    _integrate_into(P, ones, has_ki, period, e, integral, saturated, last_raw, integ)
    for i in range(n):
        tau_prime[i] = tau_prime[i] + integ[i]                                # (7.18)
    tau = np.empty(n)
    rnea_into(P[ALPHA], P[A], P[D], P[MASS], com, inertia, q, qd, tau_prime, base_acc,
              np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), tau)
    v = qd_d if from_desired else qd
    for i in range(n):
        if friction == FRICTION_NONE:
            tau[i] = tau[i] + 0.0              # + 0: as with F = 0, -0.0 becomes 0.0
        else:
            # umis_control.model.dynamics._friction, per element
            pos, neg = v[i] > 0.0, v[i] < 0.0
            f = (P[SP, i] if pos else 0.0) - (P[SN, i] if neg else 0.0)         # (5.18)
            if friction == FRICTION_FULL:
                mu = (P[VP, i] if pos else 0.0) + (P[VN, i] if neg else 0.0)
                f = f + mu * v[i]                                               # (5.19)
            tau[i] = tau[i] + f
    out = np.empty(n)
    _saturate_into(P, tau, saturated, last_raw, out)
    return out


@njit(**_OPTS)
def independent_pid(P, has_ki, period, integral, saturated, last_raw, q, qd, q_d, qd_d):
    """``IndependentPID.torque_reference``: J (Kp e + Kv e') + J Ki int e, saturated."""
    n = q.shape[0]
    e = np.empty(n)
    for i in range(n):
        e[i] = q_d[i] - q[i]
    scale = P[INERTIA_II]
    integ = np.empty(n)
    tau = np.empty(n)
    for i in range(n):
        tau[i] = scale[i] * (P[KP, i] * e[i] + P[KV, i] * (qd_d[i] - qd[i]))
    _integrate_into(P, scale, has_ki, period, e, integral, saturated, last_raw, integ)
    for i in range(n):
        tau[i] = tau[i] + scale[i] * integ[i]
    out = np.empty(n)
    _saturate_into(P, tau, saturated, last_raw, out)
    return out


@njit(**_OPTS)
def encoder_filter(q_in, qd_in, q_prev, qd_prev, has_last, span, use_step_limit, step_limit,
                   factor, vmax, margin, rate_limit, run, rejected, max_implausible, q, qd, bad):
    """``EncoderCheck.filter_reference`` into q, qd, bad (float arrays, bool); run and rejected
    counted. Returns (axes implausible this cycle, axes implausible max_implausible in a row)."""
    n = q_in.shape[0]
    n_bad = 0
    n_failing = 0
    for i in range(n):
        x, v = q_in[i], qd_in[i]
        b = abs(v) > rate_limit[i]
        if has_last:
            limit = step_limit[i] if use_step_limit else factor * vmax[i] * span + margin[i]
            b = b or abs(x - q_prev[i]) > limit
            if b:
                x = q_prev[i] + qd_prev[i] * span
                v = qd_prev[i]
        elif b:
            v = 0.0
        q[i], qd[i], bad[i] = x, v, b
        run[i] = run[i] + 1 if b else 0
        rejected[i] += 1 if b else 0
        n_bad += 1 if b else 0
        n_failing += 1 if run[i] >= max_implausible else 0
    return n_bad, n_failing


@njit(**_OPTS)
def tool_point(alpha, a, d, tool, q, frames):
    """The tool point (3,) of ``link_frames`` (kinematics.tool_pose(...)[:3, 3]), a new array;
    ``frames`` (n + 2, 4, 4): a zeroed scratch (its never-written entries stay zero)."""
    link_frames_into(alpha, a, d, q, tool, frames)
    n = q.shape[0]
    p = np.empty(3)
    for r in range(3):
        p[r] = frames[n + 1, r, 3]
    return p


@njit(**_OPTS)
def tool_pose(alpha, a, d, tool, q, frames):
    """kinematics.tool_pose: the tool's 4x4 pose, a new array (``frames`` as tool_point)."""
    link_frames_into(alpha, a, d, q, tool, frames)
    return frames[q.shape[0] + 1].copy()


@njit(**_OPTS)
def path_check(q, q_d, move_max_error, path_tol, has_path, has_tool, alpha, a, d, tool,
               frames, frames_d):
    """The numbers of ``Supervisor._path_violation_reference``: move_max_error updated in
    place (np.maximum with |q_d - q|); whether some joint is beyond its path tolerance
    (``_beyond``'s test: the first largest |e|/tol, NaN first, not <= 1); the tool deviation
    |tool(q) - tool(q_d)| (m; NaN without a tool)."""
    n = q.shape[0]
    beyond = False
    if has_path:
        best, first = -np.inf, True
        found_nan = False
        for i in range(n):
            x = abs(q_d[i] - q[i]) / path_tol[i]
            if x != x:
                found_nan = True
                break
            if first or x > best:
                best, first = x, False
        beyond = found_nan or not (best <= 1.0)
    for i in range(n):
        err = abs(q_d[i] - q[i])
        m = move_max_error[i]
        move_max_error[i] = m if (m != m or m >= err) else err     # np.maximum, NaN first
    deviation = np.nan
    if has_tool:
        link_frames_into(alpha, a, d, q, tool, frames)
        link_frames_into(alpha, a, d, q_d, tool, frames_d)
        deviation = norm_difference(frames[n + 1, :3, 3], frames_d[n + 1, :3, 3])
    return beyond, deviation


@njit(**_OPTS)
def reference_ok(q, qd, qdd, end_time, time, lower, upper, vlim, origin, dt, has_origin):
    """True if ``ControllerCycle.reference_problem`` finds nothing to say (its tests, in its
    order); False: the reference says what (it is called for the words)."""
    n = lower.shape[0]
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i]) and math.isfinite(qdd[i])):
            return False
    for i in range(n):
        if q[i] < lower[i] - 1e-9 or q[i] > upper[i] + 1e-9:
            return False
    for i in range(n):
        if abs(qd[i]) > vlim[i] * (1 + 1e-6):
            return False
    if not (math.isfinite(end_time) and end_time >= time - 1e-9):
        return False
    if has_origin:
        for i in range(n):
            if abs(q[i] - origin[i]) > vlim[i] * dt * 1.5 + 1e-6:
                return False
    return True


@njit(**_OPTS)
def track_computed_torque(q, q_d, move_max_error, path_tol, has_path, has_tool, tool_tol, alpha,
                          a, d, tool, frames, frames_d, P, com, inertia, base_acc, has_ki,
                          friction, from_desired, period, integral, saturated, last_raw, qd,
                          qd_d, qdd_d):
    """A tracked cycle in one call: :func:`path_check`, then, if the move is within its
    tolerances (no joint beyond its path tolerance, the tool within ``tool_tol`` when > 0),
    :func:`computed_torque` on the sample. Returns (beyond, deviation, violated, effort):
    effort is empty when violated (the law did not run: the supervisor holds instead)."""
    beyond, deviation = path_check(q, q_d, move_max_error, path_tol, has_path, has_tool, alpha,
                                   a, d, tool, frames, frames_d)
    violated = beyond or (has_tool and tool_tol > 0 and deviation > tool_tol)
    if violated:
        return beyond, deviation, violated, np.empty(0)
    return beyond, deviation, violated, computed_torque(
        P, com, inertia, base_acc, has_ki, friction, from_desired, period, integral, saturated,
        last_raw, q, qd, q_d, qd_d, qdd_d)


@njit(**_OPTS)
def track_independent_pid(q, q_d, move_max_error, path_tol, has_path, has_tool, tool_tol, alpha,
                          a, d, tool, frames, frames_d, P, has_ki, period, integral, saturated,
                          last_raw, qd, qd_d):
    """As :func:`track_computed_torque`, with :func:`independent_pid`."""
    beyond, deviation = path_check(q, q_d, move_max_error, path_tol, has_path, has_tool, alpha,
                                   a, d, tool, frames, frames_d)
    violated = beyond or (has_tool and tool_tol > 0 and deviation > tool_tol)
    if violated:
        return beyond, deviation, violated, np.empty(0)
    return beyond, deviation, violated, independent_pid(P, has_ki, period, integral, saturated,
                                                        last_raw, q, qd, q_d, qd_d)
