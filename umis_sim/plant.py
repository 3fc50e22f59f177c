"""The arm itself: pybullet in torque control at 2 kHz, without ROS.

pybullet (DIRECT) integrates the URDF generated from the robot description. What pybullet
does not do in torque mode, this class does:

- its default velocity motors are disabled, and its default link damping is set to zero;
- joint friction of the description (5.17-5.22, Coulomb and viscous, direction dependent) is
  applied through each joint's velocity motor, target velocity 0 and a force limit of
  c + mu |qd|: the constraint solver then applies exactly c + mu |qd| against the motion while
  the joint slides, and no more than is needed to hold it (stiction), implicitly, so that even
  the light wrist axes stay stable at 2 kHz;
- joint-limit stops: past a limit the motor pushes back with the stop torque;
- brakes (axes that have one) hold their joint when engaged, up to the brake torque.

An arm with loop bodies (seed 000's parallelogram) is the tree of its mechanism, its loop
closed by a pin (:mod:`umis_sim.closed_chain`); the above acts on each motor's joint (the
crank for seed 000's motor 3), and the passive joints' stops on theirs.

Options a user expects are in :class:`PlantOptions`.
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from typing import NamedTuple, Optional

import numpy as np

from umis_control.model.description import RobotDescription
from umis_control.model.perturbation import perturb_description
from umis_control.model.urdf import write_urdf

from ._plant_kernels import motor_targets
from .closed_chain import load_closed_chain

__all__ = ['PlantOptions', 'PlantState', 'Plant']


@dataclass(frozen=True)
class PlantOptions:
    time_step: float = 0.0005              # s (2 kHz)
    gravity: bool = True
    friction: bool = True
    # the arm's friction as a multiple of the description's (which the controller's Coulomb
    # compensation uses): the catalogue's maximum starting torque is 2-3 x its typical figure
    # (annex IV); the `as_the_robot` profile puts the arm at that maximum (umis_sim.fidelity);
    # a number, or a tuple of one per axis
    friction_factor: float = 1.0
    payload_mass: float = 0.0              # kg at the tool point
    perturbation_percent: float = 0.0      # random change of link masses and inertias, +-%
    perturbation_seed: int = 0
    initial_positions: Optional[tuple] = None   # rad; default: the description's middle
    initial_velocities: Optional[tuple] = None
    brake_torque: float = 5.0e3            # N*m a brake holds (assumed: the seed gives none)
    stop_torque: float = 5.0e3             # N*m of the joint-limit stops
    stop_stiffness: float = 50.0           # 1/s: return speed per rad past a stop


class PlantState(NamedTuple):
    time: float                 # s, sim time
    positions: np.ndarray       # rad
    velocities: np.ndarray      # rad/s
    efforts: np.ndarray         # N*m applied by the drives in the last step


class Plant:
    """One pybullet world holding the arm. ``step(efforts, brakes)`` advances one period."""

    def __new__(cls, description: RobotDescription, options: PlantOptions = PlantOptions()):
        if cls is Plant and description.loop_bodies:
            cls = _ClosedChainPlant         # a loop to close, passive joints' stops
        return object.__new__(cls)

    def __init__(self, description: RobotDescription, options: PlantOptions = PlantOptions()):
        import pybullet
        self._pb = pybullet
        self.options = options
        n = description.dof
        if options.payload_mass < 0 or options.payload_mass > description.payload.max_peak > 0:
            raise ValueError(f'payload_mass: {options.payload_mass} kg is outside 0..'
                             f'{description.payload.max_peak} kg (the arm\'s peak payload)')
        if options.time_step <= 0:
            raise ValueError('time_step: must be positive')
        factor = options.friction_factor          # a number, or one per axis
        try:
            f = np.asarray(factor, dtype=float)
        except (TypeError, ValueError):
            f = np.array(np.nan)
        if f.shape not in ((), (n,)) or not np.all(np.isfinite(f)) or np.any(f < 0):
            raise ValueError(f'friction_factor: must be a finite factor >= 0, or {n} of them, got '
                             f'{factor!r}')
        self.description = perturb_description(description, options.perturbation_percent,
                                               options.perturbation_seed)
        q0 = (np.array(options.initial_positions, dtype=float) if options.initial_positions
              is not None else 0.5 * (description.dh_lower_limits() + description.dh_upper_limits()))
        qd0 = (np.array(options.initial_velocities, dtype=float)
               if options.initial_velocities is not None else np.zeros(n))
        for name, v in (('initial_positions', q0), ('initial_velocities', qd0)):
            if v.shape != (n,) or not np.isfinite(v).all():
                raise ValueError(f'{name}: expected {n} finite values, got {v.tolist()}')
        self._lower = description.dh_lower_limits()
        self._upper = description.dh_upper_limits()
        self._has_brake = np.array([j.drive.brake for j in description.joints])
        fr = np.array([[j.friction.coulomb_positive, j.friction.coulomb_negative,
                        j.friction.viscous_positive, j.friction.viscous_negative]
                       for j in self.description.joints])
        if f.ndim == 1:
            fr = fr * f[:, None]
        elif factor != 1.0:
            fr = fr * factor
        self._friction = fr if options.friction else np.zeros_like(fr)

        if not description.loop_bodies and any(j.drive.rotor_inertia for j in description.joints):
            raise ValueError(f'{description.source}: joints.*.drive.rotor_inertia: the serial '
                             'plant has no rotors (only a closed-loop arm\'s plant gears them)')
        self.client = pybullet.connect(pybullet.DIRECT)
        chain = None
        if not self.description.loop_bodies:
            with tempfile.TemporaryDirectory() as tmp:
                urdf = write_urdf(self.description, os.path.join(tmp, 'plant.urdf'),
                                  options.payload_mass)
                self.body = pybullet.loadURDF(str(urdf), useFixedBase=True,
                                              flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                              physicsClientId=self.client)
        else:
            try:
                chain = load_closed_chain(pybullet, self.client, self.description,
                                          options.payload_mass)
            except Exception:
                pybullet.disconnect(self.client)        # a description it cannot close
                raise
            self.body = chain.body
        self.closed_chain = chain
        pb, c, b = pybullet, self.client, self.body
        pb.setTimeStep(options.time_step, physicsClientId=c)
        pb.setPhysicsEngineParameter(numSubSteps=0, physicsClientId=c)
        g = description.gravity if options.gravity else (0.0, 0.0, 0.0)
        pb.setGravity(*g, physicsClientId=c)
        if chain is None:
            self.joint_indices = [
                i for i in range(pb.getNumJoints(b, physicsClientId=c))
                if pb.getJointInfo(b, i, physicsClientId=c)[2] == pb.JOINT_REVOLUTE]
        else:                           # the motors' joints; the passive ones are not read
            self.joint_indices = chain.motor_joints
        if len(self.joint_indices) != n:
            raise RuntimeError(f'URDF has {len(self.joint_indices)} revolute joints, expected {n}')
        for link in range(-1, pb.getNumJoints(b, physicsClientId=c)):
            pb.changeDynamics(b, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                              physicsClientId=c)
        if chain is None:
            for j, q, qd in zip(self.joint_indices, q0, qd0):
                pb.resetJointState(b, j, q, qd, physicsClientId=c)
        else:
            chain.reset(pb, c, q0, qd0)
        free = self.joint_indices if chain is None else chain.tree_joints
        pb.setJointMotorControlArray(b, free, pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0] * len(free), forces=[0.0] * len(free),
                                     physicsClientId=c)
        self.dof = n
        self.step_count = 0
        self._efforts = np.zeros(n)
        self._brakes = np.zeros(n, dtype=bool)
        self._no_brakes = np.zeros(n, dtype=bool)
        self._target, self._force = np.zeros(n), np.zeros(n)
        self.read()
        # the compiled kernel loads (or compiles) on its first call: here, not in the first
        # cycle of a real-time run, where it cost the watchdogs ~0.2 s of lateness
        zero = np.zeros(n)
        motor_targets(zero, zero, self._no_brakes, self._has_brake, self._lower, self._upper,
                      self._friction, 0.0, 0.0, 0.0, np.zeros(n), np.zeros(n))

    @property
    def time(self) -> float:
        return self.step_count * self.options.time_step

    def reset(self, positions, velocities):
        """Put the arm at ``positions`` (rad) and ``velocities`` (rad/s) of the motors' joints,
        a closed loop's passive joints where the loop closes; the time runs on."""
        q, qd = np.array(positions, dtype=float), np.array(velocities, dtype=float)
        for name, v in (('positions', q), ('velocities', qd)):
            if v.shape != (self.dof,) or not np.isfinite(v).all():
                raise ValueError(f'{name}: expected {self.dof} finite values, got {v.tolist()}')
        pb, c = self._pb, self.client
        if self.closed_chain is None:
            for j, angle, rate in zip(self.joint_indices, q, qd):
                pb.resetJointState(self.body, j, angle, rate, physicsClientId=c)
        else:
            self.closed_chain.reset(pb, c, q, qd)
        return self.read()

    def read(self) -> PlantState:
        states = self._pb.getJointStates(self.body, self.joint_indices, physicsClientId=self.client)
        q = np.fromiter((s[0] for s in states), float, self.dof)
        qd = np.fromiter((s[1] for s in states), float, self.dof)
        self._q, self._qd = q, qd
        return PlantState(self.time, q.copy(), qd.copy(), self._efforts.copy())

    def _motor_targets(self, q: np.ndarray, qd: np.ndarray, brakes: np.ndarray):
        """(target velocity, max force) per joint: brake, limit stop, or friction."""
        opt = self.options
        motor_targets(q, qd, brakes, self._has_brake, self._lower, self._upper, self._friction,
                      opt.stop_stiffness, opt.stop_torque, opt.brake_torque,
                      self._target, self._force)
        return self._target, self._force

    def step(self, efforts, brakes=None) -> PlantState:
        """Apply drive torques (N*m) and brake states for one period, then integrate it."""
        efforts = np.asarray(efforts, dtype=float)
        if efforts.shape != (self.dof,) or not np.isfinite(efforts).all():
            raise ValueError(f'efforts: expected {self.dof} finite values, got {efforts.tolist()}')
        brakes = self._no_brakes if brakes is None else np.asarray(brakes, bool)
        pb, c, b = self._pb, self.client, self.body
        q, qd = self._q, self._qd          # the state the last step ended in (read once)
        target, force = self._motor_targets(q, qd, brakes)
        pb.setJointMotorControlArray(b, self.joint_indices, pb.VELOCITY_CONTROL,
                                     targetVelocities=target.tolist(), forces=force.tolist(),
                                     physicsClientId=c)
        pb.setJointMotorControlArray(b, self.joint_indices, pb.TORQUE_CONTROL,
                                     forces=efforts.tolist(), physicsClientId=c)
        pb.stepSimulation(physicsClientId=c)
        self.step_count += 1
        self._efforts = efforts
        self._brakes = brakes
        return self.read()

    def step_cycle(self, efforts: np.ndarray, brakes: np.ndarray):
        """Several periods at once (one controller cycle): rows of ``efforts`` (N*m) and
        ``brakes``; the samples (positions, velocities, efforts), one row per period. The same
        as :meth:`step` row by row, bit for bit, with one check and no per-period records."""
        efforts = np.asarray(efforts, dtype=float)
        brakes = np.asarray(brakes, dtype=bool)
        n, dof = efforts.shape
        if dof != self.dof or brakes.shape != efforts.shape or not np.isfinite(efforts).all():
            raise ValueError(f'efforts: expected rows of {self.dof} finite values, got {efforts.tolist()}')
        pb, c, b, joints = self._pb, self.client, self.body, self.joint_indices
        set_motors, step, get_states = pb.setJointMotorControlArray, pb.stepSimulation, pb.getJointStates
        velocity_control, torque_control = pb.VELOCITY_CONTROL, pb.TORQUE_CONTROL
        pos, vel = np.empty((n, dof)), np.empty((n, dof))
        q, qd = self._q, self._qd
        rows = efforts.tolist()                 # the drives' torques, converted once
        target, force = self._target, self._force
        opt = self.options
        # the serial arm: the kernel called directly (the closed chain also sets its passive
        # stops' motors in its _motor_targets)
        direct = type(self)._motor_targets is Plant._motor_targets
        limits = (self._has_brake, self._lower, self._upper, self._friction, opt.stop_stiffness,
                  opt.stop_torque, opt.brake_torque, target, force)
        for p in range(n):
            if direct:
                motor_targets(q, qd, brakes[p], *limits)
            else:
                target, force = self._motor_targets(q, qd, brakes[p])
            set_motors(b, joints, velocity_control, targetVelocities=target.tolist(),
                       forces=force.tolist(), physicsClientId=c)
            set_motors(b, joints, torque_control, forces=rows[p], physicsClientId=c)
            step(physicsClientId=c)
            states = get_states(b, joints, physicsClientId=c)
            q, qd = pos[p], vel[p]
            j = 0
            for s in states:                  # (position, velocity, reactions, torque)
                q[j] = s[0]
                qd[j] = s[1]
                j += 1
        self.step_count += n
        self._q, self._qd = pos[-1].copy(), vel[-1].copy()
        self._efforts, self._brakes = efforts[-1].copy(), brakes[-1].copy()
        return pos, vel, efforts.copy()

    def close(self):
        if self.client is not None:
            self._pb.disconnect(self.client)
            self.client = None


class _ClosedChainPlant(Plant):
    """The plant of an arm whose loop is closed by a pin (:mod:`umis_sim.closed_chain`).

    The same as :class:`Plant` per motor (torque on the motor's joint, friction, stops,
    brakes; positions and rates read on it: the crank's angle is seed 000's theta_3). The
    passive joints' stops (``kinematics.serial_joints``, the elbow alpha) act through their
    own velocity motors, from q_s = G q of the motors' state.
    """

    def __init__(self, description: RobotDescription, options: PlantOptions = PlantOptions()):
        super().__init__(description, options)
        chain = self.closed_chain
        self._stop_rows = chain.passive_stop_rows
        k = len(chain.passive_stop_joints)
        self._stop_lower, self._stop_upper = chain.passive_lower, chain.passive_upper
        self._stop_none, self._stop_friction = np.zeros(k, dtype=bool), np.zeros((k, 4))
        self._stop_target, self._stop_force = np.zeros(k), np.zeros(k)

    def _motor_targets(self, q: np.ndarray, qd: np.ndarray, brakes: np.ndarray):
        """The motors' (target, force), and the passive stops' motors set for the period."""
        opt = self.options
        if len(self._stop_rows):
            motor_targets(self._stop_rows @ q, self._stop_rows @ qd, self._stop_none,
                          self._stop_none, self._stop_lower, self._stop_upper, self._stop_friction,
                          opt.stop_stiffness, opt.stop_torque, opt.brake_torque,
                          self._stop_target, self._stop_force)
            self._pb.setJointMotorControlArray(
                self.body, self.closed_chain.passive_stop_joints, self._pb.VELOCITY_CONTROL,
                targetVelocities=self._stop_target.tolist(), forces=self._stop_force.tolist(),
                physicsClientId=self.client)
        return super()._motor_targets(q, qd, brakes)

    def closure_error(self) -> float:
        """Largest gap (m) between the two points a pin of the loop holds together."""
        return self.closed_chain.closure_error(self._pb, self.client)
