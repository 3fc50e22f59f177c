"""The robot model: the description turned into the arrays the algorithms use.

Model/data split as in Pinocchio: :class:`RobotModel` is immutable and built once from a
:class:`~umis_control.model.description.RobotDescription`; algorithms are free functions in
:mod:`kinematics`, :mod:`inverse_kinematics`, :mod:`jacobian` and :mod:`dynamics`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .description import RobotDescription, load_description
from .description_records import ArmKind, DHConvention
from .errors import NotDecoupledError

__all__ = ['RobotModel', 'load_model', 'check_joint_vector', 'rpy_to_rotation']


def rpy_to_rotation(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes X, Y, Z): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


@dataclass(frozen=True, eq=False)
class RobotModel:
    """Arrays of a revolute arm, SI units.

    ``alpha, a, d``: DH rows (3.5) in the description's convention (standard unless
    ``kinematics.convention`` says modified), their variables q_s = ``coupling`` q with q the
    actuated joints (G = I on a serial arm; ``is_standard_serial`` when the numba kernels
    apply: standard DH, G = I, no loop bodies); ``mass`` (n,), ``center_of_mass`` (n, 3) and
    ``inertia`` (n, 3, 3) of link i in DH frame i; ``tool_transform``: flange -> tool point;
    ``gravity``: gravity vector in the base frame (m/s^2).
    """
    description: RobotDescription
    alpha: np.ndarray
    a: np.ndarray
    d: np.ndarray
    mass: np.ndarray
    center_of_mass: np.ndarray
    inertia: np.ndarray
    tool_transform: np.ndarray
    gravity: np.ndarray
    lower_limits: np.ndarray
    upper_limits: np.ndarray
    effort_limits: np.ndarray
    velocity_limits: np.ndarray
    friction_coefficients: np.ndarray = field(repr=False)
    coupling: np.ndarray = None               # G in q_s = G q (dof x dof); the DH rows take q_s
    is_standard_serial: bool = True           # standard DH, G = I, no loop bodies: the kernels
    reflected_inertia: np.ndarray = None      # N^2 J_m per actuated joint (kg*m^2), the rotors

    @classmethod
    def from_description(cls, description: RobotDescription) -> 'RobotModel':
        joints, links = description.joints, description.links
        tool = np.eye(4)
        tool[:3, :3] = rpy_to_rotation(description.tool.rpy)
        tool[:3, 3] = description.tool.xyz
        friction = np.array([[j.friction.coulomb_positive, j.friction.coulomb_negative,
                              j.friction.viscous_positive, j.friction.viscous_negative]
                             for j in joints])
        arrays = dict(
            alpha=np.array([j.dh.alpha for j in joints]),
            a=np.array([j.dh.a for j in joints]),
            d=np.array([j.dh.d for j in joints]),
            mass=np.array([l.mass for l in links]),
            center_of_mass=np.array([l.center_of_mass for l in links]),
            inertia=np.array([l.inertia for l in links]),
            tool_transform=tool,
            gravity=np.array(description.gravity),
            lower_limits=description.dh_lower_limits(),
            upper_limits=description.dh_upper_limits(),
            effort_limits=description.effort_limits(),
            velocity_limits=description.velocity_limits(),
            friction_coefficients=friction,
            # a drive's rotor J_m turns N times faster than its joint: N^2 J_m at the joint
            reflected_inertia=np.array([j.drive.ratio ** 2 * j.drive.rotor_inertia
                                        for j in joints]),
        )
        structure = description.kinematics
        arrays['coupling'] = (np.array(structure.coupling, dtype=float) if structure.coupling
                              else np.eye(len(joints)))
        for value in arrays.values():
            value.setflags(write=False)
        standard = (structure.convention is DHConvention.STANDARD
                    and not structure.coupling and not description.loop_bodies
                    and not arrays['reflected_inertia'].any())
        return cls(description=description, is_standard_serial=standard, **arrays)

    @property
    def dof(self) -> int:
        return len(self.alpha)

    @property
    def joint_names(self) -> list:
        return self.description.joint_names

    @property
    def has_spherical_wrist(self) -> bool:
        """Axes 4, 5, 6 meet in one point W: a_4 = a_5 = d_5 = 0 (section 3.3)."""
        return (self.dof == 6 and self.a[3] == 0.0 and self.a[4] == 0.0 and self.d[4] == 0.0
                and abs(np.sin(self.alpha[3])) > 1e-9 and abs(np.sin(self.alpha[4])) > 1e-9)

    @property
    def kind(self) -> ArmKind:
        """The structure the description declares (``kinematics.kind``)."""
        return self.description.kinematics.kind

    @property
    def is_decoupled(self) -> bool:
        """Closed-form IK of section 3.3 applies: spherical wrist, a_1 = 0, sin(alpha_1) != 0."""
        if self.kind is ArmKind.PARALLELOGRAM_SHOULDER:
            return True     # its own closed form (seed 000, 2.21-2.29), checked there
        return self.has_spherical_wrist and self.a[0] == 0.0 and abs(np.sin(self.alpha[0])) > 1e-9

    def require_decoupled(self, what: str):
        if not self.is_decoupled:
            raise NotDecoupledError(
                f'{what} needs a decoupled 6-axis arm (spherical wrist a_4 = a_5 = d_5 = 0, '
                f'a_1 = 0); {self.description.source} does not describe one')

    def within_limits(self, q) -> np.ndarray:
        """Per joint: is the DH angle inside the mechanical limits (with the offsets)?"""
        q = np.asarray(q, dtype=float)
        return (q >= self.lower_limits) & (q <= self.upper_limits)


def load_model(path=None) -> RobotModel:
    """Load a description file (``None``: the shipped UMIS one) and build its model."""
    return RobotModel.from_description(load_description(path))


def check_joint_vector(model: RobotModel, values, what: str = 'q') -> np.ndarray:
    """Return ``values`` as a float array of length dof, or raise ValueError naming the joint."""
    x = np.asarray(values, dtype=float)
    if x.shape != (model.dof,):
        raise ValueError(f'{what}: expected {model.dof} values (one per joint '
                         f'{", ".join(model.joint_names)}), got shape {x.shape}')
    if not np.isfinite(x).all():
        i = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ValueError(f'{what}: value for {model.joint_names[i]} is not finite ({x[i]!r})')
    return x
