"""URDF of a closed-loop arm: the tree of the real mechanism, and where its loop closes.

A description with ``loop_bodies`` (seed 000's parallelogram: a crank and a coupler) is one
tree of revolute steps whose angles are linear in the actuated joints q
(:func:`~umis_control.model.coupled_chain.chain_tree`). The mechanism's tree follows from it:

- every step is a revolute joint (URDF ``continuous``: the stops are the plant's, a URDF
  limit would be a hard one in pybullet), its angle coefficients . q; its offset is folded into the
  joint's origin, so that every joint reads 0 at q = 0;
- a step on the same axis as an earlier sibling, with the same coefficients, is not a joint:
  it is a frame fixed to that sibling's body (the coupler's first step is the crank's frame
  turned by its offset, so the coupler hangs off the crank);
- motor j drives the one joint whose angle is q_j (coefficients e_j): the DH chain's joints
  where G has the row e_j, a loop body's joint (the crank) for a motor that drives the chain
  only through the coupling; the other joints are passive (the elbow, the coupler's pivot);
- the loop closes where a loop body that carries no other body (the coupler) shares a point
  with a link of the chain for every q, a point their common ancestor does not hold (the
  coupler's free end b, on the forearm): found from the model's kinematics, checked to 1e-9 m.
  URDF cannot close a loop, so the closure is returned for the simulator's constraint.
A drive's rotor (``drive.rotor_inertia``, N^2 J_m about the axis of the body its motor turns)
is not in the file either (with it a thin body's tensor fails the triangle inequality URDF
readers check): ``rotors`` says which links carry which, for the simulator to add.

Each step's frame is a link named after the body it carries (the description's link and loop
body names, with their inertial data as given, in that frame); a revolute joint's child is a
massless ``axis_<joint>`` link (modified DH: the frame before Tz(d)). ``base_link`` is DH
frame 0; ``tool`` a frame at the tool point (the payload's point mass).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from .coupled_chain import chain_tree
from .description import RobotDescription
from .errors import ModelError
from .robot import RobotModel
from .urdf import _cylinder_between, _f, _massless_inertial

__all__ = ['LoopTree', 'TreeJoint', 'LoopClosure', 'loop_tree']

_CLOSURE_TOLERANCE = 1e-9        # m: a closure point must coincide this well on every sample
_CLOSURE_SAMPLES = 12            # configurations the closure is solved and checked on
_SAME_AXIS_TOLERANCE = 1e-12     # steps whose fixed parts differ less share an axis
_BAR_RADIUS = 0.015              # m, the visuals' bars


@dataclass(frozen=True)
class TreeJoint:
    """A revolute joint of the tree: its angle (rad) is ``coefficients`` . q."""
    name: str
    coefficients: np.ndarray         # (dof,)
    motor: int                       # index of the motor that drives it, -1: passive
    serial_index: int                # the row of q_s = G q it turns (a DH joint), -1: none


@dataclass(frozen=True)
class LoopClosure:
    """The point where the loop closes, in two links' frames (m): a pin joint there."""
    parent_link: str                 # the loop body that carries no other body (the coupler)
    child_link: str                  # the chain's link it joins (the forearm)
    point_in_parent: np.ndarray
    point_in_child: np.ndarray
    parent_step: int                 # the two links' steps in the model's chain tree
    child_step: int


@dataclass(frozen=True)
class LoopTree:
    """The URDF text, its revolute joints in document order, and the loop closures."""
    urdf: str
    joints: tuple                    # TreeJoint
    closures: tuple                  # LoopClosure
    steps: tuple                     # the model's chain tree steps
    step_joints: tuple               # per step, the index in ``joints`` of the joint turning it
    rotors: tuple = ()               # (link, rotor inertia 3x3 in its frame): for the simulator

    @property
    def motor_joint_names(self) -> list:
        """The joint motor j drives, for j = 0..dof-1."""
        by_motor = {j.motor: j.name for j in self.joints if j.motor >= 0}
        return [by_motor[m] for m in range(len(by_motor))]

    @property
    def coupling(self) -> np.ndarray:
        """C (joints x dof): the tree's joint angles are C q."""
        return np.array([j.coefficients for j in self.joints])

    def closure_gaps(self, joint_angles) -> np.ndarray:
        """Per closure, the distance (m) between its two points with the tree's joints at
        ``joint_angles`` (rad, in ``joints`` order): 0 on the closed loop."""
        angles = np.asarray(joint_angles, dtype=float)
        R, o = _step_frames(self.steps, [s.offset + angles[j]
                                         for s, j in zip(self.steps, self.step_joints)])
        return np.array([np.linalg.norm(R[c.parent_step] @ c.point_in_parent + o[c.parent_step]
                                        - R[c.child_step] @ c.point_in_child - o[c.child_step])
                         for c in self.closures])


def _rpy(R: np.ndarray) -> tuple:
    """URDF roll-pitch-yaw of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:          # gimbal lock: roll carries it all
        return (math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0)
    return (math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0]))


def _origin(rotation: np.ndarray, translation) -> str:
    return (f'<origin xyz="{" ".join(_f(v) for v in translation)}" '
            f'rpy="{" ".join(_f(v) for v in _rpy(rotation))}"/>')


def _rot_z(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _inertial(mass: float, center_of_mass, inertia) -> str:
    I = np.asarray(inertia, dtype=float)
    return (f'<inertial>{_origin(np.eye(3), center_of_mass)}<mass value="{_f(mass)}"/>'
            f'<inertia ixx="{_f(I[0, 0])}" ixy="{_f(I[0, 1])}" ixz="{_f(I[0, 2])}" '
            f'iyy="{_f(I[1, 1])}" iyz="{_f(I[1, 2])}" izz="{_f(I[2, 2])}"/></inertial>')


_MASSLESS = _massless_inertial()


def _bar(point) -> str:
    """A visual bar from the link frame's origin to ``point`` (m)."""
    return _cylinder_between((0.0, 0.0, 0.0), point, _BAR_RADIUS, 'link')


def _step_frames(steps, thetas) -> tuple:
    """Rotations and origins (base frame) of every step's frame, step k turned by thetas[k]."""
    R, o = [], []
    for step, theta in zip(steps, thetas):
        Rp, op = (np.eye(3), np.zeros(3)) if step.parent < 0 else (R[step.parent], o[step.parent])
        turned = Rp @ step.pre_rotation @ _rot_z(theta)
        R.append(turned @ step.post_rotation)
        o.append(op + Rp @ step.pre_translation + turned @ step.post_translation)
    return R, o


def _same_axis(a, b) -> bool:
    return (a.parent == b.parent
            and np.allclose(a.pre_rotation, b.pre_rotation, rtol=0, atol=_SAME_AXIS_TOLERANCE)
            and np.allclose(a.pre_translation, b.pre_translation, rtol=0,
                            atol=_SAME_AXIS_TOLERANCE)
            and np.array_equal(a.coefficients, b.coefficients))


def _step_names(description: RobotDescription) -> list:
    """The link name of every step's frame: the chain's links, the loop bodies (their last
    step), ``<body>_step_<k>`` for a loop body's intermediate frames."""
    names = [l.name for l in description.links]
    for body in description.loop_bodies:
        names += [f'{body.name}_step_{k + 1}' for k in range(len(body.steps) - 1)] + [body.name]
    return names


def _find_closures(model: RobotModel, tree, carrier: list, names: list) -> tuple:
    """The pin joints that close the loop (see the module's docstring). ``carrier[k]``: the
    joint whose body frame k is fixed to."""
    dof = model.dof
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(_CLOSURE_SAMPLES):
        q = rng.uniform(model.lower_limits, model.upper_limits)
        samples.append(_step_frames(tree.steps, [s.offset + s.coefficients @ q
                                                 for s in tree.steps]))

    def ancestors(k):
        """The joints from k's body down to the base, in the mechanism's tree."""
        out = []
        while k >= 0:
            out.append(carrier[k])
            k = tree.steps[carrier[k]].parent
        return out

    joints = [r for r in range(len(tree.steps)) if carrier[r] == r]
    closures = []
    for body in tree.bodies[dof:]:
        A = body.step
        if any(carrier[A] in ancestors(tree.steps[r].parent) for r in joints if r != carrier[A]):
            continue                                   # another body hangs off it: not a leaf
        below_A = ancestors(A)
        for B in range(dof):                           # the chain's links, base side first
            if B in below_A:
                continue
            rows = np.vstack([np.hstack([R[A], -R[B]]) for R, _ in samples])
            rhs = np.concatenate([o[B] - o[A] for _, o in samples])
            x = np.linalg.lstsq(rows, rhs, rcond=None)[0]
            if np.max(np.abs(rows @ x - rhs)) > _CLOSURE_TOLERANCE:
                continue
            common = next((k for k in below_A if k in ancestors(B)), -1)
            world = np.array([R[A] @ x[:3] + o[A] for R, o in samples])
            held = world if common < 0 else np.array(
                [R[common].T @ (p - o[common]) for (R, o), p in zip(samples, world)])
            if np.max(np.ptp(held, axis=0)) < _CLOSURE_TOLERANCE:
                continue                               # a pivot the tree already has
            x[np.abs(x) < _CLOSURE_TOLERANCE] = 0.0    # the least squares' round-off
            closures.append(LoopClosure(names[A], names[B], x[:3], x[3:], A, B))
            break
        else:
            raise ModelError(f'{model.description.source}: loop body {names[A]!r} carries no '
                             'other body but closes on no link of the chain (no point of it '
                             'stays on one link for every q)')
    return tuple(closures)


def loop_tree(description: RobotDescription, payload_mass: float = 0.0) -> LoopTree:
    """The URDF of a description with loop bodies (see the module's docstring)."""
    if not (payload_mass >= 0.0 and math.isfinite(payload_mass)):
        raise ValueError(f'payload_mass: must be a finite non-negative mass, got {payload_mass!r}')
    if not description.loop_bodies:
        raise ModelError(f'{description.source}: no loop bodies, no loop to close')
    model = RobotModel.from_description(description)
    tree = chain_tree(model)
    dof = model.dof
    names = _step_names(description)
    bodies_on_step = {b.step: i for i, b in enumerate(tree.bodies)}

    # which steps are joints, which are frames fixed to a sibling's body
    carrier = []                 # carrier[k]: the step whose joint turns frame k (k or a sibling)
    for k, step in enumerate(tree.steps):
        carrier.append(next((r for r in range(k) if carrier[r] == r
                             and _same_axis(tree.steps[r], step)), k))
    serial_names = description.kinematics.serial_names or tuple(description.joint_names)

    joints, joint_name = [], {}
    for k, step in enumerate(tree.steps):
        if carrier[k] != k:
            continue
        c = step.coefficients
        unit = np.flatnonzero(c)
        motor = int(unit[0]) if len(unit) == 1 and c[unit[0]] == 1.0 else -1
        if motor >= 0:                  # a motor's joint takes the motor's name
            joint_name[k] = description.joints[motor].name
        else:                           # passive: the chain's coordinate, or the loop body's
            joint_name[k] = serial_names[k] if k < dof else names[k] + '_joint'
        joints.append((k, joint_name[k], motor))
    motors = [m for _, _, m in joints if m >= 0]
    if sorted(motors) != list(range(dof)):
        raise ModelError(f'{description.source}: the plant needs one joint per motor, turned by '
                         f'that motor alone (coefficients e_j); the tree has motors {motors}')

    closures = _find_closures(model, tree, carrier, names)

    out = ['<?xml version="1.0"?>',
           f'<!-- Generated from {description.source} by umis_control.model.urdf_loop: do not '
           'edit. The loop is closed by the simulator, not by this file: -->']
    out += [f'<!-- loop closure: {c.parent_link} {c.point_in_parent.tolist()} = '
            f'{c.child_link} {c.point_in_child.tolist()} (m) -->' for c in closures]
    out += [f'<robot name={quoteattr(description.name)}>',
            '<material name="joint"><color rgba="0.9 0.5 0.1 1"/></material>',
            '<material name="link"><color rgba="0.7 0.7 0.75 1"/></material>',
            '<link name="base_link"/>']
    # visual bars: from each frame to the joints and closure points it carries
    bars = {name: '' for name in names}
    for step in tree.steps:
        if step.parent >= 0:
            bars[names[step.parent]] += _bar(step.pre_translation)
    for c in closures:
        bars[c.parent_link] += _bar(c.point_in_parent)
    for k, step in enumerate(tree.steps):
        parent = 'base_link' if step.parent < 0 else names[step.parent]
        if k in bodies_on_step:
            b = tree.bodies[bodies_on_step[k]]
            inertial = _inertial(b.mass, b.center_of_mass, b.inertia)
        else:
            inertial = _MASSLESS
        r = carrier[k]
        if r == k:
            axis = f'axis_{joint_name[k]}'
            origin = _origin(step.pre_rotation @ _rot_z(step.offset), step.pre_translation)
            # continuous: the stops are the plant's (a URDF limit is a hard one in pybullet)
            out.append(f'<joint name={quoteattr(joint_name[k])} type="continuous">'
                       f'<parent link={quoteattr(parent)}/><child link={quoteattr(axis)}/>'
                       f'{origin}<axis xyz="0 0 1"/><dynamics damping="0" friction="0"/></joint>')
            joint_visual = ('<visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder '
                            'radius="0.03" length="0.06"/></geometry><material name="joint"/>'
                            '</visual>')
            out.append(f'<link name={quoteattr(axis)}>{_MASSLESS}{joint_visual}'
                       f'{_bar(step.post_translation)}</link>')
            fixed_R, fixed_p = step.post_rotation, step.post_translation
        else:                   # a frame of the sibling's body, turned by the offsets' difference
            axis = f'axis_{joint_name[r]}'
            turn = _rot_z(step.offset - tree.steps[r].offset)
            fixed_R, fixed_p = turn @ step.post_rotation, turn @ step.post_translation
        out.append(f'<joint name={quoteattr(names[k] + "_fixed")} type="fixed">'
                   f'<parent link={quoteattr(axis)}/><child link={quoteattr(names[k])}/>'
                   f'{_origin(fixed_R, fixed_p)}</joint>')
        out.append(f'<link name={quoteattr(names[k])}>{inertial}{bars[names[k]]}</link>')
    tool = description.tool
    point = _inertial(payload_mass, (0.0, 0.0, 0.0), np.zeros((3, 3)))
    out.append(f'<joint name={quoteattr(tool.name + "_fixed")} type="fixed">'
               f'<parent link={quoteattr(names[dof - 1])}/><child link={quoteattr(tool.name)}/>'
               f'{_origin(model.tool_transform[:3, :3], tool.xyz)}</joint>')
    out.append(f'<link name={quoteattr(tool.name)}>{point}</link>')
    out.append('</robot>')
    tree_joints = tuple(TreeJoint(name, tree.steps[k].coefficients.copy(), motor,
                                  k if k < dof else -1) for k, name, motor in joints)
    position = {k: i for i, (k, _, _) in enumerate(joints)}
    rotors = tuple((names[b.step], b.rotor.copy()) for b in tree.bodies if b.rotor.any())
    return LoopTree('\n'.join(out) + '\n', tree_joints, closures, tree.steps,
                    tuple(position[carrier[k]] for k in range(len(tree.steps))), rotors)
