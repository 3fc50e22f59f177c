"""A closed-loop arm in pybullet: the mechanism's tree, the pins that close its loop, its
passive joints' stops.

The URDF (:func:`umis_control.model.urdf_loop.loop_tree`) is the tree of the real mechanism:
the description's bodies as links, one revolute joint per motor and the passive ones (seed
000: the elbow alpha and the coupler's pivot). Each loop closure is a point-to-point
constraint (``JOINT_POINT2POINT``) between the two links' closure points: in a planar loop a
pin there closes it (its three rows have rank 2; Gauss-Seidel takes the redundant one in its
stride). The parallelogram's passive angles are linear in q (alpha = theta_3 - theta_2), so
the pin's velocity-level constraint has no curvature term along the motion: semi-implicit
Euler keeps the loop closed to round-off (1e-16 m), and the Baumgarte term (:data:`LOOP_ERP`)
only mops up what a stop's impact or the solver's tolerance leaves. The
constraint solver runs to convergence (:data:`SOLVER_ITERATIONS`, :data:`SOLVER_RESIDUAL`),
(a drive's rotor, N^2 J_m about its joint's axis, is added to the principal inertia of the
body its motor turns, as the model carries it), so that the constrained accelerations are the
model's to 1e-9 rather than to the solver's
default tolerance (tests/test_enp_plant.py). Holding still is what converges slowest (the
pin and the motors' stiction): 500 sweeps leave a creep of 5e-9 rad/s (200: 5e-6 rad/s).
The rotors (0.8 kg*m^2 on the crank, beside a 0.56 kg coupler) slow the sweeps' convergence
on fast states: 1000 sweeps left 5e-5 of relative acceleration error on one of 200 random
states, 2000 leave 4e-9; a step costs about 0.35 ms at rest or moving as a move does
(the cap binds only on such states).
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass

import numpy as np

from umis_control.model.description import RobotDescription
from umis_control.model.urdf_loop import LoopTree, loop_tree

__all__ = ['ClosedChain', 'load_closed_chain', 'SOLVER_ITERATIONS', 'SOLVER_RESIDUAL', 'LOOP_ERP',
           'PIN_MAX_FORCE']

SOLVER_ITERATIONS = 2000    # Gauss-Seidel sweeps per step at most
SOLVER_RESIDUAL = 1e-24     # (N*s)^2: stop sweeping below; stiction converges slowest
LOOP_ERP = 0.2              # share of the loop's position error corrected per step (Baumgarte)
PIN_MAX_FORCE = 1.0e9       # N: a pin, not a limited force (the default is 500 N)


@dataclass(frozen=True)
class ClosedChain:
    """The loaded arm: pybullet body, joint indices and the loop's pins."""
    tree: LoopTree
    body: int
    tree_joints: list        # pybullet index of every revolute joint of the tree (tree order)
    motor_joints: list       # pybullet index of the joint motor j drives
    passive_stop_joints: list    # pybullet indices of passive joints with a stop
    passive_stop_rows: np.ndarray    # (stops, dof): their angles are these rows . q
    passive_lower: np.ndarray    # rad, their stops
    passive_upper: np.ndarray
    pins: tuple              # pybullet constraint ids, one per closure

    def reset(self, pb, client: int, q: np.ndarray, qd: np.ndarray):
        """Every joint of the tree at the closed loop's angles C q and rates C qd."""
        C = self.tree.coupling
        for j, angle, rate in zip(self.tree_joints, C @ q, C @ qd):
            pb.resetJointState(self.body, j, float(angle), float(rate), physicsClientId=client)

    def closure_error(self, pb, client: int) -> float:
        """Largest gap (m) between the two points a pin holds together, from the tree's joint
        angles (``getLinkState`` is single precision: 3e-8 m)."""
        angles = [s[0] for s in pb.getJointStates(self.body, self.tree_joints,
                                                  physicsClientId=client)]
        return float(np.max(self.tree.closure_gaps(angles)))


def _in_inertial_frame(pb, client: int, body: int, link: int, point) -> list:
    """A point of a link's URDF frame in its centre-of-mass frame (pybullet's link frame)."""
    info = pb.getDynamicsInfo(body, link, physicsClientId=client)
    R = np.array(pb.getMatrixFromQuaternion(info[4])).reshape(3, 3)
    return (R.T @ (np.asarray(point) - np.array(info[3]))).tolist()


def _add_rotor(pb, client: int, body: int, link: int, name: str, rotor: np.ndarray):
    """A drive's rotor (N^2 J_m u u^T in the link's frame) added to the link's principal
    inertias (``changeDynamics``: the URDF reader would have refused the sum's tensor)."""
    info = pb.getDynamicsInfo(body, link, physicsClientId=client)
    R = np.array(pb.getMatrixFromQuaternion(info[4])).reshape(3, 3)    # principal axes
    added = R.T @ rotor @ R
    if np.max(np.abs(added - np.diag(np.diag(added)))) > 1e-12 * np.max(np.abs(added)):
        raise ValueError(f'link {name}: its rotor\'s axis is not a principal axis of its inertia')
    pb.changeDynamics(body, link, localInertiaDiagonal=(np.array(info[2]) + np.diag(added)).tolist(),
                      physicsClientId=client)


def load_closed_chain(pb, client: int, description: RobotDescription,
                      payload_mass: float) -> ClosedChain:
    """Load the tree, close its loop, set the solver; joints' motors and damping untouched."""
    tree = loop_tree(description, payload_mass)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'plant.urdf')
        with open(path, 'w', encoding='utf-8') as f:
            f.write(tree.urdf)
        body = pb.loadURDF(path, useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                           physicsClientId=client)
    joint_index, link_index = {}, {}
    for i in range(pb.getNumJoints(body, physicsClientId=client)):
        info = pb.getJointInfo(body, i, physicsClientId=client)
        joint_index[info[1].decode()], link_index[info[12].decode()] = i, i
    tree_joints = [joint_index[j.name] for j in tree.joints]
    motor_joints = [joint_index[name] for name in tree.motor_joint_names]
    stops = [(joint_index[j.name], j.coefficients, p.min, p.max)
             for p in description.kinematics.passive_limits
             for j in tree.joints if j.serial_index == p.index and j.motor < 0]
    if len(stops) != len(description.kinematics.passive_limits):
        raise ValueError(f'{description.source}: kinematics.serial_joints: every passive stop '
                         'must be on a passive joint of the tree (a DH joint no motor turns alone)')
    pins = []
    for closure in tree.closures:
        parent, child = link_index[closure.parent_link], link_index[closure.child_link]
        cid = pb.createConstraint(
            body, parent, body, child, pb.JOINT_POINT2POINT, [0.0, 0.0, 0.0],
            _in_inertial_frame(pb, client, body, parent, closure.point_in_parent),
            _in_inertial_frame(pb, client, body, child, closure.point_in_child),
            physicsClientId=client)
        pb.changeConstraint(cid, maxForce=PIN_MAX_FORCE, physicsClientId=client)
        pins.append(cid)
    for link, rotor in tree.rotors:
        _add_rotor(pb, client, body, link_index[link], link, rotor)
    pb.setPhysicsEngineParameter(numSolverIterations=SOLVER_ITERATIONS,
                                 solverResidualThreshold=SOLVER_RESIDUAL, erp=LOOP_ERP,
                                 physicsClientId=client)
    dof = description.dof
    return ClosedChain(tree, body, tree_joints, motor_joints, [s[0] for s in stops],
                       np.array([s[1] for s in stops]).reshape(len(stops), dof),
                       np.array([s[2] for s in stops]), np.array([s[3] for s in stops]),
                       tuple(pins))
