"""A payload at the tool point, as part of the last link (no ROS).

The plant carries its payload as a point mass at the tool point (the URDF's ``tool`` link);
the controller and the planner get the same mass here, lumped into the last link's inertial
data: mass m + m_p, centre of mass the weighted mean, inertia about the new centre by the
parallel-axis theorem (Steiner), in DH frame n, as the description gives the links.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .description import RobotDescription

__all__ = ['with_payload']


def _steiner(inertia, mass, offset):
    """Inertia about a point ``offset`` away from the centre of mass (kg*m^2)."""
    d = np.asarray(offset, dtype=float)
    return np.asarray(inertia, dtype=float) + mass * (d @ d * np.eye(3) - np.outer(d, d))


def with_payload(description: RobotDescription, mass: float) -> RobotDescription:
    """The description with a point mass ``mass`` (kg) at the tool point; 0: unchanged."""
    if not (isinstance(mass, (int, float)) and math.isfinite(mass) and mass >= 0.0):
        raise ValueError(f'payload_mass: must be a finite mass >= 0 kg, got {mass!r}')
    if mass == 0.0:
        return description
    if description.payload.max_peak and mass > description.payload.max_peak:
        raise ValueError(f'payload_mass: {mass:g} kg is beyond the arm\'s peak payload '
                         f'({description.payload.max_peak:g} kg, payload.max_peak)')
    last = description.links[-1]
    m0, c0 = last.mass, np.asarray(last.center_of_mass, dtype=float)
    p = np.asarray(description.tool.xyz, dtype=float)     # the tool point in frame n
    m = m0 + mass
    c = (m0 * c0 + mass * p) / m
    inertia = _steiner(last.inertia, m0, c0 - c) + _steiner(np.zeros((3, 3)), mass, p - c)
    link = replace(last, mass=m, center_of_mass=tuple(c),
                   inertia=tuple(tuple(float(x) for x in row) for row in inertia))
    return replace(description, links=description.links[:-1] + (link,))
