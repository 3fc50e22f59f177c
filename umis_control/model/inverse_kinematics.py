"""Closed-form inverse kinematics of a decoupled 6R arm (001 section 3.3, eq. 3.21-3.89).

Position of the wrist centre W gives theta_1..3 (two roots of theta_3, two of theta_1 each,
theta_2 by atan2); the wrist orientation gives theta_4 (two roots), theta_5 and theta_6.
Each trigonometric equation a cos(x) + b sin(x) + c = 0 is solved as
x = atan2(b, a) +- acos(-c / hypot(a, b)), which is the seed's half-angle form (3.49)-(3.52),
(3.66)-(3.67) without its division by (E - C), (W + Y).

The solver is compiled (:mod:`._ik_kernels`, numba); :mod:`._ik_reference` keeps the
pure-Python version it is tested against, bit for bit.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from . import _ik_kernels
from .description_records import ArmKind
from .errors import JointLimitError, UnreachablePoseError
from .robot import RobotModel, check_joint_vector

__all__ = ['IKSolution', 'inverse_kinematics', 'solve_ik', 'nearest_solution']


@dataclass(frozen=True)
class IKSolution:
    """One configuration reaching the pose. ``q`` in DH angles (rad), length dof."""
    q: np.ndarray
    within_limits: bool
    violated_joints: tuple
    arm_measure: float          # det J11 (m^3), eq. (4.34)
    wrist_measure: float        # det J22, eq. (4.21); sin(theta_5) on UMIS
    arm_singular: bool
    wrist_singular: bool
    position_error: float       # m, |FK(q) - target|
    orientation_error: float    # rad

    @property
    def singular(self) -> bool:
        return self.arm_singular or self.wrist_singular


class _Workspace:
    """What the kernel takes of a decoupled model, made once per model."""
    __slots__ = ('args', 'middle', 'names', 'arm_det_min', 'wrist_det_min')

    def __init__(self, model: RobotModel):
        model.require_decoupled('inverse_kinematics')
        limits = model.description.singularity
        reach = float(np.sum(np.abs(model.a)) + np.sum(np.abs(model.d)))
        self.arm_det_min, self.wrist_det_min = limits.arm_det_min, limits.wrist_det_min
        self.args = (model.alpha, model.a, model.d, model.tool_transform,
                     np.linalg.inv(model.tool_transform), model.lower_limits,
                     model.upper_limits, reach, self.arm_det_min, self.wrist_det_min)
        self.middle = 0.5 * (model.lower_limits + model.upper_limits)
        self.names = tuple(model.joint_names)


_WORKSPACES = weakref.WeakKeyDictionary()
_new_solution = object.__new__


def _workspace(model: RobotModel) -> _Workspace:
    ws = _WORKSPACES.get(model)
    if ws is None:
        ws = _WORKSPACES[model] = _Workspace(model)
    return ws


def inverse_kinematics(model: RobotModel, T_tool, reference=None) -> list:
    """Every real solution reaching the tool pose ``T_tool`` (4x4, base frame), up to 8.

    Each is checked by forward kinematics, marked inside/outside the joint limits and
    singular or not. Sorted: inside the limits first, then nearest to ``reference`` (default:
    the middle of the limits). Raises UnreachablePoseError if no real solution exists.
    Solutions at a singularity are reported (``wrist_singular``, ``arm_singular``), with the
    free angle set from ``reference``.
    """
    if model.kind is ArmKind.PARALLELOGRAM_SHOULDER:     # seed 000's closed form (2.21)-(2.29)
        from .parallelogram_ik import inverse_kinematics_parallelogram
        return inverse_kinematics_parallelogram(model, T_tool, reference)
    ws = _workspace(model)
    T_tool = np.asarray(T_tool, dtype=float)
    if T_tool.shape != (4, 4) or not np.isfinite(T_tool).all():
        raise ValueError('pose: expected a finite 4x4 homogeneous transform')
    if not _ik_kernels.is_rotation(T_tool):
        raise ValueError('pose: rotation part is not a rotation matrix')
    if reference is None:
        reference = ws.middle
    reference = check_joint_vector(model, reference, 'reference')
    return _solutions(ws, T_tool, reference)


def _solutions(ws: _Workspace, T_tool: np.ndarray, reference: np.ndarray) -> list:
    """The kernel's solutions as IKSolution records; its failures as UnreachablePoseError."""
    status, count, q, inside, marks, where = _ik_kernels.ik_solutions(*ws.args, T_tool,
                                                                      reference)
    if status != _ik_kernels.OK:
        raise UnreachablePoseError(_failure(status, where))
    q.setflags(write=False)
    names, arm_min, wrist_min = ws.names, ws.arm_det_min, ws.wrist_det_min
    out = []
    for k, (row, (arm, wrist, pos_err, rot_err)) in enumerate(zip(inside.tolist(),
                                                                  marks.tolist())):
        within = all(row)
        # the fields IKSolution(...) would set, without its nine frozen __setattr__ calls
        # (they cost more than the kernel); the record is the same
        s = _new_solution(IKSolution)
        s.__dict__.update(
            q=q[k], within_limits=within,
            violated_joints=() if within else tuple(n for n, o in zip(names, row) if not o),
            arm_measure=arm, wrist_measure=wrist, arm_singular=abs(arm) < arm_min,
            wrist_singular=abs(wrist) < wrist_min, position_error=pos_err,
            orientation_error=rot_err)
        out.append(s)
    return out


def _failure(status: int, where: np.ndarray) -> str:
    x, y, z, rho2 = where
    if status == _ik_kernels.NO_ELBOW:
        return (f'wrist centre ({x:.4f}, {y:.4f}, {z:.4f}) m is out of reach: its distance '
                f'{math.sqrt(rho2):.4f} m from the shoulder has no elbow solution (eq. 3.50)')
    if status == _ik_kernels.NO_SHOULDER:
        return (f'wrist centre ({x:.4f}, {y:.4f}, {z:.4f}) m is out of reach: no shoulder '
                f'angle theta_1 solves eq. (3.52)')
    return 'no inverse-kinematics solution reproduces the pose (at the boundary of the work space)'


def nearest_solution(solutions: list, reference) -> IKSolution:
    """The solution inside the limits nearest to ``reference`` (Euclidean, rad).

    Raises JointLimitError if none is inside the limits.
    """
    reference = np.asarray(reference, dtype=float)
    inside = [s for s in solutions if s.within_limits]
    if not inside:
        names = sorted({n for s in solutions for n in s.violated_joints})
        raise JointLimitError(
            f'{len(solutions)} solution(s) reach the pose, none inside the joint limits '
            f'(violated: {", ".join(names)})', solutions)
    return min(inside, key=lambda s: float(np.linalg.norm(s.q - reference)))


def solve_ik(model: RobotModel, T_tool, reference) -> IKSolution:
    """The configuration inside the limits nearest ``reference`` that reaches ``T_tool``.

    Raises UnreachablePoseError (no solution at all) or JointLimitError (none inside limits).
    """
    reference = check_joint_vector(model, reference, 'reference')
    return nearest_solution(inverse_kinematics(model, T_tool, reference), reference)
