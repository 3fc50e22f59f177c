"""URDF of the arm, generated from the robot description (the description stays the source).

URDF cannot put a revolute joint's axis anywhere but through the child frame's origin,
while standard DH turns joint i about z_{i-1} and places frame i at d_i, a_i from it. So
each axis gets two links:

    link_{i-1} --joint_i (revolute, about z)--> axis_i --axis_i_fixed (Tz(d) Tx(a) Rx(alpha))--> link_i

``link_i`` is exactly DH frame i and carries link i's inertial data as given in the
description (centre of mass and inertia in DH frame i, no conversion). ``axis_i`` is
massless (explicit zero inertial, so that pybullet does not invent a 1 kg default).
``link_6`` is the flange; ``tool`` is a massless frame at the tool point. ``base_link`` is
DH frame 0. Visuals are simple cylinders, for rviz; there are no collision shapes.

A description with loop bodies (seed 000's parallelogram) gets the tree of its mechanism
instead, from :mod:`umis_control.model.urdf_loop`.
"""
from __future__ import annotations

import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .description import RobotDescription
from .description_records import DHConvention
from .errors import ModelError

__all__ = ['urdf_string', 'write_urdf', 'revolute_joint_names', 'dh_frame_link_names']


def _f(x: float) -> str:
    return repr(float(x))


def _origin(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> str:
    return (f'<origin xyz="{" ".join(_f(v) for v in xyz)}" '
            f'rpy="{" ".join(_f(v) for v in rpy)}"/>')


def _massless_inertial() -> str:
    return ('<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0"/>'
            '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>')


def _cylinder_between(p0, p1, radius: float, material: str) -> str:
    """A visual cylinder from p0 to p1 (in the link frame); empty if they coincide."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    v = p1 - p0
    length = float(np.linalg.norm(v))
    if length < 1e-6:
        return ''
    u = v / length
    # rotate z onto u: roll about x then pitch about y (URDF rpy)
    pitch = math.atan2(math.hypot(u[0], u[1]), u[2])
    yaw = math.atan2(u[1], u[0])
    mid = 0.5 * (p0 + p1)
    return (f'<visual>{_origin(mid, (0.0, pitch, yaw))}<geometry><cylinder radius="{_f(radius)}" '
            f'length="{_f(length)}"/></geometry><material name="{material}"/></visual>')


def revolute_joint_names(description: RobotDescription) -> list:
    return [j.name for j in description.joints]


def dh_frame_link_names(description: RobotDescription) -> list:
    """URDF link names of DH frames 0..n (base_link, then the description's link names)."""
    return ['base_link'] + [l.name for l in description.links]


def urdf_string(description: RobotDescription, payload_mass: float = 0.0) -> str:
    """The URDF text. ``payload_mass`` (kg) puts a point mass at the tool point."""
    if not (payload_mass >= 0.0 and math.isfinite(payload_mass)):
        raise ValueError(f'payload_mass: must be a finite non-negative mass, got {payload_mass!r}')
    k = description.kinematics
    if description.loop_bodies:         # the mechanism's tree; the loop is closed by the plant
        from .urdf_loop import loop_tree    # (it takes this module's XML helpers)
        return loop_tree(description, payload_mass).urdf
    if k.convention is not DHConvention.STANDARD or k.coupling:
        raise ModelError(f'{description.source}: the URDF generator writes a serial chain in '
                         'standard DH, or the tree of an arm with loop bodies; this description '
                         'has a coupling or modified DH without loop bodies')
    names = dh_frame_link_names(description)
    out = ['<?xml version="1.0"?>',
           f'<!-- Generated from {description.source} by umis_control.model.urdf: do not edit. -->',
           f'<robot name={quoteattr(description.name)}>',
           '<material name="joint"><color rgba="0.9 0.5 0.1 1"/></material>',
           '<material name="link"><color rgba="0.7 0.7 0.75 1"/></material>',
           '<material name="tool"><color rgba="0.2 0.4 0.9 1"/></material>',
           f'<link name="{names[0]}"/>']
    for i, (joint, link) in enumerate(zip(description.joints, description.links)):
        dh, lim = joint.dh, joint.limits
        axis = f'axis_{i + 1}'
        # joint_i turns axis_i about z_{i-1} by q_i = theta_i
        out.append(
            f'<joint name={quoteattr(joint.name)} type="revolute"><parent link="{names[i]}"/>'
            f'<child link="{axis}"/>{_origin()}<axis xyz="0 0 1"/>'
            f'<limit lower="{_f(lim.dh_min)}" upper="{_f(lim.dh_max)}" '
            f'effort="{_f(lim.effort)}" velocity="{_f(lim.velocity)}"/>'
            f'<dynamics damping="0" friction="0"/></joint>')
        # visual of the link segment, drawn in axis_i: from the joint to the origin of frame i
        end = (dh.a, 0.0, dh.d)
        segment = _cylinder_between((0, 0, 0), (0, 0, dh.d), 0.04, 'link') + \
            _cylinder_between((0, 0, dh.d), end, 0.04, 'link')
        joint_visual = (f'<visual>{_origin()}<geometry><cylinder radius="0.06" length="0.12"/>'
                        f'</geometry><material name="joint"/></visual>')
        out.append(f'<link name="{axis}">{_massless_inertial()}{joint_visual}{segment}</link>')
        out.append(
            f'<joint name="{axis}_fixed" type="fixed"><parent link="{axis}"/>'
            f'<child link="{names[i + 1]}"/>{_origin((dh.a, 0.0, dh.d), (dh.alpha, 0.0, 0.0))}'
            f'</joint>')
        I = np.asarray(link.inertia)
        out.append(
            f'<link name={quoteattr(link.name)}><inertial>{_origin(link.center_of_mass)}'
            f'<mass value="{_f(link.mass)}"/><inertia ixx="{_f(I[0, 0])}" ixy="{_f(I[0, 1])}" '
            f'ixz="{_f(I[0, 2])}" iyy="{_f(I[1, 1])}" iyz="{_f(I[1, 2])}" izz="{_f(I[2, 2])}"/>'
            f'</inertial></link>')
    tool = description.tool
    tool_visual = _cylinder_between((0, 0, 0), -np.asarray(tool.xyz), 0.02, 'tool')
    if payload_mass > 0.0:
        inertial = (f'<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{_f(payload_mass)}"/>'
                    '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>')
    else:
        inertial = _massless_inertial()
    out.append(f'<joint name="{tool.name}_fixed" type="fixed"><parent link="{names[-1]}"/>'
               f'<child link={quoteattr(tool.name)}/>{_origin(tool.xyz, tool.rpy)}</joint>')
    out.append(f'<link name={quoteattr(tool.name)}>{inertial}{tool_visual}</link>')
    out.append('</robot>')
    return '\n'.join(out) + '\n'


def write_urdf(description: RobotDescription, path, payload_mass: float = 0.0) -> Path:
    """Write the URDF to ``path`` (atomically: a temporary file, then a rename)."""
    path = Path(path)
    text = urdf_string(description, payload_mass)
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(text, encoding='utf-8')
    tmp.replace(path)
    return path
