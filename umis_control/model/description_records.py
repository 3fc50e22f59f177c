"""The records of a robot description: frozen dataclasses, SI units, no validation.

:mod:`umis_control.model.description_schema` builds them from a file and validates it;
:mod:`umis_control.model.description` is where callers load one.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Optional

import numpy as np

__all__ = [
    'DH', 'JointLimits', 'Motor', 'Drive', 'Friction', 'Joint', 'Link', 'Tool', 'Payload',
    'SingularityThresholds', 'ControlSettings', 'NamedMove', 'RobotDescription',
    'DHConvention', 'ArmKind', 'PassiveLimit', 'Kinematics', 'LoopStep', 'LoopBody',
]


class DHConvention(StrEnum):
    """How a joint's ``dh`` row (alpha, a, d) is read; theta is always the joint variable."""
    STANDARD = 'standard_dh'    # ^{i-1}T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
    MODIFIED = 'modified_dh'    # ^{i-1}T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)


class ArmKind(StrEnum):
    """Which closed forms (inverse kinematics, singularity tests) the arm's structure admits."""
    SERIAL = 'serial'                                  # a decoupled serial 6R arm
    PARALLELOGRAM_SHOULDER = 'parallelogram_shoulder'  # coaxial axes 2, 3 driving a planar loop


@dataclass(frozen=True)
class DH:
    """A DH row; theta is the joint variable.

    Standard DH (:attr:`DHConvention.STANDARD`): Rz(theta) Tz(d) Tx(a) Rx(alpha), eq. (3.5).
    Modified DH: ``alpha``, ``a`` are alpha_{i-1}, a_{i-1}: Rx(alpha) Tx(a) Rz(theta) Tz(d).
    """
    alpha: float
    a: float
    d: float


@dataclass(frozen=True)
class JointLimits:
    """Mechanical limits (rad) and drive limits. DH angle = mechanical angle + dh_offset."""
    min: float
    max: float
    dh_offset: float
    velocity: float
    effort: float
    effort_peak: float
    effort_continuous: float

    @property
    def dh_min(self) -> float:
        """Lower limit in the DH convention (rad)."""
        return self.min + self.dh_offset

    @property
    def dh_max(self) -> float:
        """Upper limit in the DH convention (rad)."""
        return self.max + self.dh_offset


@dataclass(frozen=True)
class Motor:
    max_torque: float
    max_speed: float
    torque_constant: float
    resistance: float
    inductance: float
    pole_pairs: int


@dataclass(frozen=True)
class Drive:
    ratio: float
    reducer: str
    brake: bool
    encoder_counts_per_rev: int
    motor: Optional[Motor]
    rotor_inertia: float = 0.0       # kg*m^2, the motor's rotor (and what turns with it), motor side


@dataclass(frozen=True)
class Friction:
    """Harmonic-drive friction (5.17-5.22), output side: N*m and N*m*s/rad."""
    coulomb_positive: float
    coulomb_negative: float
    viscous_positive: float
    viscous_negative: float


@dataclass(frozen=True)
class Joint:
    name: str
    dh: DH
    limits: JointLimits
    drive: Drive
    friction: Friction


@dataclass(frozen=True)
class Link:
    """Mass (kg), centre of mass (m) and inertia about it (kg*m^2), in DH frame i."""
    name: str
    mass: float
    center_of_mass: tuple
    inertia: tuple


@dataclass(frozen=True)
class Tool:
    """Tool point relative to the flange (last DH frame): translation (m), roll-pitch-yaw (rad)."""
    name: str
    xyz: tuple
    rpy: tuple


@dataclass(frozen=True)
class Payload:
    max_continuous: float
    max_peak: float


@dataclass(frozen=True)
class SingularityThresholds:
    arm_det_min: float
    wrist_det_min: float


@dataclass(frozen=True)
class ControlSettings:
    """The control PC's settings (001 §7, §8, §9.3): rate, gains, supervision.

    The figures come from the description's ``control`` section (no defaults in code); only
    the move tolerances are optional (none).
    """
    rate: float                               # Hz, the real-time loop
    hand_tuned_kp: tuple                      # 1/s^2 per axis, (9.6)
    hand_tuned_kv: tuple                      # 1/s per axis, (9.7)
    response_time: float                      # s, method 2 (7.17), (9.3)
    natural_frequency: float                  # rad/s, method 1 (7.10)
    pid_response_time: float                  # s, triple pole (7.19)-(7.20)
    integral_limit: float                     # rad/s^2, PID variant's integral contribution
    max_data_age: float                       # s of sim time: older board data stops a move
    path_tolerance: tuple = ()                # rad per axis, |q_d - q| while a move runs (): none
    goal_tolerance: tuple = ()                # rad per axis, |q_end - q| within goal_time of the end
    goal_time: float = 0.5                    # s after the end for the goal tolerance to be met
    tool_tolerance: float = 0.0               # m, tool deviation |p(q) - p(q_d)| during a move (0: none)
    hold_tolerance: tuple = ()                # rad per axis: a hold drifting further is reported
    # 1/s: the independent PID as a drive's cascade (a position P loop of this gain over a
    # velocity PI loop, no velocity feed-forward; umis_sim.fidelity); 0: the PID of (7.18)
    pid_position_gain: float = 0.0


@dataclass(frozen=True)
class NamedMove:
    """A move of the config: joint targets or tool poses (absolute or relative), with times."""
    name: str
    kind: str                                 # 'joint' or 'cartesian'
    start: Optional[tuple]                    # joint angles the arm starts from (or None)
    targets: tuple                            # joint vectors, or tool poses x y z phi theta psi
    relative: bool                            # cartesian: targets are translations of the start
    times: tuple                              # s from the start of the move, one per target
    method: str = 'ik'                        # cartesian: 'ik' or 'bounded_deviation'
    tolerance: float = 1e-4                   # m, bounded deviation


@dataclass(frozen=True)
class PassiveLimit:
    """A stop on a serial-equivalent coordinate that no motor drives directly (rad)."""
    name: str
    index: int                                # 0-based row of q_s = G q
    min: float
    max: float


@dataclass(frozen=True)
class Kinematics:
    """How the joints move the chain. The defaults are a plain serial arm in standard DH.

    ``coupling`` is G (dof x dof rows) in q_s = G q: q are the actuated joints (the
    ``joints`` list, what the motors turn), q_s the variables of the DH table. Torques map
    as tau = G^T tau_s. Empty: G = I.
    """
    convention: DHConvention = DHConvention.STANDARD
    kind: ArmKind = ArmKind.SERIAL
    coupling: tuple = ()
    serial_names: tuple = ()                  # names of q_s; empty: the joint names
    passive_limits: tuple = ()                # PassiveLimit


@dataclass(frozen=True)
class LoopStep:
    """Rx(alpha) Tx(a) Rz(theta) Tz(d) with theta = theta_offset + coefficients . q (rad)."""
    alpha: float
    a: float
    d: float
    theta_offset: float
    coefficients: tuple                       # one per actuated joint


@dataclass(frozen=True)
class LoopBody:
    """A body of a closed loop, off the serial-equivalent chain (a crank, a coupler).

    Its frame is DH frame ``from_frame`` of the chain (0: the base) times its ``steps``;
    mass (kg), centre of mass (m) and inertia about it (kg*m^2) are in that frame.
    """
    name: str
    from_frame: int
    steps: tuple                              # LoopStep
    mass: float
    center_of_mass: tuple
    inertia: tuple


@dataclass(frozen=True)
class RobotDescription:
    name: str
    description: str
    gravity: tuple
    joints: tuple
    links: tuple
    tool: Tool
    payload: Payload
    singularity: SingularityThresholds
    assumptions: dict
    source: str
    control: ControlSettings
    poses: tuple = ()                         # (name, joint angles) pairs
    moves: tuple = ()                         # NamedMove
    kinematics: Kinematics = Kinematics()     # convention, coupling, passive stops
    loop_bodies: tuple = ()                   # LoopBody
    fidelity: tuple = ()                      # (profile name, ((option, value), ...)) pairs

    def pose(self, name: str) -> tuple:
        for n, q in self.poses:
            if n == name:
                return q
        raise KeyError(f'{self.source}: poses: no pose named {name!r} '
                       f'(known: {", ".join(n for n, _ in self.poses) or "none"})')

    def move(self, name: str) -> 'NamedMove':
        for m in self.moves:
            if m.name == name:
                return m
        raise KeyError(f'{self.source}: moves: no move named {name!r} '
                       f'(known: {", ".join(m.name for m in self.moves) or "none"})')

    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list:
        return [j.name for j in self.joints]

    def dh_lower_limits(self) -> np.ndarray:
        """Joint lower limits in the DH convention (rad)."""
        return np.array([j.limits.dh_min for j in self.joints])

    def dh_upper_limits(self) -> np.ndarray:
        """Joint upper limits in the DH convention (rad)."""
        return np.array([j.limits.dh_max for j in self.joints])

    def effort_limits(self) -> np.ndarray:
        """Saturation torque per axis (N*m): max during a manoeuvre."""
        return np.array([j.limits.effort for j in self.joints])

    def velocity_limits(self) -> np.ndarray:
        return np.array([j.limits.velocity for j in self.joints])
